"""The scene schema: the shipped scenes load; bad files name the key path and range."""

from pathlib import Path

import pytest
from polarwater_simulator.scene_config import load_scene, parse_scene
from polarwater_simulator.world import build_world

SCENES = Path(__file__).resolve().parents[1] / "scenes"


@pytest.mark.parametrize("name", ["on_road", "off_road", "range"])
def test_shipped_scenes_validate_and_build(name):
    config = load_scene(SCENES / f"{name}.yaml")
    world = build_world(config)
    assert config.name == name
    if name == "range":
        distances = sorted(p.centre[0] - config.drive.start_m for p in world.puddles)
        assert distances == [3.0, 5.0, 10.0, 20.0, 35.0, 60.0, 100.0]
    else:
        assert len(world.puddles) >= 10
        diam = [p.diameter_m for p in world.puddles]
        assert 0.25 < min(diam) and max(diam) < 5.5
    if name == "off_road":
        assert sum(s.material == "foliage" for s in world.solids) == 40


@pytest.mark.parametrize(
    "data,message",
    [
        ({"camera": {"pich_deg": 3}}, "camera.pich_deg: unknown key"),
        ({"camera": {"pitch_deg": 80}}, "camera.pitch_deg: .*allowed range \\[-10.0, 45.0\\]"),
        ({"render": {"spp": 0}}, "render.spp: .*allowed range \\[1, 65536\\]"),
        ({"sky": {"eta_max": 1.5}}, "sky.eta_max: .*allowed range \\[0.0, 1.0\\]"),
        ({"ground": {"kind": "mud"}}, "ground.kind: Input should be 'asphalt' or 'gravel'"),
        ({"puddles": {"diameter_m": {"min": 2, "max": 1}}}, "puddles.diameter_m: .*min"),
    ],
)
def test_schema_errors_name_the_key_path(data, message):
    with pytest.raises(ValueError, match=message):
        parse_scene({"name": "x", **data}, "scene.yaml")


def test_scene_file_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\npuddles: {count: 300}\n")
    with pytest.raises(ValueError) as info:
        load_scene(bad)
    assert len(str(info.value).splitlines()) == 1 and "puddles.count" in str(info.value)
    with pytest.raises(FileNotFoundError):
        load_scene(tmp_path / "missing.yaml")


def test_overrides_merge_into_nested_keys():
    config = load_scene(SCENES / "on_road.yaml", {"camera": {"width": 64}, "drive": {"frames": 4}})
    assert config.camera.width == 64 and config.camera.height == 720 and config.drive.frames == 4


def test_same_seed_same_world_other_seed_other_world():
    config = load_scene(SCENES / "on_road.yaml")
    a, b = build_world(config), build_world(config)
    c = build_world(config.model_copy(update={"seed": 99}))
    assert [p.centre for p in a.puddles] == [p.centre for p in b.puddles]
    assert [p.centre for p in a.puddles] != [p.centre for p in c.puddles]


def test_sky_names_come_from_the_registries():
    from typing import get_args

    from polarwater_simulator import sky, sky_polarization
    from polarwater_simulator.scene_config import SkyConfig

    fields = SkyConfig.model_fields
    assert get_args(fields["model"].annotation) == tuple(sky.SKY_MODELS)
    assert get_args(fields["polarization"].annotation) == tuple(sky_polarization.POLARIZATION_MODELS)
    assert get_args(fields["spectrum"].annotation) == sky.SKY_SPECTRA
    with pytest.raises(ValueError, match="sky.model: Input should be 'cie_clear', 'rayleigh' or 'cie_gen"):
        parse_scene({"name": "x", "sky": {"model": "prague"}}, "scene.yaml")


def test_a_new_registry_entry_appears_in_the_schema():
    import subprocess
    import sys

    # a fresh interpreter: the registries gain an entry before the schema is built from them
    code = (
        "from polarwater_simulator import sky, sky_polarization\n"
        "sky.SKY_MODELS['overcast'] = sky.SKY_MODELS['rayleigh']\n"
        "sky_polarization.POLARIZATION_MODELS['none'] = sky_polarization.POLARIZATION_MODELS['rayleigh']\n"
        "from polarwater_simulator.scene_config import parse_scene\n"
        "c = parse_scene({'name': 'x', 'sky': {'model': 'overcast', 'polarization': 'none'}}, 's.yaml')\n"
        "print(c.sky.model, c.sky.polarization)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["overcast", "none"]
