"""The detector on a DoFP rig: the expected AoLP of water, the DoFP feature set, and the model's rig."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from polarwater_detector import fileio, layout
from polarwater_detector.angles import horizon_angles
from polarwater_detector.calibration import frame_view_size
from polarwater_detector.dataset import dataset_rig, dofp_raw_path, dofp_readout
from polarwater_detector.dofp import IMX250_PATTERN, DofpReadout
from polarwater_detector.errors import ConfigError, DataError, MissingFileError
from polarwater_detector.evaluate import evaluate, pixel_metrics
from polarwater_detector.features import (
    DEFAULT_FEATURES,
    DOFP_FEATURES,
    Polarization,
    aolp_match,
    expected_aolp,
    feature_rig,
)
from polarwater_detector.geometry import plane_from_pose
from polarwater_detector.ground import Horizon
from polarwater_detector.images import read_mask, read_stereo_frame
from polarwater_detector.intrinsics import Intrinsics
from polarwater_detector.model import fit_water_model, load_model
from polarwater_detector.pipeline import FrameGeometry, classify
from polarwater_detector.testing import SyntheticCamera, write_dataset
from polarwater_detector.training import sample_pixels, train

S0_ONLY = ("sat_l", "val_l", "theta", "psi")  # the baseline: what the S0 image and the geometry give
DOLP_ONLY = ("sat_l", "val_l", "dolp", "theta", "psi")  # DoLP without the angle


def _wrapped(angle: np.ndarray) -> np.ndarray:
    """An angle difference [rad] brought to [-pi/2, pi/2) (AoLP is defined mod pi)."""
    return np.mod(angle + np.pi / 2, np.pi) - np.pi / 2


@pytest.mark.parametrize("pitch_deg,roll_deg", [(5.0, 0.0), (8.0, 4.0), (2.0, -6.0)])
def test_expected_aolp_is_the_s_polarization_of_a_horizontal_reflector(pitch_deg, roll_deg):
    camera = SyntheticCamera(pitch_deg=pitch_deg, roll_deg=roll_deg)
    calib = camera.calibration()
    plane = plane_from_pose(calib, camera.height_m, pitch_deg, roll_deg)
    horizon = Horizon(plane.a, plane.b, plane.c)
    shape = (calib.height, calib.width)
    phi = expected_aolp(horizon, shape, calib.fx, calib.cx, calib.cy)
    # independently, in the world frame (X right, Y down, Z forward): s-polarization is normal to the
    # plane of incidence through the vertical and the ray; a sensor-plane analyzer p passes (E . p)^2
    rotation = camera.rotation()
    rays_world = camera.rays() @ rotation.T
    field_world = np.cross(np.array([0.0, 1.0, 0.0]), rays_world)
    field_camera = field_world @ rotation
    truth = np.arctan2(field_camera[..., 1], field_camera[..., 0])
    below = horizon.below(shape)
    assert np.abs(_wrapped(phi - truth))[below].max() < 1e-4
    assert 0.0 <= phi.min() and phi.max() < np.pi
    spread = np.degrees(np.ptp(_wrapped(phi[below] - phi[below].mean())))
    assert spread > 2.0  # not one angle: it follows the plane of incidence across the view


def _analytic_frame(seed: int, camera: SyntheticCamera) -> tuple[FrameGeometry, np.ndarray]:
    """A DoFP frame whose S0 carries no water cue: only the polarization does.

    Water (ellipses) is a specular reflector: DoLP ~ 0.6, AoLP the expected one + 4 deg noise. The
    road is nearly unpolarized (DoLP ~ 0.05, any AoLP), but for a glossy confuser patch of water's
    DoLP whose AoLP is 60 deg off water's. S0 (grey, so no saturation) has one distribution everywhere.
    """
    rng = np.random.default_rng(seed)
    calib = camera.calibration()
    shape = (calib.height, calib.width)
    plane = plane_from_pose(calib, camera.height_m, camera.pitch_deg, camera.roll_deg)
    horizon = Horizon(plane.a, plane.b, plane.c)
    ground = horizon.below(shape)
    theta, psi = horizon_angles(horizon, ground, calib.fx, calib.cx, calib.cy)
    v, u = np.mgrid[0 : shape[0], 0 : shape[1]]
    water = np.zeros(shape, bool)
    for _ in range(3):
        cu, cv = rng.uniform(20, shape[1] - 20), rng.uniform(0.55, 0.9) * shape[0]
        water |= ((u - cu) / rng.uniform(10, 25)) ** 2 + ((v - cv) / rng.uniform(4, 8)) ** 2 < 1
    water &= ground
    confuser = np.zeros(shape, bool)
    cu, cv = rng.uniform(20, shape[1] - 20), rng.uniform(0.6, 0.9) * shape[0]
    confuser[int(cv) - 5 : int(cv) + 5, int(cu) - 15 : int(cu) + 15] = True
    confuser &= ground & ~water
    phi = expected_aolp(horizon, shape, calib.fx, calib.cx, calib.cy)
    dolp = np.abs(rng.normal(0.05, 0.03, shape))
    aolp = rng.uniform(0, np.pi, shape)
    dolp[water] = rng.normal(0.6, 0.08, water.sum())
    aolp[water] = phi[water] + np.radians(rng.normal(0.0, 4.0, water.sum()))
    dolp[confuser] = rng.normal(0.6, 0.08, confuser.sum())
    aolp[confuser] = phi[confuser] + np.radians(60.0 + rng.normal(0.0, 4.0, confuser.sum()))
    grey = rng.integers(90, 170, shape).astype(np.uint8)
    left = np.repeat(grey[..., None], 3, axis=-1)
    polarization = Polarization(dolp.astype(np.float32), np.mod(aolp, np.pi).astype(np.float32))
    geometry = FrameGeometry(
        left, left, plane, horizon, ground, theta, psi, {}, polarization, calib.fx, calib.cx, calib.cy
    )
    return geometry, water


def _score(features: tuple[str, ...], camera: SyntheticCamera) -> tuple[dict, np.ndarray, np.ndarray]:
    train_geometry, train_water = _analytic_frame(0, camera)
    x, y = sample_pixels(
        train_geometry.features(features), train_geometry.ground, train_water, 3000, np.random.default_rng(0)
    )
    model = fit_water_model(x, y, features, camera.calibration(), n_components=3, rig="dofp")
    test_geometry, test_water = _analytic_frame(1, camera)
    llr = classify(test_geometry, model).log_likelihood_ratio
    ground = test_geometry.ground
    mask, truth = llr[ground] > 0, test_water[ground]
    counts = (mask & truth).sum(), (mask & ~truth).sum(), (~mask & truth).sum(), (~mask & ~truth).sum()
    return pixel_metrics(*map(int, counts)), llr[ground & test_water], llr[ground & ~test_water]


def test_dofp_features_score_specular_water_above_the_road_and_beat_the_baselines():
    camera = SyntheticCamera(intrinsics=Intrinsics.zed(160, 90))
    dofp, water_llr, road_llr = _score(DOFP_FEATURES, camera)
    s0_only, _, _ = _score(S0_ONLY, camera)
    dolp_only, _, _ = _score(DOLP_ONLY, camera)
    assert np.median(water_llr) > 0 > np.median(road_llr)
    assert np.mean(water_llr > np.percentile(road_llr, 95)) > 0.9  # water above almost all of the road
    assert dofp["f1"] > 0.9 and dofp["precision"] > 0.9
    assert s0_only["f1"] is None or s0_only["f1"] < dofp["f1"] - 0.4  # S0 alone carries no water cue
    # DoLP alone takes the glossy confuser for water; the angle against the ground's rejects it
    assert dolp_only["precision"] < dofp["precision"] - 0.1


def test_aolp_match_is_one_on_the_expected_angle_and_minus_one_across_it():
    phi = np.array([0.1, 1.0, 3.0])
    assert np.allclose(aolp_match(phi, phi), 1.0)
    assert np.allclose(aolp_match(np.mod(phi + np.pi / 2, np.pi), phi), -1.0, atol=1e-6)
    assert np.allclose(aolp_match(np.mod(phi + np.pi, np.pi), phi), 1.0, atol=1e-6)  # mod pi


def test_polarization_from_stokes_sums_the_colour_bands():
    stokes = np.zeros((1, 1, 3, 3))
    stokes[0, 0, :, 0] = (1.0, 0.4, 0.0)  # red: 20 % horizontal
    stokes[0, 0, :, 2] = (1.0, 0.0, 0.0)  # blue: unpolarized
    p = Polarization.from_stokes(stokes)
    assert np.isclose(p.dolp[0, 0], 0.2) and np.isclose(p.aolp[0, 0], 0.0)
    assert Polarization.from_stokes(np.zeros((1, 1, 3, 1))).dolp[0, 0] == 0.0


def _linear(image: np.ndarray) -> np.ndarray:
    """The linear grey [-] of an 8-bit sRGB image (H, W, 3): the inverse of the sRGB transfer function."""
    x = image.astype(float).mean(axis=-1) / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def _dofp_copy(films, out):
    """The films dataset as a DoFP rig's: its scene record says so, each frame is two raw mosaics.

    Each view's S0 is the films view's linear grey (its texture, for the stereo pair). The left
    view's water is polarized as a specular reflector (DoLP 0.7 at the expected AoLP), the road
    barely; the right view unpolarized. The raws (12-bit, polanalyser's IMX250 order, an ideal
    analyzer) are Malus' law at each pixel's angle, and no Stokes layer is written: the detector
    demosaics the raws itself. The frames ``video_synth/img_*`` stay the films rig's H/V pair, which
    a DoFP frame's reading must not use.
    """
    shutil.copytree(films, out)
    record = {
        "camera": {"polarizer": {"rig": "dofp", "dofp": {"pattern": [list(r) for r in IMX250_PATTERN]}}}
    }
    fileio.write_json(out / layout.scene_path("synth"), record)
    camera = SyntheticCamera()
    calib = camera.calibration()
    plane = plane_from_pose(calib, camera.height_m, camera.pitch_deg)
    phi = expected_aolp(Horizon(plane.a, plane.b, plane.c), (180, 320), calib.fx, calib.cx, calib.cy)
    analyzer = np.radians(np.tile(np.asarray(IMX250_PATTERN), (90, 160)))
    rng = np.random.default_rng(3)
    for mask_path in sorted((out / "masks" / "synth").glob("left_mask_*.png")):
        number = int(mask_path.stem.split("_")[-1])
        water = read_mask(mask_path, (180, 320))
        views = read_stereo_frame(out / layout.image_path("synth", number, "png"))
        dolp = np.where(water, 0.7, 0.03) + rng.normal(0, 0.02, water.shape)
        aolp = np.where(water, phi, rng.uniform(0, np.pi, water.shape))
        for side, view, polarized in (("left", views[0], 1.0), ("right", views[1], 0.0)):
            intensity = _linear(view) / 2 * (1 + polarized * dolp * np.cos(2 * (analyzer - aolp)))
            raw = np.round(np.clip(intensity, 0, 1) * 4095).astype(np.uint16)
            fileio.write_image(out / layout.gt_path("synth", f"dofp_raw_{side}", number), raw)
    return out


@pytest.fixture(scope="module")
def rigs(tmp_path_factory):
    root = tmp_path_factory.mktemp("rigs")
    films = write_dataset(root / "films", frames=6)
    return films, _dofp_copy(films, root / "dofp")


def test_training_records_the_rig_and_refuses_the_other_rigs_data(rigs, tmp_path):
    films, dofp = rigs
    assert dataset_rig(films, "synth") == "films" and dataset_rig(dofp, "synth") == "dofp"
    assert dofp_raw_path(dofp / layout.image_path("synth", 0, "png")) is not None
    assert dofp_raw_path(films / layout.image_path("synth", 0, "png")) is None
    assert not list((dofp / "gt" / "synth").glob("dofp_stokes_*"))  # scored without the Stokes layer
    assert feature_rig(DOFP_FEATURES) == "dofp" and feature_rig(DEFAULT_FEATURES) is None
    with pytest.raises(ConfigError, match="need a DoFP rig's data, but synth was recorded by the films rig"):
        train(films, "synth", features=DOFP_FEATURES)
    model = train(dofp, "synth", features=DOFP_FEATURES, n_components=2, pixels_per_class=1000)
    assert model.rig == "dofp"
    path = model.save(tmp_path / "dofp.npz")
    loaded = load_model(path)
    assert loaded.rig == "dofp" and loaded.source == str(path)
    report = evaluate(loaded, dofp, "synth")
    assert report["recall"] > 0.8 and report["precision"] > 0.8  # it reads the frames' raw mosaics
    with pytest.raises(ConfigError) as error:
        evaluate(loaded, films, "synth")
    message = str(error.value)
    assert str(path) in message and "dofp rig" in message and "films rig" in message
    assert "\n" not in message
    films_model = train(films, "synth", n_components=2, pixels_per_class=1000)
    assert films_model.rig == "films"
    with pytest.raises(ConfigError, match="trained on the films rig, but .* recorded by the dofp rig"):
        evaluate(films_model, dofp, "synth")


def test_the_command_line_refuses_a_model_of_the_other_rig_in_one_line(rigs, tmp_path, capsys):
    from polarwater_experiments.cli import main

    films, dofp = rigs
    model = tmp_path / "dofp.npz"
    assert (
        main(
            ["train", str(dofp), "--seq", "synth", "--features", ",".join(DOFP_FEATURES), "--out", str(model)]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["evaluate", str(model), str(films), "--seq", "synth"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(model) in err and "dofp rig" in err and "films rig" in err


def test_a_format_6_model_without_a_rig_is_a_films_model(rigs, tmp_path):
    films, _ = rigs
    path = train(films, "synth", n_components=2, pixels_per_class=500).save(tmp_path / "films.npz")
    with np.load(path) as archive:
        arrays = {k: archive[k] for k in archive.files if k != "rig"}
    fileio.write_npz(tmp_path / "old.npz", arrays)
    assert load_model(tmp_path / "old.npz").rig == "films"
    arrays["rig"] = np.array("prism")
    fileio.write_npz(tmp_path / "bad.npz", arrays)
    with pytest.raises(Exception, match="rig must be one of films, dofp"):
        load_model(tmp_path / "bad.npz")
    assert json.loads(json.dumps({"rig": load_model(path).rig})) == {"rig": "films"}


def test_predict_reads_the_dofp_layers_and_refuses_the_other_rigs_frames(rigs, tmp_path):
    from polarwater_detector.predict import predict

    films, dofp = rigs
    model = train(dofp, "synth", features=DOFP_FEATURES, n_components=2, pixels_per_class=1000)
    summary = predict(model, dofp / "video_synth", tmp_path / "masks")
    assert summary["frames"] == 6 and len(list((tmp_path / "masks").glob("mask_*.png"))) == 6
    with pytest.raises(ConfigError, match="trained on the dofp rig, but .* recorded by the films rig"):
        predict(model, films / "video_synth", tmp_path / "films_masks")
    films_model = train(films, "synth", n_components=2, pixels_per_class=1000)
    with pytest.raises(ConfigError, match="trained on the films rig, but .* recorded by the dofp rig"):
        predict(films_model, dofp / "video_synth", tmp_path / "dofp_masks")


def _masks(folder):
    return {p.name: read_mask(p, (180, 320)) for p in sorted(folder.glob("mask_*.png"))}


def test_a_dofp_frame_is_its_two_raws_its_image_blanked_or_deleted(rigs, tmp_path):
    """The S0 pair comes from the raws: the frames' images (the films pair here) are never read."""
    from polarwater_detector.predict import PREDICTION_FILE, predict

    _, source = rigs
    dofp = shutil.copytree(source, tmp_path / "dofp")
    model = train(dofp, "synth", features=DOFP_FEATURES, n_components=2, pixels_per_class=1000)
    before = predict(model, dofp / "video_synth", tmp_path / "before", progress=False)
    reference = _masks(tmp_path / "before")
    assert before["frames"] == 6 and before["dofp_pattern"] == {str(dofp / "synth"): "90,45,135,0"}
    assert (
        json.loads((tmp_path / "before" / PREDICTION_FILE).read_text())["dofp_pattern"]
        == before["dofp_pattern"]
    )
    scores = evaluate(model, dofp, "synth")
    # against the baseline of calling no pixel water: the masks find the water
    assert scores["accuracy"] > scores["no_water_accuracy"] and scores["recall"] > 0.8
    assert scores["precision"] > 0.8
    images = sorted((dofp / "video_synth").glob("img_*.png"))
    for image in images:  # blanked: a black side-by-side frame
        fileio.write_image(image, np.zeros((180, 640, 3), np.uint8))
    predict(model, dofp / "video_synth", tmp_path / "blanked", progress=False)
    for image in images:
        image.unlink()
    (dofp / "video_synth").rmdir()
    assert frame_view_size(dofp) == (320, 180)  # from a raw (an SN*.conf's section is picked by it)
    predict(model, dofp / "video_synth", tmp_path / "deleted", progress=False)
    for run in ("blanked", "deleted"):
        masks = _masks(tmp_path / run)
        assert masks.keys() == reference.keys()
        for name, mask in masks.items():
            assert np.mean(mask != reference[name]) <= 1e-3, (run, name)
    without_images = evaluate(model, dofp, "synth")  # the split lists name images that are not there
    assert without_images["frames"] == scores["frames"]
    assert abs(without_images["f1"] - scores["f1"]) <= 1e-3
    right = dofp / layout.gt_path("synth", "dofp_raw_right", 1)
    right.unlink()
    with pytest.raises(MissingFileError, match="dofp_raw_right_000000001.png: the right view's raw"):
        evaluate(model, dofp, "synth")


def test_the_pattern_order_comes_from_the_records_or_the_command_line(rigs, tmp_path, capsys):
    from polarwater_experiments.cli import main

    _, source = rigs
    dofp = shutil.copytree(source, tmp_path / "dofp")
    scene = json.loads((dofp / layout.scene_path("synth")).read_text())
    (dofp / layout.scene_path("synth")).unlink()  # the readout from calibration.json alone
    calibration = json.loads((dofp / layout.CALIBRATION_FILE).read_text())
    calibration[layout.CALIBRATION_DOFP] = DofpReadout().to_record()
    fileio.write_json(dofp / layout.CALIBRATION_FILE, calibration)
    assert dofp_readout(dofp, "synth") == DofpReadout() and dataset_rig(dofp, "synth") == "dofp"
    fileio.write_json(dofp / layout.scene_path("synth"), scene)  # both records, agreeing
    model = tmp_path / "dofp.npz"
    train_args = ["train", str(dofp), "--seq", "synth", "--features", ",".join(DOFP_FEATURES)]
    assert main([*train_args, "--out", str(model)]) == 0
    capsys.readouterr()
    assert (
        main(["evaluate", str(model), str(dofp), "--seq", "synth", "--json", str(tmp_path / "r.json")]) == 0
    )
    right = json.loads((tmp_path / "r.json").read_text())
    assert "dofp pattern (row-major): synth: 90,45,135,0" in capsys.readouterr().out
    # another order by hand: the analyzers misread, recorded in the report and the prediction's record
    wrong = ["--dofp-pattern", "0,45,135,90"]
    assert (
        main(
            ["evaluate", str(model), str(dofp), "--seq", "synth", "--json", str(tmp_path / "w.json"), *wrong]
        )
        == 0
    )
    misread = json.loads((tmp_path / "w.json").read_text())
    assert misread["dofp_pattern"] == {str(dofp / "synth"): "0,45,135,90"}
    assert misread["f1"] < right["f1"] - 0.1  # the water's AoLP no longer matches the ground's
    assert main(["predict", str(model), str(dofp / "video_synth"), "--out", str(tmp_path / "p"), *wrong]) == 0
    assert (
        json.loads((tmp_path / "p" / "prediction.json").read_text())["dofp_pattern"]
        == misread["dofp_pattern"]
    )
    capsys.readouterr()
    predict_args = ["predict", str(model), str(dofp / "video_synth"), "--out", str(tmp_path / "x")]
    for bad in ("0,45,90", "0,45,90,90", "a,b,c,d"):
        with pytest.raises(SystemExit) as exited:  # argparse exits by itself on a bad argument
            main([*predict_args, "--dofp-pattern", bad])
        assert exited.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--dofp-pattern" in err, err
    calibration[layout.CALIBRATION_DOFP]["pattern"] = [[0, 45], [135, 90]]
    fileio.write_json(dofp / layout.CALIBRATION_FILE, calibration)
    with pytest.raises(DataError, match="scene.json .* and .*calibration.json .* disagree"):
        dofp_readout(dofp, "synth")
    assert dofp_readout(dofp, "synth", pattern=((0, 45), (135, 90))).pattern == ((0, 45), (135, 90))
    (dofp / layout.scene_path("synth")).unlink()
    calibration.pop(layout.CALIBRATION_DOFP)
    fileio.write_json(dofp / layout.CALIBRATION_FILE, calibration)
    with pytest.raises(MissingFileError, match="no record of the DoFP camera of synth.*--dofp-pattern"):
        dofp_readout(dofp, "synth")
    assert dofp_readout(dofp, "synth", pattern=IMX250_PATTERN) == DofpReadout()
