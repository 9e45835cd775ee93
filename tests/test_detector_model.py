"""Gaussian mixtures against sklearn, training errors, pickle-free model files and their validation."""

import json

import numpy as np
import pytest
from polarwater_detector.calibration import nominal_calibration
from polarwater_detector.config import PipelineConfig, pipeline_config_from_dict
from polarwater_detector.errors import MissingFileError, ModelFormatError, TrainingDataError
from polarwater_detector.features import DEFAULT_FEATURES, parse_features
from polarwater_detector.ground import PlaneFitConfig
from polarwater_detector.model import FORMAT_VERSION, GaussianMixtureParams, fit_water_model, load_model
from polarwater_detector.stereo import StereoConfig
from sklearn.mixture import GaussianMixture


def _data(seed=0, n=3000):
    rng = np.random.default_rng(seed)
    water = rng.normal([0.1, 0.6, 0.8, 1.2, 0.0], 0.05, (n, 5))
    ground = rng.normal([0.3, 0.3, 0.4, 1.2, 0.0], [0.1, 0.1, 0.15, 0.2, 0.3], (n, 5))
    return np.vstack([water, ground]).astype(np.float32), np.r_[np.ones(n, bool), np.zeros(n, bool)]


def test_log_likelihood_matches_sklearn():
    x, _ = _data()
    gmm = GaussianMixture(3, covariance_type="full", random_state=0).fit(x)
    params = GaussianMixtureParams.from_sklearn(gmm)
    np.testing.assert_allclose(
        params.log_likelihood(x[:500]), gmm.score_samples(x[:500]), rtol=1e-4, atol=1e-3
    )
    with pytest.raises(ValueError, match=r"\(N, 5\)"):
        params.log_likelihood(x[:, :2])


def test_fit_separates_classes_and_ratio_sign():
    x, y = _data()
    model = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), seed=0)
    held_x, held_y = _data(seed=1)
    predicted = model.log_likelihood_ratio(held_x) > 0
    assert (predicted == held_y).mean() > 0.97
    assert model.water.weights.shape == (5,) and model.water.covariances.shape == (5, 5, 5)


def test_training_needs_both_classes():
    x, y = _data()
    with pytest.raises(TrainingDataError, match="not-water"):
        fit_water_model(x[y], y[y], DEFAULT_FEATURES, nominal_calibration())
    with pytest.raises(TrainingDataError, match="0 water"):
        fit_water_model(x[~y], y[~y], DEFAULT_FEATURES, nominal_calibration())


def test_save_load_roundtrip_without_pickle(tmp_path):
    x, y = _data()
    model = fit_water_model(
        x[:, [0, 2]], y, ("sat_l", "val_l"), nominal_calibration(), n_components=2, water_fraction=0.02
    )
    path = model.save(tmp_path / "m.npz")
    with np.load(path, allow_pickle=False) as data:
        assert int(data["format_version"]) == FORMAT_VERSION and list(data["features"]) == ["sat_l", "val_l"]
        assert json.loads(str(data["calibration"]))["fx"] == 720.0
    again = load_model(path)
    assert again.features == ("sat_l", "val_l")
    np.testing.assert_array_equal(
        again.log_likelihood_ratio(x[:, [0, 2]]), model.log_likelihood_ratio(x[:, [0, 2]])
    )
    assert again.stereo_calibration() == nominal_calibration()
    assert again.water_fraction == 0.02 and again.prior_log_odds == pytest.approx(np.log(0.02 / 0.98))


def _rewrite(path, out, **changes):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        arrays.pop(key)
    np.savez(out, **arrays)
    return out


def test_load_rejects_invalid_files(tmp_path):
    x, y = _data()
    good = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), n_components=2).save(
        tmp_path / "good.npz"
    )
    with pytest.raises(MissingFileError):
        load_model(tmp_path / "none.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ModelFormatError, match="not a water-detector model"):
        load_model(tmp_path / "text.npz")
    np.savez(tmp_path / "pickled.npz", obj=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ModelFormatError):
        load_model(tmp_path / "pickled.npz")
    cases = {
        "version": ({"format_version": np.array(99)}, "version"),
        "missing": ({"water_means": None}, "unexpected model contents"),
        "shape": ({"water_means": np.zeros((2, 4))}, "inconsistent mixture shapes"),
        "weights": ({"ground_weights": np.array([0.9, 0.3])}, "sum to 1"),
        "spd": ({"water_covariances": -np.repeat(np.eye(5)[None], 2, 0)}, "positive definite"),
        "feature": ({"features": np.array(["sat_l", "sat_r", "val_l", "theta", "hue"])}, "unknown feature"),
        "calib": ({"calibration": np.array("[1, 2]")}, "calibration"),
        "prior": ({"water_fraction": np.array(1.5)}, "water_fraction must lie in"),
        "prior type": ({"water_fraction": np.array("a")}, "water_fraction must be a number"),
    }
    for name, (change, message) in cases.items():
        with pytest.raises(ModelFormatError, match=message):
            load_model(_rewrite(good, tmp_path / f"{name}.npz", **change))


def test_parse_features():
    assert parse_features("sat_l, val_l") == ("sat_l", "val_l")
    assert parse_features(["theta"]) == ("theta",)
    with pytest.raises(ValueError, match="unknown feature"):
        parse_features("sat_l,hue")
    with pytest.raises(ValueError, match="repeats"):
        parse_features("sat_l,sat_l")
    with pytest.raises(ValueError):
        parse_features("")
    with pytest.raises(TypeError):
        parse_features(3)


def test_model_file_carries_its_pipeline_settings(tmp_path):
    x, y = _data()
    config = PipelineConfig(
        stereo=StereoConfig(scale=0.25, block_size=7), plane=PlaneFitConfig(apex=(0.5, 0.6)), classify_step=2
    )
    model = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), n_components=2, config=config)
    again = load_model(model.save(tmp_path / "m.npz"))
    assert again.config == config and again.config != PipelineConfig()
    assert again.config.plane.apex == (0.5, 0.6)  # tuples survive JSON
    with pytest.raises(ValueError, match="unknown setting"):
        pipeline_config_from_dict({"stereo": {"scael": 0.5}})
    with pytest.raises(ValueError, match="scale"):
        pipeline_config_from_dict({"stereo": {"scale": 2.0}})


@pytest.mark.parametrize(
    ("version", "changes"),
    [(1, {"pipeline": None}), (2, {}), (3, {"water_fraction": None}), (4, {}), (5, {})],
    ids=[
        "without pipeline",
        "before the plane refinement",
        "without the water prior",
        "one-round refinement",
        "refinement judged on every block, no far-road seed",
    ],
)
def test_older_model_formats_are_refused_with_one_line(tmp_path, version, changes):
    x, y = _data()
    good = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), n_components=2).save(
        tmp_path / "g.npz"
    )
    old = _rewrite(good, tmp_path / "old.npz", format_version=np.array(version), **changes)
    with pytest.raises(ModelFormatError) as info:
        load_model(old)
    message = str(info.value)
    assert f"old.npz: model format version {version} " in message and "retrain" in message
    assert "\n" not in message


def test_bad_pipeline_settings_in_a_model_are_refused(tmp_path):
    x, y = _data()
    good = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), n_components=2).save(
        tmp_path / "g.npz"
    )
    with pytest.raises(ModelFormatError, match="stereo: expected a JSON object"):
        load_model(_rewrite(good, tmp_path / "badcfg.npz", pipeline=np.array('{"stereo": 3}')))


@pytest.mark.parametrize(
    "settings,needle",
    [
        ("[" * 20_000 + "]" * 20_000, "model settings are nested deeper than Python's recursion limit"),
        ('{"stereo": {"scale": ' + "9" * 5000 + "}}", "Exceeds the limit"),
    ],
)
def test_model_settings_at_python_limits_are_one_line(tmp_path, settings, needle):
    x, y = _data()
    good = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), n_components=2).save(
        tmp_path / "g.npz"
    )
    with pytest.raises(ModelFormatError, match=needle) as info:
        load_model(_rewrite(good, tmp_path / "deep.npz", pipeline=np.array(settings)))
    assert str(info.value).startswith(str(tmp_path / "deep.npz")) and "\n" not in str(info.value)
