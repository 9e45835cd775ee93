"""The typed scene schema: what a YAML scene file may say, and its allowed ranges.

A scene file describes the world (ground, puddles, objects), the sky, the
polarized stereo rig and the drive; it says nothing about how it is rendered
beyond spp and the seed. Unknown keys and out-of-range values are errors that
name the key path, e.g. ``puddles.diameter_m: ...``.

Every number must be finite (no ``.nan`` or ``.inf``) and lie in a physical
range: the principal point inside the image, a field of view between 1 and
170 degrees, ranges ``{min, max}`` within the bounds of their key, a drive
that stays on the modelled ground. Errors are
:class:`~polarwater_detector.errors.ConfigError` (one line: file, key path,
what is allowed); a value set by a command-line option is blamed on the option.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal, TypeAlias

from polarwater_detector.errors import ConfigError
from polarwater_detector.fileio import load_yaml_text, read_text
from polarwater_detector.intrinsics import (
    ZED_BASELINE_M,
    ZED_FOCAL_PX,
    ZED_HEIGHT,
    ZED_HEIGHT_M,
    ZED_WIDTH,
    Intrinsics,
)
from polarwater_detector.layout import (
    DEFAULT_IMAGE_FORMAT,
    DOFP_LAYERS,
    DRIVE_FPS,
    GUIDE_LAYERS,
    LOADER_HISTORY,
    STOKES_PRECISIONS,
    SequenceLayout,
)
from polarwater_simulator import illumination, sediments, sky, sky_polarization
from polarwater_simulator.camera import StereoRig
from polarwater_simulator.dofp import ANGLES_DEG, DEFAULT_EXTINCTION_RATIO, IMX250_PATTERN, DofpSensor
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    SerializerFunctionWrapHandler,
    Tag,
    ValidationError,
    field_validator,
    model_serializer,
    model_validator,
)

Fraction = Annotated[float, Field(ge=0.0, le=1.0)]

MAX_FOV_DEG, MIN_FOV_DEG = 170.0, 1.0
"""Horizontal field of view allowed for ``camera.focal_px`` [deg]."""

ROAD_BEHIND_START_M = 20.0  # the ground extends this far behind drive.start_m [m]


def names_of(registry: Iterable[str]) -> Any:
    """The ``Literal`` of a registry's names, so that the schema spells none of them itself.

    >>> names_of({"a": 1, "b": 2}) == Literal["a", "b"]
    True
    """
    return Literal[tuple(registry)]


if TYPE_CHECKING:  # the names are known when the registries are imported, not to mypy
    SkyModelName: TypeAlias = str
    SkyPolarizationName: TypeAlias = str
    SkySpectrumName: TypeAlias = str
    SkyColourName: TypeAlias = str
    CloudPolarizationName: TypeAlias = str
    CloudDiffuseName: TypeAlias = str
    SedimentName: TypeAlias = str
else:
    SkyModelName = names_of(sky.SKY_MODELS)
    SkyPolarizationName = names_of(sky_polarization.POLARIZATION_MODELS)
    SkySpectrumName = names_of(sky.SKY_SPECTRA)
    SkyColourName = names_of(sky.SKY_COLOURS)
    CloudPolarizationName = names_of(sky_polarization.CLOUD_DEPOLARIZATION)
    CloudDiffuseName = names_of(illumination.CLOUD_DIFFUSE)
    SedimentName = names_of(sediments.SEDIMENTS)


class Strict(BaseModel):
    """Unknown keys are errors, values are frozen, and no float may be NaN or infinite."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Range(Strict):
    """A closed interval [min, max], within the ``bounds`` of its key."""

    bounds: ClassVar[tuple[float, float]] = (-math.inf, math.inf)
    min: float
    max: float

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if self.min > self.max:
            raise ValueError(f"min ({self.min}) must be <= max ({self.max})")
        low, high = self.bounds
        if self.min < low or self.max > high:
            raise ValueError(f"{{min, max}} must lie in [{low:g}, {high:g}], got [{self.min}, {self.max}]")
        return self


class DiameterRange(Range):
    """Puddle diameters [m]."""

    bounds = (0.1, 20.0)


class DistanceRange(Range):
    """Puddle distances ahead of the first rig position [m]."""

    bounds = (1.0, 1000.0)


class LateralRange(Range):
    """Lateral offsets, left positive [m]."""

    bounds = (-50.0, 50.0)


class DepthRange(Range):
    """Puddle depths [m]."""

    bounds = (0.005, 0.1)


class OffsetRange(Range):
    """Offsets of trees beyond the road edge [m]."""

    bounds = (0.0, 50.0)


class SunAngles(Strict):
    """The sun by its zenith and compass azimuth [deg]."""

    zenith_deg: Annotated[float, Field(ge=0.0, le=89.0)] = 35.0
    azimuth_deg: Annotated[float, Field(ge=-360.0, le=360.0)] = 0.0


class SunSite(Strict):
    """The sun of a site and time (pvlib's solar position)."""

    latitude_deg: Annotated[float, Field(ge=-90.0, le=90.0)]
    longitude_deg: Annotated[float, Field(ge=-180.0, le=360.0)]
    time_utc: str

    @field_validator("time_utc", mode="before")
    @classmethod
    def _iso_time(cls, value: Any) -> Any:
        if isinstance(value, datetime):  # YAML reads an unquoted timestamp as a datetime
            return value.isoformat()
        if isinstance(value, str):
            try:
                datetime.fromisoformat(value)
            except ValueError:
                raise ValueError(
                    f"expected an ISO 8601 time (2016-06-21T02:00:00+00:00), got {value!r}"
                ) from None
        return value


def _sun_kind(value: Any) -> str:
    """``SunSite`` when the mapping names a site or a time, else ``SunAngles``."""
    keys = value.keys() if isinstance(value, dict) else vars(value) if isinstance(value, BaseModel) else ()
    return "SunSite" if {"latitude_deg", "longitude_deg", "time_utc"} & set(keys) else "SunAngles"


class SkyConfig(Strict):
    """The sky: sun position, radiance model, polarization pattern, spectrum and light levels.

    ``model`` names a radiance model of :data:`polarwater_simulator.sky.SKY_MODELS`;
    ``polarization`` a pattern of :data:`polarwater_simulator.sky_polarization.POLARIZATION_MODELS`
    (the Berry pattern's neutral points are ``neutral_point_separation_deg`` apart); ``spectrum``
    one of :data:`polarwater_simulator.sky.SKY_SPECTRA`. The allowed names are those registries'
    keys, read when this module is imported (:func:`names_of`).

    ``cie_general`` is the CIE standard general sky ``cie_type``, 1-15 from overcast to clear,
    coloured by ``colour`` (``preetham`` with ``turbidity`` 2-10, or ``single_scattering``), its
    degree of polarization lowered under cloud by ``cloud_polarization`` (``hegedus2007`` or
    ``none``), and the sun's share of the light lowered under cloud by ``cloud_diffuse``
    (:data:`polarwater_simulator.illumination.CLOUD_DIFFUSE`: ``none`` keeps ``diffuse_fraction``,
    ``kasten_czeplak1980`` raises it with the type's cover, to 1 under overcast); these five keys
    need ``cie_general``, and the record leaves them out for the other models.
    """

    sun: Annotated[
        Annotated[SunAngles, Tag("SunAngles")] | Annotated[SunSite, Tag("SunSite")],
        Discriminator(_sun_kind),
    ] = SunAngles()
    model: SkyModelName = sky.DEFAULT_MODEL
    cie_type: Annotated[int, Field(ge=1, le=15)] = 12
    turbidity: Annotated[float, Field(ge=2.0, le=10.0)] = 4.0
    colour: SkyColourName = sky.DEFAULT_OPTIONS.colour
    cloud_polarization: CloudPolarizationName = sky_polarization.DEFAULT_CLOUD_DEPOLARIZATION
    cloud_diffuse: CloudDiffuseName = "none"
    polarization: SkyPolarizationName = sky_polarization.DEFAULT_POLARIZATION
    neutral_point_separation_deg: Annotated[float, Field(ge=0.0, le=90.0)] = (
        sky_polarization.NEUTRAL_POINT_SEPARATION_DEG
    )
    eta_max: Fraction = 0.8
    spectrum: SkySpectrumName = sky.DEFAULT_SPECTRUM
    diffuse_fraction: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.15
    tau_550: Annotated[float, Field(gt=0.0, le=2.0)] = 0.0966
    heading_deg: Annotated[float, Field(ge=-360.0, le=360.0)] = 0.0

    GENERAL_KEYS: ClassVar[tuple[str, ...]] = (
        "cie_type",
        "turbidity",
        "colour",
        "cloud_polarization",
        "cloud_diffuse",
    )

    @model_validator(mode="after")
    def _general_keys(self) -> SkyConfig:
        given = [key for key in self.GENERAL_KEYS if key in self.model_fields_set]
        if given and self.model != "cie_general":
            raise ValueError(f"{', '.join(given)} need model: cie_general (got model: {self.model})")
        return self

    @model_serializer(mode="wrap")
    def _general_record(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        record = handler(self)
        if self.model != "cie_general":  # the record of a cie_clear or rayleigh sky keeps its bytes
            for key in self.GENERAL_KEYS:
                record.pop(key, None)
        return record

    def options(self) -> sky.SkyOptions:
        """The ``cie_general`` model's :class:`polarwater_simulator.sky.SkyOptions`."""
        return sky.SkyOptions(self.cie_type, self.turbidity, self.colour)

    def diffuse_share(self) -> float:
        """The sky's share of the global light: ``diffuse_fraction``, raised by cloud (``cloud_diffuse``).

        See :func:`polarwater_simulator.illumination.cloudy_diffuse_fraction`; a sky other than
        ``cie_general`` has no cloud.
        """
        cloud = self.options().cloud_fraction if self.model == "cie_general" else 0.0
        return illumination.cloudy_diffuse_fraction(self.diffuse_fraction, cloud, self.cloud_diffuse)


class DofpConfig(Strict):
    """A division-of-focal-plane polarization sensor in each view (:mod:`polarwater_simulator.dofp`).

    ``pattern`` is the 2x2 order of the micro-polarizer angles [deg] (row 0, then row 1; the
    four of 0, 45, 90, 135 in some order; Sony IMX250's as polanalyser documents it by
    default); ``extinction_ratio`` [-] is one value or, for the colour sensor, one per R, G, B
    band; ``angle_sigma_deg`` the per-pixel angle defects [deg]; ``crosstalk`` the fraction of
    a pixel's signal from its 4-neighbours [-]; ``colour`` the IMX250MYR-like colour sensor
    (RGGB over 2x2 super-pixels) instead of the mono IMX250MZR; ``transmittance`` the sum of
    the principal transmittances [-]; ``full_well_e`` and ``read_noise_e`` [e-], ``adc_bits``
    [bit]; ``noise`` shot and read noise on; ``pixel_pitch_um`` the pixel pitch [um] (recorded;
    the intrinsics are in pixels). :data:`DOFP_PRESETS` holds IMX250-like cameras.
    """

    pattern: tuple[tuple[float, float], tuple[float, float]] = IMX250_PATTERN
    extinction_ratio: (
        Annotated[float, Field(ge=1.0, le=1e6)]
        | tuple[
            Annotated[float, Field(ge=1.0, le=1e6)],
            Annotated[float, Field(ge=1.0, le=1e6)],
            Annotated[float, Field(ge=1.0, le=1e6)],
        ]
    ) = DEFAULT_EXTINCTION_RATIO
    angle_sigma_deg: Annotated[float, Field(ge=0.0, le=10.0)] = 0.0
    crosstalk: Annotated[float, Field(ge=0.0, le=0.5)] = 0.0
    colour: bool = False
    transmittance: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    full_well_e: Annotated[float, Field(ge=100.0, le=1e7)] = 10000.0
    read_noise_e: Annotated[float, Field(ge=0.0, le=1000.0)] = 2.5
    adc_bits: Annotated[int, Field(ge=8, le=16)] = 12
    noise: bool = True
    pixel_pitch_um: Annotated[float, Field(gt=0.0, le=100.0)] = 3.45

    @model_validator(mode="after")
    def _sensor(self) -> DofpConfig:
        if sorted(a for row in self.pattern for a in row) != list(ANGLES_DEG):
            raise ValueError(
                f"pattern must hold the angles {list(ANGLES_DEG)} in some order, got {self.pattern}"
            )
        if isinstance(self.extinction_ratio, tuple) and not self.colour:
            raise ValueError("extinction_ratio: one value per R, G, B band needs colour: true")
        return self

    def sensor(self) -> DofpSensor:
        """The sensor model's parameters (:class:`polarwater_simulator.dofp.DofpSensor`)."""
        return DofpSensor(
            pattern=self.pattern,
            extinction_ratio=self.extinction_ratio,
            transmittance=self.transmittance,
            angle_sigma_deg=self.angle_sigma_deg,
            crosstalk=self.crosstalk,
            colour=self.colour,
            full_well_e=self.full_well_e,
            read_noise_e=self.read_noise_e,
            adc_bits=self.adc_bits,
            noise=self.noise,
        )


class PolarizerConfig(Strict):
    """The rig's polarizers: ``films`` (default) or ``dofp``.

    ``films`` is the paper's ZED with a dichroic film in front of each lens (left horizontal,
    right vertical), ``max_transmittance`` and ``efficiency`` its film. ``dofp`` is a stereo
    pair of division-of-focal-plane cameras on the same baseline and mount, each with the
    sensor of the ``dofp`` block (:class:`DofpConfig`). A films rig's record leaves out
    ``rig`` and ``dofp``, so its ``meta/<seq>/scene.json`` keeps its bytes.
    """

    rig: Literal["films", "dofp"] = "films"
    max_transmittance: Annotated[float, Field(gt=0.0, le=1.0)] = 0.42
    efficiency: Fraction = 0.999
    dofp: DofpConfig = DofpConfig()

    @model_validator(mode="after")
    def _rig(self) -> PolarizerConfig:
        if self.rig == "films" and "dofp" in self.model_fields_set:
            raise ValueError("a dofp block needs rig: dofp (the films rig has no DoFP sensor)")
        return self

    @model_serializer(mode="wrap")
    def _films_record(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        record = handler(self)
        if self.rig == "films":
            record.pop("rig", None)
            record.pop("dofp", None)
        return record


DOFP_PRESETS: dict[str, dict[str, Any]] = {
    # IMX250MZR-like: 2448x2048 at 3.45 um; a 4.75 mm lens (1377 px) gives the ZED's 83 deg field of view
    "imx250": {"width": 2448, "height": 2048, "focal_px": 1377.0, "pixel_pitch_um": 3.45},
    # the ZED's 1280x720 view and focal length, for side-by-side studies with the films rig
    "imx250_zed": {
        "width": ZED_WIDTH,
        "height": ZED_HEIGHT,
        "focal_px": ZED_FOCAL_PX,
        "pixel_pitch_um": 3.45,
    },
}
"""DoFP camera presets: view size [px], focal length [px] and pixel pitch [um] (see :func:`dofp_camera`)."""


def dofp_camera(preset: str, colour: bool = False) -> dict[str, Any]:
    """The ``camera`` overrides of a DoFP preset, for :func:`load_scene`'s ``overrides``.

    >>> dofp_camera("imx250")["polarizer"]["rig"], dofp_camera("imx250")["width"]
    ('dofp', 2448)
    >>> CameraConfig.model_validate(dofp_camera("imx250_zed", colour=True)).polarizer.dofp.colour
    True
    """
    if preset not in DOFP_PRESETS:
        raise ConfigError(f"DoFP preset must be one of {', '.join(DOFP_PRESETS)}, got {preset!r}")
    values = dict(DOFP_PRESETS[preset])
    sensor = {"pixel_pitch_um": values.pop("pixel_pitch_um"), "colour": colour}
    return {**values, "polarizer": {"rig": "dofp", "dofp": sensor}}


class NoiseConfig(Strict):
    """Shot and read noise, and ZED-like row stripes, in electrons."""

    enabled: bool = False
    full_well_e: Annotated[float, Field(ge=100.0, le=1e7)] = 8000.0
    read_noise_e: Annotated[float, Field(ge=0.0, le=1000.0)] = 4.0
    stripes: bool = False
    stripe_amplitude: Annotated[float, Field(ge=0.0, le=0.2)] = 0.02


class CameraConfig(Strict):
    """The polarized stereo rig: intrinsics [px], pose [m, deg], film, response, exposure, noise.

    :meth:`intrinsics` and :meth:`rig` are the one mapping onto the camera model's types
    (:class:`~polarwater_detector.intrinsics.Intrinsics`,
    :class:`~polarwater_simulator.camera.StereoRig`).
    """

    width: Annotated[int, Field(ge=16, le=8192)] = ZED_WIDTH
    height: Annotated[int, Field(ge=16, le=8192)] = ZED_HEIGHT
    focal_px: Annotated[float, Field(ge=1.0, le=1e6)] = ZED_FOCAL_PX
    cx: Annotated[float, Field(ge=0.0, le=8192.0)] | None = None
    cy: Annotated[float, Field(ge=0.0, le=8192.0)] | None = None
    baseline_m: Annotated[float, Field(gt=0.0, le=2.0)] = ZED_BASELINE_M
    height_m: Annotated[float, Field(gt=0.1, le=10.0)] = ZED_HEIGHT_M
    pitch_deg: Annotated[float, Field(ge=-10.0, le=45.0)] = 5.0
    roll_deg: Annotated[float, Field(ge=-20.0, le=20.0)] = 0.0
    polarizer: PolarizerConfig = PolarizerConfig()
    response: Literal["srgb", "camera"] = "camera"
    exposure: Annotated[float, Field(gt=0.0, le=1000.0)] = 1.0
    noise: NoiseConfig = NoiseConfig()

    @model_validator(mode="after")
    def _intrinsics(self) -> CameraConfig:
        for key, value, size in (("cx", self.cx, self.width), ("cy", self.cy, self.height)):
            if value is not None and not 0.0 <= value <= size - 1:
                raise ValueError(f"{key} = {value} must lie inside the image, [0, {size - 1}] px")
        side = 4 if self.polarizer.dofp.colour else 2  # whole 2x2 super-pixels (colour: whole Bayer cells)
        if self.polarizer.rig == "dofp" and (self.width % side or self.height % side):
            raise ValueError(
                f"a DoFP view's width and height must be multiples of {side}, got {self.width}x{self.height}"
            )
        fov = math.degrees(2.0 * math.atan(self.width / (2.0 * self.focal_px)))
        if not MIN_FOV_DEG <= fov <= MAX_FOV_DEG:
            low = self.width / (2.0 * math.tan(math.radians(MAX_FOV_DEG / 2)))
            high = self.width / (2.0 * math.tan(math.radians(MIN_FOV_DEG / 2)))
            raise ValueError(
                f"focal_px = {self.focal_px} gives a {fov:.3g} deg field of view; "
                f"allowed [{low:.4g}, {high:.4g}] px for width {self.width}"
            )
        return self

    def intrinsics(self) -> Intrinsics:
        """Both views' pinhole model; an unset ``cx``/``cy`` is the image centre.

        >>> CameraConfig(width=320, height=180, focal_px=180.0).intrinsics().cx
        159.5
        """
        return Intrinsics.centred(self.width, self.height, self.focal_px, self.cx, self.cy)

    def rig(self) -> StereoRig:
        """The stereo rig: :meth:`intrinsics` on the baseline, at the mount's height, pitch and roll.

        >>> rig = CameraConfig(pitch_deg=3.0).rig()
        >>> rig.pitch_deg, rig.baseline_m == CameraConfig().baseline_m
        (3.0, True)
        """
        return StereoRig(
            self.intrinsics(),
            baseline_m=self.baseline_m,
            height_m=self.height_m,
            pitch_deg=self.pitch_deg,
            roll_deg=self.roll_deg,
        )


class WearConfig(Strict):
    """Road wear (``polarwater_simulator.road_wear``); none by default.

    Counts of cracks, sealed patches, damp patches, manhole and drain covers, spread over the
    first ``distance_m`` ahead of the start; ``tyre_tracks`` the darkening of the polished
    wheel paths (0: none) and ``marking_fade`` the share of paint worn off the markings [-];
    ``rut_depth_m`` and ``rut_width_m`` the wheel ruts pressed into the track (0: none;
    ``polarwater_simulator.ruts``), left out of the record while off.
    """

    cracks: Annotated[int, Field(ge=0, le=1000)] = 0
    sealed_patches: Annotated[int, Field(ge=0, le=200)] = 0
    damp_patches: Annotated[int, Field(ge=0, le=200)] = 0
    manholes: Annotated[int, Field(ge=0, le=50)] = 0
    drains: Annotated[int, Field(ge=0, le=100)] = 0
    tyre_tracks: Fraction = 0.0
    marking_fade: Fraction = 0.0
    distance_m: Annotated[float, Field(ge=5.0, le=2000.0)] = 120.0
    rut_depth_m: Annotated[float, Field(ge=0.0, le=0.15)] = 0.0
    rut_width_m: Annotated[float, Field(ge=0.15, le=1.0)] = 0.4

    @model_serializer(mode="wrap")
    def _record(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return without_defaults(self, handler(self), ("rut_depth_m", "rut_width_m"))


class GrassHeightRange(Range):
    """Heights of grass clumps [m]."""

    bounds = (0.02, 1.5)


class GroundCoverConfig(Strict):
    """Grass clumps on the verges and stones on the road (``polarwater_simulator.ground_cover``).

    Clumps and stones per square metre (none by default) and the clumps' heights, over the
    first ``distance_m`` ahead of the start.
    """

    grass_clumps_per_m2: Annotated[float, Field(ge=0.0, le=40.0)] = 0.0
    grass_height_m: GrassHeightRange = GrassHeightRange(min=0.08, max=0.35)
    stones_per_m2: Annotated[float, Field(ge=0.0, le=100.0)] = 0.0
    distance_m: Annotated[float, Field(ge=5.0, le=2000.0)] = 80.0


class GroundConfig(Strict):
    """The ground surface and road layout [m].

    ``tiling`` lays the ground textures: ``stochastic`` (Heitz & Neyret's tiling and blending, no
    tile repeats; ``polarwater_simulator.stochastic_texture``) or ``repeat`` (the former plain
    tiles, a visible checkerboard at 1280x720). ``wear`` marks the road and ``cover`` scatters
    grass clumps and stones (both off by default; a scene that leaves them so keeps its former
    record).
    """

    kind: Literal["asphalt", "gravel"] = "asphalt"
    tiling: Literal["stochastic", "repeat"] = "stochastic"
    road_width_m: Annotated[float, Field(ge=2.0, le=40.0)] = 7.0
    markings: bool = True
    verges: bool = True
    verge_width_m: Annotated[float, Field(ge=0.0, le=50.0)] = 6.0
    length_m: Annotated[float, Field(ge=10.0, le=2000.0)] = 200.0
    wear: WearConfig = WearConfig()
    cover: GroundCoverConfig = GroundCoverConfig()

    @model_serializer(mode="wrap")
    def _record(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return without_defaults(self, handler(self), ("wear", "cover"))


class PuddleSpot(Strict):
    """An explicitly placed puddle, at ``distance_m`` ahead of the start and ``lateral_m`` left."""

    distance_m: Annotated[float, Field(ge=1.0, le=1000.0)]
    lateral_m: Annotated[float, Field(ge=-50.0, le=50.0)] = 0.0
    diameter_m: Annotated[float, Field(ge=0.1, le=20.0)] = 1.0


class PuddleConfig(Strict):
    """Random and explicit puddles, their outlines, ripples, suspended particles and floating leaves.

    ``sediment_share`` of the puddles (none by default) hold muddy water of one of the
    ``sediments`` colours (``polarwater_simulator.sediments``: spectral absorption and
    scattering; ``sigma_t_per_m`` is then their particles' extinction at 550 nm), the others the
    grey particles of ``particle_albedo``. ``floating_leaves_per_m2`` fallen leaves float on
    each square metre of water (``polarwater_simulator.floating_leaves``; none by default). A
    scene that leaves these at their defaults keeps its former record.
    """

    count: Annotated[int, Field(ge=0, le=200)] = 12
    diameter_m: DiameterRange = DiameterRange(min=0.3, max=5.0)
    distance_m: DistanceRange = DistanceRange(min=3.0, max=100.0)
    lateral_m: LateralRange = LateralRange(min=-3.0, max=3.0)
    depth_m: DepthRange = DepthRange(min=0.005, max=0.1)
    spots: list[PuddleSpot] = []
    irregularity: Annotated[float, Field(ge=0.0, le=0.45)] = 0.25
    ripple_amplitude_m: Annotated[float, Field(ge=0.0, le=0.01)] = 0.0
    ripple_wavelength_m: Annotated[float, Field(gt=0.0, le=5.0)] = 0.3
    sigma_t_per_m: Annotated[float, Field(ge=0.0, le=1000.0)] = 4.0
    particle_albedo: Fraction = 0.9
    wet_rim_m: Annotated[float, Field(ge=0.0, le=2.0)] = 0.15
    free_tail_m: Annotated[float, Field(ge=0.0, le=5000.0)] = 0.0
    sediment_share: Fraction = 0.0
    sediments: Annotated[list[SedimentName], Field(min_length=1)] = list(sediments.SEDIMENTS)
    floating_leaves_per_m2: Annotated[float, Field(ge=0.0, le=400.0)] = 0.0

    NEWER: ClassVar[tuple[str, ...]] = ("sediment_share", "sediments", "floating_leaves_per_m2")

    @model_serializer(mode="wrap")
    def _record(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return without_defaults(self, handler(self), self.NEWER)


def without_defaults(model: BaseModel, record: dict[str, Any], keys: Iterable[str]) -> dict[str, Any]:
    """``record`` without the ``keys`` whose value in ``model`` is their default.

    A scene that leaves a newer section at its default then keeps the record (``scene.json``)
    it had before the section existed, so existing datasets stay valid.
    """
    for key in keys:
        if getattr(model, key) == type(model).model_fields[key].default:
            record.pop(key, None)
    return record


class BuildingOffsetRange(Range):
    """Set-backs of buildings from the road edge [m]."""

    bounds = (1.0, 200.0)


class VehicleConfig(Strict):
    """Lofted cars with glass cabins (``polarwater_simulator.vehicles``); none by default.

    ``parked`` cars stand on the verges, ``oncoming`` ones in the other lane facing the rig,
    ``distance_m`` ahead of the first rig position.
    """

    parked: Annotated[int, Field(ge=0, le=50)] = 0
    oncoming: Annotated[int, Field(ge=0, le=20)] = 0
    distance_m: DistanceRange = DistanceRange(min=5.0, max=150.0)


class VegetationConfig(Strict):
    """Branching trees with instanced leaf clusters, bushes and hedges (``polarwater_simulator.vegetation``).

    ``offset_m`` is the trees' distance beyond the road edge (bushes stand nearer); none by default.
    """

    trees: Annotated[int, Field(ge=0, le=200)] = 0
    bushes: Annotated[int, Field(ge=0, le=300)] = 0
    hedges: Annotated[int, Field(ge=0, le=30)] = 0
    offset_m: OffsetRange = OffsetRange(min=1.5, max=10.0)


class StructureConfig(Strict):
    """Buildings with glass windows, fences, guard rails and signs (``polarwater_simulator.structures``).

    ``building_offset_m`` is the buildings' set-back from the road edge; none by default.
    """

    buildings: Annotated[int, Field(ge=0, le=40)] = 0
    fences: Annotated[int, Field(ge=0, le=30)] = 0
    guard_rails: Annotated[int, Field(ge=0, le=30)] = 0
    signs: Annotated[int, Field(ge=0, le=60)] = 0
    building_offset_m: BuildingOffsetRange = BuildingOffsetRange(min=6.0, max=30.0)


class ObjectConfig(Strict):
    """Objects above the ground: kerbs, poles, box cars, sphere trees, and the procedural families.

    ``vehicles``, ``vegetation`` and ``structures`` (the families of issue 21, each drawn from
    its own random stream) are off by default, and a scene that leaves them so keeps its
    former record. ``collisions`` is ``ignore`` (objects are drawn where they fall, as before)
    or ``avoid`` (no two objects overlap, none stands in the driven lane or a puddle:
    ``polarwater_simulator.collisions``); a scene that leaves it at ``ignore`` keeps its record.
    """

    kerbs: bool = False
    poles: Annotated[int, Field(ge=0, le=100)] = 0
    cars: Annotated[int, Field(ge=0, le=50)] = 0
    trees: Annotated[int, Field(ge=0, le=200)] = 0
    tree_offset_m: OffsetRange = OffsetRange(min=1.0, max=6.0)
    vehicles: VehicleConfig = VehicleConfig()
    vegetation: VegetationConfig = VegetationConfig()
    structures: StructureConfig = StructureConfig()
    collisions: Literal["ignore", "avoid"] = "ignore"

    FAMILIES: ClassVar[tuple[str, ...]] = ("vehicles", "vegetation", "structures")

    @model_serializer(mode="wrap")
    def _record(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return without_defaults(self, handler(self), (*self.FAMILIES, "collisions"))


class ConfuserConfig(Strict):
    """Surfaces a colour image may take for water (``polarwater_simulator.confusers``); none by default."""

    wet_patches: Annotated[int, Field(ge=0, le=200)] = 0
    stains: Annotated[int, Field(ge=0, le=200)] = 0
    painted_patches: Annotated[int, Field(ge=0, le=200)] = 0
    shadow_casters: Annotated[int, Field(ge=0, le=200)] = 0
    size_m: DiameterRange = DiameterRange(min=0.6, max=3.0)
    distance_m: DistanceRange = DistanceRange(min=3.0, max=100.0)
    lateral_m: LateralRange = LateralRange(min=-3.0, max=3.0)


class DriveConfig(Strict):
    """The drive: ``frames`` listed frames at ``fps``; in the real layout ``history_frames`` before them.

    ``earlier_step`` is the number of frames between the 5 earlier frames of a split-list line
    (2 on-road, 1 off-road in the published lists). ``history_frames`` (default: 16, the authors'
    loader's history, in the real layout; 0 in the compact one) are rendered before the first
    listed frame, which stands at ``start_m``. ``split`` is ``interleaved`` (test frames spread
    over the drive) or ``stretch`` (the first ``1 - test_fraction`` of the frames train, and the
    test frames lie more than ``split_gap_m``, the view range by default, beyond them).
    """

    frames: Annotated[int, Field(ge=1, le=100000)] = 4
    speed_mps: Annotated[float, Field(ge=0.0, le=60.0)] = 8.0
    fps: Annotated[float, Field(gt=0.0, le=240.0)] = DRIVE_FPS
    start_m: Annotated[float, Field(ge=-1000.0, le=2000.0)] = 0.0
    test_fraction: Fraction = 0.5
    earlier_step: Annotated[int, Field(ge=1, le=30)] = 2
    history_frames: Annotated[int, Field(ge=0, le=1000)] | None = None
    split: Literal["interleaved", "stretch"] = "interleaved"
    split_gap_m: Annotated[float, Field(ge=0.0, le=10000.0)] = 100.0


class RenderConfig(Strict):
    """Rendering and dataset layout: ``layout`` real (default) or compact, ``image_format`` ppm or png.

    The image format defaults to PPM in the real layout and PNG in the compact one
    (see :mod:`polarwater_detector.layout`).
    """

    # The budget is the measured one: `polarwater experiment budget` (docs/results/budget.json,
    # "choice", 12 frames at 1280x720) picks the cheapest spp, raw or denoised, whose detector
    # metrics (means over 32 trainings) are within 0.01 of the 256-spp reference's and whose water
    # (H-V)/(H+V) error, net of the reference's own noise, is <= 0.02: 16 spp with OIDN (water
    # 0.017, precision -0.0096 +- 0.0056; 8 spp with OIDN: water 0.020, precision -0.011 +- 0.006).
    spp: Annotated[int, Field(ge=1, le=65536)] = 16
    # 8 bounces lose 0.01 % of the light on water and nothing on the road against 16 (same file)
    max_depth: Annotated[int, Field(ge=2, le=64)] = 8
    denoise: bool = True
    # samples per pixel of the direct-sky pixels (every ray of the pixel leaves the scene, with a
    # margin: polarwater_simulator.sample_split); null: `spp` like every other pixel
    sky_spp: Annotated[int, Field(ge=1, le=65536)] | None = None
    # OIDN's filter quality: `high` unless docs/results/denoise_quality.md shows a cheaper one within
    # the budget rule (water (H-V)/(H+V) error <= 0.02)
    denoise_quality: Literal["high", "balanced", "fast"] = "high"
    # gt/<seq>/stokes_*: S0 half float, DoLP and AoLP quantized, a compressed .npz (14.9 MB a frame
    # at 1280x720, DoLP and AoLP within 1e-3 of float32's), or float32 .npy (66 MB); `recapture`
    # reproduces the generator's images byte for byte from float32 Stokes and, when denoised, OIDN's guides
    # gt/<seq>/guides_*.npy (22 MB, `guides: true`)
    stokes_layers: bool = True
    stokes_precision: Literal["half", "float"] = "half"
    guides: bool = False
    layout: Literal["real", "compact"] = "real"
    image_format: Literal["ppm", "png"] | None = None

    @model_validator(mode="after")
    def _sky_within_budget(self) -> RenderConfig:
        if self.sky_spp is not None and self.sky_spp > self.spp:
            raise ValueError(f"sky_spp ({self.sky_spp}) must not exceed spp ({self.spp})")
        return self

    @property
    def optional_layers(self) -> tuple[str, ...]:
        """The optional layers of each frame (:data:`polarwater_detector.layout.OPTIONAL_LAYERS`)."""
        if not self.stokes_layers:
            return ()
        guides = GUIDE_LAYERS if self.denoise and self.guides else ()
        return STOKES_PRECISIONS[self.stokes_precision] + guides


class SceneConfig(Strict):
    """A whole scene file."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")]
    seed: Annotated[int, Field(ge=0, lt=2**32)] = 0  # Mitsuba's sampler seed width (view_seeds)
    camera: CameraConfig = CameraConfig()
    sky: SkyConfig = SkyConfig()
    ground: GroundConfig = GroundConfig()
    puddles: PuddleConfig = PuddleConfig()
    objects: ObjectConfig = ObjectConfig()
    confusers: ConfuserConfig = ConfuserConfig()
    drive: DriveConfig = DriveConfig()
    render: RenderConfig = RenderConfig()

    @property
    def sequence(self) -> SequenceLayout:
        """The sequence's layout on disk (:class:`polarwater_detector.layout.SequenceLayout`)."""
        layout, drive = self.render.layout, self.drive
        history = drive.history_frames
        if history is None:
            history = LOADER_HISTORY if layout == "real" else 0
        return SequenceLayout(
            seq=self.name,
            layout=layout,
            image_format=self.render.image_format or DEFAULT_IMAGE_FORMAT[layout],
            earlier_step=drive.earlier_step,
            history_frames=history,
            frames=drive.frames,
            fps=drive.fps,
            test_fraction=drive.test_fraction,
            optional_layers=self.render.optional_layers
            + (DOFP_LAYERS if self.camera.polarizer.rig == "dofp" else ()),
            split=drive.split,
            spacing_m=drive.speed_mps / drive.fps,
            split_gap_m=drive.split_gap_m,
        )

    @model_validator(mode="after")
    def _drive_on_ground(self) -> SceneConfig:
        d = self.drive
        end = d.start_m + (d.frames - 1) * d.speed_mps / d.fps
        if end > self.ground.length_m:
            raise ValueError(
                f"drive: the rig ends at {end:.4g} m (start_m + (frames - 1) * speed_mps / fps), "
                f"beyond ground.length_m = {self.ground.length_m:g} m"
            )
        return self

    @model_validator(mode="after")
    def _layout(self) -> SceneConfig:
        try:
            history = self.sequence.history_frames
        except ConfigError as exc:
            raise ValueError(str(exc).removeprefix(f"{self.name}: ")) from None
        behind = history * self.drive.speed_mps / self.drive.fps
        if behind > ROAD_BEHIND_START_M:
            raise ValueError(
                f"drive: the {history} history frames start {behind:.4g} m before drive.start_m, beyond "
                f"the {ROAD_BEHIND_START_M:g} m of road behind it (lower speed_mps or raise fps)"
            )
        return self


def allowed_range(loc: tuple) -> str | None:
    """The bounds declared on the field at ``loc``, e.g. ``[-10.0, 45.0]``, or None."""
    model: type[BaseModel] | None = SceneConfig
    info = None
    for key in loc:
        if model is None or not isinstance(key, str) or key not in model.model_fields:
            return None
        info = model.model_fields[key]
        annotation = info.annotation
        model = annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None
    if info is None:
        return None
    lower = upper = None
    for meta in info.metadata:
        lower = getattr(meta, "ge", None) if getattr(meta, "ge", None) is not None else lower
        lower = f"({meta.gt}" if getattr(meta, "gt", None) is not None else lower
        upper = getattr(meta, "le", None) if getattr(meta, "le", None) is not None else upper
        upper = f"{meta.lt})" if getattr(meta, "lt", None) is not None else upper
    if lower is None and upper is None:
        return None
    low = lower if isinstance(lower, str) else f"[{'-inf' if lower is None else lower}"
    high = upper if isinstance(upper, str) else f"{'inf' if upper is None else upper}]"
    return f"{low}, {high}"


_UNION_TAGS = ("SunAngles", "SunSite")


def _key_path(loc: tuple) -> str:
    return ".".join(str(p) for p in loc) or "<root>"


def format_validation_error(
    error: ValidationError, source: str, option_names: Mapping[str, str] | None = None
) -> str:
    """One line naming the first bad key path and what is allowed there.

    A key in ``option_names`` (e.g. ``{"drive.frames": "--frames"}``) was set on the command
    line: the message names the option instead of ``source``.
    """
    first = error.errors()[0]
    loc = tuple(p for p in first["loc"] if p not in _UNION_TAGS)
    path = _key_path(loc)
    message = "unknown key" if first["type"] == "extra_forbidden" else first["msg"]
    message = message.removeprefix("Value error, ")
    bounds = allowed_range(loc)
    if bounds and first["type"] != "extra_forbidden":
        message += f"; allowed range {bounds}"
    more = len(error.errors()) - 1
    where = f"{source}: {path}"
    if option_names and path in option_names:
        where = f"{option_names[path]} (sets {path} of {source})"
    return f"{where}: {message}" + (f" (+{more} more)" if more else "")


def _yaml_kind(data: object) -> str:
    return {list: "list", str: "string", int: "number", float: "number", bool: "boolean"}.get(
        type(data), type(data).__name__
    )


def parse_scene(
    data: object, source: str = "<scene>", option_names: Mapping[str, str] | None = None
) -> SceneConfig:
    """Validate a mapping into a :class:`SceneConfig`; :class:`ConfigError` with one line on failure."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a scene must be a YAML mapping of keys, got a {_yaml_kind(data)}")
    try:
        return SceneConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source, option_names)) from None


def load_scene(
    path: str | Path, overrides: dict | None = None, option_names: Mapping[str, str] | None = None
) -> SceneConfig:
    """Read and validate a YAML scene file, with optional nested overrides.

    Parameters
    ----------
    path : str or Path
        The scene file (UTF-8 YAML, a mapping at the top).
    overrides : dict, optional
        Nested values that replace the file's, e.g. ``{"drive": {"frames": 2}}``.
    option_names : mapping, optional
        Command-line option of each overridden key path, for messages.

    Raises
    ------
    MissingFileError
        The file does not exist.
    DataError
        It cannot be read or is not UTF-8.
    ConfigError
        It is not YAML, not a mapping, or a key is unknown or out of range.
    """
    path = Path(path)
    data = load_yaml_text(read_text(path, "scene file"), path, "scene file")
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a scene must be a YAML mapping of keys, got a {_yaml_kind(data)}")
    return parse_scene(merge(data, overrides or {}, str(path)), str(path), option_names)


def merge(
    base: Mapping[str, Any], overrides: Mapping[str, Any], source: str = "<scene>", prefix: str = ""
) -> dict:
    """Recursively merge ``overrides`` into a copy of ``base``.

    A section of ``base`` that an override descends into must be a mapping:

    >>> merge({"camera": {"width": 64}}, {"camera": {"height": 32}})
    {'camera': {'width': 64, 'height': 32}}
    >>> merge({"camera": [1, 2]}, {"camera": {"width": 64}}, "scene.yaml")
    Traceback (most recent call last):
    polarwater_detector.errors.ConfigError: scene.yaml: camera: expected a mapping of keys, got a list
    """
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping):
            current = out.get(key)
            if current is not None and not isinstance(current, Mapping):
                raise ConfigError(
                    f"{source}: {prefix}{key}: expected a mapping of keys, got a {_yaml_kind(current)}"
                )
            out[key] = merge(current or {}, value, source, f"{prefix}{key}.")
        else:
            out[key] = value
    return out
