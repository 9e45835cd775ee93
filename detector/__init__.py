"""The paper's stereo-polarization water detector (Nguyen, Milford, Mahony, ICRA 2017)."""
