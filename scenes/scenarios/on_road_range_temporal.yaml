# Short test worlds for the temporal range across worlds: the on_road scenario's draws, key for key,
# from another seed (no world, scene seed or puddle is one of the on_road or on_road_range sets'),
# every world a test world of 2 listed frames (the real layout's lists need 2 lines at least) with
# the 5 earlier frames the temporal filter reads, in the real layout. The benchmark set's list lines
# name 5 earlier frames 2 apart at 30 frames a second (1/15 s apart); here the drive runs at 15 frames
# a second with earlier_step 1, so the earlier frames stand at the same times and places (and the
# filter's settings are the same: runs.temporal_settings gives a frame interval of 1/15 s for both),
# and only the 7 frames the filter reads are rendered (5 history, 2 listed), not the 16 history
# frames and 30 fps of the benchmark's drive.
# polarwater render --scenario on_road_range_temporal --worlds 100 --out DIR
# polarwater experiment range_worlds --size paper --data ON_ROAD_SET --range-data DIR [DIR ...] --out OUT
name: on_road_range_temporal
extends: on_road
seed: 3018
test_worlds: 1.0
description: two-frame test worlds of the on_road scenario's distribution, with the temporal filter's earlier frames
scene:
  drive:
    frames: 2
    fps: 15.0
    earlier_step: 1
    history_frames: 5
    test_fraction: 1.0
