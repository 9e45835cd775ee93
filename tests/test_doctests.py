"""Run the numpydoc examples of the simulator modules as tests.

The modules are imported by their installed names (``polarwater_simulator.*``), so each is
imported once, not a second time under its folder's name.
"""

from __future__ import annotations

import doctest
import importlib

import pytest

DOCTEST_MODULES = [
    "backend",
    "capture",
    "confusers",
    "dataset",
    "dofp",
    "groundtruth",
    "illumination",
    "physics",
    "ray_cache",
    "render",
    "scene_config",
    "sensor_model",
    "shapes",
    "sky",
    "sky_colour",
    "sky_polarization",
    "stochastic_texture",
    "sun",
    "world",
]


@pytest.mark.parametrize("name", DOCTEST_MODULES)
def test_module_examples(name: str) -> None:
    module = importlib.import_module(f"polarwater_simulator.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
