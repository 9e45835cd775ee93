"""The dataset's ``manifest.json``: the SHA-256 of every file, and what resume and ``verify`` trust.

A rerun of ``polarwater render`` trusts a frame only when *every* file of it is
listed in the previous manifest and hashes to the listed digest; anything else
(a truncated PNG, a flipped byte, an empty file, a frame written but never
recorded) is rendered again. The manifest a run writes lists only the files it
has just written or just verified that way, so a damaged or stray file is never
blessed. It is rewritten after the sequence files and after every frame, so a
``kill -9`` loses at most the frame in progress.

Every file under the dataset folder is covered, dot files and nested files
named ``manifest.json`` or ``timings.json`` included; only the top-level
``manifest.json``, ``timings.json`` (render times, which differ between runs)
and the folder's lock file are not. :func:`verify` reports files that are
missing, corrupted, or present but unlisted.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from polarwater_detector import fileio, layout
from polarwater_detector.errors import DataError, MissingFileError

MANIFEST = "manifest.json"
TIMINGS = "timings.json"
FORMAT_VERSION = layout.FORMAT_VERSION
NOT_LISTED = (MANIFEST, TIMINGS, fileio.LOCK_NAME)
"""Top-level files the manifest does not cover; the same names in a subfolder are covered."""

_DIGEST = re.compile(r"^[0-9a-f]{64}$")
logger = logging.getLogger(__name__)


def digest(path: Path) -> str | None:
    """SHA-256 of a file, or None when it cannot be read (permissions, a folder, gone)."""
    try:
        return fileio.sha256_file(path)
    except OSError:
        return None


def dataset_files(out: str | Path) -> list[str]:
    """List every file under ``out`` that a manifest must cover, as sorted relative POSIX paths."""
    out = Path(out)
    return sorted(
        p.relative_to(out).as_posix()
        for p in out.rglob("*")
        if p.is_file() and not (p.parent == out and p.name in NOT_LISTED)
    )


def _check_listing(path: Path, files: Any) -> dict[str, str]:
    if not isinstance(files, dict):
        raise DataError(f"{path}: 'files' must be a JSON object of path: sha256, got {type(files).__name__}")
    for rel, digest in files.items():
        pure = PurePosixPath(rel)
        if pure.is_absolute() or ".." in pure.parts or not rel:
            raise DataError(f"{path}: {rel!r} is not a path inside the dataset")
        if not isinstance(digest, str) or not _DIGEST.match(digest):
            raise DataError(f"{path}: {rel}: {digest!r} is not a sha256 digest")
    return dict(files)


def read_manifest(out: str | Path) -> dict[str, str]:
    """Read ``out/manifest.json``: the digest of each listed file, by relative path.

    Raises
    ------
    MissingFileError
        No folder, or no manifest in it.
    DataError
        The manifest is not UTF-8, not JSON, or not ``{"format_version": 1, "files": {...}}``.
    """
    out = Path(out)
    if not out.is_dir():
        raise MissingFileError(f"dataset folder not found: {out}")
    path = out / MANIFEST
    if not path.is_file():
        raise MissingFileError(f"no {MANIFEST} in {out}")
    data = fileio.read_json(path, "manifest")
    if data.get("format_version") != FORMAT_VERSION or "files" not in data:
        raise DataError(f"{path}: not a polarwater manifest of format version {FORMAT_VERSION}")
    return _check_listing(path, data["files"])


@dataclass
class Manifest:
    """The manifest a render is building: files just written or just verified, by digest.

    ``previous`` is what the folder's old manifest listed; :meth:`verified` checks files
    against it, :meth:`add_written` records files this run has just written.
    """

    out: Path
    previous: dict[str, str] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)

    @classmethod
    def resume(cls, out: str | Path) -> Manifest:
        """Start from the folder's manifest; an unusable one is logged and trusts nothing."""
        out = Path(out)
        try:
            previous = read_manifest(out)
        except MissingFileError:
            previous = {}
        except DataError as exc:
            logger.warning("%s; every frame will be rendered again", exc)
            previous = {}
        return cls(out, previous)

    def matches(self, rels: Iterable[str]) -> bool:
        """Tell whether every file in ``rels`` is listed in the old manifest and hashes to its digest."""
        for rel in rels:
            path = self.out / rel
            if rel not in self.previous or not path.is_file():
                return False
            if digest(path) != self.previous[rel]:
                return False
        return True

    def listed(self, rels: Iterable[str]) -> bool:
        """Tell whether the old manifest listed any of ``rels`` (a frame that was once complete)."""
        return any(rel in self.previous for rel in rels)

    def verified(self, rels: Iterable[str]) -> bool:
        """Keep the files ``rels`` when :meth:`matches`; returns whether it did."""
        rels = list(rels)
        if not self.matches(rels):
            return False
        self.files.update({rel: self.previous[rel] for rel in rels})
        return True

    def add_written(self, digests: dict[str, str] | Iterable[str]) -> None:
        """Record files this run has just written: digests by path, or paths to hash now."""
        if isinstance(digests, dict):
            self.files.update(digests)
        else:
            self.files.update({rel: fileio.sha256_file(self.out / rel) for rel in digests})

    def write(self) -> str:
        """Write ``manifest.json`` (atomically) listing exactly :attr:`files`; returns its SHA-256."""
        listing = {"format_version": FORMAT_VERSION, "files": dict(sorted(self.files.items()))}
        return fileio.write_json(self.out / MANIFEST, listing)

    def keep_unchanged(self) -> list[str]:
        """Keep every other file the old manifest lists that still hashes to its digest.

        These are files this run did not write (another sequence of the folder, say), verified
        now; a changed or missing one is left out. Returns the paths left out.
        """
        dropped = []
        for rel in sorted(set(self.previous) - set(self.files)):
            if not self.verified([rel]):
                dropped.append(rel)
        return dropped

    def strays(self) -> list[str]:
        """Files in the folder that this manifest does not list."""
        return sorted(set(dataset_files(self.out)) - set(self.files))


def frame_files(sequence: layout.SequenceLayout, frame: int) -> list[str]:
    """List the relative paths of every file of one frame, its metadata last."""
    return list(sequence.paths(frame).values())


def frame_done(out: str | Path, sequence: layout.SequenceLayout, frame: int) -> bool:
    """Tell whether every file of ``frame`` is listed in ``out``'s manifest and unchanged."""
    return Manifest.resume(out).matches(frame_files(sequence, frame))


def verify(out: str | Path) -> dict[str, list[str]]:
    """Compare a dataset folder with its manifest: missing, corrupted and unlisted files.

    Raises
    ------
    MissingFileError, DataError
        As :func:`read_manifest`.
    """
    out = Path(out)
    listed = read_manifest(out)
    present = set(dataset_files(out))
    return {
        "missing": sorted(set(listed) - present),
        "corrupted": sorted(f for f in set(listed) & present if digest(out / f) != listed[f]),
        "unlisted": sorted(present - set(listed)),
    }


def record_timings(out: str | Path, seq: str, frame: int, timings: dict[str, float]) -> None:
    """Add one frame's timings [s] to ``timings.json``, keyed ``<seq>/<frame>``.

    An unreadable ``timings.json`` is logged and started again.
    """
    path = Path(out) / TIMINGS
    data: dict[str, Any] = {"frames": {}}
    if path.is_file():
        try:
            data = fileio.read_json(path, "timings")
            if not isinstance(data.get("frames"), dict):
                raise DataError(f"{path}: timings must hold a 'frames' object")
        except DataError as exc:
            logger.warning("%s; starting it again", exc)
            data = {"frames": {}}
    data["frames"][f"{seq}/{frame}"] = timings
    fileio.write_json(path, data)


_LAYER_FILE = (
    (re.compile(r"^video_[^/]+/img_\d{9}\.\w+$"), "image"),
    (re.compile(r"^masks/[^/]+/left_mask_\d{9}\.png$"), "mask"),
    (re.compile(r"^meta/[^/]+/img_\d{9}\.json$"), "meta"),
    (re.compile(r"^gt/[^/]+/(?P<kind>[a-z_]+)_\d{9}\.\w+$"), None),
)


def layer_bytes(out: str | Path) -> dict[str, float]:
    """Measure the bytes per frame of each layer of a dataset folder, and their ``total``.

    A frame is a ``meta/<seq>/img_%09d.json`` (each frame has one, written last); a layer's
    figure is its files' bytes over the frames. Sequence files (lists, calibration, scene,
    ``dataset.json``, the manifest) belong to no frame and are not counted.

    Parameters
    ----------
    out : str or pathlib.Path
        A dataset folder, or one being rendered.

    Returns
    -------
    dict of str to float
        Bytes per frame [B] by layer (``image``, ``mask``, ``meta`` and the kinds of
        :data:`polarwater_detector.layout.GT_FILES`), sorted by name, then ``total``.

    Raises
    ------
    DataError
        If the folder holds no frame.
    """
    out = Path(out)
    sizes: dict[str, int] = {}
    files: dict[str, int] = {}
    for name in dataset_files(out):
        for pattern, layer in _LAYER_FILE:
            found = pattern.match(name)
            if found is not None:
                key = layer or found.group("kind")
                sizes[key] = sizes.get(key, 0) + (out / name).stat().st_size
                files[key] = files.get(key, 0) + 1
                break
    frames = files.get("meta", 0)
    if frames == 0:
        raise DataError(f"{out}: no frame (meta/<seq>/img_*.json) to measure")
    per_frame = {key: sizes[key] / frames for key in sorted(sizes)}
    return {**per_frame, "total": sum(per_frame.values())}
