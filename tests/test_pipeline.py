"""The one-way render path's stages, each against an independent composition or closed form."""

import numpy as np
import pytest
from polarwater_detector.intrinsics import Intrinsics
from polarwater_simulator import capture, frame_writer, illumination, sensor_model, sky
from polarwater_simulator.camera import StereoRig
from polarwater_simulator.groundtruth import GroundTruth
from polarwater_simulator.render import StereoStokes
from polarwater_simulator.scene_config import CameraConfig


def test_sky_irradiance_of_a_uniform_sky_is_pi(monkeypatch):
    monkeypatch.setattr(sky, "sky_radiance", lambda mu, *args, **kw: np.ones_like(mu))
    assert illumination.sky_horizontal_irradiance(np.array([0.0, 0.6, 0.8]), 0.1, "flat") == pytest.approx(
        np.pi, rel=1e-4
    )


def test_illumination_keeps_the_diffuse_fraction():
    sun = np.array([0.5, 0.0, np.sqrt(0.75)])
    light = illumination.Illumination.of(sun, 0.0966, "rayleigh", 0.3)
    e_sky = illumination.sky_horizontal_irradiance(sun, 0.0966, "rayleigh")
    beam = light.sun_normal_irradiance * float(sky.sun_transmittance(sun[2])) * sun[2]
    assert e_sky / (beam + e_sky) == pytest.approx(0.3)
    hidden = illumination.Illumination.of(sun, 0.0966, "rayleigh", 1.0)  # overcast: all of it is the sky's
    assert hidden.sun_normal_irradiance == 0.0 and hidden.global_horizontal == pytest.approx(e_sky)
    for share in (0.0, 1.5):
        with pytest.raises(ValueError, match="diffuse_fraction"):
            illumination.Illumination.of(sun, 0.0966, "rayleigh", share)


def test_capture_maps_a_white_diffuser_to_the_exposure():
    """An unpolarized white diffuser under E has radiance E / pi and is recorded at ``exposure``."""
    light = illumination.Illumination(sun_normal_irradiance=1.0, global_horizontal=7.0)
    camera = CameraConfig(response="srgb", exposure=0.5)
    settings = capture.CaptureSettings.of(camera, denoise=False, light=light)
    assert settings.denoise_quality == "high"
    assert capture.CaptureSettings.of(camera, True, light, "fast").denoise_quality == "fast"
    stokes = np.zeros((2, 3, 4, 3))
    stokes[:, :, 0] = 7.0 / np.pi
    image = capture.capture(stokes, 0.0, settings, np.random.default_rng(0))
    expected = sensor_model.encode_8bit(np.full((2, 3, 3), 0.5))
    np.testing.assert_array_equal(image, expected)


def test_capture_stereo_puts_the_horizontal_view_left():
    light = illumination.Illumination(1.0, np.pi)
    settings = capture.CaptureSettings.of(CameraConfig(response="srgb"), False, light)
    s = np.zeros((4, 5, 4, 3))
    s[:, :, 0], s[:, :, 1] = 0.5, 0.4  # mostly horizontally polarized
    cameras = StereoRig(Intrinsics.centred(5, 4, 4.0)).cameras()
    frame = capture.capture_stereo(StereoStokes(s, s, 0.0), cameras, settings, np.random.default_rng(0))
    assert frame.image.shape == (4, 10, 3)
    assert frame.image[:, :5].mean() > frame.image[:, 5:].mean()


def test_writer_refuses_a_frame_without_every_layer(tmp_path):
    gt = GroundTruth(*(np.zeros((2, 2)) for _ in range(4)), angles=np.zeros((2, 2, 2)))
    layers = frame_writer.frame_layers(
        np.zeros((2, 4, 3), np.uint8), StereoStokes(*[np.zeros((2, 2, 4, 3))] * 2, 0.0), gt
    )
    meta = {"files": {name: "x" for name in layers}}
    del layers["depth"]
    with pytest.raises(ValueError, match="depth"):
        frame_writer.write_frame(tmp_path, "s", 0, layers, meta)
    assert not any(tmp_path.rglob("*"))
    del meta["files"]["depth"]
    frame_writer.write_frame(tmp_path, "s", 0, layers, meta)
    assert not (tmp_path / "gt/s/depth_000000000.npz").exists()
    assert (tmp_path / "gt/s/angles_000000000.npz").is_file() and (
        tmp_path / "meta/s/img_000000000.json"
    ).is_file()
