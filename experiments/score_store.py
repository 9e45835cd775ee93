"""Test-world scores kept on disk, keyed by everything a score depends on: a rerun scores only new worlds.

A study that scores many rendered worlds (:mod:`~polarwater_experiments.range_worlds`: some 600 scores,
17 minutes here) is rerun whenever more worlds are rendered. The store keeps each score as
``<root>/<key[:2]>/<key>.json``; the key is the SHA-256 of

- the model's content (:meth:`~polarwater_detector.model.WaterModel.fingerprint`);
- the world's files as they are now: every file of its frame, ground-truth, mask and metadata
  folders and its split lists, with the dataset's calibration files, by path and SHA-256
  (:func:`world_fingerprint`; hashed on every run, not taken from the manifest);
- the scoring code: the detector package's sources, the scoring functions' sources and the versions
  of the libraries the detector computes with (:func:`code_fingerprint`);
- whether the temporal filter scores too, and its settings.

A stored score is used only when its file parses, names the key it is stored under and holds every
field of a score; anything else is logged and scored again, and the new score replaces it.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import inspect
import json
import logging
from collections.abc import Callable, Iterable
from dataclasses import asdict
from pathlib import Path
from typing import Any

STORE_FORMAT = 1
"""Version of the stored scores' layout; a new one keys every score anew."""
LIBRARIES = (
    "numpy",
    "scipy",
    "opencv-python-headless",
    "scikit-learn",
    "numba",
    "imagecodecs",
    "polanalyser",
)
"""The detector's computing libraries, whose versions are part of the code's fingerprint."""
SCORE_FIELDS = ("frames", "per_distance")
"""Fields every stored score holds, with :data:`~polarwater_experiments.generalization.METRICS`."""

logger = logging.getLogger(__name__)


def _digest(parts: Iterable[str]) -> str:
    digest = hashlib.sha256()
    for part in parts:
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()


def _version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


@functools.cache
def code_fingerprint() -> str:
    """SHA-256 (hex) of the scoring code: the detector's and scoring functions' sources, library versions."""
    import polarwater_detector
    from polarwater_experiments import generalization, runs

    package = Path(polarwater_detector.__file__).parent
    sources = [f"{p.relative_to(package)}\n{p.read_text()}" for p in sorted(package.rglob("*.py"))]
    functions = [
        inspect.getsource(f)
        for f in (generalization.score_world, generalization._strip, runs.temporal_settings)
    ]
    versions = [f"{name}=={_version(name)}" for name in LIBRARIES]
    return _digest([f"format {STORE_FORMAT}", *sources, *functions, *versions])


def world_files(data: Path, world: str) -> list[Path]:
    """The files a world's score reads: its frame, truth, mask and metadata folders, lists, calibration.

    Every path comes from :mod:`~polarwater_detector.layout`; a folder the world lacks adds nothing.

    Raises
    ------
    DataError
        The world has no files of its own in ``data``.
    """
    from polarwater_detector import layout
    from polarwater_detector.errors import DataError

    folders = [
        Path(layout.image_path(world, 0)).parent,
        Path(layout.mask_path(world, 0)).parent,
        Path(layout.gt_path(world, "depth", 0)).parent,
        Path(layout.scene_path(world)).parent,
    ]
    own = [p for folder in folders for p in sorted((data / folder).glob("*")) if p.is_file()]
    own += [data / n for n in (layout.list_name(world, s) for s in layout.SPLITS) if (data / n).is_file()]
    if not own:
        raise DataError(f"{data}: world {world!r} has no files to score")
    shared = [data / n for n in (layout.CALIBRATION_FILE, layout.zed_conf_name()) if (data / n).is_file()]
    return own + shared


def world_fingerprint(data: Path, world: str) -> str:
    """SHA-256 (hex) over the world's files (:func:`world_files`), each by its path and content."""
    from polarwater_detector.fileio import sha256_file

    return _digest(f"{p.relative_to(data).as_posix()}:{sha256_file(p)}" for p in world_files(data, world))


def score_key(model_fingerprint: str, world_fingerprint: str, temporal: Any) -> str:
    """The key of one score: code, model, world files, temporal settings (``None``: single frame)."""
    settings = "single frame" if temporal is None else json.dumps(asdict(temporal), sort_keys=True)
    return _digest([code_fingerprint(), model_fingerprint, world_fingerprint, settings])


def _usable(stored: Any, key: str) -> bool:
    from polarwater_experiments.generalization import METRICS

    if not isinstance(stored, dict) or stored.get("key") != key or not isinstance(stored.get("score"), dict):
        return False
    return all(name in stored["score"] for name in (*METRICS, *SCORE_FIELDS))


class ScoreStore:
    """Scores of test worlds by model, kept under ``root`` (module notes).

    Parameters
    ----------
    root : Path
        The store's folder (created when the first score is written).

    Attributes
    ----------
    reused, scored : int
        Scores read from the store, and computed (and stored), by this store object.
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.reused = 0
        self.scored = 0
        self._worlds: dict[tuple[Path, str], str] = {}  # world fingerprints, hashed once a store

    def path(self, key: str) -> Path:
        """Where the score of ``key`` is kept."""
        return self.root / key[:2] / f"{key}.json"

    def read(self, key: str) -> dict[str, Any] | None:
        """The stored score of ``key``; ``None`` when there is none, or not a whole score of that key."""
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            stored = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            logger.warning("%s: unreadable stored score (%s); scoring again", path, exc)
            return None
        if not _usable(stored, key):
            logger.warning("%s: not a whole score of its key; scoring again", path)
            return None
        return stored["score"]

    def score(
        self,
        model_fingerprint: str,
        data: Path,
        world: str,
        temporal: Any,
        compute: Callable[[], dict[str, Any]],
    ) -> dict[str, Any]:
        """The score of ``world`` in ``data`` by the model: the stored one, else ``compute()``, stored.

        ``temporal``: the temporal filter's settings when it scores too, else ``None``.
        """
        from polarwater_detector.fileio import json_bytes, write_json

        if (data, world) not in self._worlds:
            self._worlds[data, world] = world_fingerprint(data, world)
        key = score_key(model_fingerprint, self._worlds[data, world], temporal)
        stored = self.read(key)
        if stored is not None:
            self.reused += 1
            return stored
        score = compute()
        write_json(
            self.path(key), {"key": key, "world": world, "data": str(data), "score": score}, allow_nan=True
        )
        stored = self.read(key)  # the written file, read back: a fresh score and a stored one are alike
        if stored is None or json_bytes(stored, allow_nan=True) != json_bytes(score, allow_nan=True):
            raise RuntimeError(f"{self.path(key)}: the stored score does not read back as written")
        self.scored += 1
        return stored
