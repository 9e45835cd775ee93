"""Section II of Nguyen, Milford & Mahony (ICRA 2017) as vectorized numpy.

Angles are in radians and every argument broadcasts. Equation labels are the
paper's LaTeX labels, because the printed numbering varies.

References
----------
.. [1] C. V. Nguyen, M. Milford, R. Mahony, "3D tracking of water hazards with
   polarized stereo cameras", ICRA 2017.
.. [2] M. Born, E. Wolf, *Principles of Optics*, 7th ed., Sec. 1.5.
.. [3] M. Illguth, "Effect of sky polarization ...", 2015 (Rayleigh sky model).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

N_AIR = 1.0
N_WATER = 1.333


def _check_index(name: str, value: ArrayLike) -> Array:
    arr = np.asarray(value, dtype=float)
    if np.any(~np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be a finite refractive index > 0, got {value!r}")
    return arr


def _check_unit(name: str, value: ArrayLike) -> Array:
    arr = np.asarray(value, dtype=float)
    if np.any(~np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}")
    return arr


def snell(theta: ArrayLike, n1: ArrayLike = N_AIR, n2: ArrayLike = N_WATER) -> Array:
    """Refraction angle by Snell's law, eq ``snell_law``.

    ``sin(theta') = n1 / n2 * sin(theta)``.

    Parameters
    ----------
    theta : array_like
        Angle of incidence from the surface normal [rad].
    n1, n2 : array_like
        Refractive indices of the incident and the transmitting medium [-].

    Returns
    -------
    numpy.ndarray
        Refraction angle [rad]; NaN beyond the critical angle (total internal
        reflection, possible only when ``n1 > n2``).

    Examples
    --------
    >>> round(float(np.degrees(snell(np.radians(45.0)))), 3)
    32.037
    >>> bool(np.isnan(snell(np.radians(80.0), 1.333, 1.0)))
    True
    """
    n1, n2 = _check_index("n1", n1), _check_index("n2", n2)
    s = n1 / n2 * np.sin(np.asarray(theta, dtype=float))
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(s) <= 1.0, np.arcsin(np.clip(s, -1.0, 1.0)), np.nan)


def fresnel_reflectance(
    theta: ArrayLike, n1: ArrayLike = N_AIR, n2: ArrayLike = N_WATER
) -> tuple[Array, Array]:
    """Fresnel power reflectances, eqs ``refl_coef_perp`` and ``refl_coef_paral``.

    Parameters
    ----------
    theta : array_like
        Angle of incidence (equal to the reflection angle) [rad].
    n1, n2 : array_like
        Refractive indices of the incident and the transmitting medium [-].

    Returns
    -------
    R_perp, R_par : numpy.ndarray
        Reflectance for light polarized perpendicular (s) and parallel (p) to
        the plane of incidence [-]. Beyond the critical angle both are 1.

    Examples
    --------
    >>> r_s, r_p = fresnel_reflectance(0.0)
    >>> round(float(r_s), 5), round(float(r_p), 5)
    (0.02037, 0.02037)
    >>> float(fresnel_reflectance(np.arctan(1.333))[1]) < 1e-12
    True
    """
    n1, n2 = _check_index("n1", n1), _check_index("n2", n2)
    theta = np.asarray(theta, dtype=float)
    cos_i = np.cos(theta)
    radicand = 1.0 - (n1 / n2) ** 2 * np.sin(theta) ** 2
    tir = radicand < 0.0
    root = np.sqrt(np.where(tir, 0.0, radicand))
    r_perp = ((n1 * cos_i - n2 * root) / (n1 * cos_i + n2 * root)) ** 2
    r_par = ((n1 * root - n2 * cos_i) / (n1 * root + n2 * cos_i)) ** 2
    return np.where(tir, 1.0, r_perp), np.where(tir, 1.0, r_par)


def fresnel_transmittance(
    theta: ArrayLike, n1: ArrayLike = N_AIR, n2: ArrayLike = N_WATER
) -> tuple[Array, Array]:
    """Fresnel power transmittances, eqs ``refr_coef_perp`` and ``refr_coef_paral``.

    ``T = 1 - R`` for each polarization (energy conservation at the interface).

    Parameters
    ----------
    theta : array_like
        Angle of incidence [rad].
    n1, n2 : array_like
        Refractive indices of the incident and the transmitting medium [-].

    Returns
    -------
    T_perp, T_par : numpy.ndarray
        Transmittances [-]; 0 beyond the critical angle.

    Examples
    --------
    >>> t_s, t_p = fresnel_transmittance(0.0)
    >>> round(float(t_s), 5)
    0.97963
    """
    r_perp, r_par = fresnel_reflectance(theta, n1, n2)
    return 1.0 - r_perp, 1.0 - r_par


def scattering_angle(theta_sun: ArrayLike, theta_view: ArrayLike, psi: ArrayLike) -> Array:
    """Angle between the sun and a viewed sky point, eq ``scattering_angle``.

    ``cos(gamma) = sin(theta_sun) sin(theta_view) cos(psi) + cos(theta_sun) cos(theta_view)``.

    Parameters
    ----------
    theta_sun : array_like
        Solar zenith angle [rad].
    theta_view : array_like
        Zenith angle of the viewed sky point [rad].
    psi : array_like
        Azimuth between the sun and the viewed point [rad].

    Returns
    -------
    numpy.ndarray
        Scattering angle gamma in [0, pi] [rad].

    Examples
    --------
    >>> round(float(np.degrees(scattering_angle(0.0, np.pi / 2, 0.0))), 6)
    90.0
    """
    cos_g = np.sin(theta_sun) * np.sin(theta_view) * np.cos(psi) + np.cos(theta_sun) * np.cos(theta_view)
    return np.arccos(np.clip(cos_g, -1.0, 1.0))


def rayleigh_degree(gamma: ArrayLike, eta_max: ArrayLike = 0.8) -> Array:
    """Degree of linear polarization of the Rayleigh sky, eq ``rayleigh_scattering``.

    ``eta = eta_max sin^2(gamma) / (1 + cos^2(gamma))``.

    Parameters
    ----------
    gamma : array_like
        Scattering angle between the sun and the viewed point [rad].
    eta_max : array_like
        Maximum degree of polarization, reached at ``gamma = 90 deg`` [-], in [0, 1].

    Returns
    -------
    numpy.ndarray
        Degree of linear polarization [-].

    Examples
    --------
    >>> float(rayleigh_degree(np.pi / 2, 0.8))
    0.8
    >>> float(rayleigh_degree(0.0))
    0.0
    """
    eta_max = _check_unit("eta_max", eta_max)
    gamma = np.asarray(gamma, dtype=float)
    return eta_max * np.sin(gamma) ** 2 / (1.0 + np.cos(gamma) ** 2)


def _unit(v: ArrayLike, name: str) -> Array:
    v = np.asarray(v, dtype=float)
    if v.shape[-1:] != (3,):
        raise ValueError(f"{name} must have a last axis of length 3, got shape {v.shape}")
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError(f"{name} must be non-zero")
    return v / norm


def default_stokes_basis(travel: ArrayLike) -> Array:
    """Mitsuba's Stokes reference x-axis for light travelling along ``travel``.

    The same construction as ``mi.coordinate_system`` (Duff et al. 2017), so
    that numpy and Mitsuba Stokes vectors agree without a rotation.

    Examples
    --------
    >>> default_stokes_basis([0.0, 0.0, 1.0]).round(6).tolist()
    [1.0, -0.0, -0.0]
    """
    n = _unit(travel, "travel")
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    sign = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    return np.stack([x * x * a * sign + 1.0, b * sign, x * -sign], axis=-1)


def sky_stokes(
    view_dir: ArrayLike,
    sun_dir: ArrayLike,
    eta_max: ArrayLike = 0.8,
    radiance: ArrayLike = 1.0,
    basis: ArrayLike | None = None,
) -> Array:
    """Linear Stokes vector of sky light seen along ``view_dir``.

    The degree of polarization follows eq ``rayleigh_scattering`` with the
    scattering angle between ``sun_dir`` and ``view_dir``; the electric field
    oscillates perpendicular to the scattering plane (sun, observer, viewed
    point), i.e. along ``sun_dir x view_dir``.

    Parameters
    ----------
    view_dir : array_like, shape (..., 3)
        Direction from the observer to the sky point (world frame) [-].
    sun_dir : array_like, shape (..., 3)
        Direction from the observer to the sun [-].
    eta_max : array_like
        Maximum degree of polarization [-].
    radiance : array_like
        Total radiance S0 [W m^-2 sr^-1, or any consistent unit].
    basis : array_like, shape (..., 3), optional
        Reference x-axis of the Stokes frame, perpendicular to the direction
        the light travels (``-view_dir``). Default: Mitsuba's
        ``stokes_basis(-view_dir)`` (see :func:`default_stokes_basis`).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``(S0, S1, S2)``; S1 > 0 means the field lies along ``basis``. The
        handedness is Mitsuba's: y = travel x basis.

    Examples
    --------
    >>> s = sky_stokes([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.8, basis=[0.0, 1.0, 0.0])
    >>> s.round(6).tolist()
    [1.0, 0.8, 0.0]
    """
    view = _unit(view_dir, "view_dir")
    sun = _unit(sun_dir, "sun_dir")
    travel = -view
    if basis is None:
        bx = default_stokes_basis(travel)
    else:
        bx = np.asarray(basis, dtype=float)
        bx = bx - np.sum(bx * travel, axis=-1, keepdims=True) * travel
        bx = _unit(bx, "basis")
    by = np.cross(travel, bx)
    cos_g = np.clip(np.sum(view * sun, axis=-1), -1.0, 1.0)
    dop = rayleigh_degree(np.arccos(cos_g), eta_max)
    e_field = np.cross(sun, view)
    norm = np.linalg.norm(e_field, axis=-1)
    safe = np.where(norm > 1e-12, norm, 1.0)[..., None]
    e_field = np.where(norm[..., None] > 1e-12, e_field / safe, bx)
    chi = np.arctan2(np.sum(e_field * by, axis=-1), np.sum(e_field * bx, axis=-1))
    s0 = np.broadcast_to(np.asarray(radiance, dtype=float), dop.shape)
    return np.stack([s0, s0 * dop * np.cos(2 * chi), s0 * dop * np.sin(2 * chi)], axis=-1)


def _check_scattering(mu_particles: ArrayLike, mu_bottom: ArrayLike) -> Array:
    mu_p = _check_unit("mu_particles", mu_particles)
    mu_b = _check_unit("mu_bottom", mu_bottom)
    total = mu_p + mu_b
    if np.any(total > 1.0 + 1e-12):
        raise ValueError(
            f"mu_particles + mu_bottom must be <= 1 (the rest is absorbed), got {np.max(total)!r}"
        )
    return total


def entering_energy(
    E_perp_S: ArrayLike,
    E_par_S: ArrayLike,
    theta: ArrayLike,
    n1: ArrayLike = N_AIR,
    n2: ArrayLike = N_WATER,
) -> Array:
    """Energy entering the water, the paper's F^S (unlabelled equation, Sec. II-B).

    ``F^S = E_perp^S (1 - R_perp(theta)) + E_par^S (1 - R_par(theta))``.

    Examples
    --------
    >>> round(float(entering_energy(0.5, 0.5, 0.0)), 5)
    0.97963
    """
    r_perp, r_par = fresnel_reflectance(theta, n1, n2)
    return np.asarray(E_perp_S) * (1.0 - r_perp) + np.asarray(E_par_S) * (1.0 - r_par)


def reflected_energy(
    E_perp_S: ArrayLike,
    E_par_S: ArrayLike,
    theta: ArrayLike,
    mu_particles: ArrayLike,
    mu_bottom: ArrayLike,
    n1: ArrayLike = N_AIR,
    n2: ArrayLike = N_WATER,
) -> tuple[Array, Array]:
    """Energy leaving a puddle, eqs ``reflr_energy_perpend`` and ``reflr_energy_parallel``.

    Exactly as printed, with ``theta' = theta``::

        E_perp^R = E_perp^S R_perp(theta) + 0.5 F^S (mu_p + mu_b) (1 - R_perp(theta))
        E_par^R  = E_par^S  R_par(theta)  + 0.5 F^S (mu_p + mu_b) (1 - R_par(theta))

    Parameters
    ----------
    E_perp_S, E_par_S : array_like
        Incident energy polarized perpendicular / parallel to the reflection plane.
    theta : array_like
        Reflection angle [rad].
    mu_particles, mu_bottom : array_like
        Fractions of the entering energy scattered by suspended particles and by
        the bottom [-]; each in [0, 1] and their sum <= 1.
    n1, n2 : array_like
        Refractive indices of air and water [-].

    Returns
    -------
    E_perp_R, E_par_R : numpy.ndarray
        Outgoing energy in each polarization, same unit as the inputs.

    Raises
    ------
    ValueError
        Naming the argument when a mu is outside [0, 1] or their sum exceeds 1.

    Examples
    --------
    >>> e_s, e_p = reflected_energy(0.5, 0.5, 0.0, 0.2, 0.2)
    >>> round(float(e_s), 5), round(float(e_p), 5)
    (0.20212, 0.20212)
    """
    scatter = _check_scattering(mu_particles, mu_bottom)
    r_perp, r_par = fresnel_reflectance(theta, n1, n2)
    f_s = entering_energy(E_perp_S, E_par_S, theta, n1, n2)
    return _emerging(E_perp_S, E_par_S, r_perp, r_par, 0.5 * f_s * scatter)


def _emerging(
    E_perp_S: ArrayLike, E_par_S: ArrayLike, r_perp: Array, r_par: Array, diffuse: ArrayLike
) -> tuple[Array, Array]:
    """Specular reflection plus a diffuse part refracted out, per polarization."""
    scattered = np.asarray(diffuse, dtype=float)
    return (
        np.asarray(E_perp_S, dtype=float) * r_perp + scattered * (1.0 - r_perp),
        np.asarray(E_par_S, dtype=float) * r_par + scattered * (1.0 - r_par),
    )


def hemispherical_reflectance(n1: float = N_AIR, n2: float = N_WATER, samples: int = 4096) -> float:
    """Reflectance of a smooth interface for isotropic, unpolarized light [-].

    ``r = 2 int_0^{pi/2} (R_perp + R_par)/2 cos(t) sin(t) dt`` by the midpoint rule.
    Seen from inside water (``n1 > n2``) it includes total internal reflection.

    Examples
    --------
    >>> round(hemispherical_reflectance(1.0, 1.333), 3)
    0.066
    >>> round(hemispherical_reflectance(1.333, 1.0), 3)
    0.475
    """
    t = (np.arange(samples) + 0.5) * (0.5 * np.pi / samples)
    r_perp, r_par = fresnel_reflectance(t, n1, n2)
    weight = 2.0 * np.cos(t) * np.sin(t) * (0.5 * np.pi / samples)
    return float(np.sum(0.5 * (r_perp + r_par) * weight))


def reflected_energy_refined(
    E_perp_S: ArrayLike,
    E_par_S: ArrayLike,
    theta: ArrayLike,
    mu_particles: ArrayLike,
    mu_bottom: ArrayLike,
    n1: float = N_AIR,
    n2: float = N_WATER,
    entering: ArrayLike | None = None,
) -> tuple[Array, Array]:
    """Energy leaving a puddle, refined beyond eqs ``reflr_energy_*`` (not in the paper).

    Three effects the printed model leaves out:

    1. *Whole-sky illumination*: light enters from every direction of the sky,
       not only from the specular one; ``entering`` is the entering
       cosine-weighted flux divided by pi (default: an isotropic source,
       ``(E_perp_S + E_par_S) (1 - r_e)`` with the hemispherical reflectance ``r_e``).
    2. *Internal reflection*: of the diffuse light returning to the surface,
       the fraction ``r_i = 1 - (1 - r_e) / n^2`` (total internal reflection
       included) goes back down and is scattered again, a geometric series.
    3. *Radiance compression*: radiance leaving a medium of relative index
       ``n = n2 / n1`` is divided by ``n^2`` (the n-squared law of radiance).

    With ``A = mu_particles + mu_bottom`` the diffuse radiance inside is
    ``L = A entering / (1 - A r_i)`` and::

        E_pol^R = E_pol^S R_pol(theta) + 0.5 L (1 - R_pol(theta)) / n^2

    Parameters and units as :func:`reflected_energy`. The ``mu`` here are
    *single-pass* fractions (one trip down and back up, before any internal
    reflection); a measured returned fraction, which already holds the internal
    reflections, goes through :func:`single_pass_mu` first, or the series
    counts them twice.

    Examples
    --------
    >>> e_s, e_p = reflected_energy_refined(0.5, 0.5, 0.0, 0.2, 0.2)
    >>> round(float(e_s), 4)
    0.1372
    """
    scatter = _check_scattering(mu_particles, mu_bottom)
    n_rel = float(n2) / float(n1)
    r_e = hemispherical_reflectance(n1, n2)
    r_i = diffuse_internal_reflectance(n1, n2)
    if entering is None:
        entering = (np.asarray(E_perp_S) + np.asarray(E_par_S)) * (1.0 - r_e)
    inside = scatter * np.asarray(entering, dtype=float) / (1.0 - scatter * r_i)
    r_perp, r_par = fresnel_reflectance(theta, n1, n2)
    return _emerging(E_perp_S, E_par_S, r_perp, r_par, 0.5 * inside / n_rel**2)


def diffuse_internal_reflectance(n1: float = N_AIR, n2: float = N_WATER) -> float:
    """Fraction of isotropic radiance inside the water that the surface sends back down [-].

    ``r_i = 1 - (1 - r_e) / n^2`` with the hemispherical reflectance ``r_e`` from outside and
    ``n = n2 / n1`` (reciprocity; total internal reflection included).

    Examples
    --------
    >>> round(diffuse_internal_reflectance(), 4)
    0.4746
    """
    n_rel = float(n2) / float(n1)
    return float(1.0 - (1.0 - hemispherical_reflectance(n1, n2)) / n_rel**2)


def single_pass_mu(
    mu_particles: ArrayLike, mu_bottom: ArrayLike, n1: float = N_AIR, n2: float = N_WATER
) -> tuple[Array, Array]:
    """Single-pass ``mu`` of measured returned fractions, for :func:`reflected_energy_refined`.

    A returned fraction ``M`` measured below the surface (upwelling flux over entering flux)
    already sums the internal reflections: ``M = A / (1 - A r_i)`` for the single-pass
    ``A`` (:func:`diffuse_internal_reflectance`), which may exceed 1 over a bright bottom.
    This inverts it, ``A = M / (1 + M r_i)``, and scales ``mu_particles`` and ``mu_bottom``
    alike.

    Examples
    --------
    >>> p, b = single_pass_mu(0.2, 0.1)
    >>> total = float(p + b)
    >>> round(total / (1 - total * diffuse_internal_reflectance()), 12)
    0.3
    """
    mu_p, mu_b = np.asarray(mu_particles, dtype=float), np.asarray(mu_bottom, dtype=float)
    if not (
        np.all(np.isfinite(mu_p)) and np.all(np.isfinite(mu_b)) and np.all(mu_p >= 0) and np.all(mu_b >= 0)
    ):
        raise ValueError(f"measured mu must be finite and >= 0, got {mu_particles!r}, {mu_bottom!r}")
    scale = 1.0 / (1.0 + (mu_p + mu_b) * diffuse_internal_reflectance(n1, n2))
    _check_scattering(mu_p * scale, mu_b * scale)
    return mu_p * scale, mu_b * scale
