"""Materials as Mitsuba BSDF dicts, with small procedural textures.

Polarization matters here (see DEVELOPERS.md): ``diffuse`` and rough
dielectrics depolarize, while ``pplastic`` (polarized plastic: a specular
microfacet layer over a diffuse base) and the smooth ``dielectric`` keep
polarization. Dry asphalt, wet ground, paint and car bodies therefore use
``pplastic``, so that they polarize a little in the render, as they do in the
real data and where the detector's false positives come from.

Texture coordinates of the ground meshes are world (x, y) in metres. Each
ground texture (asphalt, gravel, grass) is a scalar :func:`pattern` in [0, 1]
times a base colour, ``albedo = base (1 + spread (2 p - 1))``, laid over the
ground by ``tiling``: ``"stochastic"`` (default: Heitz & Neyret's
tiling-and-blending, :mod:`polarwater_simulator.stochastic_texture`, so no
tile repeats) or ``"repeat"`` (the former plain ``repeat`` bitmaps, whose
tile shows again every ``tile_m``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

WATER_IOR = 1.333
TEXTURE_PX = 256
ASPHALT_TILE_M = 2.0
ASPHALT_TEXTURE_PX = 1024  # 2 mm texels: the ZED's pixel covers 7 mm of road across at 5 m
STONE_SPACING_MM = 9.0  # mean distance between aggregate centres: stones of about 4 to 20 mm


@dataclass(frozen=True)
class TextureSeeds:
    """Seeds of the procedural textures of one scene (drawn from its ``textures`` stream), and their tiling.

    The default seeds are the fixed ones textures used before they had a stream of their own; a
    scene gets its own from :func:`polarwater_simulator.world.texture_seeds`. ``tiling`` is one of
    :data:`polarwater_simulator.stochastic_texture.TILINGS` (``ground.tiling`` of a scene).
    """

    asphalt: int = 11
    gravel: int = 12
    grass: int = 13
    tiling: str = "stochastic"


SEED_FIELDS = ("asphalt", "gravel", "grass")


@dataclass(frozen=True)
class GroundTexture:
    """A ground texture: base colour [-], relative swing of its pattern [-] and tile size [m]."""

    base: tuple[float, float, float]
    spread: float
    tile_m: float


GROUND_TEXTURES = {
    "asphalt": GroundTexture((0.10, 0.10, 0.095), 0.6, ASPHALT_TILE_M),
    "gravel": GroundTexture((0.24, 0.20, 0.15), 0.7, 1.0),
    "grass": GroundTexture((0.06, 0.14, 0.04), 0.6, 1.5),
}


FIXED_TEXTURES = TextureSeeds()


@cache
def _noise(seed: int, size: int = TEXTURE_PX, grain: float = 0.4) -> np.ndarray:
    """Tileable texture in [0, 1], (size, size): aggregate-like grain over soft blotches.

    ``grain`` weights the per-texel grain (stones a few mm across, blurred a
    little) against smooth periodic waves (patches and stains). Fine texture
    is what stereo matching locks onto, as on real asphalt.
    """
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / size
    blotches = np.zeros((size, size))
    for octave in range(3):
        freq = 2 ** (octave + 1)
        for _ in range(4):
            kx, ky = rng.integers(-freq, freq + 1, 2)
            blotches += (
                rng.normal()
                / (octave + 1)
                * np.cos(2 * np.pi * (kx * x + ky * y) + rng.uniform(0, 2 * np.pi))
            )
    fine = rng.normal(size=(size, size))
    fine = 0.5 * fine + 0.125 * sum(np.roll(fine, shift, axis) for shift in (-1, 1) for axis in (0, 1))
    field = grain * fine / fine.std() + (1 - grain) * blotches / max(blotches.std(), 1e-9)
    field -= field.min()
    return field / field.max()


@cache
def aggregate(
    seed: int,
    size: int = ASPHALT_TEXTURE_PX,
    tile_m: float = ASPHALT_TILE_M,
    spacing_mm: float = STONE_SPACING_MM,
) -> np.ndarray:
    """Tileable asphalt albedo pattern in [0, 1], (size, size): stones in dark binder.

    Stone centres are uniform random points (mean spacing ``spacing_mm``);
    every texel belongs to its nearest centre (a periodic Voronoi tessellation,
    so cells span roughly half to twice the spacing), each stone gets its own
    brightness, and a thin dark seam of binder runs where two cells meet. The
    aggregate of dense asphalt is 4 to 20 mm across (EN 13108-1 gradings
    AC 8 to AC 22), which the ZED resolves on the near road.

    >>> a = aggregate(1, size=64, tile_m=0.128, spacing_mm=8.0)
    >>> a.shape, float(a.min()), float(a.max())
    ((64, 64), 0.0, 1.0)
    """
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    count = max(4, int(round((tile_m * 1000.0 / spacing_mm) ** 2)))
    centres = rng.uniform(0.0, size, (count, 2))
    rows, cols = np.mgrid[0:size, 0:size]
    texels = np.stack([rows.ravel(), cols.ravel()], axis=-1) + 0.5
    distance, index = cKDTree(centres, boxsize=size).query(texels, k=2, workers=-1)
    brightness = rng.lognormal(0.0, 0.45, count)
    seam_px = 0.6e-3 / (tile_m / size)  # 0.6 mm of binder either side of a cell edge
    seam = np.clip((distance[:, 1] - distance[:, 0]) / max(seam_px, 1e-9), 0.0, 1.0)
    field = ((0.35 + 0.65 * seam) * brightness[index[:, 0]]).reshape(size, size)
    low, high = np.percentile(field, (0.5, 99.5))
    return np.clip((field - low) / max(high - low, 1e-9), 0.0, 1.0)


def pattern(kind: str, seed: int) -> np.ndarray:
    """The scalar pattern in [0, 1] of a ground texture (``asphalt``, ``gravel``, ``grass``), one tile.

    Asphalt: 70 % :func:`aggregate` stones, 30 % soft blotches (2 m tile of 1024 texels); gravel
    (1 m) and grass (1.5 m): grain over blotches (:func:`_noise`, 256 texels).
    """
    if kind == "asphalt":
        return 0.7 * aggregate(seed) + 0.3 * _noise(seed, size=ASPHALT_TEXTURE_PX, grain=0.0)
    if kind in ("gravel", "grass"):
        return _noise(seed)
    raise ValueError(f"unknown ground texture {kind!r}; choose one of {', '.join(GROUND_TEXTURES)}")


def _albedo_rgb(kind: str, seed: int, darken: float = 1.0) -> np.ndarray:
    """The former ``repeat`` bitmap of a ground texture: ``base (1 + spread (2 p - 1))`` per texel."""
    texture = GROUND_TEXTURES[kind]
    if kind == "asphalt":
        return _asphalt_albedo(seed) * darken
    return _textured(texture.base, texture.spread, seed=seed) * darken


def ground_texture(kind: str, seeds: TextureSeeds, darken: float = 1.0) -> dict[str, Any]:
    """The albedo texture of a ground kind (``asphalt``, ``gravel``, ``grass``), tiled by ``seeds.tiling``."""
    from polarwater_simulator import stochastic_texture

    texture = GROUND_TEXTURES[kind]
    seed = int(getattr(seeds, kind))
    if stochastic_texture.validate_tiling(seeds.tiling) == "repeat":
        return _bitmap(_albedo_rgb(kind, seed, darken), texture.tile_m)
    base = tuple(float(c) * darken for c in texture.base)
    tile = stochastic_texture.gaussian_tile((kind, seed))
    return stochastic_texture.texture_dict(tile, base, texture.spread, texture.tile_m, seed)  # type: ignore[arg-type]


def _bitmap(rgb: np.ndarray, tile_m: float) -> dict[str, Any]:
    import mitsuba as mi

    # a Bitmap (not a raw "data" tensor) so that spectral variants upsample the RGB values
    bitmap = mi.Bitmap(np.ascontiguousarray(rgb, dtype=np.float32), mi.Bitmap.PixelFormat.RGB)
    return {
        "type": "bitmap",
        "bitmap": bitmap,
        "wrap_mode": "repeat",
        "filter_type": "bilinear",
        "to_uv": mi.ScalarTransform4f().scale([1.0 / tile_m, 1.0 / tile_m, 1.0]),
    }


def _textured(base: tuple[float, float, float], spread: float, seed: int) -> np.ndarray:
    noise = _noise(seed)[..., None]
    return np.clip(np.asarray(base) * (1.0 + spread * (noise - 0.5) * 2.0), 0.0, 1.0)


def asphalt(darken: float = 1.0, alpha: float = 0.35, seeds: TextureSeeds = FIXED_TEXTURES) -> dict[str, Any]:
    """Dark, rough asphalt (``pplastic``) with visible aggregate; ``darken`` < 1 and low alpha make it wet.

    The albedo is the :func:`aggregate` pattern (stones of 4 to 20 mm) over
    soft patches and stains at the scale of metres.
    """
    albedo = ground_texture("asphalt", seeds, darken)
    return {"type": "pplastic", "diffuse_reflectance": albedo, "alpha": alpha}


@cache
def _asphalt_albedo(seed: int) -> np.ndarray:
    """The dry asphalt albedo of one texture seed (computed once: every road patch and rim shares it)."""
    texture = GROUND_TEXTURES["asphalt"]
    base = np.asarray(texture.base)
    stones = pattern("asphalt", seed)[..., None]
    albedo = np.clip(base * (1.0 + texture.spread * (stones - 0.5) * 2.0), 0.0, 1.0)
    albedo.setflags(write=False)
    return albedo


def gravel(darken: float = 1.0, alpha: float = 0.5, seeds: TextureSeeds = FIXED_TEXTURES) -> dict[str, Any]:
    """Brown, rough, textured gravel (``pplastic``); ``darken`` < 1 and low alpha make it wet."""
    albedo = ground_texture("gravel", seeds, darken)
    return {"type": "pplastic", "diffuse_reflectance": albedo, "alpha": alpha}


def ground(kind: str, wet: bool = False, seeds: TextureSeeds = FIXED_TEXTURES) -> dict[str, Any]:
    """Return the ground material; wet ground is darker and glossier (the paper's wet rim)."""
    factory = {"asphalt": asphalt, "gravel": gravel}
    if kind not in factory:
        raise ValueError(f"unknown ground {kind!r}; choose one of {', '.join(factory)}")
    return factory[kind](darken=0.55, alpha=0.06, seeds=seeds) if wet else factory[kind](seeds=seeds)


def lane_markings(
    road_width_m: float,
    dash_m: float = 3.0,
    period_m: float = 12.0,
    seeds: TextureSeeds = FIXED_TEXTURES,
    fade: float = 0.0,
) -> dict[str, Any]:
    """Asphalt blended with white paint: a dashed centre line and two edge lines.

    ``fade`` in [0, 1] is the share of paint worn off (``ground.wear.marking_fade``): the
    paint's blend weight is ``1 - fade``.
    """
    import mitsuba as mi

    nx, ny = 240, 140
    x = (np.arange(nx) + 0.5) / nx * period_m
    y = (np.arange(ny) + 0.5) / ny * road_width_m - road_width_m / 2
    yy, xx = np.meshgrid(y, x, indexing="ij")
    centre = (np.abs(yy) < 0.06) & (xx < dash_m)
    edges = np.abs(np.abs(yy) - (road_width_m / 2 - 0.25)) < 0.075
    weight = (centre | edges).astype(np.float32)[..., None]
    if fade > 0:
        weight = weight * np.float32(1.0 - fade)
    to_uv = (
        mi.ScalarTransform4f().scale([1 / period_m, 1 / road_width_m, 1]).translate([0, road_width_m / 2, 0])
    )
    paint = {
        "type": "pplastic",
        "diffuse_reflectance": {"type": "rgb", "value": [0.65, 0.65, 0.62]},
        "alpha": 0.3,
    }
    return {
        "type": "blendbsdf",
        "weight": {
            "type": "bitmap",
            "data": mi.TensorXf(weight),
            "wrap_mode": "repeat",
            "filter_type": "bilinear",
            "raw": True,
            "to_uv": to_uv,
        },
        "bsdf_0": asphalt(seeds=seeds),
        "bsdf_1": paint,
    }


def grass(seeds: TextureSeeds = FIXED_TEXTURES) -> dict[str, Any]:
    """Green, textured, matte verges (``diffuse``: grass depolarizes)."""
    return {"type": "diffuse", "reflectance": ground_texture("grass", seeds)}


def water() -> dict[str, Any]:
    """Return a smooth water surface: it keeps full polarization."""
    return {"type": "dielectric", "int_ior": WATER_IOR, "ext_ior": 1.0}


CAR_COLOURS = ((0.5, 0.05, 0.04), (0.05, 0.1, 0.35), (0.6, 0.6, 0.6), (0.04, 0.04, 0.04))


def solid(name: str) -> dict[str, Any]:
    """Materials of the objects above the ground."""
    if name.startswith("car_paint_"):
        colour = CAR_COLOURS[int(name.rsplit("_", 1)[1]) % len(CAR_COLOURS)]
        return {
            "type": "pplastic",
            "diffuse_reflectance": {"type": "rgb", "value": list(colour)},
            "alpha": 0.08,
        }
    table: dict[str, dict[str, Any]] = {
        "concrete": {
            "type": "pplastic",
            "diffuse_reflectance": {"type": "rgb", "value": [0.35, 0.34, 0.32]},
            "alpha": 0.4,
        },
        "metal": {"type": "roughconductor", "material": "Al", "alpha": 0.25},
        "glass_dark": {
            "type": "pplastic",
            "diffuse_reflectance": {"type": "rgb", "value": [0.02, 0.02, 0.025]},
            "alpha": 0.02,
        },
        "bark": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.12, 0.08, 0.05]}},
        "foliage": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.05, 0.12, 0.04]}},
    }
    if name not in table:
        raise ValueError(f"unknown material {name!r}")
    return table[name]


def particles(sigma_t_per_m: float, albedo: float, g: float = 0.0) -> dict[str, Any]:
    """Suspended particles: a homogeneous medium with a depolarizing phase function (asymmetry g)."""
    return {
        "type": "homogeneous",
        "sigma_t": float(sigma_t_per_m),
        "albedo": {"type": "spectrum", "value": float(albedo)},
        "phase": {"type": "depolarizing_hg", "g": float(g)},
    }
