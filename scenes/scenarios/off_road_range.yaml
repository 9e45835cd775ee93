# Many short test worlds for the range study across worlds: the off_road scenario's draws, key for
# key, from another seed (so no world, scene seed or puddle is one of the off_road set's), every world
# a test world of 4 listed frames about 2-4 m apart (1.5 frames a second at the drawn 3-6 m/s), in the
# compact layout without history frames. A range bin's standard error over test worlds is set by the
# worlds, not by the frames within one (the benchmark set's 20 frames of a world move 2-4 m and see the
# same puddles), so a world of 4 frames gives a range bin nearly what a world of 36 rendered frames
# (20 listed, 16 history) does, at a ninth of the cost. Single frame only: there is no history to filter.
# polarwater render --scenario off_road_range --worlds 100 --out DIR
# polarwater experiment range_worlds --size paper --data OFF_ROAD_SET --range-data DIR --out OUT
name: off_road_range
extends: off_road
seed: 3016
test_worlds: 1.0
description: short test-only worlds of the off_road scenario's distribution, for the range across worlds
scene:
  render:
    layout: compact
  drive:
    frames: 4
    fps: 1.5
    test_fraction: 1.0
