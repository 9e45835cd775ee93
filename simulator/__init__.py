"""polarwater simulator: polarization physics, the polarized sky, scenes, rendering, datasets."""
