# on_road.yaml seen by a division-of-focal-plane rig (issue 22): the same world, drive and render; only the sensor differs.
# A country road: asphalt lanes with markings, grass verges, open sky.
name: on_road_dofp
seed: 1
sky:
  sun: {zenith_deg: 40.0, azimuth_deg: 30.0}   # or {latitude_deg, longitude_deg, time_utc}
  eta_max: 0.8
  heading_deg: 180.0        # the car drives south, away from the (southern-hemisphere) sun
camera:
  pitch_deg: 5.0
  polarizer:                # the only change from on_road.yaml: a stereo pair of DoFP cameras
    rig: dofp               # (mono IMX250MZR-like; the imx250_zed preset: the ZED's 1280x720, 720 px focal)
    dofp: {pixel_pitch_um: 3.45}
ground:
  kind: asphalt
  road_width_m: 7.0
  markings: true
  verges: true
  length_m: 260.0
puddles:
  count: 14
  diameter_m: {min: 0.3, max: 5.0}
  distance_m: {min: 3.0, max: 100.0}
  lateral_m: {min: -3.0, max: 3.0}
  depth_m: {min: 0.005, max: 0.1}
  ripple_amplitude_m: 0.0005
  wet_rim_m: 0.15
objects:
  kerbs: true
  poles: 6
  cars: 2
drive:
  frames: 8
  speed_mps: 8.0
  fps: 30.0                 # the ZED records at 30 fps
  earlier_step: 2           # earlier frames 2 apart in the split lists, as on-road in the real data
  test_fraction: 0.5
render:
  spp: 16                  # the measured budget: docs/results/budget.json ("choice"), with render.denoise
