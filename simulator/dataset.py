"""Synthetic datasets in the real 'water on road' layout, resumable and verifiable.

The layout is the data contract of :mod:`polarwater_detector.layout` (frames, masks, split
lists, ``calibration.json``, ``SN0.conf``, ``dataset.json``, ground truth and metadata); this
module holds the sequence files, the manifest and its check;
:mod:`polarwater_simulator.pipeline` renders the frames and
:mod:`polarwater_simulator.frame_writer` writes them. Besides the layout's files::

    meta/<seq>/scene.json            the validated scene configuration of each sequence
    timings.json                     render times (the only file that differs between runs)
    manifest.json                    sha256 of every other file

Several sequences can share one folder (one camera): each render adds or completes its
sequence, and ``both_road_{train,test}.txt`` list all of them.

Every file is written atomically (:mod:`polarwater_detector.fileio`); a frame's metadata
JSON is written last. :mod:`polarwater_simulator.manifest` keeps ``manifest.json``: a frame
counts as done only when every file of it hashes to the digest the manifest lists.
"""

from __future__ import annotations

import hashlib
import json
import logging
import platform
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from polarwater_detector import fileio, layout
from polarwater_detector.errors import ConfigError, DataError
from polarwater_simulator import sensor_model
from polarwater_simulator.scene_config import SceneConfig, parse_scene

FORMAT_VERSION = layout.FORMAT_VERSION
frame_paths = layout.frame_paths
logger = logging.getLogger(__name__)


scene_path = layout.scene_path


def write_json(path: Path, data: Any) -> str:
    """Write strict JSON (no NaN) atomically; returns its SHA-256."""
    return fileio.write_json(path, data)


def write_png(path: Path, image: np.ndarray) -> str:
    """Write an image, checked and atomically; returns its SHA-256."""
    return fileio.write_image(path, image)


def write_npy(path: Path, array: np.ndarray) -> str:
    """Write a float32 ``.npy`` atomically; returns its SHA-256."""
    return fileio.write_npy(path, array, dtype=np.float32)


def software_versions() -> dict[str, str]:
    """Versions of the packages that shape the rendered files."""
    from importlib.metadata import version

    return {
        "polarwater": version("polarwater"),
        "mitsuba": version("mitsuba"),
        "drjit": version("drjit"),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "python": platform.python_version(),
    }


def calibration(config: SceneConfig) -> dict[str, Any]:
    """Describe the camera for ``calibration.json`` (``polarwater_detector.layout.calibration_record``).

    >>> from polarwater_simulator.scene_config import parse_scene
    >>> record = calibration(parse_scene({"name": "x", "camera": {"width": 320, "height": 180}}, "x.yaml"))
    >>> record["cx"], record["cy"], record["right_polarizer_deg"]
    (159.5, 89.5, 90.0)
    """
    c = config.camera
    dofp = c.polarizer.dofp.sensor().readout.to_record() if c.polarizer.rig == "dofp" else None
    return layout.calibration_record(
        c.intrinsics(),
        c.baseline_m,
        camera_height_m=c.height_m,
        pitch_deg=c.pitch_deg,
        roll_deg=c.roll_deg,
        left_polarizer_deg=sensor_model.LEFT_POLARIZER_DEG,
        right_polarizer_deg=sensor_model.RIGHT_POLARIZER_DEG,
        dofp=dofp,
    )


def split_lists(config: SceneConfig) -> dict[str, list[str]]:
    """Return the lines of ``<seq>_train.txt`` and ``<seq>_test.txt``."""
    return config.sequence.split_lists()


POSE_KEYS = ("camera_height_m", "pitch_deg", "roll_deg")
"""Keys of ``calibration.json`` that may differ between the sequences of one folder (the rig's mount
per world; each sequence's pose is in its ``meta/<seq>/scene.json``)."""


def _camera_part(record: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in json.loads(json.dumps(record)).items() if k not in POSE_KEYS}


def check_same_camera(
    config: SceneConfig, out: Path, listed: Mapping[str, str] | None = None
) -> dict[str, Any]:
    """Refuse a scene whose camera differs from the one of the sequences already in ``out``.

    The camera is the intrinsics, baseline and polarizers; the pose (:data:`POSE_KEYS`) may differ
    between sequences. A damaged ``calibration.json`` is judged by the digest the old manifest
    (``listed``) gives it: the same camera writes the same bytes. Returns the record to write:
    this scene's, with the pose set to None where another sequence of the folder has another.
    """
    path = out / layout.CALIBRATION_FILE
    record = calibration(config)
    if not path.is_file():
        return record
    other = ConfigError(
        f"{path}: the sequences of one dataset folder share one camera, and scene "
        f"{config.name!r} has another; use another --out"
    )
    try:
        existing = fileio.read_json(path, "calibration")
    except DataError as exc:
        digest = (listed or {}).get(layout.CALIBRATION_FILE)
        if digest is not None and digest != hashlib.sha256(fileio.json_bytes(record)).hexdigest():
            raise other from None
        logger.warning("%s; rewriting it", exc)
        return record
    if _camera_part(existing) != _camera_part(record):
        raise other
    others = set(_dataset_sequences(out)) - {config.name}
    for key in POSE_KEYS:
        if others and existing.get(key) != record[key]:
            record[key] = None  # the sequences' poses differ: see meta/<seq>/scene.json
    return record


def _dataset_sequences(out: Path) -> dict[str, Any]:
    """The sequences ``dataset.json`` lists; a damaged one is rebuilt from the scenes in ``meta/``."""
    path = out / layout.DATASET_FILE
    if not path.is_file():
        return {}
    try:
        return dict(
            layout.read_dataset_record(fileio.read_json(path, "dataset record"), str(path))["sequences"]
        )
    except DataError as exc:
        logger.warning("%s; rebuilding it from meta/*/scene.json", exc)
    sequences: dict[str, Any] = {}
    for scene in sorted(out.glob("meta/*/scene.json")):
        try:
            config = parse_scene(fileio.read_json(scene, "scene record"), str(scene))
        except (DataError, ConfigError) as exc:
            logger.warning("%s; left out of %s", exc, path)
            continue
        sequences[config.name] = config.sequence.describe()
    return sequences


def write_sequence_files(
    config: SceneConfig,
    out: Path,
    listed: Mapping[str, str] | None = None,
    scenario: Mapping[str, Any] | None = None,
    lists: bool = True,
    list_prefix: str | None = None,
    pending: Collection[str] = (),
) -> dict[str, str]:
    """Write calibration.json, SN0.conf, the scene and dataset.json; with ``lists``, the split lists too.

    Returns the SHA-256 of every file written, by relative path (for the manifest).
    ``listed`` is the old manifest, which judges a damaged ``calibration.json``. ``scenario``
    (:func:`polarwater_simulator.scenario.scenario_record`) is kept in ``dataset.json``, with its
    worlds merged into those already recorded. ``lists`` False leaves the lists to
    :func:`write_lists`, called once the sequence's frames are on disk (a loader run during a
    render never finds a list naming frames not yet written). ``list_prefix`` goes before
    every path of every list (``render --list-prefix``); None keeps the one ``dataset.json``
    records. ``pending`` names the sequences this run renders (:func:`write_lists`).
    """
    record = check_same_camera(config, out, listed)
    sequences = _dataset_sequences(out)
    sequences[config.name] = config.sequence.describe()
    scenarios = _merged_scenarios(_dataset_scenarios(out), scenario)
    for name in set(scenarios) & set(sequences):
        raise ConfigError(
            f"{out}: sequence {name!r} and scenario {name!r} would share the lists {name}_*.txt; "
            "use another --out"
        )
    old_prefix = dataset_list_prefix(out)
    prefix = old_prefix if list_prefix is None else layout.check_list_prefix(list_prefix)
    written = {
        layout.CALIBRATION_FILE: write_json(out / layout.CALIBRATION_FILE, record),
        layout.zed_conf_name(): fileio.write_text(
            out / layout.zed_conf_name(),
            layout.zed_conf_text(config.camera.intrinsics(), config.camera.baseline_m),
        ),
        scene_path(config.name): write_json(out / scene_path(config.name), config.model_dump(mode="json")),
        layout.DATASET_FILE: write_json(
            out / layout.DATASET_FILE, layout.dataset_record(sequences, scenarios, prefix)
        ),
    }
    if lists or prefix != old_prefix:  # a new prefix: every list on disk takes it now
        written.update(write_lists(config if lists else None, out, old_prefix, {*pending, config.name}))
    return written


def dataset_list_prefix(out: Path) -> str:
    """The split lists' path prefix ``dataset.json`` records ('' without one or a readable record)."""
    path = out / layout.DATASET_FILE
    if not path.is_file():
        return ""
    try:
        return str(
            layout.read_dataset_record(fileio.read_json(path, "dataset record"), str(path)).get(
                "list_prefix", ""
            )
        )
    except DataError:
        return ""


def write_lists(
    config: SceneConfig | None, out: Path, old_prefix: str | None = None, pending: Collection[str] = ()
) -> dict[str, str]:
    """Write ``config``'s split lists, then the combined lists, as ``dataset.json`` describes the folder.

    Call it once ``config``'s frames are on disk (None: the combined lists only). The other
    sequences' lists are read back from disk (their paths re-prefixed when ``old_prefix``, the
    prefix they were written with, differs from the recorded one); a sequence ``dataset.json``
    names whose lists are not on disk (a render that did not finish, or lists removed) is left
    out of the combined lists with a warning naming ``dataset.json`` (silently for those in
    ``pending``, whose frames this run is still rendering). Returns the SHA-256 of
    every file written, by relative path.
    """
    sequences = _dataset_sequences(out)
    scenarios = _dataset_scenarios(out)
    prefix = dataset_list_prefix(out)
    old_prefix = prefix if old_prefix is None else old_prefix
    written: dict[str, str] = {}
    lists: dict[tuple[str, str], str | None] = {}
    if config is not None:
        for split, lines in split_lists(config).items():
            lists[config.name, split] = layout.list_text(
                [layout.prefixed_line(line, prefix) for line in lines]
            )
    absent = []
    for seq in sorted(sequences):
        for split in layout.SPLITS:
            if (seq, split) in lists:
                continue
            path = out / layout.list_name(seq, split)
            if not path.is_file():
                lists[seq, split] = None
                if seq not in pending:
                    absent.append(path.name)
                continue
            text = fileio.read_text(path)
            if old_prefix != prefix:
                text = layout.list_text(
                    [
                        layout.prefixed_line(layout.unprefixed_line(line, old_prefix), prefix)
                        for line in text.splitlines()
                    ]
                )
            lists[seq, split] = text
    for (seq, split), listed in lists.items():
        if listed is not None and (seq == (config.name if config else None) or old_prefix != prefix):
            name = layout.list_name(seq, split)
            written[name] = fileio.write_text(out / name, listed)
    if absent:
        logger.warning(
            "%s names sequences whose split lists are not on disk (%s): left out of the combined lists; "
            "render their scenes into %s again to complete them",
            out / layout.DATASET_FILE,
            ", ".join(absent[:4]) + (", ..." if len(absent) > 4 else ""),
            out,
        )
    complete = {
        seq for seq in sequences if all(lists.get((seq, split)) is not None for split in layout.SPLITS)
    }
    members = {w for record_ in scenarios.values() for w in record_["worlds"]}
    role_lists = {}
    for name, record_ in scenarios.items():
        for role in layout.SPLITS:
            worlds = sorted(
                w for w, info in record_["worlds"].items() if info["role"] == role and w in complete
            )
            lines = [
                line
                for w in worlds
                for split in layout.SPLITS
                for line in (lists[w, split] or "").splitlines()
            ]
            role_lists[name, role] = layout.list_text(sorted(lines))  # by world, then frame
            rel = layout.list_name(name, role)
            written[rel] = fileio.write_text(out / rel, role_lists[name, role])
    if len(sequences) > 1:  # a scenario's worlds enter by role: held out by world, as the role lists
        for split in layout.SPLITS:
            name = layout.list_name(layout.BOTH, split)
            text = "".join(role_lists[s, split] for s in sorted(scenarios)) + "".join(
                lists[s, split] or "" for s in sorted(complete) if s not in members
            )
            written[name] = fileio.write_text(out / name, text)
    return written


def _dataset_scenarios(out: Path) -> dict[str, Any]:
    """The scenarios ``dataset.json`` records (none when it is missing or damaged)."""
    path = out / layout.DATASET_FILE
    if not path.is_file():
        return {}
    try:
        record = layout.read_dataset_record(fileio.read_json(path, "dataset record"), str(path))
    except DataError:
        return {}
    return dict(record.get("scenarios") or {})


SCENARIO_NOTES = ("worlds", "source", "description")
"""A scenario record's entries that do not decide its worlds: the worlds themselves, the file's
path (another checkout or machine resumes the set) and the prose."""


def _scenario_laws(record: Mapping[str, Any]) -> dict[str, Any]:
    """What decides a scenario's worlds: name, base, seed, share of test worlds and each key's law."""
    return {k: v for k, v in record.items() if k not in SCENARIO_NOTES}


def _merged_scenarios(recorded: dict[str, Any], scenario: Mapping[str, Any] | None) -> dict[str, Any]:
    """``recorded`` with ``scenario`` added: its worlds join those of the same scenario and seed.

    Raises
    ------
    ConfigError
        The folder holds worlds of a scenario of this name drawn from another scenario or seed.
    """
    if scenario is None:
        return recorded
    name = scenario["name"]
    old = recorded.get(name)
    if old is not None and _scenario_laws(old) != _scenario_laws(json.loads(json.dumps(scenario))):
        raise ConfigError(
            f"dataset.json holds worlds of scenario {name!r} drawn from another scenario file or seed; "
            "use another --out"
        )
    worlds = {**(old or {}).get("worlds", {}), **scenario["worlds"]}
    return {**recorded, name: {**scenario, "worlds": dict(sorted(worlds.items()))}}
