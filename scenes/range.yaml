# Puddles of a set size at set distances, for the detection-range study.
# They alternate left and right of the lane centre, so that the triangle in front
# of the car, where the detector fits the ground plane, stays mostly dry.
name: range
seed: 3
sky:
  sun: {zenith_deg: 40.0, azimuth_deg: 30.0}
  heading_deg: 180.0
camera:
  pitch_deg: 5.0
ground:
  kind: asphalt
  road_width_m: 12.0
  markings: true
  verges: true
  length_m: 200.0
puddles:
  count: 0
  spots:
    - {distance_m: 3.0, lateral_m: 2.8, diameter_m: 3.0}
    - {distance_m: 5.0, lateral_m: -3.0, diameter_m: 3.0}
    - {distance_m: 10.0, lateral_m: 3.0, diameter_m: 3.0}
    - {distance_m: 20.0, lateral_m: -3.0, diameter_m: 3.0}
    - {distance_m: 35.0, lateral_m: 3.0, diameter_m: 3.0}
    - {distance_m: 60.0, lateral_m: -3.0, diameter_m: 3.0}
    - {distance_m: 100.0, lateral_m: 3.0, diameter_m: 3.0}
  depth_m: {min: 0.02, max: 0.02}
  wet_rim_m: 0.1
drive:
  frames: 1
  speed_mps: 0.0
  test_fraction: 1.0
render:
  spp: 16                  # the measured budget: docs/results/budget.json ("choice"), with render.denoise
  layout: compact           # one still frame per condition: no history, PNG
