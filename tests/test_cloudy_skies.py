"""Cloudy skies: the sun's share under cloud (Kasten and Czeplak), the cloudy scenarios, ``extends``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from polarwater_detector.errors import ConfigError
from polarwater_simulator import scenario as sc
from polarwater_simulator import sky
from polarwater_simulator.illumination import Illumination, cloudy_diffuse_fraction
from polarwater_simulator.scene_config import parse_scene

SKY_KEYS = {
    "sky.model",
    "sky.cie_type",
    "sky.turbidity",
    "sky.colour",
    "sky.cloud_polarization",
    "sky.cloud_diffuse",
}
"""The keys a cloudy scenario adds or replaces; every other draw is its plain scenario's."""


def test_the_diffuse_share_follows_kasten_and_czeplak_at_their_clear_share():
    """Kasten and Czeplak (1980): D/G = 0.3 + 0.7 (N/8)^2, N the cover in oktas."""
    for oktas in range(9):
        expected = 0.3 + 0.7 * (oktas / 8) ** 2
        assert cloudy_diffuse_fraction(0.3, oktas / 8, "kasten_czeplak1980") == pytest.approx(expected)
    assert cloudy_diffuse_fraction(0.12, 0.0, "kasten_czeplak1980") == 0.12  # a clear sky keeps its share
    with pytest.raises(ValueError, match="unknown cloud diffuse model"):
        cloudy_diffuse_fraction(0.3, 0.5, "angstrom")
    with pytest.raises(ValueError, match="cloud cover"):
        cloudy_diffuse_fraction(0.3, 1.5, "kasten_czeplak1980")


def test_an_overcast_sky_hides_the_sun_and_keeps_the_global_light_the_skys():
    sun = np.array([0.3, 0.0, 0.95])
    sun /= np.linalg.norm(sun)
    options = sky.SkyOptions(1, 4.0)
    hidden = Illumination.of(sun, 0.1, "rayleigh", 1.0, "cie_general", options)
    lit = Illumination.of(sun, 0.1, "rayleigh", 0.5, "cie_general", options)
    assert hidden.sun_normal_irradiance == 0.0 and lit.sun_normal_irradiance > 0.0
    assert hidden.global_horizontal == pytest.approx(0.5 * lit.global_horizontal)  # E_glob = E_sky / f


def test_the_scene_option_needs_cie_general_and_follows_the_types_cover():
    def share(cie_type: int) -> float:
        config = parse_scene(
            {
                "name": "a",
                "sky": {
                    "model": "cie_general",
                    "cie_type": cie_type,
                    "diffuse_fraction": 0.15,
                    "cloud_diffuse": "kasten_czeplak1980",
                },
            }
        )
        return config.sky.diffuse_share()

    assert share(1) == 1.0 and share(12) == 0.15
    assert share(7) == pytest.approx(0.15 + 0.85 * 0.25)  # partly cloudy: cover 0.5
    assert (
        parse_scene({"name": "a", "sky": {"model": "cie_general", "cie_type": 1}}).sky.diffuse_share() == 0.15
    )
    with pytest.raises(ConfigError, match="cloud_diffuse need model: cie_general"):
        parse_scene({"name": "a", "sky": {"cloud_diffuse": "kasten_czeplak1980"}})
    assert "cloud_diffuse" not in parse_scene({"name": "a"}).model_dump(mode="json")["sky"]  # old records


@pytest.mark.parametrize("name", ["on_road", "off_road"])
def test_a_cloudy_scenario_draws_its_plain_scenarios_worlds_under_every_cie_sky(name):
    from polarwater_simulator.world import build_world

    plain, cloudy = sc.load_scenario(name), sc.load_scenario(f"{name}_cloudy")
    assert cloudy.config.extends == name and cloudy.config.seed == plain.config.seed
    assert cloudy.base == plain.base and set(cloudy.draws) == set(plain.draws) | SKY_KEYS
    assert all(cloudy.draws[p] == d for p, d in plain.draws.items() if p not in SKY_KEYS)
    types = set()
    for index in range(60):
        a, b = sc.draw_world(plain, index), sc.draw_world(cloudy, index)
        assert a.config.seed == b.config.seed and a.role == b.role
        assert {k: v for k, v in a.drawn.items() if k not in SKY_KEYS} == {
            k: v for k, v in b.drawn.items() if k not in SKY_KEYS
        }
        assert b.config.sky.model == "cie_general" and 2.0 <= b.config.sky.turbidity <= 6.0
        types.add(b.config.sky.cie_type)
        if index < 2:
            assert [p.centre for p in build_world(a.config).puddles] == [
                p.centre for p in build_world(b.config).puddles
            ]
    groups = {"overcast" if t <= 5 else "partly cloudy" if t <= 10 else "clear" for t in types}
    assert groups == {"overcast", "partly cloudy", "clear"} and len(types) >= 12


def test_extends_merges_sections_replaces_draws_and_refuses_a_cycle(tmp_path):
    parent = {
        "name": "parent",
        "base": "on_road",
        "seed": 5,
        "scene": {"sky": {"eta_max": {"min": 0.6, "max": 0.8}, "tau_550": 0.1}, "puddles": {"count": 4}},
    }
    (tmp_path / "parent.yaml").write_text(yaml.safe_dump(parent))
    child = {"name": "child", "extends": "parent.yaml", "scene": {"sky": {"eta_max": [0.7, 0.75]}}}
    (tmp_path / "child.yaml").write_text(yaml.safe_dump(child))
    scenario = sc.load_scenario(tmp_path / "child.yaml")
    assert scenario.config.seed == 5 and scenario.config.base == "on_road"
    assert scenario.draws["sky.eta_max"].candidates() == [0.7, 0.75]  # replaced, not merged with min/max
    assert scenario.draws["sky.tau_550"].candidates() == [0.1] and "puddles.count" in scenario.draws
    assert scenario.describe()["extends"] == "parent.yaml"
    (tmp_path / "loop.yaml").write_text(yaml.safe_dump({"name": "loop", "extends": "loop.yaml"}))
    with pytest.raises(ConfigError, match="loop.yaml: extends: .*cycle"):
        sc.load_scenario(tmp_path / "loop.yaml")
    (tmp_path / "orphan.yaml").write_text(yaml.safe_dump({"name": "orphan", "extends": "no_such_scenario"}))
    with pytest.raises(Exception, match="no_such_scenario"):
        sc.load_scenario(tmp_path / "orphan.yaml")


def test_an_overcast_world_renders_without_its_sun_and_a_clear_one_as_before(tiny_scene, variant, tmp_path):
    from polarwater_simulator.generate import generate

    def render(cie_type: int, cloud_diffuse: str, folder: str) -> tuple[dict, np.ndarray]:
        general = {"model": "cie_general", "cie_type": cie_type, "cloud_diffuse": cloud_diffuse}
        config = parse_scene(tiny_scene(sky=general, drive={"frames": 1}))
        generate(config, tmp_path / folder, variant, progress=False)
        paths = config.sequence.paths(0)
        meta = json.loads((tmp_path / folder / paths["meta"]).read_text())
        return meta, (tmp_path / folder / paths["image"]).read_bytes()

    overcast, image = render(1, "kasten_czeplak1980", "overcast")
    assert overcast["sky"]["diffuse_share"] == 1.0 and overcast["sky"]["sun_normal_irradiance_550"] == 0.0
    assert len(set(image[-200:])) > 1  # something was rendered
    lit, _ = render(1, "none", "lit")
    assert lit["sky"]["sun_normal_irradiance_550"] > 0.0 and "diffuse_share" not in lit["sky"]
    clear_a, bytes_a = render(12, "kasten_czeplak1980", "clear_a")
    clear_b, bytes_b = render(12, "none", "clear_b")
    assert clear_a["sky"]["sun_normal_irradiance_550"] == clear_b["sky"]["sun_normal_irradiance_550"]
    assert bytes_a == bytes_b  # no cloud: the same frame
