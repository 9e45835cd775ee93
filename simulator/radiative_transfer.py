"""Multiple scattering in a puddle: a plane-parallel slab under a smooth Fresnel surface.

The puddle of the paper's Fig. 3, as a one-dimensional radiative-transfer
problem solved by *adding-doubling* [1]_, [2]_:

* a smooth air-water interface (Fresnel, with internal reflection and total
  internal reflection from below);
* a homogeneous layer of optical depth ``tau`` whose particles scatter with
  single-scattering albedo ``omega`` and an isotropic or Henyey-Greenstein
  phase function (asymmetry ``g``), and depolarize;
* a Lambertian bottom of reflectance ``rho``;
* the n-squared law of radiance across the interface.

Because every event inside the water depolarizes (the particles' phase
function and the Lambertian bottom), the intensity obeys the scalar
transfer equation; polarization enters only through the Fresnel
transmittances of the surface. The azimuth-independent (m = 0 Fourier)
component is solved, which is exact for isotropic scattering and for
azimuthally uniform illumination, as in the validator's sources.

Discretization (the matrix-operator form of [2]_, Sec. 3): radiance on a
Gauss-Legendre quadrature in the cosine ``mu`` inside the water, split at the
critical cosine ``mu_c = sqrt(1 - 1/n^2)`` so that the kink of the internal
Fresnel reflectance and the edge of the refracted sky cone fall on a node
boundary [3]_. Extra nodes of zero weight carry the radiance in the exit
directions without changing the solution. A layer is built by doubling from
a thin layer of optical depth <= ``1e-7`` (single scattering and exact
direct transmission), and combined with the bottom and the surface by adding.

References
----------
.. [1] H. C. van de Hulst, *Multiple Light Scattering*, vol. 1, Academic Press,
   1980, Ch. 5 (the doubling method).
.. [2] J. E. Hansen, L. D. Travis, "Light scattering in planetary
   atmospheres", Space Sci. Rev. 16, 527-610 (1974), Sec. 3 (adding and
   doubling).
.. [3] W. J. Wiscombe, "On initialization, error and flux conservation in the
   doubling method", JQSRT 16, 637-658 (1976).
.. [4] S. A. Prahl, M. J. C. van Gemert, A. J. Welch, "Determining the optical
   properties of turbid media by using the adding-doubling method", Appl.
   Opt. 32, 559-568 (1993) (adding-doubling under a Fresnel boundary).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from polarwater_simulator import physics
from polarwater_simulator.water_slab import WaterSlab
from threadpoolctl import threadpool_limits

Array = NDArray[np.float64]

THIN_LAYER = 1.0e-7
NODES_PER_RANGE = 24
EXIT_NODES = 64
AZIMUTHS = 256

Transmittance = Callable[[Array], Array]


@dataclass(frozen=True)
class Quadrature:
    """Cosine nodes ``mu`` in (0, 1] and weights ``weight`` (zero for exit-only nodes)."""

    mu: Array
    weight: Array


def _gauss(a: float, b: float, k: int) -> tuple[Array, Array]:
    x, w = np.polynomial.legendre.leggauss(k)
    return 0.5 * (b - a) * x + 0.5 * (b + a), 0.5 * (b - a) * w


def quadrature(critical_cosine: float, k: int = NODES_PER_RANGE, exit_nodes: int = EXIT_NODES) -> Quadrature:
    """Double-range Gauss-Legendre nodes on [0, mu_c] and [mu_c, 1], plus zero-weight exit nodes.

    The exit nodes are Chebyshev points on [mu_c, 1], the cosines inside the
    water from which light can leave into air.

    Examples
    --------
    >>> q = quadrature(0.66, 8, 4)
    >>> round(float(q.weight.sum()), 12), round(float(np.sum(q.mu * q.weight)), 12)
    (1.0, 0.5)
    """
    if not 0.0 <= critical_cosine < 1.0:
        raise ValueError(f"critical_cosine must lie in [0, 1), got {critical_cosine!r}")
    parts = [_gauss(0.0, critical_cosine, k)] if critical_cosine > 0 else []
    parts.append(_gauss(critical_cosine, 1.0, k))
    cheb = np.cos((np.arange(exit_nodes) + 0.5) * np.pi / exit_nodes)
    exits = critical_cosine + (1.0 - critical_cosine) * 0.5 * (1.0 + cheb)
    mu = np.concatenate([p[0] for p in parts] + [exits])
    weight = np.concatenate([p[1] for p in parts] + [np.zeros(exit_nodes)])
    return Quadrature(mu, weight)


def azimuthal_phase(mu_out: ArrayLike, mu_in: ArrayLike, g: float, azimuths: int = AZIMUTHS) -> Array:
    """Azimuth-averaged Henyey-Greenstein phase function ``p0(mu_out, mu_in)`` [-].

    ``p0 = (1 / 2 pi) int_0^{2 pi} p(cos Theta) d phi`` with
    ``cos Theta = mu_out mu_in + sqrt(1 - mu_out^2) sqrt(1 - mu_in^2) cos phi``
    and ``p`` normalized to ``int p d omega = 4 pi``, so that
    ``1/2 int_{-1}^{1} p0(mu, mu') d mu' = 1``. Signed cosines: ``mu_out`` and
    ``mu_in`` of opposite sign give back-scattering.

    Examples
    --------
    >>> float(azimuthal_phase(0.3, -0.7, 0.0))
    1.0
    >>> mu, w = np.polynomial.legendre.leggauss(64)
    >>> round(float(0.5 * np.sum(w * azimuthal_phase(mu, 0.4, 0.6))), 4)
    1.0
    """
    mu_o = np.asarray(mu_out, dtype=float)[..., None]
    mu_i = np.asarray(mu_in, dtype=float)[..., None]
    if g == 0.0:
        return np.ones(np.broadcast_shapes(mu_o.shape, mu_i.shape)[:-1])
    phi = (np.arange(azimuths) + 0.5) * (2.0 * np.pi / azimuths)
    cos_t = mu_o * mu_i + np.sqrt(np.clip(1 - mu_o**2, 0, 1) * np.clip(1 - mu_i**2, 0, 1)) * np.cos(phi)
    p = (1.0 - g * g) / (1.0 + g * g - 2.0 * g * cos_t) ** 1.5
    return np.asarray(p.mean(axis=-1))


def _phase_matrices(q: Quadrature, g: float) -> tuple[Array, Array]:
    """Forward (same hemisphere) and backward p0 on the nodes, renormalized on the quadrature.

    Column j (incident direction) is scaled so that the discrete scattering
    integral ``1/2 sum_i w_i (p_fwd + p_back)`` is exactly 1 (flux
    conservation of the discrete problem, [3]_).
    """
    forward = azimuthal_phase(q.mu[:, None], q.mu[None, :], g)
    backward = azimuthal_phase(q.mu[:, None], -q.mu[None, :], g)
    total = 0.5 * (q.weight @ forward + q.weight @ backward)
    return forward / total[None, :], backward / total[None, :]


@dataclass(frozen=True)
class Layer:
    """Reflection and transmission operators of a homogeneous, symmetric layer.

    ``R[i, j]`` maps radiance incident in stream ``j`` to reflected radiance in
    stream ``i``; the quadrature weight of ``j`` is included. ``T`` includes the
    direct (unscattered) beam on its diagonal.
    """

    R: Array
    T: Array


def layer(q: Quadrature, optical_depth: float, albedo: float, g: float = 0.0) -> Layer:
    """Doubling: operators of a layer of ``optical_depth`` [-] ([1]_ Ch. 5, [2]_ eqs. 27-28).

    Starts from a thin layer ``delta = tau / 2^k <= THIN_LAYER`` in single
    scattering, ``R = omega delta p_back w / (2 mu)``,
    ``T = exp(-delta/mu) + omega delta p_fwd w / (2 mu)``, then doubles ``k``
    times: ``R2 = R + T (I - R R)^-1 R T``, ``T2 = T (I - R R)^-1 T``.

    Examples
    --------
    >>> q = quadrature(0.66, 8, 0)
    >>> lay = layer(q, 1.0, 0.0)
    >>> bool(np.allclose(np.diag(lay.T), np.exp(-1.0 / q.mu)))
    True
    """
    size = q.mu.size
    if optical_depth == 0.0:
        return Layer(np.zeros((size, size)), np.eye(size))
    k = max(0, int(np.ceil(np.log2(optical_depth / THIN_LAYER))))
    delta = optical_depth / 2.0**k
    forward, backward = _phase_matrices(q, g)
    scale = albedo * delta / (2.0 * q.mu)[:, None] * q.weight[None, :]
    R = scale * backward
    T = np.diag(np.exp(-delta / q.mu)) + scale * forward
    eye = np.eye(size)
    for _ in range(k):
        TG = np.linalg.solve((eye - R @ R).T, T.T).T  # T (I - R R)^-1
        R, T = R + TG @ R @ T, TG @ T
    return Layer(R, T)


def lambertian(q: Quadrature, reflectance: float) -> Array:
    """Reflection operator of a Lambertian surface: ``L_up = 2 rho sum_j w_j mu_j L_j``."""
    return np.broadcast_to(2.0 * reflectance * q.weight * q.mu, (q.mu.size, q.mu.size)).copy()


def on_top_of(top: Layer, below: Array) -> Array:
    """Reflection of ``top`` over a reflector ``below`` (adding, [2]_ eq. 25)."""
    eye = np.eye(top.R.shape[0])
    return top.R + top.T @ np.linalg.solve(eye - below @ top.R, below @ top.T)


def internal_reflectance(mu: ArrayLike, n: float) -> Array:
    """Unpolarized reflectance of the surface for light from inside the water [-].

    ``mu`` is the cosine inside the water; 1 beyond the critical angle.

    >>> float(internal_reflectance(0.5, 1.333))
    1.0
    """
    r_s, r_p = physics.fresnel_reflectance(np.arccos(np.clip(mu, -1, 1)), n, 1.0)
    return 0.5 * (r_s + r_p)


def unpolarized_transmittance(theta_air: Array, n: float) -> Array:
    """Fresnel transmittance of unpolarized light entering water at ``theta_air`` [-]."""
    t_s, t_p = physics.fresnel_transmittance(theta_air, 1.0, n)
    return 0.5 * (t_s + t_p)


def air_angle(mu_water: ArrayLike, n: float) -> Array:
    """Angle in air [rad] of light refracted to cosine ``mu_water``; NaN inside the TIR cone."""
    sin_air = n * np.sqrt(np.clip(1.0 - np.asarray(mu_water, dtype=float) ** 2, 0.0, 1.0))
    with np.errstate(invalid="ignore"):
        return np.where(sin_air <= 1.0, np.arcsin(np.minimum(sin_air, 1.0)), np.nan)


@dataclass(frozen=True)
class Fields:
    """Radiance fields of a lit slab, in units of the sky radiance.

    ``down`` and ``up`` are the radiances just below the surface on the
    quadrature ``q``; ``up_sensor`` is the upwelling radiance at optical depth
    ``sensor_depth`` below the surface.
    """

    q: Quadrature
    down: Array
    up: Array
    up_sensor: Array
    entering: Array

    def flux(self, radiance: Array) -> float:
        """Hemispheric flux ``2 pi sum w mu L`` of a radiance vector, over pi [-]."""
        return float(2.0 * np.sum(self.q.weight * self.q.mu * radiance))


def solve(slab: WaterSlab, transmittance: Transmittance | None = None, sensor_depth: float = 0.0) -> Fields:
    """Radiance just below the surface of ``slab`` lit by a uniform sky of radiance 1.

    Parameters
    ----------
    slab : WaterSlab
        The slab.
    transmittance : callable, optional
        ``theta_air [rad] -> [-]``: the fraction of the sky radiance arriving
        from ``theta_air`` that the surface transmits, averaged over azimuth
        (it depends on the sky's polarization). Default: unpolarized sky.
    sensor_depth : float
        Optical depth below the surface at which ``up_sensor`` is wanted [-],
        in [0, optical_depth].

    Returns
    -------
    Fields
        With ``entering = n^2 t(theta_air)`` inside the refracted cone (the
        n-squared law) and 0 in the total-internal-reflection cone.
    """
    if not 0.0 <= sensor_depth <= slab.optical_depth:
        raise ValueError(f"sensor_depth must lie in [0, {slab.optical_depth}], got {sensor_depth!r}")
    with threadpool_limits(limits=1, user_api="blas"):  # ~100x100 matrices: threads only contend
        return _solve(slab, transmittance, sensor_depth)


def _solve(slab: WaterSlab, transmittance: Transmittance | None, sensor_depth: float) -> Fields:
    t_fn = transmittance or (lambda th: unpolarized_transmittance(th, slab.ior))
    q = quadrature(slab.critical_cosine)
    theta_air = air_angle(q.mu, slab.ior)
    inside = np.isfinite(theta_air)
    entering = np.zeros_like(q.mu)
    entering[inside] = slab.ior**2 * np.asarray(t_fn(theta_air[inside]), dtype=float)
    bottom = lambertian(q, slab.bottom_reflectance)
    upper = layer(q, sensor_depth, slab.albedo, slab.g)
    lower = on_top_of(layer(q, slab.optical_depth - sensor_depth, slab.albedo, slab.g), bottom)
    whole = on_top_of(upper, lower)
    surface = np.diag(internal_reflectance(q.mu, slab.ior))
    eye = np.eye(q.mu.size)
    up = np.asarray(np.linalg.solve(eye - whole @ surface, whole @ entering), dtype=np.float64)
    down = np.asarray(entering + surface @ up, dtype=np.float64)
    down_sensor = np.asarray(np.linalg.solve(eye - upper.R @ lower, upper.T @ down), dtype=np.float64)
    return Fields(q, down, up, lower @ down_sensor, entering)


@lru_cache(maxsize=256)
def _exit_table(slab: WaterSlab, transmittance_key: tuple[float, ...] | None) -> tuple[Array, Array]:
    t_fn = None if transmittance_key is None else _tabulated(transmittance_key)
    fields = solve(slab, t_fn)
    exits = fields.q.weight == 0
    order = np.argsort(fields.q.mu[exits])
    return fields.q.mu[exits][order], fields.up[exits][order]


TRANSMITTANCE_GRID = np.linspace(0.0, 0.5 * np.pi, 181)


def _tabulated(values: tuple[float, ...]) -> Transmittance:
    table = np.asarray(values)
    return lambda th: np.interp(th, TRANSMITTANCE_GRID, table)


def upwelling_radiance(
    slab: WaterSlab, theta_air: ArrayLike, transmittance: Transmittance | None = None
) -> Array:
    """Diffuse radiance just below the surface travelling towards exit angle ``theta_air``.

    In units of the sky radiance; ``theta_air`` [rad] in [0, pi/2]. The
    transmittance (see :func:`solve`) is tabulated on 1-degree steps.

    Examples
    --------
    >>> black = WaterSlab(1.0, 0.0, 0.0)
    >>> float(upwelling_radiance(black, 0.3))
    0.0
    """
    key = None if transmittance is None else tuple(float(x) for x in transmittance(TRANSMITTANCE_GRID))
    mu_nodes, up_nodes = _exit_table(slab, key)
    theta = np.asarray(theta_air, dtype=float)
    mu_water = np.cos(physics.snell(theta, 1.0, slab.ior))
    from scipy.interpolate import CubicSpline

    return np.asarray(CubicSpline(mu_nodes, up_nodes)(mu_water))


def reflected_energy_slab(
    E_perp_S: ArrayLike,
    E_par_S: ArrayLike,
    theta: ArrayLike,
    slab: WaterSlab,
    transmittance: Transmittance | None = None,
) -> tuple[Array, Array]:
    """Energy leaving a slab, specular plus multiply scattered (the refined model).

    ``E_pol^R = E_pol^S R_pol(theta) + 0.5 L_up(theta') (1 - R_pol(theta)) / n^2``,
    with ``L_up`` from :func:`upwelling_radiance` (adding-doubling). It replaces
    the printed model's ``F^S (mu_p + mu_b)`` by the solved radiance field.

    Parameters
    ----------
    E_perp_S, E_par_S : array_like
        Source energy per polarization in the specular direction (sky radiance
        1 in total, as the validator's sources) [radiance].
    theta : array_like
        Reflection angle [rad].
    slab : WaterSlab
        The slab.
    transmittance : callable, optional
        Azimuth-averaged transmittance of the sky (see :func:`solve`).

    Returns
    -------
    E_perp_R, E_par_R : numpy.ndarray
        Outgoing energy per polarization [radiance].

    Examples
    --------
    >>> clear = WaterSlab(0.0, 0.0, 0.0)
    >>> e_s, e_p = reflected_energy_slab(0.5, 0.5, 0.0, clear)
    >>> round(float(e_s), 5)
    0.01019
    """
    theta = np.asarray(theta, dtype=float)
    r_s, r_p = physics.fresnel_reflectance(theta, 1.0, slab.ior)
    diffuse = 0.5 * upwelling_radiance(slab, theta, transmittance) / slab.ior**2
    return (
        np.asarray(E_perp_S) * r_s + diffuse * (1.0 - r_s),
        np.asarray(E_par_S) * r_p + diffuse * (1.0 - r_p),
    )


def returned_fraction(
    slab: WaterSlab, transmittance: Transmittance | None = None, sensor_depth: float = 0.0
) -> float:
    """Upwelling flux at ``sensor_depth`` divided by the flux that entered the water [-].

    The quantity the validator measures as ``mu_particles + mu_bottom``.

    Examples
    --------
    >>> round(returned_fraction(WaterSlab(0.0, 0.0, 1.0, ior=1.0)), 6)
    1.0
    """
    fields = solve(slab, transmittance, sensor_depth)
    entered = fields.flux(fields.entering)
    return fields.flux(fields.up_sensor) / entered if entered > 0 else 0.0
