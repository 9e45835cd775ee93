"""The world's random draws: each family of objects has its own stream."""

import numpy as np
import pytest
from polarwater_experiments.ablations import VARIANTS
from polarwater_experiments.runs import scene
from polarwater_simulator.scene_config import merge
from polarwater_simulator.world import build_world, stream

TOGGLES = {
    "no_objects": {"objects": {"kerbs": False, "poles": 0, "cars": 0, "trees": 0}},
    "no_rims": {"puddles": {"wet_rim_m": 0.0}},
    "more_poles": {"objects": {"poles": 20}},
    "more_cars": {"objects": {"cars": 9}},
    "many_trees": {"objects": {"trees": 60, "tree_offset_m": {"min": 0.3, "max": 3.0}}},
    **{f"ablation_{name}": overrides for name, overrides in VARIANTS.items() if overrides},
}


def _puddles(world):
    return [(p.instance, p.centre, p.outline.tobytes(), p.depth_m) for p in world.puddles]


def _family(world, materials):
    return [s.describe() for s in world.solids if s.material.split("_")[0] in materials]


@pytest.mark.parametrize("scene_name", ["on_road", "off_road"])
@pytest.mark.parametrize("toggle", sorted(TOGGLES))
def test_toggling_an_object_family_leaves_every_puddle_where_it_was(scene_name, toggle):
    base = scene(scene_name)
    changed = scene(scene_name, merge({}, TOGGLES[toggle]))
    assert changed != base  # the toggle does change the scene
    a, b = build_world(base), build_world(changed)
    assert len(a.puddles) >= 10
    assert _puddles(a) == _puddles(b)


def test_each_object_family_draws_from_its_own_stream():
    base = scene("on_road", {"objects": {"poles": 4, "cars": 3, "trees": 5}})
    more_poles = build_world(
        base.model_copy(update={"objects": base.objects.model_copy(update={"poles": 9})})
    )
    world = build_world(base)
    assert _family(world, {"car", "glass"}) == _family(more_poles, {"car", "glass"})
    assert _family(world, {"bark", "foliage"}) == _family(more_poles, {"bark", "foliage"})
    assert len(_family(more_poles, {"metal"})) == 9 and len(_family(world, {"metal"})) == 4
    # the first four poles stay where they were
    assert _family(more_poles, {"metal"})[:4] == _family(world, {"metal"})


def test_streams_are_seed_sequence_children_and_differ():
    draws = {name: stream(5, name).uniform(size=4) for name in ("puddles", "trees", "noise")}
    assert not np.allclose(draws["puddles"], draws["trees"])
    child = np.random.SeedSequence(5).spawn(8)[6].spawn(3)[2]  # noise, then frame 2
    np.testing.assert_array_equal(
        stream(5, "noise", 2).uniform(size=4), np.random.default_rng(child).uniform(size=4)
    )
    with pytest.raises(ValueError, match="stream"):
        stream(5, "clouds")


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_every_ablation_variant_keeps_the_open_sky_puddles(variant):
    from polarwater_experiments.ablations import variant_scene

    base = build_world(variant_scene("open_sky", "full"))
    assert len(base.puddles) == 16
    assert _puddles(build_world(variant_scene(variant, "full"))) == _puddles(base)


def test_confusers_stay_off_the_puddles_and_the_casters_on_the_sun_side():
    from polarwater_experiments.ablations import variant_scene
    from polarwater_simulator import confusers

    world = build_world(variant_scene("confusers", "full"))
    kinds = [p.kind for p in world.patches]
    assert {k: kinds.count(k) for k in confusers.PATCH_KINDS} == {"wet": 6, "stain": 6, "paint": 4}
    for patch in world.patches:
        for puddle in world.puddles:
            gap = np.hypot(*(np.asarray(patch.centre) - puddle.centre))
            assert gap > patch.reach_m + np.max(np.hypot(*puddle.outline.T)) + puddle.rim_m
    half = world.config.ground.road_width_m / 2
    casters = [s for s in world.solids if s.kind == "cylinder" and s.size == confusers.STREET_LIGHT]
    assert len(casters) == 3
    assert all(
        np.sign(s.centre[1]) == np.sign(world.sun_direction[1]) and abs(s.centre[1]) > half for s in casters
    )
    # their shadows reach the road: a 6 m pole's shadow tip lies inside the road edges
    tip = np.array(casters[0].centre[:2]) - 6.0 * world.sun_direction[:2] / world.sun_direction[2]
    assert abs(tip[1]) < half


def test_confuser_patches_become_upward_meshes(mi):
    from polarwater_experiments.ablations import variant_scene
    from polarwater_simulator.builder import scene_dict
    from polarwater_simulator.illumination import Illumination

    config = variant_scene("confusers", "quick")
    world = build_world(config)
    entries = scene_dict(mi, world, world.cameras(0)[0], Illumination(1.0, 1.0))
    names = [k for k in entries if k.startswith("confuser_")]
    assert len(names) == len(world.patches) == 16
    normals = np.array(entries[names[0]].face_normal(mi.UInt32(0)))
    assert normals.reshape(-1)[2] > 0.99


def test_textures_draw_from_their_own_stream_and_follow_the_seed(mi, monkeypatch):
    from polarwater_simulator import builder, materials, stochastic_texture
    from polarwater_simulator.pipeline import illumination

    def stone_seeds(config):  # the seeds the builder makes the scene's asphalt stones with
        world = build_world(config)
        used = []
        real = stochastic_texture.gaussian_tile  # cached per seed: spy on the calls, not on the work
        monkeypatch.setattr(stochastic_texture, "gaussian_tile", lambda key: (used.append(key) or real(key)))
        builder.scene_dict(mi, world, world.cameras(0)[0], illumination(world))
        monkeypatch.setattr(stochastic_texture, "gaussian_tile", real)
        return {seed for kind, seed in used if kind == "asphalt"}, world.textures

    small = {"puddles": {"count": 1}, "objects": {"poles": 0, "cars": 0, "kerbs": False}}
    base = scene("on_road", small)
    used, seeds = stone_seeds(base)
    assert used == {seeds.asphalt}
    again, _ = stone_seeds(scene("on_road", merge(small, {"objects": {"poles": 5}})))
    other, other_seeds = stone_seeds(base.model_copy(update={"seed": base.seed + 1}))
    assert again == used  # other families leave the textures alone
    assert other_seeds != seeds and other != used  # another scene seed, other stones
    a, b = (materials.aggregate(x, size=64, tile_m=0.128) for x in (seeds.asphalt, other_seeds.asphalt))
    assert not np.array_equal(a, b)
