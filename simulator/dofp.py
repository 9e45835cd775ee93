"""The division-of-focal-plane (DoFP) polarization camera: Stokes images in, a raw mosaic out, and back.

A DoFP sensor (Sony IMX250MZR, mono, or IMX250MYR, colour) carries a wire-grid
micro-polarizer on every pixel, at 0, 45, 90 or 135 deg, in a repeating 2x2
super-pixel. Pixel ``p`` at row ``r`` and column ``c`` records (eq ``dofp_pixel``)

::

    I_p = t/2 [S0 + e (S1 cos 2 a_p + S2 sin 2 a_p)],                    (dofp_pixel)
    a_p = A[r mod 2][c mod 2] + delta_p,   e = (ER - 1) / (ER + 1),

with ``A`` the 2x2 pattern of nominal angles (a parameter: sources disagree on
Sony's order; :data:`IMX250_PATTERN` is polanalyser's), ``delta_p ~ N(0, sigma^2)``
the pixel's angle defect (fixed for a camera, :func:`pixel_angles`), ``ER`` the
extinction ratio (one, or one per colour band) and ``t`` the sum of the
principal transmittances. For a fully polarized beam at angle ``phi`` this is
Malus' law with extinction, ``I(a) = t/2 S0 [1 + e cos 2(a - phi)]``.

The colour sensor puts one colour filter over each 2x2 polarizer super-pixel and a
Bayer pattern over the super-pixels (RGGB: the super-pixel at even super-row and
even super-column is red, at odd and odd blue, the others green;
:func:`colour_channels`), so ``I_p`` takes the channel of its super-pixel. A mono
sensor weights the channels (:data:`MONO_WEIGHTS`). Then, per pixel, nearest-
neighbour crosstalk with fraction ``x`` (eq ``dofp_crosstalk``), shot and read
noise in electrons and a ``b``-bit ADC with saturation (eq ``dofp_adc``):

::

    J_p  = (1 - x) I_p + x/4 sum_{q in N4(p)} I_q                          (dofp_crosstalk)
    n_p  = Poisson(J_p N_fw) + Normal(0, sigma_r^2)   [e-]
    DN_p = clip(round(n_p / N_fw (2^b - 1)), 0, 2^b - 1)                  (dofp_adc)

Intensities are exposed linear values with 1.0 = the full well ``N_fw``.

**Stokes frame.** Every function here works in the camera frame: x = image-right,
y = image-down (row index increasing), angles counted from x towards y, that is
clockwise on the displayed image; AoLP lies in [0, pi). polarwater's stored
Stokes images (``gt/<seq>/stokes_*.npy``) use y = image-up: convert them with
:func:`stokes_to_camera_frame` (S2 changes sign). That per-ray frame is the
sensor's axes on the optical axis only: off axis a micro-polarizer, a dichroic
sheet in the sensor plane like a film in the lens plane, passes a field at another
angle in it (up to 17 deg at the ZED's corners, none for the 0 deg pixels;
:func:`ray_frame_angles`). The Stokes images from the raw are in the sensor's axes;
their noise-free ground truth is what an ideal DoFP reports (:func:`sensor_frame_stokes`)
for the nominal analyzers' angles ``phi_k`` in the per-ray frame::

    I_k = 1/2 [S0 + S1 cos 2 phi_k + S2 sin 2 phi_k],   k = 0, 45, 90, 135 deg
    S0' = (I_0 + I_45 + I_90 + I_135) / 2,   S1' = I_0 - I_90,   S2' = I_45 - I_135   (dofp_sensor_frame)

Demosaicing and Stokes from the raw are the detector's reading of a raw
(:mod:`polarwater_detector.dofp`, by polanalyser; :func:`demosaic`, :func:`stokes_from_raw`),
whose order ``((90, 45), (135, 0))`` is :data:`IMX250_PATTERN`; another order is handled by
relabelling its outputs. The simulator uses exactly what the detector does on the same raw.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from polarwater_detector import dofp as readout_model
from polarwater_detector.dofp import (  # the detector's reading of a raw, re-exported
    ANGLES_DEG,
    IMX250_PATTERN,
    DofpReadout,
    Pattern,
    demosaic,  # noqa: F401 (callers demosaic through this module)
    extinction_efficiency,
    s0_view,  # noqa: F401
)

DEFAULT_EXTINCTION_RATIO = 300.0
"""Datasheet-like extinction ratio at 525 nm [-] (not verified against Sony's datasheet here).

Sony's IMX250MZR/MYR flyer and camera makers' pages (LUCID Phoenix/Triton polarization
models) quote values of a few hundred to one in green; Stockmans et al., "Sub-percent
characterization and polarimetric performance analysis of commercial micro-polarizer
array detectors" (2024, arXiv:2405.07864) measure such sensors.
"""

MONO_WEIGHTS = (0.2126, 0.7152, 0.0722)
"""Weights of R, G, B for a mono sensor (Rec. 709 luminance, a stand-in for the IMX250MZR's QE) [-]."""


def stokes_to_camera_frame(stokes: np.ndarray) -> np.ndarray:
    """Stokes images (H, W, 3 or 4, C) from polarwater's stored frame (y up) to the camera's (y down).

    Flipping y turns an angle ``phi`` into ``-phi``: S2 (and S3) change sign. The map is
    its own inverse.

    >>> s = np.array([1.0, 0.0, 1.0]).reshape(1, 1, 3, 1)  # field at +45 deg towards image-up
    >>> stokes_to_camera_frame(s)[0, 0, :, 0].tolist()  # 135 deg in the camera frame
    [1.0, 0.0, -1.0]
    """
    stokes = _check_stokes(stokes)
    out = stokes.astype(float, copy=True)
    out[:, :, 2:] *= -1.0
    return out


def pattern_angles(shape: tuple[int, int], pattern: Pattern = IMX250_PATTERN) -> np.ndarray:
    """Nominal micro-polarizer angle of each pixel (H, W) [deg], the 2x2 ``pattern`` tiled.

    >>> pattern_angles((2, 4)).tolist()
    [[90.0, 45.0, 90.0, 45.0], [135.0, 0.0, 135.0, 0.0]]
    """
    tile = readout_model.check_pattern(pattern)
    height, width = _check_shape(shape)
    return np.tile(tile, ((height + 1) // 2, (width + 1) // 2))[:height, :width]


def pixel_angles(
    shape: tuple[int, int],
    pattern: Pattern = IMX250_PATTERN,
    sigma_deg: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Actual micro-polarizer angle of each pixel (H, W) [deg]: the pattern plus N(0, sigma^2) defects.

    The defects are a property of the sensor: draw them once per camera (from its own
    seeded ``rng``) and use them for every frame.
    """
    if not np.isfinite(sigma_deg) or sigma_deg < 0.0:
        raise ValueError(f"angle defect sigma must be finite and >= 0 deg, got {sigma_deg}")
    angles = pattern_angles(shape, pattern)
    if sigma_deg == 0.0:
        return angles
    if rng is None:
        raise ValueError("angle defects (sigma_deg > 0) need a seeded numpy Generator")
    return angles + rng.normal(0.0, sigma_deg, angles.shape)


def ray_frame_angles(
    sensor_angles_deg: np.ndarray, ray_angles_deg: np.ndarray, pattern: Pattern
) -> np.ndarray:
    """Each pixel's micro-polarizer angle (H, W) [deg] in the per-ray Stokes frame, defects included.

    ``ray_angles_deg`` (4, H, W) are the nominal :data:`ANGLES_DEG` analyzers' angles in that
    frame (off axis they leave the nominal ones, as a film's do); ``sensor_angles_deg`` (H, W)
    are :func:`pixel_angles`' (sensor axes), whose defects are carried over.

    >>> nominal = np.broadcast_to(np.reshape(ANGLES_DEG, (4, 1, 1)), (4, 2, 2))
    >>> ray_frame_angles(pattern_angles((2, 2)) + 1.0, nominal, IMX250_PATTERN).tolist()
    [[91.0, 46.0], [136.0, 1.0]]
    """
    sensor = np.asarray(sensor_angles_deg, dtype=float)
    rays = np.asarray(ray_angles_deg, dtype=float)
    if rays.shape != (len(ANGLES_DEG), *sensor.shape):
        raise ValueError(f"expected ray-frame angles (4, {sensor.shape}), got {rays.shape}")
    nominal = pattern_angles(sensor.shape, pattern)
    index = np.searchsorted(ANGLES_DEG, nominal)
    if not np.array_equal(np.asarray(ANGLES_DEG)[np.minimum(index, 3)], nominal):
        raise ValueError(f"the pattern must hold the angles {ANGLES_DEG}, got {pattern}")
    return np.take_along_axis(rays, index[None], axis=0)[0] + (sensor - nominal)


def sensor_frame_stokes(stokes: np.ndarray, ray_angles_deg: np.ndarray) -> np.ndarray:
    """Stokes images (H, W, 3, C) as an ideal DoFP with nominal angles reports them, eq ``dofp_sensor_frame``.

    ``stokes`` are in the per-ray frame (camera sign) and ``ray_angles_deg`` (4, H, W) the
    :data:`ANGLES_DEG` analyzers' angles in it. With ``I_k = 1/2 [S0 + S1 cos 2 phi_k + S2 sin
    2 phi_k]`` (no extinction loss, defects, crosstalk or noise) the sensor reports
    ``S0' = (I_0 + I_45 + I_90 + I_135) / 2``, ``S1' = I_0 - I_90``, ``S2' = I_45 - I_135``: the
    Stokes images in the sensor's axes, the noise-free ground truth of :func:`stokes_from_raw`.
    Where ``phi_k`` are the nominal angles (on the optical axis) it is the identity.
    """
    stokes = _check_stokes(stokes)
    phi = np.radians(np.asarray(ray_angles_deg, dtype=float))
    if phi.shape != (len(ANGLES_DEG), *stokes.shape[:2]):
        raise ValueError(f"expected ray-frame angles (4, {stokes.shape[:2]}), got {phi.shape}")
    c2, s2 = np.cos(2 * phi)[..., None], np.sin(2 * phi)[..., None]
    i0, i45, i90, i135 = 0.5 * (stokes[:, :, 0] + stokes[:, :, 1] * c2 + stokes[:, :, 2] * s2)
    return np.stack([(i0 + i45 + i90 + i135) / 2, i0 - i90, i45 - i135], axis=2)


def colour_channels(shape: tuple[int, int]) -> np.ndarray:
    """Colour channel (0 R, 1 G, 2 B) of each pixel (H, W) of the colour sensor.

    One colour per 2x2 polarizer super-pixel, RGGB Bayer over the super-pixels.

    >>> colour_channels((4, 4)).tolist()
    [[0, 0, 1, 1], [0, 0, 1, 1], [1, 1, 2, 2], [1, 1, 2, 2]]
    """
    height, width = _check_shape(shape)
    rows, cols = np.indices((height, width)) // 2 % 2
    return np.array([[0, 1], [1, 2]])[rows, cols]


def analyzer_intensity(
    stokes: np.ndarray, angles_deg: np.ndarray, transmittance: float, efficiency: float | np.ndarray
) -> np.ndarray:
    """Intensity (H, W, C) behind per-pixel analyzers at ``angles_deg`` (H, W), eq ``dofp_pixel``.

    ``stokes`` (H, W, 3 or 4, C) is in the camera frame; ``efficiency`` is ``e``, one or
    one per channel (C,).

    >>> s = np.tile(np.reshape([1.0, 1.0, 0.0], (1, 1, 3, 1)), (1, 2, 1, 1))  # horizontal, polarized
    >>> analyzer_intensity(s, np.array([[0.0, 90.0]]), 1.0, 1.0)[..., 0].round(6).tolist()
    [[1.0, 0.0]]
    """
    stokes = _check_stokes(stokes)
    angle = np.radians(np.asarray(angles_deg, dtype=float))
    if angle.shape != stokes.shape[:2]:
        raise ValueError(f"angles {angle.shape} do not match the Stokes images {stokes.shape[:2]}")
    if not 0.0 < transmittance <= 1.0:
        raise ValueError(f"transmittance must lie in (0, 1], got {transmittance}")
    e = np.broadcast_to(np.asarray(efficiency, dtype=float), stokes.shape[3:])
    c2, s2 = np.cos(2 * angle)[..., None], np.sin(2 * angle)[..., None]
    return transmittance / 2 * (stokes[:, :, 0] + e * (stokes[:, :, 1] * c2 + stokes[:, :, 2] * s2))


def sensor_plane(
    intensity: np.ndarray, colour: bool, mono_weights: tuple[float, ...] = MONO_WEIGHTS
) -> np.ndarray:
    """One value per pixel (H, W): the super-pixel's Bayer channel (colour) or the weighted channels (mono).

    A single-channel ``intensity`` (H, W, 1) is a mono sensor's already.
    """
    intensity = np.asarray(intensity, dtype=float)
    if intensity.ndim != 3:
        raise ValueError(f"expected an intensity image (H, W, C), got shape {intensity.shape}")
    channels = intensity.shape[2]
    if colour:
        if channels != 3:
            raise ValueError(f"the colour sensor needs RGB intensities (C = 3), got C = {channels}")
        index = colour_channels(intensity.shape[:2])
        return np.take_along_axis(intensity, index[..., None], axis=2)[..., 0]
    if channels == 1:
        return intensity[..., 0]
    weights = np.asarray(mono_weights, dtype=float)
    if weights.shape != (channels,) or not np.isclose(weights.sum(), 1.0):
        raise ValueError(f"mono weights must be {channels} values summing to 1, got {mono_weights}")
    return intensity @ weights


def apply_crosstalk(image: np.ndarray, fraction: float) -> np.ndarray:
    """Nearest-neighbour crosstalk (H, W), eq ``dofp_crosstalk``: ``fraction`` comes from the 4-neighbours.

    Borders reflect (without repeating the edge), which keeps the 2x2 pattern's parity.

    >>> apply_crosstalk(np.array([[0.0, 4.0], [4.0, 0.0]]), 0.25).tolist()
    [[1.0, 3.0], [3.0, 1.0]]
    """
    if not 0.0 <= fraction <= 0.5:
        raise ValueError(f"crosstalk fraction must lie in [0, 0.5], got {fraction}")
    image = np.asarray(image, dtype=float)
    if image.ndim != 2 or min(image.shape) < 2:
        raise ValueError(f"expected a mosaic (H, W) of at least 2x2 pixels, got shape {image.shape}")
    if fraction == 0.0:
        return image
    p = np.pad(image, 1, mode="reflect")
    neighbours = p[:-2, 1:-1] + p[2:, 1:-1] + p[1:-1, :-2] + p[1:-1, 2:]
    return (1.0 - fraction) * image + fraction / 4.0 * neighbours


def digitize(
    signal: np.ndarray,
    full_well_e: float,
    read_noise_e: float,
    adc_bits: int,
    rng: np.random.Generator | None,
) -> np.ndarray:
    """Shot and read noise and the ADC, eq ``dofp_adc``: signal (1.0 = full well) to DN, uint16.

    ``rng`` None is the noise-free limit (the ADC's rounding and saturation stay).

    >>> digitize(np.array([[0.0, 0.5, 2.0]]), 10000.0, 2.5, 12, None).tolist()
    [[0, 2048, 4095]]
    """
    if not full_well_e > 0.0 or not read_noise_e >= 0.0:
        raise ValueError(f"full well must be > 0 and read noise >= 0 [e-], got {full_well_e}, {read_noise_e}")
    if not 1 <= adc_bits <= 16:
        raise ValueError(f"ADC bits must lie in [1, 16], got {adc_bits}")
    electrons = np.clip(np.asarray(signal, dtype=float), 0.0, None) * full_well_e
    if rng is not None:
        electrons = rng.poisson(electrons).astype(float) + rng.normal(0.0, read_noise_e, electrons.shape)
    top = 2**adc_bits - 1
    return np.clip(np.round(electrons / full_well_e * top), 0, top).astype(np.uint16)


@dataclass(frozen=True)
class DofpSensor:
    """A DoFP sensor's parameters (see the module docstring's equations).

    Attributes
    ----------
    pattern : tuple of tuple of float
        Nominal 2x2 micro-polarizer angles [deg], row 0 then row 1.
    extinction_ratio : float or tuple of float
        ER [-], one, or one per channel (R, G, B) for the colour sensor.
    transmittance : float
        ``t``, the sum of the principal transmittances [-], in (0, 1].
    angle_sigma_deg : float
        Standard deviation of the per-pixel angle defects [deg].
    crosstalk : float
        Fraction of a pixel's signal that comes from its 4-neighbours [-], [0, 0.5].
    colour : bool
        IMX250MYR-like colour sensor (RGGB over super-pixels) or mono.
    full_well_e, read_noise_e : float
        Full-well capacity and read noise [e-].
    adc_bits : int
        ADC resolution [bit]; DN = 2^bits - 1 at full well.
    noise : bool
        Shot and read noise on (off: the noise-free limit).
    """

    pattern: Pattern = IMX250_PATTERN
    extinction_ratio: float | tuple[float, ...] = DEFAULT_EXTINCTION_RATIO
    transmittance: float = 1.0
    angle_sigma_deg: float = 0.0
    crosstalk: float = 0.0
    colour: bool = False
    full_well_e: float = 10000.0
    read_noise_e: float = 2.5
    adc_bits: int = 12
    noise: bool = True

    def __post_init__(self) -> None:
        readout_model.check_pattern(self.pattern)
        ratio = np.atleast_1d(np.asarray(self.extinction_ratio, dtype=float))
        if ratio.shape not in ((1,), (3,)) or (ratio.size == 3 and not self.colour):
            raise ValueError("extinction_ratio: one value, or three (R, G, B) for the colour sensor")
        extinction_efficiency(ratio)
        if not 0.0 < self.transmittance <= 1.0:
            raise ValueError(f"transmittance must lie in (0, 1], got {self.transmittance}")
        pixel_angles((2, 2), self.pattern, self.angle_sigma_deg, np.random.default_rng(0))
        apply_crosstalk(np.zeros((2, 2)), self.crosstalk)
        digitize(np.zeros((1, 1)), self.full_well_e, self.read_noise_e, self.adc_bits, None)

    @property
    def efficiency(self) -> np.ndarray:
        """``e`` per channel (1 or 3,) [-]."""
        return np.atleast_1d(extinction_efficiency(self.extinction_ratio))

    @property
    def full_scale(self) -> int:
        """The DN of a full well."""
        return 2**self.adc_bits - 1

    @property
    def readout(self) -> DofpReadout:
        """What reading this sensor's raw needs (:class:`polarwater_detector.dofp.DofpReadout`)."""
        ratio = tuple(np.atleast_1d(self.extinction_ratio).astype(float).tolist())
        shared = ("pattern", "colour", "adc_bits", "transmittance")
        return DofpReadout(**{name: getattr(self, name) for name in shared}, extinction_ratio=ratio)

    def metadata(self) -> dict[str, Any]:
        """The sensor as JSON-ready values, the pattern order included (for a frame's metadata)."""
        record = asdict(self)
        record["pattern"] = [list(row) for row in self.pattern]
        record["extinction_ratio"] = np.atleast_1d(self.extinction_ratio).astype(float).tolist()
        record["stokes_frame"] = "camera: x image-right, y image-down, angles from x towards y"
        record["colour_filter"] = "RGGB over 2x2 polarizer super-pixels" if self.colour else "mono"
        return record


def raw_mosaic(
    stokes: np.ndarray, sensor: DofpSensor, angles_deg: np.ndarray, rng: np.random.Generator | None = None
) -> np.ndarray:
    """The raw mosaic (H, W) uint16 DN of Stokes images (H, W, 3 or 4, C) in the camera frame.

    ``stokes`` are exposed (1.0 = full well); ``angles_deg`` (H, W) are the camera's
    :func:`pixel_angles`; ``rng`` draws the noise when ``sensor.noise`` is on.
    """
    if sensor.noise and rng is None:
        raise ValueError("a noisy sensor needs a seeded numpy Generator")
    intensity = analyzer_intensity(stokes, angles_deg, sensor.transmittance, sensor.efficiency)
    signal = apply_crosstalk(sensor_plane(intensity, sensor.colour), sensor.crosstalk)
    return digitize(
        signal, sensor.full_well_e, sensor.read_noise_e, sensor.adc_bits, rng if sensor.noise else None
    )


def stokes_from_raw(raw: np.ndarray, sensor: DofpSensor) -> np.ndarray:
    """Stokes images (H, W, 3, C) in the camera frame from a raw mosaic, in full wells.

    The detector's reading (:func:`polarwater_detector.dofp.stokes_from_raw`) with the sensor's
    nominal readout: demosaiced by polanalyser, corrected for ``t`` and ``e``.
    """
    return readout_model.stokes_from_raw(raw, sensor.readout)


def stokes_from_angle_images(images: np.ndarray, sensor: DofpSensor) -> np.ndarray:
    """Stokes images (H, W, 3, C) in full wells from the four angle images of :func:`demosaic` [DN].

    :func:`polarwater_detector.dofp.stokes_from_angle_images` with the sensor's nominal readout.
    """
    return readout_model.stokes_from_angle_images(images, sensor.readout)


def polarization_products(stokes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DoLP [-] and AoLP [rad, 0..pi) (H, W, C) of Stokes images (H, W, 3, C), by polanalyser.

    DoLP is NaN where S0 is 0; from a noisy raw it may exceed 1.
    """
    import polanalyser as pa

    stokes = _check_stokes(stokes)
    with np.errstate(divide="ignore", invalid="ignore"):
        dolp = pa.cvtStokesToDoLP(stokes[:, :, :3], axis=2)
    return dolp, pa.cvtStokesToAoLP(stokes[:, :, :3], axis=2)


def _check_stokes(stokes: np.ndarray) -> np.ndarray:
    stokes = np.asarray(stokes)
    if stokes.ndim != 4 or stokes.shape[2] not in (3, 4):
        raise ValueError(f"expected Stokes images (H, W, 3 or 4, C), got shape {stokes.shape}")
    return stokes


def _check_shape(shape: tuple[int, int]) -> tuple[int, int]:
    if len(shape) != 2 or min(shape) < 1:
        raise ValueError(f"expected an image shape (H, W) >= 1, got {shape}")
    return int(shape[0]), int(shape[1])
