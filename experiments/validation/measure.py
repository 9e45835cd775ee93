"""Measurement: the paper's ``mu`` from irradiance meters, the sweep's seeds and samples, each case."""

from __future__ import annotations

from typing import Any

import numpy as np
from polarwater_experiments.validation.cases import (
    SOURCES,
    SWEEP_MAX_SPP_FACTOR,
    SWEEP_REFERENCE_RETURN,
    Source,
    ValidationConfig,
)
from polarwater_experiments.validation.models import MODELS
from polarwater_experiments.validation.quadrature import (
    bin_statistics,
    binned_model,
    entering_flux,
    pixel_angles,
    source_transmittance,
)
from polarwater_experiments.validation.scenes import render_case, render_irradiance
from polarwater_simulator import radiative_transfer as rt
from polarwater_simulator.water_slab import WaterSlab


def _ratio(num: tuple[float, float], den: tuple[float, float]) -> tuple[float, float]:
    value = num[0] / den[0]
    return value, abs(value) * float(np.hypot(num[1] / num[0] if num[0] else 0.0, den[1] / den[0]))


def _seed(config: ValidationConfig, name: str) -> int:
    return config.seed + 1009 * (list(SOURCES).index(name) if name in SOURCES else 0)


def sweep_seed(base: int, puddle: int, source: str) -> int:
    """Seed of one (puddle, source) of the sweep, independent of every other pair [-].

    ``numpy.random.SeedSequence(base, spawn_key=(puddle, source index))``'s
    first 32-bit word, reduced to 31 bits so that the meter's offsets
    (``+ 17``, ``+ 7919 k``) stay within Mitsuba's unsigned 32-bit seed.

    Examples
    --------
    >>> sweep_seed(0, 0, "unpolarized") != sweep_seed(0, 1, "unpolarized")
    True
    """
    if puddle < 0 or source not in SOURCES:
        raise ValueError(f"sweep_seed needs puddle >= 0 and a source of SOURCES, got {puddle}, {source!r}")
    sequence = np.random.SeedSequence(base, spawn_key=(puddle, list(SOURCES).index(source)))
    return int(sequence.generate_state(1, dtype=np.uint32)[0]) & 0x7FFFFFFF


def sweep_spp(base_spp: int, predicted_return: float) -> int:
    """Samples per pixel for a sweep puddle, from the slab model's predicted return [-].

    The relative standard error of a render bin goes as
    ``1 / sqrt(p * spp)`` for a return ``p`` (``mu_p + mu_b``, unpolarized
    source, predicted by :func:`radiative_transfer.returned_fraction`), so
    ``spp = base_spp * SWEEP_REFERENCE_RETURN / p`` keeps it near that of a
    puddle returning ``SWEEP_REFERENCE_RETURN`` at ``base_spp``. Clamped to
    ``[base_spp, SWEEP_MAX_SPP_FACTOR * base_spp]`` and rounded to the nearest
    power of two (in log2). Fixed before rendering: it never sees a render.

    Examples
    --------
    >>> sweep_spp(256, 0.06), sweep_spp(256, 0.138), sweep_spp(256, 0.6)
    (1024, 512, 256)
    """
    if base_spp <= 0 or not predicted_return > 0:
        raise ValueError(f"sweep_spp needs base_spp > 0 and a return > 0, got {base_spp}, {predicted_return}")
    wanted = base_spp * SWEEP_REFERENCE_RETURN / predicted_return
    clamped = float(np.clip(wanted, base_spp, SWEEP_MAX_SPP_FACTOR * base_spp))
    return int(min(2 ** round(np.log2(clamped)), SWEEP_MAX_SPP_FACTOR * base_spp))


def predicted_return(slab: WaterSlab) -> float:
    """The slab model's ``mu_p + mu_b`` of ``slab`` under the unpolarized source [-]."""
    source = SOURCES["unpolarized"]
    transmittance = source_transmittance(source, slab.ior)
    return rt.returned_fraction(slab, transmittance, slab.sensor_optical_depth)


def measure_mu(
    mi: Any,
    config: ValidationConfig,
    slab: WaterSlab,
    source: Source,
    sky: tuple[float, float],
    seed: int = 0,
) -> dict[str, Any]:
    """Measure the paper's ``mu`` of ``slab`` lit by ``source``, with the slab model's prediction.

    ``sky`` is the sky's irradiance on a horizontal meter in air (pi times its
    radiance, in render units); the entering flux is ``sky`` times
    :func:`entering_flux` (checked by :func:`run_validation`).
    """
    entered = (sky[0] * entering_flux(source, slab.ior), sky[1] * entering_flux(source, slab.ior))
    total = _ratio(render_irradiance(mi, slab, source, True, config.meter_spp, seed), entered)
    black = slab.with_black_bottom()
    particles = _ratio(render_irradiance(mi, black, source, True, config.meter_spp, seed + 1), entered)
    t_fn = source_transmittance(source, slab.ior)
    depth = slab.sensor_optical_depth
    return {
        "mu_total": total[0],
        "mu_total_se": total[1],
        "mu_particles": particles[0],
        "mu_particles_se": particles[1],
        "mu_bottom": total[0] - particles[0],
        "sensor_depth_m": float(depth / slab.sigma_t) if slab.sigma_t > 0 else None,
        "slab_model_mu_total": rt.returned_fraction(slab, t_fn, depth),
        "slab_model_mu_particles": rt.returned_fraction(black, t_fn, depth),
    }


def _clip_mu(mu: dict[str, float]) -> dict[str, float]:
    """Measured ``mu`` limited to [0, 1] (noise can push a zero a hair below)."""
    p = float(np.clip(mu["mu_particles"], 0.0, 1.0))
    return {"mu_particles": p, "mu_bottom": float(np.clip(mu["mu_bottom"], 0.0, 1.0 - p))}


def measure_case(
    mi: Any,
    config: ValidationConfig,
    name: str,
    source: Source,
    slab: WaterSlab | None,
    spp: int,
    mu: dict[str, float] | None = None,
    lobe: str | None = None,
    half_width_deg: float | None = None,
    seed: int | None = None,
) -> dict[str, Any]:
    """Render one case and compare it with every model of :data:`MODELS` per angle.

    ``mu`` (``mu_particles``, ``mu_bottom``) feeds the printed model; a clear
    puddle over a black bottom, or the mirror, has ``mu = 0``. Each source
    renders with its own seed (``seed``, or the source's seed of the
    validation), so that the sources' noise is independent.
    """
    mu = _clip_mu(mu or {"mu_particles": 0.0, "mu_bottom": 0.0})
    centre, sub = pixel_angles(config)
    hw = config.bin_half_width_deg if half_width_deg is None else half_width_deg
    perp_img, par_img = render_case(
        mi, config, slab, source, spp, lobe, _seed(config, name) if seed is None else seed
    )
    perp, perp_se = bin_statistics(perp_img, centre, config.angles_deg, hw)
    par, par_se = bin_statistics(par_img, centre, config.angles_deg, hw)
    result: dict[str, Any] = {
        "source": {"E_perp_S": source.E_perp_S, "E_par_S": source.E_par_S},
        "mu": mu,
        "render": {
            "perp": perp.tolist(),
            "par": par.tolist(),
            "perp_se": perp_se.tolist(),
            "par_se": par_se.tolist(),
            "spp": spp,
        },
    }
    model_slab = slab if slab is not None else WaterSlab(ior=config.n)
    for key, factory in MODELS.items():
        m_perp, m_par = binned_model(factory(source, model_slab, mu), centre, sub, config.angles_deg, hw)
        result[key] = {
            "perp": m_perp.tolist(),
            "par": m_par.tolist(),
            "error_perp": (m_perp - perp).tolist(),
            "error_par": (m_par - par).tolist(),
            "rel_error_perp": ((m_perp - perp) / np.maximum(perp, 1e-12)).tolist(),
            "rel_error_par": ((m_par - par) / np.maximum(par, 1e-12)).tolist(),
        }
    return result


def _measured_mu(
    mi: Any, config: ValidationConfig, slab: WaterSlab, source: Source, sky: tuple[float, float], seed: int
) -> dict[str, Any]:
    if config.parameters == "measured":
        return measure_mu(mi, config, slab, source, sky, seed)
    return {"mu_particles": config.mu_particles, "mu_bottom": config.mu_bottom, "given": config.parameters}
