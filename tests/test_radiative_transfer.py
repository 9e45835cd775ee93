"""The adding-doubling slab model against closed forms and conservation laws."""

import numpy as np
import pytest
from polarwater_simulator import physics
from polarwater_simulator import radiative_transfer as rt
from polarwater_simulator.water_slab import WaterSlab
from scipy import integrate, special

THETA = np.radians([0.0, 20.0, 45.0, 70.0, 85.0])


def test_albedo_zero_without_interface_is_single_pass_attenuation():
    # absorbing layer, Lambertian bottom, n = 1: L_up(mu) = 2 rho E_3(tau) exp(-tau / mu)
    tau, rho = 0.7, 0.4
    up = rt.upwelling_radiance(WaterSlab(tau, 0.0, rho, ior=1.0), THETA)
    expected = 2 * rho * special.expn(3, tau) * np.exp(-tau / np.cos(THETA))
    # spline over the exit nodes: 1e-5 up to 70 deg; 3e-4 at 85 deg, where exp(-tau/mu) is steep (n = 1 only)
    np.testing.assert_allclose(up[:-1], expected[:-1], rtol=1e-5)
    np.testing.assert_allclose(up[-1], expected[-1], rtol=5e-4)


def test_albedo_zero_under_fresnel_surface_matches_interreflection_series():
    # B = rho/pi * bottom irradiance; B = 2 rho a / (1 - 2 rho b), with the refracted sky (a)
    # and the internally reflected return (b), integrated independently by scipy.quad
    tau, rho, n = 0.4, 0.5, 1.333
    mu_c = np.sqrt(1 - 1 / n**2)

    def sky(mu):
        theta_air = np.arcsin(min(n * np.sqrt(1 - mu * mu), 1.0))
        return n**2 * float(rt.unpolarized_transmittance(theta_air, n)) * mu * np.exp(-tau / mu)

    a = integrate.quad(sky, mu_c, 1.0, limit=200)[0]
    b = integrate.quad(
        lambda m: float(rt.internal_reflectance(m, n)) * m * np.exp(-2 * tau / m),
        0,
        1,
        points=[mu_c],
        limit=200,
    )[0]
    bottom = 2 * rho * a / (1 - 2 * rho * b)
    up = rt.upwelling_radiance(WaterSlab(tau, 0.0, rho, ior=n), THETA)
    mu_w = np.cos(physics.snell(THETA, 1.0, n))
    np.testing.assert_allclose(up, bottom * np.exp(-tau / mu_w), rtol=1e-4)


def test_weak_scattering_is_single_scattering():
    # isotropic single scattering of diffuse light:
    # (omega/2) int mu'/(mu+mu') (1 - e^{-tau(1/mu+1/mu')}) dmu'
    omega, tau = 1e-4, 0.5
    up = rt.upwelling_radiance(WaterSlab(tau, omega, 0.0, ior=1.0), THETA)
    mu = np.cos(THETA)

    def single(u):
        return (
            0.5
            * omega
            * integrate.quad(lambda m: m / (u + m) * (1 - np.exp(-tau * (1 / u + 1 / m))), 0, 1)[0]
        )

    expected = [single(u) for u in mu]
    np.testing.assert_allclose(up, expected, rtol=1e-3)


@pytest.mark.parametrize("g", [0.0, 0.6])
def test_lossless_puddle_returns_everything_that_entered(g):
    slab = WaterSlab(2.0, 1.0, 1.0, g=g)
    fields = rt.solve(slab)
    left = fields.flux(fields.up * (1 - rt.internal_reflectance(fields.q.mu, slab.ior)))
    assert left / fields.flux(fields.entering) == pytest.approx(1.0, abs=2e-5)
    # with some absorption the puddle must return less
    lossy = rt.solve(WaterSlab(2.0, 0.9, 1.0, g=g))
    assert lossy.flux(lossy.up) < 0.95 * fields.flux(fields.up)


def test_entering_flux_obeys_n_squared_law():
    fields = rt.solve(WaterSlab(0.0, 0.0, 0.0))
    assert fields.flux(fields.entering) == pytest.approx(
        1 - physics.hemispherical_reflectance(1.0, 1.333), rel=1e-4
    )


def test_reflected_energy_of_clear_water_over_black_bottom_is_fresnel():
    e_s, e_p = rt.reflected_energy_slab(0.9, 0.1, THETA, WaterSlab(1.0, 0.0, 0.0))
    r_s, r_p = physics.fresnel_reflectance(THETA)
    np.testing.assert_allclose(e_s, 0.9 * r_s, atol=1e-15)
    np.testing.assert_allclose(e_p, 0.1 * r_p, atol=1e-15)


def test_returned_fraction_falls_with_sensor_depth_only_slightly_near_the_surface():
    slab = WaterSlab(1.0, 0.95, 0.3)
    top, deeper = rt.returned_fraction(slab), rt.returned_fraction(slab, sensor_depth=0.05)
    assert deeper != top and abs(deeper - top) < 0.05 * top


def test_hg_phase_is_normalized_and_bad_inputs_are_rejected():
    mu, w = np.polynomial.legendre.leggauss(96)
    for mu_in in (-0.9, 0.1, 0.8):
        assert 0.5 * np.sum(w * rt.azimuthal_phase(mu, mu_in, 0.7)) == pytest.approx(1.0, rel=2e-3)
    with pytest.raises(ValueError, match="albedo"):
        WaterSlab(1.0, 1.5, 0.0)
    with pytest.raises(ValueError, match="optical_depth"):
        WaterSlab(-1.0, 0.5, 0.0)
    with pytest.raises(ValueError, match="sensor_depth"):
        rt.solve(WaterSlab(1.0, 0.5, 0.0), sensor_depth=2.0)
