"""Step 6: the water and not-water Gaussian mixtures (Section IV-C) and their pickle-free storage.

A model file is an ``.npz`` read with ``allow_pickle=False`` holding, for each
class ``water`` / ``ground``, ``<class>_weights (K,)``, ``<class>_means (K, F)``,
``<class>_covariances (K, F, F)``, plus ``features`` (F names),
``calibration`` and ``pipeline`` (JSON text: the training data's calibration and the
:class:`~polarwater_detector.config.PipelineConfig` the model was trained with, and must be scored with),
``water_fraction`` (the share of water among the training frames' ground pixels, the temporal filter's
prior), ``rig`` (``films`` or ``dofp``: the rig that recorded the training data; a file without it, written
before the DoFP rig existed, is a films model) and ``format_version`` (6; older files are refused:
version 1 lacks ``pipeline``, version 2 predates the plane refinement, so its settings would score it
with another geometry than it was trained on, version 3 lacks ``water_fraction``, version 4 refined the
plane in one round, which its settings do not record, version 5 judged the refinement on every block,
water included, and had no far-road fallback seed).
Training is in :mod:`polarwater_detector.training`.
"""

from __future__ import annotations

import hashlib
import json
import struct
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from polarwater_detector.calibration import StereoCalibration, calibration_from_dict
from polarwater_detector.config import DEFAULT_PIPELINE, PipelineConfig, pipeline_config_from_dict
from polarwater_detector.errors import ConfigError, MissingFileError, ModelFormatError, TrainingDataError
from polarwater_detector.features import RIGS, feature_rig, parse_features
from polarwater_detector.fileio import limit_message, write_npz
from polarwater_detector.kernels import mixture_log_densities

if TYPE_CHECKING:  # scikit-learn is imported when a model is trained, not with the package
    from sklearn.mixture import GaussianMixture

FORMAT_VERSION = 6
_OLD_FORMATS = {
    1: "does not record its pipeline settings",
    2: "was trained without the plane refinement of format 3",
    3: "does not record the share of water in its training frames",
    4: "refined the ground plane in one round (format 5: two, PlaneRefineConfig.rounds)",
    5: "judged the plane refinement on every block and had no far-road seed (format 6: on the fit's "
    "inliers, and PipelineConfig.fallback_plane)",
}
_CLASSES = ("water", "ground")
_PARAMS = ("weights", "means", "covariances")
_KEYS = frozenset(
    {"format_version", "features", "calibration", "pipeline", "water_fraction", "rig"}
    | {f"{c}_{p}" for c in _CLASSES for p in _PARAMS}
)
_OPTIONAL_KEYS = frozenset({"rig"})  # format 6 files of the films rig predate it


@dataclass(frozen=True)
class GaussianMixtureParams:
    """Full-covariance Gaussian mixture ``p(x) = sum_k pi_k N(x; a_k, S_k)`` (Section IV-C).

    Attributes
    ----------
    weights : numpy.ndarray
        ``(K,)`` component weights pi_k, positive, summing to 1.
    means : numpy.ndarray
        ``(K, F)`` component means a_k.
    covariances : numpy.ndarray
        ``(K, F, F)`` symmetric positive-definite covariances S_k.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    _whiten: np.ndarray = field(init=False, repr=False, compare=False)
    _bias: np.ndarray = field(init=False, repr=False, compare=False)
    _log_norm: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        w, m, c = (np.asarray(x, dtype=np.float64) for x in (self.weights, self.means, self.covariances))
        if (
            w.ndim != 1
            or m.ndim != 2
            or c.ndim != 3
            or m.shape[0] != w.size
            or c.shape != (w.size, m.shape[1], m.shape[1])
        ):
            raise ModelFormatError(
                f"inconsistent mixture shapes: weights {w.shape}, means {m.shape}, covariances {c.shape}"
            )
        if not (np.all(np.isfinite(w)) and np.all(w > 0) and abs(w.sum() - 1) < 1e-6):
            raise ModelFormatError("mixture weights must be positive and sum to 1")
        if not (np.all(np.isfinite(m)) and np.all(np.isfinite(c)) and np.allclose(c, np.swapaxes(c, 1, 2))):
            raise ModelFormatError("mixture means and covariances must be finite, covariances symmetric")
        try:
            chol = np.linalg.cholesky(c)
        except np.linalg.LinAlgError as exc:
            raise ModelFormatError("mixture covariances must be positive definite") from exc
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "means", m)
        object.__setattr__(self, "covariances", c)
        # Whitening W_k = sqrt(1/2) L_k^-1 (lower-triangular) and b_k = -W_k a_k: the squares of
        # W_k x + b_k sum to (x - a_k)^T S_k^-1 (x - a_k) / 2.
        whiten = np.sqrt(0.5) * np.linalg.inv(chol)
        object.__setattr__(self, "_whiten", np.tril(whiten).astype(np.float32))
        object.__setattr__(self, "_bias", (-np.einsum("kij,kj->ki", whiten, m)).astype(np.float32))
        # log pi_k - (F log 2 pi + log|S_k|) / 2
        log_det = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
        log_norm = np.log(w) - 0.5 * (m.shape[1] * np.log(2 * np.pi) + log_det)
        object.__setattr__(self, "_log_norm", log_norm.astype(np.float32))

    @classmethod
    def from_sklearn(cls, gmm: GaussianMixture) -> GaussianMixtureParams:
        """Take the parameters of a fitted full-covariance sklearn mixture."""
        return cls(gmm.weights_, gmm.means_, gmm.covariances_)

    def log_likelihood(self, x: np.ndarray) -> np.ndarray:
        """``log p(x)`` per row of ``x`` ``(N, F)``; float32 ``(N,)``."""
        return log_likelihoods((self,), x)[0]


def log_likelihoods(mixtures: Sequence[GaussianMixtureParams], x: np.ndarray) -> np.ndarray:
    """Log-densities of several mixtures over the same rows, in one float32 pass over the data.

    Per pixel and component the whitened ``y = sqrt(1/2) L_k^-1 (x - a_k)`` (with ``S_k = L_k L_k^T``)
    gives ``log pi_k N(x; a_k, S_k)``, and a log-sum-exp over each mixture's components gives
    ``log p(x) = log sum_k pi_k N(x; a_k, S_k)``, in the compiled
    :func:`~polarwater_detector.kernels.mixture_log_densities`.

    Parameters
    ----------
    mixtures : sequence of GaussianMixtureParams
        Mixtures over the same F features.
    x : numpy.ndarray
        ``(N, F)`` features; fastest as float32 with contiguous columns (a transposed ``(F, N)`` array).

    Returns
    -------
    numpy.ndarray
        ``(M, N)`` float32, ``log p_m(x_n)`` for the M mixtures.

    Raises
    ------
    ValueError
        If ``x`` is not ``(N, F)``.
    """
    dims = mixtures[0].means.shape[1]
    if x.ndim != 2 or x.shape[1] != dims or any(m.means.shape[1] != dims for m in mixtures):
        raise ValueError(f"expected (N, {dims}) features, got {x.shape}")
    return mixture_log_densities(
        np.asarray(x, dtype=np.float32).T,  # (F, N), copied only when its columns are not contiguous
        np.concatenate([m._whiten for m in mixtures]),
        np.concatenate([m._bias for m in mixtures]),
        np.concatenate([m._log_norm for m in mixtures]),
        np.cumsum([0] + [m.weights.size for m in mixtures]),
    )


@dataclass(frozen=True)
class WaterModel:
    """Water and not-water mixtures over a named feature set.

    Attributes
    ----------
    water, ground : GaussianMixtureParams
        Mixtures of water and not-water pixels.
    features : tuple of str
        Feature names (order of the mixture dimensions).
    calibration : dict
        :meth:`StereoCalibration.to_dict` of the training data.
    config : PipelineConfig
        Pipeline settings the model was trained with; evaluation and prediction use them.
    water_fraction : float
        Share of water among the ground pixels of the training frames, in (0, 1) [-]: the prior of the
        temporal filter (:attr:`prior_log_odds`).
    rig : {"films", "dofp"}
        The rig that recorded the training data (:data:`~polarwater_detector.features.RIGS`); the model
        scores that rig's data only (:meth:`check_rig`).
    source : str
        The file the model was read from ('' for a model made in memory); named by :meth:`check_rig`.
    """

    water: GaussianMixtureParams
    ground: GaussianMixtureParams
    features: tuple[str, ...]
    calibration: dict[str, Any]
    config: PipelineConfig = DEFAULT_PIPELINE
    water_fraction: float = 0.5
    rig: str = "films"
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.rig not in RIGS:
            raise ModelFormatError(f"rig must be one of {', '.join(RIGS)}, got {self.rig!r}")
        if feature_rig(self.features) not in (None, self.rig):
            raise ModelFormatError(f"features {', '.join(self.features)} need the dofp rig, not {self.rig}")
        if not 0 < self.water_fraction < 1:
            raise ModelFormatError(f"water_fraction must lie in (0, 1), got {self.water_fraction}")
        object.__setattr__(self, "water_fraction", float(self.water_fraction))
        names = parse_features(self.features)
        for mixture in (self.water, self.ground):
            if mixture.means.shape[1] != len(names):
                raise ModelFormatError(
                    f"mixture has {mixture.means.shape[1]} dimensions for {len(names)} features"
                )
        object.__setattr__(self, "features", names)

    @property
    def prior_log_odds(self) -> float:
        """Prior log-odds of water ``log(p / (1 - p))`` of a ground pixel, ``p = water_fraction`` [nats]."""
        return float(np.log(self.water_fraction / (1.0 - self.water_fraction)))

    def check_rig(self, data_rig: str, where: str) -> None:
        """Refuse data of another rig than the model's, with one line naming the model and both rigs.

        Parameters
        ----------
        data_rig : {"films", "dofp"}
            The rig that recorded the data (:func:`~polarwater_detector.dataset.dataset_rig`).
        where : str
            The data, for the message (a dataset folder and its sequence).

        Raises
        ------
        ConfigError
            If ``data_rig`` is not :attr:`rig`.
        """
        if data_rig != self.rig:
            model = f"model {self.source}" if self.source else "the model"
            raise ConfigError(
                f"{model} was trained on the {self.rig} rig, but {where} was recorded by the {data_rig} rig; "
                f"score it with a model trained on {data_rig} data"
            )

    def stereo_calibration(self) -> StereoCalibration:
        """Return the calibration stored with the model."""
        return calibration_from_dict(self.calibration)

    def log_likelihood_ratio(self, x: np.ndarray) -> np.ndarray:
        """``log p(x | water) - log p(x | not water)`` per row of ``x`` ``(N, F)``; water where > 0."""
        water, ground = log_likelihoods((self.water, self.ground), x)
        return water - ground

    def save(self, path: str | Path) -> Path:
        """Write the model as a pickle-free ``.npz``, atomically; returns the path written.

        Raises
        ------
        OutputError
            The file cannot be written (full disk, read-only, a folder in the way); an
            existing model at ``path`` is left as it was.
        """
        path = Path(path)
        write_npz(path, self.arrays())
        return path

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays a model file holds (:meth:`save`), by name."""
        arrays: dict[str, np.ndarray] = {
            "format_version": np.array(FORMAT_VERSION),
            "features": np.array(self.features, dtype=np.str_),
            "calibration": np.array(json.dumps(self.calibration)),
            "pipeline": np.array(json.dumps(self.config.to_dict())),
            "water_fraction": np.array(self.water_fraction),
            "rig": np.array(self.rig),
        }
        for cls, mixture in zip(_CLASSES, (self.water, self.ground), strict=False):
            for param in _PARAMS:
                arrays[f"{cls}_{param}"] = np.asarray(getattr(mixture, param))
        return arrays

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the model's content: every array of its file, name, dtype, shape and bytes.

        Two models score alike when their fingerprints are equal (the file's zip timestamps do not count).
        """
        digest = hashlib.sha256()
        for name, array in sorted(self.arrays().items()):
            digest.update(f"{name}:{array.dtype.str}:{array.shape};".encode())
            digest.update(np.ascontiguousarray(array).tobytes())
        return digest.hexdigest()


def load_model(path: str | Path) -> WaterModel:
    """Read a model written by :meth:`WaterModel.save`.

    Raises
    ------
    MissingFileError
        If ``path`` does not exist.
    ModelFormatError
        If it is not an npz of this format version with consistent shapes.
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"model not found: {path}")
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ModelFormatError(f"{path} is a single .npy array, not a water-detector model (.npz)")
        with data:
            archive = data.zip
            if archive is None:  # numpy closed the archive: nothing left to read
                raise ModelFormatError(f"{path}: the model archive could not be opened")
            damaged = archive.testzip()  # numpy reads members without checking their CRC
            if damaged is not None:
                raise ModelFormatError(f"{path}: damaged model file ({damaged} fails its CRC check)")
            arrays = {key: data[key] for key in data.files}
    except (
        OSError,
        ValueError,
        EOFError,
        KeyError,
        NotImplementedError,  # zipfile: a version or compression byte that is not a zip's
        RuntimeError,  # zipfile: an "encrypted" flag
        struct.error,
        zipfile.BadZipFile,
        zlib.error,
    ) as exc:
        if isinstance(exc, ModelFormatError):
            raise
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelFormatError(
            f"{path} is not a water-detector model (.npz without pickles): {reason}"
        ) from exc
    version = arrays.get("format_version")
    if version is None or version.shape != () or version.dtype.kind not in "iu":
        raise ModelFormatError(f"{path}: no model format version; not a water-detector model")
    if int(version) < FORMAT_VERSION:
        reason = _OLD_FORMATS.get(int(version), "is outdated")
        raise ModelFormatError(
            f"{path}: model format version {int(version)} {reason}; "
            f"retrain it with `polarwater train` (format {FORMAT_VERSION})"
        )
    if int(version) != FORMAT_VERSION:
        raise ModelFormatError(f"{path}: model format version {int(version)} is newer than {FORMAT_VERSION}")
    if not set(arrays) <= _KEYS or not _KEYS - _OPTIONAL_KEYS <= set(arrays):
        raise ModelFormatError(f"{path}: unexpected model contents {sorted(set(arrays) ^ _KEYS)}")
    rig = arrays.get("rig", np.array("films"))
    if rig.shape != () or rig.dtype.kind != "U" or str(rig) not in RIGS:
        raise ModelFormatError(f"{path}: rig must be one of {', '.join(RIGS)}")
    features, calibration, pipeline = arrays["features"], arrays["calibration"], arrays["pipeline"]
    if (
        features.ndim != 1
        or features.dtype.kind != "U"
        or any(a.shape != () or a.dtype.kind != "U" for a in (calibration, pipeline))
    ):
        raise ModelFormatError(
            f"{path}: features must be a list of names, calibration and pipeline JSON strings"
        )
    try:
        water, ground = (GaussianMixtureParams(*(arrays[f"{c}_{p}"] for p in _PARAMS)) for c in _CLASSES)
        calib = json.loads(str(calibration))
        calibration_from_dict(calib)
        config = pipeline_config_from_dict(json.loads(str(pipeline)))
        fraction = arrays["water_fraction"]
        if fraction.shape != () or fraction.dtype.kind != "f":
            raise ModelFormatError(f"{path}: water_fraction must be a number")
        return WaterModel(
            water,
            ground,
            features=tuple(str(f) for f in features),
            calibration=calib,
            config=config,
            water_fraction=float(fraction),
            rig=str(rig),
            source=str(path),
        )
    except RecursionError as exc:
        raise ModelFormatError(f"{path}: model settings are {limit_message(exc)}") from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise ModelFormatError(f"{path}: {_one_line(exc)}") from exc


def _one_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def fit_water_model(
    x: np.ndarray,
    is_water: np.ndarray,
    features: Sequence[str],
    calibration: StereoCalibration,
    n_components: int = 5,
    seed: int = 0,
    config: PipelineConfig = DEFAULT_PIPELINE,
    water_fraction: float | None = None,
    rig: str = "films",
) -> WaterModel:
    """Fit the two mixtures to labelled feature rows.

    Parameters
    ----------
    x : numpy.ndarray
        ``(N, F)`` features.
    is_water : numpy.ndarray
        ``(N,)`` boolean labels.
    features : sequence of str
        Names of the F columns.
    calibration : StereoCalibration
        Stored with the model.
    n_components : int
        Components per mixture (5 in the paper).
    seed : int
        sklearn random state.
    config : PipelineConfig
        Pipeline settings that produced ``x``, stored with the model.
    water_fraction : float, optional
        Share of water among the training frames' ground pixels; by default that of the rows.
    rig : {"films", "dofp"}
        The rig that recorded the rows, stored with the model.

    Raises
    ------
    TrainingDataError
        If either class has fewer rows than ``n_components``.
    ConfigError
        If the features need another rig than ``rig`` (the DoFP features, films data).
    """
    if feature_rig(features) not in (None, rig):
        raise ConfigError(f"features {', '.join(features)} need data of the dofp rig, got the {rig} rig's")
    if x.ndim != 2 or is_water.shape != (x.shape[0],):
        raise ValueError(f"expected (N, F) features and (N,) labels, got {x.shape} and {is_water.shape}")
    counts = {"water": int(is_water.sum()), "not-water": int((~is_water).sum())}
    for label, count in counts.items():
        if count < max(n_components, 2) * 10:
            raise TrainingDataError(
                f"training pixels contain only {count} {label} pixels below the horizon; need both classes"
            )
    from sklearn.mixture import GaussianMixture

    water, ground = (
        GaussianMixtureParams.from_sklearn(
            GaussianMixture(
                n_components=n_components, covariance_type="full", random_state=seed, reg_covar=1e-5
            ).fit(rows.astype(np.float64))
        )
        for rows in (x[is_water], x[~is_water])
    )
    fraction = counts["water"] / x.shape[0] if water_fraction is None else water_fraction
    return WaterModel(water, ground, tuple(features), calibration.to_dict(), config, fraction, rig)
