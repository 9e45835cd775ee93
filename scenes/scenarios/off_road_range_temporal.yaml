# Short test worlds for the temporal range across worlds: the off_road scenario's draws, key for key,
# from another seed (no world, scene seed or puddle is one of the off_road or off_road_range sets'),
# every world a test world of 2 listed frames (the real layout's lists need 2 lines at least) with
# the 5 earlier frames the temporal filter reads (1 apart at 30 frames a second, as the off_road
# set's list lines name them), in the real layout: 7 rendered frames, not the 16 history frames of
# the benchmark's drive.
# polarwater render --scenario off_road_range_temporal --worlds 100 --out DIR
# polarwater experiment range_worlds --size paper --scenario off_road --data OFF_ROAD_SET --range-data DIR --out OUT
name: off_road_range_temporal
extends: off_road
seed: 3019
test_worlds: 1.0
description: two-frame test worlds of the off_road scenario's distribution, with the temporal filter's earlier frames
scene:
  drive:
    frames: 2
    history_frames: 5
    test_fraction: 1.0
