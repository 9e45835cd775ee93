"""Polarizer films, camera response, noise and encoding."""

import numpy as np
import pytest
from polarwater_simulator import sensor_model as sm


def test_ideal_polarizer_obeys_malus():
    angles = np.radians(np.arange(0, 181, 15))
    for a in angles:
        stokes = np.array([1.0, np.cos(2 * a), np.sin(2 * a), 0.0])  # fully polarized at angle a
        out = sm.polarizer_mueller(0.0, 1.0, 1.0) @ stokes
        assert out[0] == pytest.approx(np.cos(a) ** 2, abs=1e-12)


def test_partial_polarizer_transmittances_and_efficiency():
    k1, k2 = sm.polarizer_transmittances(0.42, 0.999)
    assert (k1 - k2) / (k1 + k2) == pytest.approx(0.999)
    m = sm.polarizer_mueller(90.0, 0.42, 0.999)
    assert m[0] @ [1, 0, 0, 0] == pytest.approx((k1 + k2) / 2)  # unpolarized light
    assert m[0] @ [1, -1, 0, 0] == pytest.approx(k1)  # vertical light through a vertical film
    assert m[0] @ [1, 1, 0, 0] == pytest.approx(k2, abs=1e-12)
    # a physical Mueller matrix: output DoP never exceeds 1
    rng = np.random.default_rng(0)
    for _ in range(100):
        d = rng.uniform(-1, 1, 3)
        s = np.r_[1.0, d / max(1.0, np.linalg.norm(d))]
        out = sm.polarizer_mueller(rng.uniform(0, 180), 0.42, 0.9) @ s
        assert np.linalg.norm(out[1:]) <= out[0] + 1e-12
    with pytest.raises(ValueError):
        sm.polarizer_transmittances(1.5, 0.9)


def test_filtered_intensity_matches_the_mueller_row():
    rng = np.random.default_rng(1)
    stokes = rng.uniform(0, 1, (4, 5, 4, 3))
    out = sm.filtered_intensity(stokes, 30.0)
    expected = np.tensordot(stokes, sm.polarizer_mueller(30.0)[0], axes=([2], [0]))
    np.testing.assert_allclose(out, expected)
    with pytest.raises(ValueError, match="Stokes"):
        sm.filtered_intensity(stokes[:, :, :3], 0.0)


def test_camera_response_keeps_grey_grey_and_changes_colour():
    grey = np.full((1, 1, 3), 0.3)
    np.testing.assert_allclose(sm.camera_response(grey), grey, rtol=1e-6)
    red = np.array([[[0.5, 0.1, 0.1]]])
    assert not np.allclose(sm.camera_response(red), red, rtol=1e-3)
    np.testing.assert_allclose(sm.camera_response(red, "srgb", 2.0), 2 * red)
    with pytest.raises(ValueError, match="response"):
        sm.camera_response(red, "film")


def test_encode_matches_the_srgb_transfer_function():
    lin = np.array([0.0, 0.0031308, 0.18, 0.5, 1.0, 2.0])
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.minimum(lin, 1) ** (1 / 2.4) - 0.055)
    np.testing.assert_array_equal(sm.encode_8bit(lin), np.round(np.clip(srgb, 0, 1) * 255).astype(np.uint8))


def test_srgb_encode_is_colours_cctf_bit_for_bit():
    """The direct transfer function gives colour-science's values exactly (old path), and so its 8 bits."""
    import colour

    rng = np.random.default_rng(4)
    lin = np.concatenate(
        [
            rng.uniform(-0.5, 1.5, 200_000),
            rng.uniform(0.0, 0.01, 50_000),
            [0.0, 0.0031308, 1.0, np.nextafter(0, 1), 0.5, 2.0],
        ]
    )
    old = colour.cctf_encoding(np.clip(lin, 0.0, 1.0), function="sRGB")
    np.testing.assert_array_equal(sm.srgb_encode(lin), old)
    np.testing.assert_array_equal(sm.encode_8bit(lin), np.round(old * 255.0).astype(np.uint8))


def test_shot_noise_statistics():
    rng = np.random.default_rng(2)
    signal = np.full((200, 200, 3), 0.25)
    noisy = sm.add_sensor_noise(signal, rng, full_well_e=1000.0, read_noise_e=0.0)
    assert noisy.mean() == pytest.approx(0.25, rel=0.01)
    assert noisy.var() == pytest.approx(0.25 / 1000.0, rel=0.05)  # Poisson: var = mean / full well
    striped = sm.add_sensor_noise(np.zeros((100, 50, 3)), rng, stripes=True, stripe_amplitude=0.05)
    row_means = striped.mean(axis=(1, 2))
    assert row_means.std() > 0.03  # whole rows move together in the dark


def test_denoise_reduces_monte_carlo_noise_and_keeps_the_mean():
    rng = np.random.default_rng(7)
    clean = np.tile(np.linspace(0.1, 0.6, 64)[None, :, None], (48, 1, 3))
    noisy = clean * rng.gamma(4.0, 0.25, clean.shape)  # multiplicative, like few-spp renders
    out = sm.denoise(noisy)
    assert np.abs(out - clean).mean() < 0.4 * np.abs(noisy - clean).mean()
    assert out.mean() == pytest.approx(clean.mean(), rel=0.05)
    np.testing.assert_array_equal(sm.denoise(noisy), out)  # deterministic


def test_denoise_qualities_are_oidns_filters():
    rng = np.random.default_rng(7)
    clean = np.tile(np.linspace(0.1, 0.6, 64)[None, :, None], (48, 1, 3))
    noisy = clean * rng.gamma(4.0, 0.25, clean.shape)
    outs = {q: sm.denoise(noisy, quality=q) for q in sm.DENOISE_QUALITIES}
    np.testing.assert_array_equal(outs["high"], sm.denoise(noisy))  # the default
    for quality, out in outs.items():
        assert np.abs(out - clean).mean() < 0.5 * np.abs(noisy - clean).mean(), quality
    assert not np.array_equal(outs["fast"], outs["high"])  # another network
    with pytest.raises(ValueError, match="denoise quality"):
        sm.denoise(noisy, quality="default")


# -- the dichroic film in the lens plane -------------------------------------------------------
ZED = dict(width=1280, height=720, focal_px=720.0)


def _film_closed_form_deg(camera, u, v, pass_angle_deg):
    """Film angle in the per-ray frame, derived by hand in the camera's (right, down, forward) frame.

    For a ray (a, b, 1) with a = (u - cx) / f, b = (v - cy) / f: the per-ray x is (1, 0, -a) and
    y is (ab, -(1 + a^2), b) (both unnormalized). A vertical absorption axis (0, -1, 0) passes
    d x a ~ (1, 0, -a) = x: angle 0. A horizontal one (1, 0, 0) passes (0, -1, b), whose angle
    from y is atan(a b / sqrt(1 + a^2 + b^2)) towards -x: 90 deg plus that.
    """
    cx, cy = camera.principal_point
    a, b = (u - cx) / camera.focal_px, (v - cy) / camera.focal_px
    if pass_angle_deg == 0.0:
        return np.zeros_like(a)
    assert pass_angle_deg == 90.0
    return 90.0 + np.degrees(np.arctan(a * b / np.sqrt(1 + a * a + b * b)))


@pytest.mark.parametrize("pose", [dict(), dict(yaw_deg=30.0, pitch_deg=5.0, roll_deg=4.0)])
@pytest.mark.parametrize("pass_angle", [0.0, 90.0])
def test_film_angle_matches_the_closed_form_at_corners_and_centre(pose, pass_angle):
    from polarwater_simulator.camera import PinholeCamera

    cam = PinholeCamera.from_size(**ZED, **pose)
    angles = sm.film_angles_deg(cam, pass_angle)
    u = np.array([0, 1279, 0, 1279, 639, 640, 939])
    v = np.array([0, 0, 719, 719, 359, 360, 559])
    expected = _film_closed_form_deg(cam, u.astype(float), v.astype(float), pass_angle)
    got = angles[v, u]
    wrapped = (got - expected + 90.0) % 180.0 - 90.0
    np.testing.assert_allclose(wrapped, 0.0, atol=1e-9)


def test_film_frame_figures_of_the_issue():
    """The vertical film's field leaves the per-ray y axis by 5.9 deg at (300, 200) px, 17.3 at corners."""
    from polarwater_simulator.camera import PinholeCamera

    cam = PinholeCamera.from_size(**ZED)
    cx, cy = cam.principal_point
    right = sm.film_angles_deg(cam, 90.0) - 90.0
    assert abs(right[round(cy + 200), round(cx + 300)]) == pytest.approx(5.9, abs=0.05)
    corners = np.abs(right[[0, 0, -1, -1], [0, -1, 0, -1]])
    np.testing.assert_allclose(corners, 17.3, atol=0.05)
    assert abs(right[359:361, 639:641]).max() < 0.05  # on axis: the per-ray frame is right
    left = sm.film_angles_deg(cam, 0.0)
    assert np.abs((left + 90.0) % 180.0 - 90.0).max() < 1e-9


def test_film_intensity_obeys_malus_for_the_transmitted_field():
    """A fully polarized field e passes k1 (e.t)^2 + k2 (e.(d x t))^2 with t the unit d x absorption axis."""
    from polarwater_simulator.camera import PinholeCamera

    cam = PinholeCamera.from_size(width=64, height=36, focal_px=36.0, pitch_deg=5.0)
    rays = cam.pixel_rays()
    up = cam.up()
    x = np.cross(rays, up)
    x /= np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(-rays, x)
    rng = np.random.default_rng(4)
    chi = rng.uniform(0, np.pi, rays.shape[:2])  # field angle in the per-ray frame
    e = np.cos(chi)[..., None] * x + np.sin(chi)[..., None] * y
    stokes = np.stack([np.ones_like(chi), np.cos(2 * chi), np.sin(2 * chi), np.zeros_like(chi)], -1)
    stokes = np.repeat(stokes[..., None], 3, axis=-1)
    k1, k2 = sm.polarizer_transmittances(0.42, 0.9)
    for pass_angle in (0.0, 90.0):
        _, absorption = sm.film_axes(cam, pass_angle)
        t = np.cross(rays, absorption)
        t /= np.linalg.norm(t, axis=-1, keepdims=True)
        along = np.sum(e * t, -1) ** 2
        expected = k1 * along + k2 * (1.0 - along)
        got = sm.film_intensity(stokes, cam, pass_angle, 0.42, 0.9)
        np.testing.assert_allclose(got[..., 1], expected, rtol=1e-12, atol=1e-12)
    # the old per-ray-frame film differs where the geometry says it must: the corners of the right view
    old = sm.filtered_intensity(stokes, 90.0, 0.42, 0.9)[..., 1]
    assert np.abs(old - got[..., 1]).max() > 0.01
    with pytest.raises(ValueError, match="match"):
        sm.film_intensity(stokes[:10], cam, 0.0)
