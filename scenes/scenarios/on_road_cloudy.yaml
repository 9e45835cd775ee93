# Country roads under every sky from overcast to clear: the on_road scenario's draws, key for key
# (its seed: world i draws on_road's world i's sun, road, puddles, objects and rig, and the same
# scene seed), under a CIE standard general sky instead of its clear one. The type is drawn from
# all 15 (1-5 overcast, 6-10 partly cloudy, 11-15 clear), coloured by the Preetham model at a drawn
# turbidity; cloud lowers the sky's degree of polarization (Hegedus et al. 2007) and raises the
# diffuse share of the light (Kasten and Czeplak 1980), to the hidden sun of an overcast day.
# polarwater render --scenario on_road_cloudy --worlds 50 --out DIR
name: on_road_cloudy
extends: on_road
description: the on_road worlds under CIE general skies from overcast to clear, the sun's share lowered by cloud
scene:
  sky:
    model: cie_general
    cie_type: {min: 1, max: 15}
    turbidity: {min: 2.0, max: 6.0}
    colour: preetham
    cloud_polarization: hegedus2007
    cloud_diffuse: kasten_czeplak1980
