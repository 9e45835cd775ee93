"""The shipped scene descriptions (``*.yaml``), installed as package data.

A scene is named by its file's stem: ``on_road``, ``off_road``, ``range``, and the DoFP rig's
``on_road_dofp``, ``off_road_dofp`` (the same worlds; only the sensor differs).

>>> "on_road" in names()
True
>>> resolve("on_road").name
'on_road.yaml'
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from polarwater_detector.errors import MissingFileError

SCENES_DIR = Path(str(importlib.resources.files(__name__)))


def names() -> list[str]:
    """The shipped scenes' names, sorted."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.yaml"))


def path(name: str) -> Path:
    """The file of the shipped scene ``name``.

    Raises
    ------
    MissingFileError
        If no shipped scene has that name; the message lists those that exist.
    """
    candidate = SCENES_DIR / f"{name}.yaml"
    if not candidate.is_file():
        raise MissingFileError(f"no shipped scene named {name!r}; shipped: {', '.join(names())}")
    return candidate


def resolve(scene: str | Path) -> Path:
    """A scene file given as a path, or a shipped scene's name (``on_road``).

    An existing file wins over a shipped name. Anything else is looked up as a name
    when it has no folder and no suffix, and reported as a missing file otherwise.
    """
    given = Path(scene)
    if given.is_file() or given.suffix or len(given.parts) != 1:
        if not given.is_file():
            raise MissingFileError(f"scene file not found: {given} (shipped scenes: {', '.join(names())})")
        return given
    return path(str(scene))


SCENARIOS_DIR = SCENES_DIR / "scenarios"


def scenario_names() -> list[str]:
    """The shipped scenarios' names, sorted.

    >>> scenario_names()  # doctest: +NORMALIZE_WHITESPACE
    ['off_road', 'off_road_cloudy', 'off_road_range', 'off_road_range_temporal', 'off_road_rich',
     'on_road', 'on_road_cloudy', 'on_road_range', 'on_road_range_temporal', 'on_road_rich']
    """
    return sorted(p.stem for p in SCENARIOS_DIR.glob("*.yaml"))


def resolve_scenario(scenario: str | Path) -> Path:
    """A scenario file given as a path, or a shipped scenario's name (``on_road``, ``on_road_rich``, ...).

    Raises
    ------
    MissingFileError
        Neither an existing file nor a shipped scenario's name.
    """
    given = Path(scenario)
    if given.is_file():
        return given
    if given.suffix or len(given.parts) != 1:
        raise MissingFileError(
            f"scenario file not found: {given} (shipped scenarios: {', '.join(scenario_names())})"
        )
    candidate = SCENARIOS_DIR / f"{scenario}.yaml"
    if not candidate.is_file():
        raise MissingFileError(
            f"no shipped scenario named {scenario!r}; shipped: {', '.join(scenario_names())}"
        )
    return candidate
