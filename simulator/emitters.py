"""Polarized environment emitters for Mitsuba 3, registered from Python.

Every built-in Mitsuba emitter is unpolarized. The two plugins here return a
Mueller matrix whose first column is the emitted Stokes vector, expressed in
``mi.mueller.stokes_basis(travel)`` where ``travel`` is the direction the
light travels (from the sky towards the scene):

``polarized_sky`` (also registered as ``rayleigh_sky``)
    A clear sky: the radiance of one of :data:`polarwater_simulator.sky.SKY_MODELS`
    (default the CIE standard clear sky) with one of the polarization patterns of
    :mod:`polarwater_simulator.sky_polarization` on top (default eq
    ``rayleigh_scattering``, the field perpendicular to the scattering plane),
    importance-sampled from a tabulated luminance map.
``polarized_source``
    Uniform radiance with a set degree and angle of polarization.

World frame: ``up`` (default +z) is the zenith.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import drjit as dr
import mitsuba as mi
import numpy as np
from polarwater_simulator import sky, sky_polarization

SAMPLING_RESOLUTION = (64, 128)  # (zenith rows, azimuth columns) of the luminance table
BOUNDING_RADIUS = 1.0e4  # [m] radius of the disk that sample_ray emits from
MIN_NORM = 1e-9


def _interp_regular(x: Any, start: float, step: float, table: tuple[float, ...]) -> Any:
    """Linear interpolation in a table sampled at ``start + k step``, clamped at its ends (drjit)."""
    values = mi.Float(np.asarray(table, dtype=np.float32))
    last = len(table) - 1

    def one(v: Any) -> Any:
        position = dr.clip((v - start) * (1.0 / step), 0.0, float(last))
        index = dr.minimum(mi.UInt32(dr.floor(position)), last - 1)
        t = position - mi.Float(index)
        return dr.lerp(dr.gather(mi.Float, values, index), dr.gather(mi.Float, values, index + 1), t)

    if dr.depth_v(x) > 1:  # a spectrum: one lane per wavelength
        return type(x)(*(one(x[k]) for k in range(len(x))))
    return one(x)


def _xp() -> SimpleNamespace:
    xp = SimpleNamespace(exp=dr.exp, maximum=dr.maximum, where=dr.select, sqrt=dr.safe_sqrt, cos=dr.cos)
    xp.acos, xp.interp_regular = dr.safe_acos, _interp_regular
    return xp


def _get(props: mi.Properties, name: str, default: Any) -> Any:
    value: Any = props.get(name, default)
    return value


def _vector(props: mi.Properties, name: str, default: tuple[float, float, float]) -> np.ndarray:
    value = np.asarray(_get(props, name, default), dtype=float).reshape(3)
    norm = np.linalg.norm(value)
    if not np.isfinite(norm) or norm == 0:
        raise ValueError(f"{name} must be a non-zero 3-vector, got {value.tolist()}")
    return value / norm


def _vec3(value: np.ndarray) -> mi.Vector3f:
    return mi.Vector3f(float(value[0]), float(value[1]), float(value[2]))


def _unit_float(props: mi.Properties, name: str, default: float) -> float:
    value = float(_get(props, name, default))
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must lie in [0, 1], got {value}")
    return value


def polarized_spectrum(radiance: Any, dop: Any, e_field: mi.Vector3f, travel: mi.Vector3f) -> Any:
    """Mueller matrix whose first column is linearly polarized light.

    ``radiance`` is the per-wavelength S0, ``dop`` the degree of linear
    polarization, ``e_field`` the oscillation direction of the polarized part.
    With ``c, s`` the field's components on Mitsuba's Stokes basis
    ``x = stokes_basis(travel)`` and ``y = travel x x``, the angle of
    polarization chi gives ``cos 2chi = (c^2 - s^2) / (c^2 + s^2)`` and
    ``sin 2chi = 2cs / (c^2 + s^2)``: no trigonometry on the hot path.
    """
    if not mi.is_polarized:
        return radiance
    basis_x = mi.mueller.stokes_basis(travel)
    c = dr.dot(e_field, basis_x)
    s = dr.dot(e_field, dr.cross(travel, basis_x))
    norm2 = c * c + s * s
    scale = dr.select(norm2 > MIN_NORM, dop / norm2, 0.0)
    spec = mi.mueller.depolarizer(radiance)
    spec[1, 0] = radiance * ((c * c - s * s) * scale)
    spec[2, 0] = radiance * ((2.0 * c * s) * scale)
    return spec


class _Environment(mi.Emitter):
    """Shared parts of an infinitely distant emitter."""

    def __init__(self, props: mi.Properties) -> None:
        super().__init__(props)
        self.m_flags = mi.EmitterFlags.Infinite | mi.EmitterFlags.SpatiallyVarying

    # -- subclasses provide these three ---------------------------------
    def stokes(self, direction: Any, wavelengths: Any, active: Any) -> Any:
        raise NotImplementedError

    def sample_dir(self, sample: Any) -> tuple[Any, Any]:
        raise NotImplementedError

    def pdf_dir(self, direction: Any) -> Any:
        raise NotImplementedError

    # -- the mi.Emitter interface ----------------------------------------
    def eval(self, si: Any, active: Any = True) -> Any:
        return self.stokes(-si.wi, si.wavelengths, active)

    def eval_direction(self, it: Any, ds: Any, active: Any = True) -> Any:
        return self.stokes(ds.d, it.wavelengths, active)

    def sample_direction(self, it: Any, sample: Any, active: Any = True) -> Any:
        d, pdf = self.sample_dir(sample)
        dist = 2.0 * dr.maximum(BOUNDING_RADIUS, dr.norm(it.p))
        ds: Any = dr.zeros(mi.DirectionSample3f)
        ds.p = dr.fma(d, dist, it.p)
        ds.n = -d
        ds.uv = sample
        ds.time = it.time
        ds.pdf = pdf
        ds.delta = mi.Bool(False)
        ds.emitter = mi.EmitterPtr(self)
        ds.d = d
        ds.dist = dist
        ok = active & (pdf > 0)
        weight = self.stokes(d, it.wavelengths, ok) / dr.select(ok, pdf, 1.0)
        return ds, dr.select(ok, weight, 0.0)

    def pdf_direction(self, it: Any, ds: Any, active: Any = True) -> Any:
        return dr.select(active, self.pdf_dir(ds.d), 0.0)

    def sample_wavelengths(self, si: Any, sample: Any, active: Any = True) -> Any:
        shifted: Any = mi.sample_shifted(sample)  # one sample per wavelength of the spectral variant
        wavelengths, weight = mi.sample_rgb_spectrum(shifted)
        return wavelengths, mi.mueller.depolarizer(
            mi.UnpolarizedSpectrum(weight)
        ) if mi.is_polarized else weight

    def sample_ray(self, time: Any, sample1: Any, sample2: Any, sample3: Any, active: Any = True) -> Any:
        shifted: Any = mi.sample_shifted(sample1)
        wavelengths, spectral_weight = mi.sample_rgb_spectrum(shifted)
        d, pdf = self.sample_dir(sample3)
        disk = mi.warp.square_to_uniform_disk_concentric(sample2) * BOUNDING_RADIUS
        origin = mi.Point3f(d * BOUNDING_RADIUS + mi.Frame3f(-d).to_world(mi.Vector3f(disk.x, disk.y, 0.0)))
        ok = active & (pdf > 0)
        scale = spectral_weight * (dr.pi * BOUNDING_RADIUS**2) / dr.select(ok, pdf, 1.0)
        weight = self.stokes(d, wavelengths, ok) * mi.UnpolarizedSpectrum(dr.select(ok, scale, 0.0))
        return mi.Ray3f(origin, -d, time, wavelengths), weight

    def sample_position(self, time: Any, sample: Any, active: Any = True) -> Any:
        return dr.zeros(mi.PositionSample3f), dr.full(mi.Float, dr.nan)

    def pdf_position(self, ps: Any, active: Any = True) -> Any:
        return mi.Float(0.0)

    def bbox(self) -> mi.ScalarBoundingBox3f:
        return mi.ScalarBoundingBox3f()

    def traverse(self, callback: Any) -> None:
        pass

    def parameters_changed(self, keys: Any = None) -> None:
        pass


class PolarizedSky(_Environment):
    """Polarized clear sky (plugin ``polarized_sky``, alias ``rayleigh_sky``).

    Properties
    ----------
    sun_direction : vector
        Direction from the scene towards the sun (world frame).
    up : vector
        Zenith direction, default (0, 0, 1).
    model : str
        Radiance model of :data:`polarwater_simulator.sky.SKY_MODELS` (``"cie_clear"``).
    polarization : str
        Pattern of :data:`polarwater_simulator.sky_polarization.POLARIZATION_MODELS` (``"rayleigh"``).
    neutral_point_separation_deg : float
        Babinet-Brewster separation of the ``"berry"`` pattern [deg] (30).
    eta_max : float
        Maximum degree of polarization of eq ``rayleigh_scattering`` (0.8).
    scale : float
        Zenith radiance at 550 nm (1.0).
    tau_550 : float
        Rayleigh optical depth at 550 nm (0.0966).
    spectrum : str
        ``"rayleigh"`` (blue sky, black-body sun) or ``"flat"``.
    cie_type : int
        CIE standard general sky of the ``"cie_general"`` model, 1 to 15 (12).
    turbidity : float
        Turbidity of the ``"preetham"`` colour, 2 to 10 (4).
    colour : str
        Colour model of ``"cie_general"``, :data:`polarwater_simulator.sky.SKY_COLOURS` (``"preetham"``).
    cloud_polarization : str
        :data:`polarwater_simulator.sky_polarization.CLOUD_DEPOLARIZATION` (``"hegedus2007"``): the
        ``"cie_general"`` model lowers ``eta_max`` by its type's cloud share (eq ``cloudy_eta_max``).

    Sampling draws directions from a tabulated map of the 550 nm radiance
    times ``sin(theta)`` over the upper hemisphere (bilinear, Mitsuba's
    ``Hierarchical2D0``, as its ``envmap`` uses), so the estimator's weight
    stays near constant.
    """

    def __init__(self, props: mi.Properties) -> None:
        super().__init__(props)
        self.up = _vector(props, "up", (0.0, 0.0, 1.0))
        self.sun = _vector(props, "sun_direction", (0.0, 0.0, 1.0))
        self.eta_max = _unit_float(props, "eta_max", 0.8)
        self.scale = float(_get(props, "scale", 1.0))
        self.tau_550 = float(_get(props, "tau_550", sky.TAU_550))
        self.spectrum = sky.validate_spectrum(str(_get(props, "spectrum", sky.DEFAULT_SPECTRUM)))
        self.model = sky.validate_model(str(_get(props, "model", sky.DEFAULT_MODEL)))
        self.polarization = sky_polarization.validate_polarization(
            str(_get(props, "polarization", sky_polarization.DEFAULT_POLARIZATION))
        )
        self.separation_deg = float(
            _get(props, "neutral_point_separation_deg", sky_polarization.NEUTRAL_POINT_SEPARATION_DEG)
        )
        if self.scale < 0 or self.tau_550 <= 0:
            raise ValueError("scale must be >= 0 and tau_550 > 0")
        self.options = sky.SkyOptions(
            int(_get(props, "cie_type", sky.DEFAULT_OPTIONS.cie_type)),
            float(_get(props, "turbidity", sky.DEFAULT_OPTIONS.turbidity)),
            str(_get(props, "colour", sky.DEFAULT_OPTIONS.colour)),
        )
        cloud = self.options.cloud_fraction if self.model == "cie_general" else 0.0
        self.cloud_polarization = str(
            _get(props, "cloud_polarization", sky_polarization.DEFAULT_CLOUD_DEPOLARIZATION)
        )
        self.eta_max = sky_polarization.cloudy_eta_max(self.eta_max, cloud, self.cloud_polarization)
        self.cos_sun = float(np.dot(self.up, self.sun))
        self.frame = mi.Frame3f(_vec3(self.up))
        self.sun_local = self._local_to_world().T @ self.sun
        sky_polarization.neutral_points(self.sun_local, self.separation_deg)  # checks the separation
        self.warp = mi.Hierarchical2D0(self._luminance_table(), normalize=True)

    def _luminance_table(self) -> np.ndarray:
        rows, cols = SAMPLING_RESOLUTION
        theta = np.linspace(0.0, 0.5 * np.pi, rows)
        phi = np.linspace(0.0, 2.0 * np.pi, cols)
        t, p = np.meshgrid(theta, phi, indexing="ij")
        local = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)
        world = local @ self._local_to_world().T
        cos_gamma = world @ self.sun
        lum = sky.sky_radiance(
            np.maximum(np.cos(t), 1e-3),
            cos_gamma,
            self.cos_sun,
            scale=1.0,
            tau_550=self.tau_550,
            spectrum=self.spectrum,
            model=self.model,
            options=self.options,
        )
        return np.ascontiguousarray((lum * np.sin(t) + 1e-6 * np.sin(t)).astype(np.float32))

    def _local_to_world(self) -> np.ndarray:
        f = self.frame
        return np.array(
            [[f.s.x[0], f.t.x[0], f.n.x[0]], [f.s.y[0], f.t.y[0], f.n.y[0]], [f.s.z[0], f.t.z[0], f.n.z[0]]],
            dtype=float,
        )

    def stokes(self, direction: Any, wavelengths: Any, active: Any) -> Any:
        """Mueller matrix whose first column is the Stokes vector arriving from ``direction``."""
        sun = _vec3(self.sun)
        cos_view = dr.dot(direction, _vec3(self.up))
        cos_gamma = dr.clip(dr.dot(direction, sun), -1.0, 1.0)
        radiance = sky.sky_radiance(
            cos_view,
            cos_gamma,
            self.cos_sun,
            wavelengths,
            self.scale,
            self.tau_550,
            self.spectrum,
            _xp(),
            self.model,
            self.options,
        )
        radiance = mi.UnpolarizedSpectrum(dr.select(active, radiance, 0.0))
        local = self.frame.to_local(direction)
        pattern = sky_polarization.POLARIZATION_MODELS[self.polarization]
        dop, field = pattern(
            local.x, local.y, local.z, self.sun_local, self.eta_max, self.separation_deg, _xp()
        )
        e_field = self.frame.to_world(mi.Vector3f(field[0], field[1], field[2]))
        return polarized_spectrum(radiance, dop, e_field, -direction)

    def sample_dir(self, sample: Any) -> tuple[Any, Any]:
        """Sample a direction towards the sky from the luminance table; returns it and its pdf [1/sr]."""
        square: Any = mi.Vector2f(sample)
        uv, pdf = self.warp.sample(square)
        theta, phi = uv.y * (0.5 * dr.pi), uv.x * (2.0 * dr.pi)
        sin_t, cos_t = dr.sincos(theta)
        sin_p, cos_p = dr.sincos(phi)
        d = self.frame.to_world(mi.Vector3f(sin_t * cos_p, sin_t * sin_p, cos_t))
        return d, pdf / (dr.maximum(sin_t, 1e-7) * dr.pi * dr.pi)

    def pdf_dir(self, direction: Any) -> Any:
        """Solid-angle density of :meth:`sample_dir` [1/sr]."""
        local = self.frame.to_local(direction)
        cos_t = dr.clip(local.z, -1.0, 1.0)
        theta = dr.acos(cos_t)
        phi = dr.atan2(local.y, local.x)
        phi = dr.select(phi < 0, phi + 2.0 * dr.pi, phi)
        uv: Any = mi.Vector2f(phi / (2.0 * dr.pi), theta / (0.5 * dr.pi))
        sin_t = dr.safe_sqrt(1.0 - cos_t * cos_t)
        pdf = self.warp.eval(uv) / (dr.maximum(sin_t, 1e-7) * dr.pi * dr.pi)
        return dr.select(cos_t > 0, pdf, 0.0)

    def to_string(self) -> str:
        """Describe the emitter."""
        return (
            f"PolarizedSky[sun_direction={self.sun.tolist()}, model={self.model!r}, options={self.options}, "
            f"polarization={self.polarization!r}, eta_max={self.eta_max}, scale={self.scale}, "
            f"spectrum={self.spectrum!r}]"
        )


class PolarizedSource(_Environment):
    """Uniform, partially linearly polarized environment (plugin ``polarized_source``).

    Properties
    ----------
    radiance : float
        Spectrally flat total radiance S0 (1.0).
    dop : float
        Degree of linear polarization in [0, 1] (0).
    axis : vector
        World direction whose projection, perpendicular to the direction the
        light travels, is the reference field direction (default (0, 1, 0)).
    angle : float
        Angle of polarization from that reference, counter-clockwise about the
        travel direction [deg] (0).
    """

    def __init__(self, props: mi.Properties) -> None:
        super().__init__(props)
        self.radiance = float(_get(props, "radiance", 1.0))
        self.dop = _unit_float(props, "dop", 0.0)
        self.axis = _vector(props, "axis", (0.0, 1.0, 0.0))
        self.angle = float(np.radians(float(_get(props, "angle", 0.0))))
        if self.radiance < 0:
            raise ValueError(f"radiance must be >= 0, got {self.radiance}")

    def stokes(self, direction: Any, wavelengths: Any, active: Any) -> Any:
        """Mueller matrix whose first column is the Stokes vector arriving from ``direction``."""
        travel = -direction
        axis = _vec3(self.axis)
        ref = dr.normalize(axis - travel * dr.dot(axis, travel))
        field = ref * np.cos(self.angle) + dr.cross(travel, ref) * np.sin(self.angle)
        radiance = mi.UnpolarizedSpectrum(dr.select(active, self.radiance, 0.0))
        return polarized_spectrum(radiance, self.dop, field, travel)

    def sample_dir(self, sample: Any) -> tuple[Any, Any]:
        """Sample a uniform direction on the sphere; returns it and its pdf [1/sr]."""
        return mi.warp.square_to_uniform_sphere(sample), mi.Float(0.25 / dr.pi)

    def pdf_dir(self, direction: Any) -> Any:
        """Solid-angle density of :meth:`sample_dir` [1/sr]."""
        return dr.full(mi.Float, 0.25 / dr.pi, dr.width(direction))

    def to_string(self) -> str:
        """Describe the emitter."""
        return f"PolarizedSource[radiance={self.radiance}, dop={self.dop}, axis={self.axis.tolist()}]"


RayleighSky = PolarizedSky  # the former name


def register() -> None:
    """Register ``polarized_sky`` (alias ``rayleigh_sky``) and ``polarized_source`` for this variant."""
    mi.register_emitter("polarized_sky", lambda props: PolarizedSky(props))
    mi.register_emitter("rayleigh_sky", lambda props: PolarizedSky(props))
    mi.register_emitter("polarized_source", lambda props: PolarizedSource(props))
