# off_road.yaml seen by a division-of-focal-plane rig (issue 22): the same world, drive and render; only the sensor differs.
# A gravel car park ringed by trees that block part of the sky and cast shade.
name: off_road_dofp
seed: 2
sky:
  sun: {latitude_deg: -35.28697, longitude_deg: 149.13583, time_utc: "2016-06-21T01:30:00+00:00"}
  eta_max: 0.8
  heading_deg: 200.0
camera:
  pitch_deg: 5.0
  polarizer:                # the only change from off_road.yaml: a stereo pair of DoFP cameras
    rig: dofp               # (mono IMX250MZR-like; the imx250_zed preset: the ZED's 1280x720, 720 px focal)
    dofp: {pixel_pitch_um: 3.45}
ground:
  kind: gravel
  road_width_m: 24.0
  markings: false
  verges: false
  length_m: 220.0
puddles:
  count: 16
  diameter_m: {min: 0.3, max: 5.0}
  distance_m: {min: 3.0, max: 100.0}
  lateral_m: {min: -9.0, max: 9.0}
  depth_m: {min: 0.005, max: 0.1}
  sigma_t_per_m: 12.0
  wet_rim_m: 0.2
objects:
  trees: 40
  tree_offset_m: {min: 0.5, max: 8.0}
  cars: 4
drive:
  frames: 8
  speed_mps: 5.0
  fps: 30.0                 # the ZED records at 30 fps
  earlier_step: 1           # earlier frames 1 apart, as off-road in the real data
  test_fraction: 0.5
render:
  spp: 16                  # the measured budget: docs/results/budget.json ("choice"), with render.denoise
