"""The DoFP pixel model against closed forms, and polanalyser's conventions against ours."""

import numpy as np
import pytest
from polarwater_simulator import dofp

pa = pytest.importorskip("polanalyser")


def uniform_stokes(shape, s0, dolp, aolp_deg, channels=1):
    """Stokes images (H, W, 3, C) in the camera frame of one partially polarized beam per channel."""
    s0, dolp, aolp = (np.broadcast_to(np.asarray(v, float), (channels,)) for v in (s0, dolp, aolp_deg))
    vector = np.stack(
        [s0, s0 * dolp * np.cos(2 * np.radians(aolp)), s0 * dolp * np.sin(2 * np.radians(aolp))]
    )
    return np.broadcast_to(vector, (*shape, 3, channels)).copy()


def ideal(**kwargs):
    return dofp.DofpSensor(**{"noise": False, "adc_bits": 16, **kwargs})


@pytest.mark.parametrize("phi", [0.0, 20.0, 45.0, 90.0, 117.0, 170.0])
@pytest.mark.parametrize("ratio", [1.0, 10.0, 300.0, 1e9])
def test_malus_with_extinction(phi, ratio):
    """A fully polarized beam at phi gives I(a) = t/2 S0 [1 + e cos 2(a - phi)] at every pixel."""
    stokes = uniform_stokes((4, 6), 0.8, 1.0, phi)
    angles = dofp.pattern_angles((4, 6))
    e, t = (ratio - 1) / (ratio + 1), 0.9
    out = dofp.analyzer_intensity(stokes, angles, t, dofp.extinction_efficiency(ratio))[..., 0]
    expected = t / 2 * 0.8 * (1 + e * np.cos(2 * np.radians(angles - phi)))
    np.testing.assert_allclose(out, expected, atol=1e-12)
    raw = dofp.raw_mosaic(stokes, ideal(transmittance=t, extinction_ratio=ratio), angles)
    np.testing.assert_allclose(raw / 65535, expected, atol=0.5 / 65535)


def test_extinction_efficiency_and_default():
    assert dofp.extinction_efficiency(1.0) == 0.0
    assert dofp.extinction_efficiency(300.0) == pytest.approx(299 / 301)
    assert dofp.DEFAULT_EXTINCTION_RATIO == 300.0
    with pytest.raises(ValueError, match="extinction"):
        dofp.extinction_efficiency(0.5)


def test_stored_frame_to_camera_frame():
    """The stored frame has y up: a field at +phi towards image-up is at -phi in the camera's."""
    stored = uniform_stokes((2, 2), 1.0, 1.0, 30.0)  # 30 deg from image-right towards image-up
    camera = dofp.stokes_to_camera_frame(stored)
    np.testing.assert_allclose(camera, uniform_stokes((2, 2), 1.0, 1.0, 150.0), atol=1e-12)
    np.testing.assert_array_equal(dofp.stokes_to_camera_frame(camera), stored)  # its own inverse
    # the micro-polarizer that passes it all is the one at 150 deg (towards image-down from x)
    angles = np.full((2, 2), 150.0)
    np.testing.assert_allclose(dofp.analyzer_intensity(camera, angles, 1.0, 1.0), 1.0)
    assert dofp.stokes_to_camera_frame(np.zeros((1, 1, 4, 3))).shape == (1, 1, 4, 3)


def test_noise_free_limit_and_noise_statistics():
    stokes = uniform_stokes((200, 200), 0.5, 0.0, 0.0)
    angles = dofp.pattern_angles((200, 200))
    clean = dofp.raw_mosaic(stokes, dofp.DofpSensor(noise=False), angles)
    assert np.all(clean == round(0.25 * 4095))  # t/2 S0 of a full well, 12 bits
    sensor = dofp.DofpSensor(full_well_e=10000.0, read_noise_e=3.0)
    noisy = dofp.raw_mosaic(stokes, sensor, angles, np.random.default_rng(1)).astype(float)
    electrons = noisy / 4095 * 10000.0
    assert electrons.mean() == pytest.approx(2500.0, abs=3 * 50 / 200)
    assert electrons.std() == pytest.approx(np.sqrt(2500.0 + 9.0 + (10000 / 4095) ** 2 / 12), rel=0.02)
    with pytest.raises(ValueError, match="Generator"):
        dofp.raw_mosaic(stokes, sensor, angles)


def test_saturation_and_black():
    angles = dofp.pattern_angles((4, 4))
    raw = dofp.raw_mosaic(
        uniform_stokes((4, 4), 3.0, 0.0, 0.0), dofp.DofpSensor(), angles, np.random.default_rng(0)
    )
    assert raw.dtype == np.uint16 and np.all(raw == 4095)
    assert np.all(dofp.digitize(np.full((2, 2), -1.0), 1e4, 0.0, 12, None) == 0)
    assert dofp.digitize(np.array([[1.0]]), 1e4, 0.0, 8, None)[0, 0] == 255


def test_determinism_by_seed():
    stokes = uniform_stokes((16, 16), 0.6, 0.4, 30.0, 3)
    sensor = dofp.DofpSensor(colour=True, angle_sigma_deg=1.0, crosstalk=0.05)

    def capture(defect_seed, noise_seed):
        angles = dofp.pixel_angles((16, 16), sensor.pattern, 1.0, np.random.default_rng(defect_seed))
        return dofp.raw_mosaic(stokes, sensor, angles, np.random.default_rng(noise_seed))

    np.testing.assert_array_equal(capture(0, 1), capture(0, 1))
    assert not np.array_equal(capture(0, 1), capture(0, 2))
    assert not np.array_equal(capture(0, 1), capture(5, 1))


def test_angle_defects():
    pattern = dofp.pattern_angles((100, 100))
    angles = dofp.pixel_angles((100, 100), sigma_deg=2.0, rng=np.random.default_rng(3))
    assert (angles - pattern).std() == pytest.approx(2.0, rel=0.03)
    np.testing.assert_array_equal(dofp.pixel_angles((100, 100)), pattern)
    with pytest.raises(ValueError, match="Generator"):
        dofp.pixel_angles((4, 4), sigma_deg=1.0)


def test_crosstalk_keeps_light_and_lowers_contrast():
    """With crosstalk x, a fully polarized beam's 0/90 contrast falls by 1 - 2x on the IMX250 grid."""
    stokes = uniform_stokes((8, 8), 1.0, 1.0, 0.0)
    angles = dofp.pattern_angles((8, 8))
    plane = dofp.sensor_plane(dofp.analyzer_intensity(stokes, angles, 1.0, 1.0), colour=False)
    mixed = dofp.apply_crosstalk(plane, 0.1)
    assert mixed.mean() == pytest.approx(plane.mean())
    at_0, at_90 = mixed[angles == 0.0], mixed[angles == 90.0]
    # 0 and 90 deg pixels neighbour only 45 and 135 deg ones (0.5 each): contrast 1 - x
    np.testing.assert_allclose(at_0 - at_90, 0.9)
    with pytest.raises(ValueError, match="crosstalk"):
        dofp.apply_crosstalk(plane, 0.6)


def test_colour_super_pixels():
    stokes = uniform_stokes((4, 8), [0.8, 0.4, 0.2], 0.0, 0.0, channels=3)
    plane = dofp.sensor_plane(dofp.analyzer_intensity(stokes, dofp.pattern_angles((4, 8)), 1.0, 1.0), True)
    np.testing.assert_allclose(plane[:2, :2], 0.4)  # red super-pixel: t/2 S0
    np.testing.assert_allclose(plane[:2, 2:4], 0.2)
    np.testing.assert_allclose(plane[2:, :2], 0.2)
    np.testing.assert_allclose(plane[2:, 2:4], 0.1)
    mono = dofp.sensor_plane(np.ones((2, 2, 3)), False)
    np.testing.assert_allclose(mono, 1.0)


def test_input_checks():
    with pytest.raises(ValueError, match="Stokes"):
        dofp.analyzer_intensity(np.zeros((2, 2, 2, 1)), np.zeros((2, 2)), 1.0, 1.0)
    with pytest.raises(ValueError, match="angles"):
        dofp.analyzer_intensity(np.zeros((2, 2, 3, 1)), np.zeros((3, 2)), 1.0, 1.0)
    with pytest.raises(ValueError, match="pattern"):
        dofp.pattern_angles((2, 2), ((0.0, 45.0, 90.0),))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="extinction_ratio"):
        dofp.DofpSensor(extinction_ratio=(300.0, 200.0, 100.0))  # per band needs the colour sensor
    with pytest.raises(ValueError, match="ADC"):
        dofp.DofpSensor(adc_bits=17)
    with pytest.raises(ValueError, match="four angles"):
        dofp.demosaic(np.zeros((4, 4), np.uint16), ((0.0, 0.0), (90.0, 90.0)))
    with pytest.raises(ValueError, match="uint"):
        dofp.demosaic(np.zeros((4, 4)))


def test_metadata_records_the_pattern():
    meta = dofp.DofpSensor(pattern=((0.0, 45.0), (135.0, 90.0))).metadata()
    assert meta["pattern"] == [[0.0, 45.0], [135.0, 90.0]]
    assert meta["extinction_ratio"] == [300.0] and meta["adc_bits"] == 12
    assert "image-down" in meta["stokes_frame"]


# --- polanalyser's conventions against ours ---------------------------------------------------------


def test_polanalyser_demosaicing_order_is_ours():
    """Polanalyser's own demosaicing of our IMX250 raw gives the 0, 45, 90, 135 deg images of our model."""
    stokes = uniform_stokes((16, 16), 0.7, 0.5, 25.0)
    sensor = ideal()
    raw = dofp.raw_mosaic(stokes, sensor, dofp.pattern_angles((16, 16)))
    images = pa.demosaicing(raw, pa.COLOR_PolarMono)
    for angle, image in zip(dofp.ANGLES_DEG, images, strict=True):
        expected = dofp.analyzer_intensity(stokes, np.full((16, 16), angle), 1.0, sensor.efficiency)
        np.testing.assert_allclose(image[2:-2, 2:-2] / 65535, expected[2:-2, 2:-2, 0], atol=1e-4)


@pytest.mark.parametrize("pattern", [dofp.IMX250_PATTERN, ((0.0, 45.0), (135.0, 90.0))])
def test_polanalyser_stokes_dolp_aolp_match_ours_mono(pattern):
    truth = uniform_stokes((16, 16), 0.6, 0.55, 120.0)  # AoLP 120 deg: S2 < 0 in the camera frame
    sensor = ideal(pattern=pattern, transmittance=0.8)
    raw = dofp.raw_mosaic(truth, sensor, dofp.pixel_angles((16, 16), pattern))
    stokes = dofp.stokes_from_raw(raw, sensor)
    inner = np.s_[2:-2, 2:-2]
    np.testing.assert_allclose(stokes[inner], truth[inner], atol=2e-4)
    dolp, aolp = dofp.polarization_products(stokes)
    np.testing.assert_allclose(dolp[inner], 0.55, atol=1e-3)
    np.testing.assert_allclose(np.degrees(aolp[inner]), 120.0, atol=0.1)
    if pattern != dofp.IMX250_PATTERN:  # the order matters: read with polanalyser's, the angle is wrong
        wrong = dofp.stokes_from_raw(raw, ideal(transmittance=0.8))
        assert abs(np.degrees(dofp.polarization_products(wrong)[1][8, 8, 0]) - 120.0) > 10.0


def test_polanalyser_stokes_match_ours_colour():
    """Each RGB channel keeps its own AoLP through the colour mosaic and polanalyser's COLOR_PolarRGB."""
    truth = uniform_stokes((32, 32), [0.5, 0.7, 0.3], [0.2, 0.5, 0.9], [20.0, 60.0, 150.0], channels=3)
    sensor = ideal(colour=True, extinction_ratio=(200.0, 300.0, 250.0))
    raw = dofp.raw_mosaic(truth, sensor, dofp.pattern_angles((32, 32)))
    stokes = dofp.stokes_from_raw(raw, sensor)
    inner = np.s_[4:-4, 4:-4]
    np.testing.assert_allclose(stokes[inner], truth[inner], atol=5e-4)
    dolp, aolp = dofp.polarization_products(stokes)
    np.testing.assert_allclose(dolp[inner], np.broadcast_to([0.2, 0.5, 0.9], dolp[inner].shape), atol=2e-3)
    np.testing.assert_allclose(
        np.degrees(aolp[inner]), np.broadcast_to([20.0, 60.0, 150.0], aolp[inner].shape), atol=0.3
    )


def test_noisy_raw_recovers_stokes_on_average():
    truth = uniform_stokes((64, 64), 0.5, 0.3, 70.0)
    sensor = dofp.DofpSensor()
    raw = dofp.raw_mosaic(truth, sensor, dofp.pattern_angles((64, 64)), np.random.default_rng(7))
    stokes = dofp.stokes_from_raw(raw, sensor)
    np.testing.assert_allclose(stokes[4:-4, 4:-4].mean(axis=(0, 1)), truth[0, 0], atol=3e-3)


def test_sensor_frame_stokes_is_the_identity_on_axis_and_a_rotation_for_rotated_analyzers():
    truth = uniform_stokes((2, 3), 0.7, 0.5, 30.0, channels=2)
    nominal = np.broadcast_to(np.reshape(dofp.ANGLES_DEG, (4, 1, 1)), (4, 2, 3))
    np.testing.assert_allclose(dofp.sensor_frame_stokes(truth, nominal), truth, atol=1e-12)
    # analyzers turned by psi in the ray frame: the sensor sees the field at AoLP - psi
    np.testing.assert_allclose(
        dofp.sensor_frame_stokes(truth, nominal + 10.0), uniform_stokes((2, 3), 0.7, 0.5, 20.0, 2), atol=1e-12
    )
    with pytest.raises(ValueError, match="ray-frame"):
        dofp.sensor_frame_stokes(truth, nominal[:3])


def test_ray_frame_angles_keep_the_defects():
    shape = (4, 4)
    nominal = np.broadcast_to(np.reshape(dofp.ANGLES_DEG, (4, 1, 1)), (4, *shape))
    sensor = dofp.pixel_angles(shape, sigma_deg=1.0, rng=np.random.default_rng(0))
    off_axis = nominal + np.reshape([0.0, -5.0, -8.0, -1.0], (4, 1, 1))
    out = dofp.ray_frame_angles(sensor, off_axis, dofp.IMX250_PATTERN)
    expected = {0.0: 0.0, 45.0: -5.0, 90.0: -8.0, 135.0: -1.0}
    pattern = dofp.pattern_angles(shape)
    np.testing.assert_allclose(out - sensor, np.vectorize(expected.get)(pattern))
    with pytest.raises(ValueError, match="ray-frame"):
        dofp.ray_frame_angles(sensor, off_axis[:, :2], dofp.IMX250_PATTERN)
