"""The scenario sampler: parsing, determinism, the drawn laws (KS), roles and held-out lists."""

from __future__ import annotations

import json
import math
from datetime import datetime

import numpy as np
import pytest
import yaml
from polarwater_detector.errors import ConfigError, MissingFileError
from polarwater_scenes import resolve, scenario_names
from polarwater_simulator import scenario as sc
from polarwater_simulator.scene_config import SunAngles, SunSite, load_scene
from scipy import stats

TINY_SCENE_CHANGES = {
    "puddles": {"count": 2, "distance_m": {"min": 3.0, "max": 20.0}, "spots": []},
    "drive": {"frames": 4},
}
TINY_SCENARIO = {
    "name": "tiny",
    "base": "tiny.yaml",
    "seed": 5,
    "test_worlds": 0.5,
    "scene": {
        "sky": {"sun": {"zenith_deg": {"min": 20.0, "max": 60.0}}, "model": ["cie_clear", "rayleigh"]},
        "camera": {"pitch_deg": {"min": 4.0, "max": 6.0}},
        "puddles": {"count": {"min": 1, "max": 3}},
    },
}


def write_scenario(folder, tiny_scene, scenario=None, scene=None):
    (folder / "tiny.yaml").write_text(yaml.safe_dump(scene or tiny_scene(**TINY_SCENE_CHANGES)))
    path = folder / "tiny_scenario.yaml"
    path.write_text(yaml.safe_dump(scenario or TINY_SCENARIO))
    return path


def parse(scene_section, base=None):
    return sc.parse_scenario({"name": "t", "scene": scene_section}, "s.yaml") if base is None else None


# -- parsing --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("section", "needle"),
    [
        ({"sky": {"hue": 1}}, "scene.sky.hue: unknown key"),
        ({"sky": {"eta_max": {"min": 0.5, "max": 1.5}}}, "scene.sky.eta_max: 1.5 is not allowed"),
        ({"sky": {"eta_max": {"min": 0.9, "max": 0.5}}}, "min (0.9) must be <= max (0.5)"),
        ({"sky": {"model": ["cie_clear", "prague"]}}, "scene.sky.model: 'prague' is not allowed"),
        ({"sky": {"eta_max": {"dist": "gamma", "a": 1}}}, "unknown distribution 'gamma'"),
        ({"sky": {"eta_max": {"dist": "normal", "mean": 0.5}}}, "scene.sky.eta_max: sd: Field required"),
        ({"puddles": {"count": {"min": 1.5, "max": 3}}}, "integer ends"),
        ({"puddles": {"count": {"dist": "normal", "mean": 3, "sd": 1}}}, "normal needs a real key"),
        ({"puddles": {"diameter_m": {"min": {"min": 0.01, "max": 0.5}, "max": 3}}}, "diameter_m.min: 0.01"),
        ({"sky": {"eta_max": {"lo": 1}}}, "expected a value, {min, max}, a list or {dist: ...}"),
    ],
)
def test_a_bad_scenario_key_is_one_line_naming_it(section, needle):
    with pytest.raises(ConfigError) as info:
        sc.parse_scenario({"name": "t", "scene": section}, "s.yaml")
    message = str(info.value)
    assert message.startswith("s.yaml: scene.") and needle in message and "\n" not in message


def test_scenario_settings_are_checked():
    with pytest.raises(ConfigError, match=r"s.yaml: name: String should match"):
        sc.parse_scenario({"name": "on_road2"}, "s.yaml")  # a digit would be read as the frame number
    with pytest.raises(ConfigError, match=r"s.yaml: worlds: unknown key"):
        sc.parse_scenario({"name": "t", "worlds": 3}, "s.yaml")
    with pytest.raises(MissingFileError, match="no shipped scenario named 'nowhere'"):
        sc.load_scenario("nowhere")


def test_a_range_key_takes_its_own_range_as_a_value():
    draws = sc.parse_scenario(
        {"name": "t", "scene": {"puddles": {"diameter_m": {"min": 0.3, "max": 5.0}}}}, "s"
    ).draws
    assert {k: d.candidates() for k, d in draws.items()} == {
        "puddles.diameter_m.min": [0.3],
        "puddles.diameter_m.max": [5.0],
    }


def test_the_drawn_scene_holds_the_drawn_values(tiny_scene, tmp_path):
    scenario = sc.load_scenario(write_scenario(tmp_path, tiny_scene))
    world = sc.draw_world(scenario, 2)
    assert world.name == "tiny_aac" and world.config.name == "tiny_aac"
    assert world.config.sky.sun.zenith_deg == world.drawn["sky.sun.zenith_deg"]
    assert world.config.camera.pitch_deg == world.drawn["camera.pitch_deg"]
    assert world.config.puddles.count == world.drawn["puddles.count"]
    assert world.config.camera.width == 32  # the base scene's, not drawn
    assert world.config.seed == sc.scene_seed(5, 2)


def test_a_site_sun_replaces_the_base_scenes_angles():
    scenario = sc.load_scenario("off_road")
    world = sc.draw_world(scenario, 0)
    assert isinstance(world.config.sky.sun, SunSite)
    hour = sc.solar_hour(world.config.sky.sun.time_utc, world.config.sky.sun.longitude_deg)
    assert 9.0 <= hour <= 15.0
    on_road = sc.draw_world(sc.load_scenario("on_road"), 0)
    assert isinstance(on_road.config.sky.sun, SunAngles)


# -- determinism ----------------------------------------------------------------------------------------


def dumps(worlds):
    return [json.dumps(w.config.model_dump(mode="json"), sort_keys=True) for w in worlds]


def test_the_same_seed_gives_the_same_worlds_and_another_seed_others():
    scenario = sc.load_scenario("on_road")
    first, again = sc.draw_worlds(scenario, 6), sc.draw_worlds(scenario, 6)
    assert dumps(first) == dumps(again)
    other = sc.draw_worlds(scenario, 6, seed=scenario.config.seed + 1)
    assert not set(dumps(first)) & set(dumps(other))
    assert len(set(dumps(first))) == 6  # the worlds of one draw differ from each other


def test_a_world_does_not_depend_on_how_many_are_drawn():
    scenario = sc.load_scenario("on_road")
    assert dumps(sc.draw_worlds(scenario, 3)) == dumps(sc.draw_worlds(scenario, 8))[:3]


def test_adding_a_key_leaves_the_other_keys_draws_as_they_were():
    base = {"sky": {"eta_max": {"min": 0.5, "max": 0.9}}}
    more = {"sky": {"eta_max": {"min": 0.5, "max": 0.9}, "tau_550": {"min": 0.08, "max": 0.12}}}
    a = sc.draw_world(sc.parse_scenario({"name": "t", "scene": base}, "s"), 4)
    b = sc.draw_world(sc.parse_scenario({"name": "t", "scene": more}, "s"), 4)
    assert a.drawn["sky.eta_max"] == b.drawn["sky.eta_max"] and a.config.seed == b.config.seed
    assert a.config.sky.tau_550 != b.config.sky.tau_550


def test_world_names_hold_no_digit_and_roles_split_every_prefix():
    names = [sc.world_name("on_road", i) for i in range(60)]
    assert len(set(names)) == 60 and not any(ch.isdigit() for name in names for ch in name)
    for share in (0.25, 0.5, 1 / 3):
        roles = [sc.world_role(i, share) for i in range(40)]
        for n in range(1, 41):
            assert roles[:n].count("test") == math.floor(n * share + 1e-9)


# -- the drawn laws ---------------------------------------------------------------------------------------

KS_WORLDS = 400


@pytest.fixture(scope="module")
def drawn_worlds():
    scenario = sc.load_scenario("on_road")
    return scenario, [w.drawn for w in sc.draw_worlds(scenario, KS_WORLDS)]


def test_continuous_draws_follow_their_laws_ks(drawn_worlds):
    scenario, drawn = drawn_worlds
    tested = 0
    for path, draw in scenario.draws.items():
        law = draw.reference()
        if isinstance(law, tuple):
            continue
        values = np.array([d[path] for d in drawn], dtype=float)
        assert stats.kstest(values, law.cdf).pvalue > 1e-3, path
        # and the test can fail: the same values shifted by a fifth of the law's 10-90 % spread
        shifted = law.mean() + 0.2 * (law.ppf(0.9) - law.ppf(0.1))
        assert stats.kstest(values - law.mean() + shifted, law.cdf).pvalue < 1e-3, path
        tested += 1
    assert tested >= 15


def test_discrete_draws_follow_their_laws_chi_square(drawn_worlds):
    scenario, drawn = drawn_worlds
    tested = 0
    for path, draw in scenario.draws.items():
        law = draw.reference()
        if not isinstance(law, tuple) or len(law[0]) < 2:
            continue
        values, probabilities = law
        observed = [sum(d[path] == v for d in drawn) for v in values]
        assert sum(observed) == KS_WORLDS, path
        expected = np.array(probabilities) * KS_WORLDS
        assert stats.chisquare(observed, expected).pvalue > 1e-3, path
        tested += 1
    assert tested >= 8


def test_solar_time_draws_a_uniform_solar_hour():
    scenario = sc.load_scenario("off_road")
    draw = scenario.draws["sky.sun.time_utc"]
    hours = [sc.solar_hour(draw.sample(sc.key_stream(1, i, "x")), 149.13583) for i in range(300)]
    assert stats.kstest(hours, draw.reference().cdf).pvalue > 1e-3


# -- the shipped scenarios cover the shipped scenes ----------------------------------------------------------


RICH_REPLACED = ("objects.trees", "objects.cars")
"""Keys the rich scenarios set to 0: their branching trees and lofted cars replace these."""
RICH_SETTINGS = {"objects.collisions": ["avoid"]}
"""Settings the rich scenarios fix away from the shipped scenes': their objects keep apart."""
FAMILY_KEYS = ("objects.vehicles.", "objects.vegetation.", "objects.structures.", "ground.wear.")
"""The families' keys: off in the shipped scenes (their plain point), drawn on in the rich scenarios."""


@pytest.mark.parametrize(
    ("name", "base"),
    [
        ("on_road", "on_road"),
        ("off_road", "off_road"),
        ("on_road_rich", "on_road"),
        ("off_road_rich", "off_road"),
    ],
)
def test_a_shipped_scenarios_ranges_cover_its_shipped_scene(name, base):
    scenario = sc.load_scenario(name)
    scene = load_scene(resolve(base))
    assert scenario_names() == [
        "off_road",
        "off_road_cloudy",
        "off_road_range",
        "off_road_range_temporal",
        "off_road_rich",
        "on_road",
        "on_road_cloudy",
        "on_road_range",
        "on_road_range_temporal",
        "on_road_rich",
    ]
    covered = 0
    for path, draw in scenario.draws.items():
        value = scene
        for key in path.split("."):
            value = getattr(value, key, None)
        if value is None or path.startswith(("drive.frames", "render.")):  # size and storage, not the world
            continue
        if name.endswith("_rich") and path in RICH_REPLACED:
            assert draw.candidates() == [0], path
            continue
        if name.endswith("_rich") and path in RICH_SETTINGS:
            assert draw.candidates() == RICH_SETTINGS[path], path
            continue
        if path.startswith(FAMILY_KEYS):  # the rich worlds' additions: the shipped scene has none
            assert name.endswith("_rich") and max(draw.candidates()) > 0, path
            continue
        candidates = draw.candidates()
        if isinstance(draw, sc.SolarTime):
            moment = datetime.fromisoformat(value)
            assert draw.first <= moment.date() <= draw.last
            assert draw.hour_low <= sc.solar_hour(value, draw.longitude_deg) <= draw.hour_high
        elif isinstance(value, bool | str):
            assert value in candidates, path
        elif path.endswith(".min"):  # a range's low end: the worlds' ranges reach as low
            assert min(candidates) <= value, (path, value, candidates)
        elif path.endswith(".max"):
            assert max(candidates) >= value, (path, value, candidates)
        elif isinstance(value, int | float):
            assert min(candidates) <= value <= max(candidates), (path, value, candidates)
        covered += 1
    assert covered >= 20


@pytest.mark.parametrize("name", ["on_road", "off_road"])
def test_a_rich_scenario_draws_its_plain_scenarios_worlds_plus_the_families(name):
    from polarwater_simulator.world import build_world

    plain, rich = sc.load_scenario(name), sc.load_scenario(f"{name}_rich")
    assert plain.config.seed == rich.config.seed and plain.base == rich.base
    shared = {p: d for p, d in rich.draws.items() if p not in RICH_REPLACED and p in plain.draws}
    unused = {"objects.tree_offset_m.min", "objects.tree_offset_m.max"}  # the sphere trees' offsets
    assert set(plain.draws) - set(RICH_REPLACED) - unused == set(shared)
    assert all(shared[p] == plain.draws[p] for p in shared)
    families = {p for p in rich.draws if p.startswith(FAMILY_KEYS)}
    assert len(families) >= 10
    for index in (0, 1):
        a, b = sc.draw_world(plain, index), sc.draw_world(rich, index)
        assert a.config.seed == b.config.seed
        assert {k: v for k, v in a.drawn.items() if k in shared} == {
            k: v for k, v in b.drawn.items() if k in shared
        }
        wa, wb = build_world(a.config), build_world(b.config)
        assert [p.centre for p in wa.puddles] == [p.centre for p in wb.puddles]  # the same puddles
        assert wa.placements == [] and len(wb.placements) > 0


def test_the_benchmark_scenarios_list_twenty_frames_per_world():
    for name in ("on_road", "off_road"):
        world = sc.draw_world(sc.load_scenario(name), 0)
        assert world.config.drive.frames == 20 and world.config.render.layout == "real"


# -- rendering worlds (slow: 32x18 at 1 spp) ------------------------------------------------------------


def render_cli(argv):
    from polarwater_experiments.cli import main

    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["render", "--out", "x"], "give a SCENE or --scenario FILE"),
        (["render", "on_road", "--scenario", "on_road", "--out", "x"], "not both"),
        (["render", "on_road", "--worlds", "3", "--out", "x"], "--worlds: draws worlds of a --scenario"),
        (["render", "--scenario", "nowhere", "--out", "x"], "no shipped scenario named 'nowhere'"),
    ],
)
def test_render_scenario_user_errors_are_one_line(argv, needle, capsys):
    assert render_cli(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err


@pytest.fixture(scope="module")
def rendered(tiny_scene, tmp_path_factory, variant):
    folder = tmp_path_factory.mktemp("scenario")
    path = write_scenario(folder, tiny_scene)
    out = folder / "data"
    assert render_cli(["-q", "render", "--scenario", str(path), "--worlds", "3", "--out", str(out)]) == 0
    return folder, path, out


def files_of(out):
    return {
        p.relative_to(out).as_posix(): p.read_bytes()
        for p in sorted(out.rglob("*"))
        if p.is_file() and p.name not in ("timings.json", ".polarwater.lock")
    }


def test_worlds_are_sequences_with_role_lists_and_a_scenario_record(rendered):
    from polarwater_detector.dataset import load_split
    from polarwater_simulator.manifest import verify

    _, _, out = rendered
    record = json.loads((out / "dataset.json").read_text())
    worlds = record["scenarios"]["tiny"]["worlds"]
    assert sorted(record["sequences"]) == ["tiny_aaa", "tiny_aab", "tiny_aac"] == sorted(worlds)
    assert [worlds[w]["role"] for w in sorted(worlds)] == ["train", "test", "train"]
    assert (
        worlds["tiny_aab"]["drawn"]["sky.sun.zenith_deg"]
        == json.loads((out / "meta/tiny_aab/scene.json").read_text())["sky"]["sun"]["zenith_deg"]
    )
    assert {r.seq for r in load_split(out, "tiny", "train")} == {"tiny_aaa", "tiny_aac"}
    assert {r.seq for r in load_split(out, "tiny", "test")} == {"tiny_aab"}
    # both_road enters the worlds by role: its test list is the held-out worlds' frames
    assert (out / "both_road_test.txt").read_text() == (out / "tiny_test.txt").read_text()
    assert json.loads((out / "calibration.json").read_text())["pitch_deg"] is None  # drawn per world
    assert not any(verify(out).values())


def test_the_role_lists_do_not_leak_and_the_check_finds_a_leak(rendered):
    from polarwater_detector.dataset import load_split
    from polarwater_experiments.splits import SplitLeakError, check_no_leak, split_leaks

    _, _, out = rendered
    train, test = load_split(out, "tiny", "train"), load_split(out, "tiny", "test")
    assert check_no_leak(train, test, "roles").empty
    assert split_leaks(train, test).puddles == []
    own_train, own_test = load_split(out, "tiny_aab", "train"), load_split(out, "tiny_aab", "test")
    leaks = split_leaks(own_train, own_test)  # the interleaved split of one world shares it
    assert leaks.worlds == [
        "tiny_aab"
    ]  # (its puddles may not reach a pixel at 32x18; see test_generalization)
    with pytest.raises(SplitLeakError, match="share"):
        check_no_leak(train + own_test[:1], test, "a leaked frame")


def test_the_same_seed_renders_the_same_bytes_and_a_rerun_resumes(rendered, tmp_path, caplog):
    folder, path, out = rendered
    again = tmp_path / "again"
    assert render_cli(["-q", "render", "--scenario", str(path), "--worlds", "3", "--out", str(again)]) == 0
    assert files_of(again) == files_of(out)
    # a fourth world: the first three are kept (not rendered again), the roles' lists grow
    before = {rel: data for rel, data in files_of(again).items() if rel.startswith("video_")}
    assert render_cli(["render", "--scenario", str(path), "--worlds", "4", "--out", str(again)]) == 0
    after = files_of(again)
    assert all(after[rel] == data for rel, data in before.items())
    assert "tiny_aad" in json.loads((again / "dataset.json").read_text())["sequences"]
    assert "video_tiny_aad/img_000000003.png" in (again / "tiny_test.txt").read_text()


def test_a_set_resumes_from_another_checkout_and_from_an_older_release(rendered, tmp_path, variant):
    """The scenario file's path and keys added since a world was written do not re-render it."""
    import shutil

    from polarwater_detector import fileio
    from polarwater_simulator.generate import generate_many
    from polarwater_simulator.manifest import MANIFEST

    folder, path, out = rendered
    copy = tmp_path / "data"
    shutil.copytree(out, copy)
    moved = tmp_path / "checkout"  # another clone of the repository holds the same scenario file
    moved.mkdir()
    shutil.copy(folder / "tiny.yaml", moved / "tiny.yaml")
    shutil.copy(path, moved / path.name)
    scenario = sc.load_scenario(moved / path.name)
    worlds = sc.draw_worlds(scenario, 3)

    def rerun():
        record = sc.scenario_record(scenario, worlds)
        return generate_many([w.config for w in worlds], copy, variant, progress=False, scenario=record)

    assert rerun().rendered == []
    scenes = json.loads((copy / "dataset.json").read_text())["scenarios"]["tiny"]
    assert scenes["source"] == str(moved / path.name)
    # an older release wrote tiny_aab's record before the `confusers` key (all defaults) existed
    rel = "meta/tiny_aab/scene.json"
    older = {k: v for k, v in json.loads((copy / rel).read_text()).items() if k != "confusers"}
    fileio.write_json(copy / rel, older)
    manifest = json.loads((copy / MANIFEST).read_text())
    unlisted = dict(manifest, files={**manifest["files"], rel: "0" * 64})
    fileio.write_json(copy / MANIFEST, unlisted)
    assert sorted(rerun().rendered) == [0, 1, 2, 3]  # a record the manifest does not list vouches for nothing
    fileio.write_json(copy / rel, older)
    manifest = json.loads((copy / MANIFEST).read_text())
    manifest["files"][rel] = fileio.sha256_file(copy / rel)
    fileio.write_json(copy / MANIFEST, manifest)
    assert rerun().rendered == []  # the listed older record is this scene under today's schema
    assert (
        json.loads((copy / rel).read_text())["confusers"]
        == worlds[1].config.model_dump(mode="json")["confusers"]
    )
    older["seed"] += 1  # a different scene is refused, older or not
    fileio.write_json(copy / rel, older)
    with pytest.raises(ConfigError, match="different scene configuration"):
        rerun()


def test_another_seed_draws_other_worlds_and_cannot_join_the_folder(rendered, tmp_path):
    _, path, out = rendered
    code = render_cli(
        ["-q", "render", "--scenario", str(path), "--worlds", "1", "--seed", "9", "--out", str(out)]
    )
    assert code == 2  # world tiny_aaa of seed 9 is another scene than the folder's tiny_aaa


def test_ray_renders_the_worlds_as_the_local_backend_does(rendered, tmp_path):
    pytest.importorskip("ray")
    _, path, out = rendered
    code = render_cli(
        ["-q", "render", "--scenario", str(path), "--worlds", "3", "--backend", "ray", "--out", str(tmp_path)]
    )
    import ray

    ray.shutdown()
    assert code == 0
    assert files_of(tmp_path) == files_of(out)


def test_a_duplicate_key_in_a_scenario_is_one_line(tmp_path, capsys):
    path = tmp_path / "dup.yaml"
    path.write_text("name: t\nscene: {sky: {eta_max: 0.5}}\nscene: {}\n")
    assert render_cli(["render", "--scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "duplicate key 'scene'" in err and str(path) in err
