"""The rig choice of camera.polarizer: films by default (its record unchanged), dofp with its sensor block."""

from pathlib import Path

import pytest
from polarwater_detector.errors import ConfigError
from polarwater_simulator import dofp
from polarwater_simulator.scene_config import (
    DOFP_PRESETS,
    SceneConfig,
    dofp_camera,
    load_scene,
    parse_scene,
)

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def test_films_is_the_default_and_its_record_has_no_new_keys():
    config = load_scene(SCENES / "on_road.yaml")
    assert config.camera.polarizer.rig == "films"
    record = config.model_dump(mode="json")["camera"]["polarizer"]
    assert record == {"max_transmittance": 0.42, "efficiency": 0.999}
    assert '"rig"' not in config.model_dump_json() and '"dofp"' not in config.model_dump_json()
    assert SceneConfig.model_validate(config.model_dump(mode="json")) == config


def test_dofp_block_round_trips_and_builds_the_sensor():
    data = {
        "name": "x",
        "camera": {"polarizer": {"rig": "dofp", "dofp": {"crosstalk": 0.02, "colour": True}}},
    }
    config = parse_scene(data)
    record = config.model_dump(mode="json")["camera"]["polarizer"]
    assert record["rig"] == "dofp" and record["dofp"]["pattern"] == [[90.0, 45.0], [135.0, 0.0]]
    assert SceneConfig.model_validate(config.model_dump(mode="json")) == config
    sensor = config.camera.polarizer.dofp.sensor()
    assert isinstance(sensor, dofp.DofpSensor)
    assert sensor.crosstalk == 0.02 and sensor.colour and sensor.adc_bits == 12
    assert sensor.extinction_ratio == dofp.DEFAULT_EXTINCTION_RATIO


@pytest.mark.parametrize(
    "polarizer,message",
    [
        ({"dofp": {}}, "camera.polarizer: a dofp block needs rig: dofp"),
        ({"rig": "prism"}, "camera.polarizer.rig: Input should be 'films' or 'dofp'"),
        ({"rig": "dofp", "dofp": {"pattern": [[0, 0], [90, 135]]}}, "dofp: pattern must hold"),
        ({"rig": "dofp", "dofp": {"extinction_ratio": [300, 200, 100]}}, "needs colour: true"),
        ({"rig": "dofp", "dofp": {"extinction_ratio": 0.5}}, "extinction_ratio"),
        ({"rig": "dofp", "dofp": {"adc_bits": 20}}, "adc_bits: .*allowed range \\[8, 16\\]"),
        ({"rig": "dofp", "dofp": {"crosstalk": 0.7}}, "crosstalk: .*allowed range \\[0.0, 0.5\\]"),
        ({"rig": "dofp", "dofp": {"angle_sigma_deg": -1}}, "angle_sigma_deg: .*allowed range"),
        ({"rig": "dofp", "dofp": {"lens": 1}}, "dofp.lens: unknown key"),
    ],
)
def test_dofp_errors_name_the_key_path(polarizer, message):
    with pytest.raises(ConfigError, match=message):
        parse_scene({"name": "x", "camera": {"polarizer": polarizer}}, "scene.yaml")


def test_dofp_views_hold_whole_super_pixels():
    camera = {"width": 64, "height": 18, "polarizer": {"rig": "dofp"}}
    assert parse_scene({"name": "x", "camera": camera}).camera.height == 18  # mono: 2x2
    camera["polarizer"] = {"rig": "dofp", "dofp": {"colour": True}}
    with pytest.raises(ConfigError, match="multiples of 4"):
        parse_scene({"name": "x", "camera": camera})
    assert parse_scene({"name": "x", "camera": {"width": 33, "height": 18}}).camera.width == 33  # films


def test_presets():
    assert set(DOFP_PRESETS) == {"imx250", "imx250_zed"}
    imx = load_scene(SCENES / "on_road.yaml", {"camera": dofp_camera("imx250")}).camera
    assert (imx.width, imx.height, imx.polarizer.rig, imx.polarizer.dofp.pixel_pitch_um) == (
        2448,
        2048,
        "dofp",
        3.45,
    )
    zed = load_scene(SCENES / "on_road.yaml", {"camera": dofp_camera("imx250_zed", colour=True)}).camera
    films = load_scene(SCENES / "on_road.yaml").camera
    assert (zed.width, zed.height, zed.focal_px) == (films.width, films.height, films.focal_px)
    assert zed.polarizer.dofp.colour
    with pytest.raises(ConfigError, match="preset"):
        dofp_camera("imx999")


@pytest.mark.parametrize("name", ["on_road", "off_road"])
def test_shipped_dofp_variant_differs_from_its_scene_only_in_the_sensor(name):
    from polarwater_scenes import names, resolve
    from polarwater_simulator.world import build_world

    assert f"{name}_dofp" in names()
    films, variant = load_scene(resolve(name)), load_scene(resolve(f"{name}_dofp"))
    a, b = films.model_dump(mode="json"), variant.model_dump(mode="json")
    assert b["name"] == f"{name}_dofp" and b["camera"]["polarizer"]["rig"] == "dofp"
    polarizers = a["camera"].pop("polarizer"), b["camera"].pop("polarizer")
    a.pop("name"), b.pop("name")
    assert a == b  # world, drive, render and the rest of the camera are the scene's
    assert polarizers[0] != polarizers[1]
    preset = load_scene(resolve(name), {"camera": dofp_camera("imx250_zed")}).camera
    assert variant.camera == preset  # the imx250_zed preset: the ZED's view with a DoFP sensor
    assert variant.camera.polarizer.dofp.sensor() == dofp.DofpSensor()  # datasheet-like defaults
    # the same random world: the puddles do not depend on the scene's name or its sensor
    assert [p.centre for p in build_world(films).puddles] == [p.centre for p in build_world(variant).puddles]
