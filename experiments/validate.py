"""The energy-model validator (a façade): the paper's Fig. 4 from the models and from renders.

The code lives in :mod:`polarwater_experiments.validation`, one module per concern (cases,
scenes, quadrature, models, measurement, claims, presentation, runs); this module re-exports
its public names so that ``from polarwater_experiments.validate import ...`` and
``polarwater experiment validate`` keep working.
"""

from __future__ import annotations

from polarwater_experiments.validation.cases import (
    CAMERA_HEIGHT_M,
    DEFAULT_PUDDLE,
    FULL_ANGLES,
    LOBE_TOLERANCE,
    MAX_ANGLE_DEG,
    METER_BATCHES,
    MODEL_TARGET,
    N_SE,
    PARAMETERS,
    QUICK_ANGLES,
    REL_TOLERANCE,
    SOURCE_AXIS,
    SOURCES,
    STRIP_FOV_DEG,
    STRIP_PITCH_DEG,
    SUPERSAMPLE,
    SWEEP,
    SWEEP_MAX_SPP_FACTOR,
    SWEEP_REFERENCE_RETURN,
    Source,
    ValidationConfig,
)
from polarwater_experiments.validation.claims import (
    claim_checks,
    claim_difference_grows,
    claim_parallel_source,
    dark_checks,
    entering_check,
    failed_checks,
    mu_checks,
    specular_checks,
    sweep_summary,
    worst_error,
)
from polarwater_experiments.validation.measure import (
    measure_case,
    measure_mu,
    predicted_return,
    sweep_seed,
    sweep_spp,
)
from polarwater_experiments.validation.models import MODELS, Model
from polarwater_experiments.validation.presentation import findings, sweep_findings
from polarwater_experiments.validation.quadrature import (
    bin_statistics,
    binned_model,
    entering_flux,
    pixel_angles,
    source_transmittance,
)
from polarwater_experiments.validation.runs import run_sweep, run_validation, sweep_puddle
from polarwater_experiments.validation.scenes import render_case, render_irradiance, strip_camera

__all__ = [
    "CAMERA_HEIGHT_M",
    "DEFAULT_PUDDLE",
    "FULL_ANGLES",
    "LOBE_TOLERANCE",
    "MAX_ANGLE_DEG",
    "METER_BATCHES",
    "MODELS",
    "MODEL_TARGET",
    "N_SE",
    "PARAMETERS",
    "QUICK_ANGLES",
    "REL_TOLERANCE",
    "SOURCES",
    "SOURCE_AXIS",
    "STRIP_FOV_DEG",
    "STRIP_PITCH_DEG",
    "SUPERSAMPLE",
    "SWEEP",
    "SWEEP_MAX_SPP_FACTOR",
    "SWEEP_REFERENCE_RETURN",
    "Model",
    "Source",
    "ValidationConfig",
    "bin_statistics",
    "binned_model",
    "claim_checks",
    "claim_difference_grows",
    "claim_parallel_source",
    "dark_checks",
    "entering_check",
    "entering_flux",
    "failed_checks",
    "findings",
    "measure_case",
    "measure_mu",
    "mu_checks",
    "pixel_angles",
    "predicted_return",
    "render_case",
    "render_irradiance",
    "run_sweep",
    "run_validation",
    "source_transmittance",
    "specular_checks",
    "strip_camera",
    "sweep_findings",
    "sweep_puddle",
    "sweep_seed",
    "sweep_spp",
    "sweep_summary",
    "worst_error",
]
