"""Cost of the procedural families (issue 21): scene load and a small stereo pair, with and without.

Usage: python tools/bench_families.py [--size 160x90] [--spp 8] [--worlds 1]

For world i of each plain scenario (on_road, off_road) and of its rich twin (the same draws plus
the families), it prints the CPU seconds (process time, all threads) of building the world and
loading its Mitsuba scene, of the first render (with the kernel's compilation) and of a warm
stereo pair at the given size and spp, and the rich/plain ratios. CPU time, not wall time, as
the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import time

from polarwater_simulator import builder, scenario
from polarwater_simulator.backend import choose_variant, load_mitsuba
from polarwater_simulator.pipeline import illumination
from polarwater_simulator.render import render_stokes
from polarwater_simulator.world import build_world


def measure(mi, config, spp: int) -> dict[str, float]:
    """CPU seconds of load, first render and a warm pair of one world's first listed frame."""
    t = time.process_time()
    world = build_world(config)
    frame = config.sequence.history_frames
    left, _ = world.cameras(frame)
    scene = builder.load_scene(mi, world, left, illumination(world))
    load = time.process_time() - t
    t = time.process_time()
    render_stokes(scene, spp=1)
    first = time.process_time() - t
    t = time.process_time()
    for seed in (1, 2):  # two views: the left camera twice (the right one costs the same)
        render_stokes(scene, spp=spp, seed=seed)
    pair = time.process_time() - t
    return {"load_s": load, "first_render_s": first, "pair_s": pair, "placements": len(world.placements)}


def main() -> None:
    """Measure every plain and rich world and print the rows and the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="160x90")
    parser.add_argument("--spp", type=int, default=8)
    parser.add_argument("--worlds", type=int, default=1)
    args = parser.parse_args()
    width, height = map(int, args.size.split("x"))
    mi = load_mitsuba(choose_variant())
    overrides = {"camera": {"width": width, "height": height, "focal_px": 720.0 * width / 1280}}
    results = {}
    for name in ("on_road", "off_road"):  # warm the texture caches, so that no row pays for them
        warm = scenario.draw_world(scenario.load_scenario(name), 0, overrides=overrides).config
        builder.load_scene(
            mi, build_world(warm), build_world(warm).cameras(0)[0], illumination(build_world(warm))
        )
    for name in ("on_road", "off_road"):
        for index in range(args.worlds):
            row = {}
            for label, scen in (("plain", name), ("rich", f"{name}_rich")):
                world = scenario.draw_world(scenario.load_scenario(scen), index, overrides=overrides)
                row[label] = measure(mi, world.config, args.spp)
                print(name, index, label, json.dumps(row[label]), flush=True)
            row["ratio"] = {
                k: row["rich"][k] / row["plain"][k] for k in ("load_s", "first_render_s", "pair_s")
            }
            print(name, index, "ratio", json.dumps(row["ratio"]), flush=True)
            results[f"{name}_{index}"] = row
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
