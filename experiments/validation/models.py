"""The energy models the renders are compared with (:data:`MODELS`): printed, refined and refined_v1."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from polarwater_experiments.validation.cases import Source
from polarwater_experiments.validation.quadrature import entering_flux, source_transmittance
from polarwater_simulator import physics
from polarwater_simulator import radiative_transfer as rt
from polarwater_simulator.water_slab import WaterSlab

Model = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _printed(source: Source, slab: WaterSlab, mu: dict[str, float]) -> Model:
    return lambda theta: physics.reflected_energy(
        source.E_perp_S, source.E_par_S, theta, mu["mu_particles"], mu["mu_bottom"], 1.0, slab.ior
    )


def _refined(source: Source, slab: WaterSlab, mu: dict[str, float]) -> Model:
    t_fn = source_transmittance(source, slab.ior)
    return lambda theta: rt.reflected_energy_slab(source.E_perp_S, source.E_par_S, theta, slab, t_fn)


def _refined_v1(source: Source, slab: WaterSlab, mu: dict[str, float]) -> Model:
    # the measured mu hold the internal reflections already: the series takes single-pass ones
    single = physics.single_pass_mu(mu["mu_particles"], mu["mu_bottom"], 1.0, slab.ior)
    return lambda theta: physics.reflected_energy_refined(
        source.E_perp_S,
        source.E_par_S,
        theta,
        *single,
        1.0,
        slab.ior,
        entering=entering_flux(source, slab.ior),
    )


MODELS: dict[str, Callable[[Source, WaterSlab, dict[str, float]], Model]] = {
    "model": _printed,
    "refined": _refined,
    "refined_v1": _refined_v1,
}
