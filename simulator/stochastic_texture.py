"""Stochastic tiling of the ground textures: no tile repeats, however far the road runs.

A plain ``repeat`` bitmap shows its tile again every ``tile_m`` metres, which
reads as a checkerboard across a road seen at 1280x720. Here each ground
texture is a scalar pattern ``p`` in [0, 1] (stones, grain, blotches) times a
base colour, ``albedo = base (1 + spread (2 p - 1))``, and ``p`` is drawn by
the tiling-and-blending operator of Heitz & Neyret [1]_:

1. The tile is Gaussianized once: ``G = Phi^-1(F(p))`` with ``F`` the
   pattern's empirical distribution function, so ``G`` is standard normal;
   ``T^-1`` (:data:`LUT_SIZE` quantiles of ``p``) maps back.
2. The texture plane (in tile units) is cut into a triangle grid of side
   ``1 / 3`` tile (eq ``skewed_grid``); each grid vertex gets its own random
   offset and rotation of the tile from an integer hash of the vertex and the
   texture's seed (:func:`vertex_transforms`).
3. At a point with barycentric weights ``w_1..3`` in its triangle, the three
   transformed tiles are blended so that the variance is kept
   (eq ``variance_preserving_blend``)::

       G = sum_i w_i G_i / sqrt(sum_i w_i^2)

   and ``p = T^-1(Phi(G))`` has the tile's histogram again.

The same formulas run in numpy (:func:`stochastic_pattern`, for tests and
analysis) and in the Mitsuba texture plugin ``stochastic_tiles``
(:class:`StochasticTiles`), through an array namespace as in
:mod:`polarwater_simulator.sky`. Everything is deterministic from the seed,
which a scene draws from its ``textures`` stream.

References
----------
.. [1] E. Heitz, F. Neyret, "High-Performance By-Example Noise using a
   Histogram-Preserving Blending Operator", Proc. ACM Comput. Graph.
   Interact. Tech. 1(2), 2018 (HPG 2018).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from types import SimpleNamespace
from typing import Any

import numpy as np
from scipy.special import erf

LUT_SIZE = 256
GRID_SCALE = 2.0 * np.sqrt(3.0)  # Heitz & Neyret's triangle grid: vertices about 1/3 tile apart
VERTEX_OFFSET = 1048576.0  # keeps grid indices positive before they become unsigned integers
TILINGS = ("stochastic", "repeat")
DEFAULT_TILING = "stochastic"
_M1, _M2, _M3 = 0x7FEB352D, 0x846CA68B, 0x9E3779B9  # integer hash constants (lowbias32)


def validate_tiling(tiling: str) -> str:
    """Raise ``ValueError`` unless ``tiling`` is one of :data:`TILINGS`."""
    if tiling not in TILINGS:
        raise ValueError(f"unknown tiling {tiling!r}; choose one of {', '.join(TILINGS)}")
    return tiling


@dataclass(frozen=True)
class GaussianTile:
    """A Gaussianized pattern tile and its inverse transform.

    Attributes
    ----------
    gauss : ndarray, (n, n)
        ``Phi^-1(F(p))`` per texel [-]: standard normal values.
    lut : ndarray, (LUT_SIZE,)
        Quantiles of ``p`` at probabilities ``(k + 0.5) / LUT_SIZE`` [-].
    """

    gauss: np.ndarray
    lut: np.ndarray


def gaussianize(pattern: np.ndarray, lut_size: int = LUT_SIZE) -> GaussianTile:
    """Histogram transform ``T`` of step 1: a standard normal tile and the quantiles of ``p``.

    >>> tile = gaussianize(np.random.default_rng(0).uniform(size=(64, 64)) ** 3)
    >>> abs(round(float(tile.gauss.mean()), 6)), round(float(tile.gauss.std()), 2), tile.lut.shape
    (0.0, 1.0, (256,))
    """
    from scipy.special import ndtri

    values = np.asarray(pattern, dtype=float)
    ranks = np.argsort(np.argsort(values, axis=None, kind="stable"), kind="stable")
    gauss = ndtri((ranks + 0.5) / ranks.size).reshape(values.shape)
    lut = np.quantile(values, (np.arange(lut_size) + 0.5) / lut_size)
    return GaussianTile(gauss, lut)


NUMPY = SimpleNamespace(floor=np.floor, where=np.where, sqrt=np.sqrt, sin=np.sin, cos=np.cos)
NUMPY.uint = lambda x: np.asarray(x, dtype=np.float64).astype(np.uint32)
NUMPY.unit = lambda h: np.asarray(h, dtype=np.float64) / 4294967296.0


def _mix(h: Any) -> Any:
    """lowbias32 integer finalizer (C. Wellons): a well-mixed 32-bit hash of ``h``."""
    h = h ^ (h >> 16)
    h = h * _M1
    h = h ^ (h >> 15)
    h = h * _M2
    return h ^ (h >> 16)


def _seed_key(seed: int) -> int:
    """lowbias32 of the seed, in Python integers (masked to 32 bits)."""
    h = int(seed) & 0xFFFFFFFF
    h ^= h >> 16
    h = (h * _M1) & 0xFFFFFFFF
    h ^= h >> 15
    h = (h * _M2) & 0xFFFFFFFF
    return h ^ (h >> 16)


def skewed_grid(u: Any, v: Any, xp: Any = NUMPY) -> tuple[list[tuple[Any, Any]], list[Any]]:
    """Triangle-grid vertices and barycentric weights of points (u, v) [tile units] (eq ``skewed_grid``).

    The plane, scaled by :data:`GRID_SCALE`, is skewed so that equilateral
    triangles become half unit squares; a point's triangle is the lower or
    upper half of its square.

    Returns
    -------
    vertices : list of 3 (i, j)
        Integer grid coordinates (as floats) of the triangle's vertices.
    weights : list of 3 arrays
        Barycentric weights [-], summing to 1.

    >>> _, w = skewed_grid(np.array([0.1, 2.7]), np.array([0.4, -1.3]))
    >>> np.allclose(sum(w), 1.0), bool(min(float(x.min()) for x in w) >= 0.0)
    (True, True)
    """
    su, sv = u * GRID_SCALE, v * GRID_SCALE
    a = su - sv * (1.0 / np.sqrt(3.0))  # skewed coordinates
    b = sv * (2.0 / np.sqrt(3.0))
    ia, ib = xp.floor(a), xp.floor(b)
    fa, fb = a - ia, b - ib
    f3 = 1.0 - fa - fb
    lower = f3 > 0.0
    w1 = xp.where(lower, f3, -f3)
    w2 = xp.where(lower, fb, 1.0 - fb)
    w3 = xp.where(lower, fa, 1.0 - fa)
    v1 = (xp.where(lower, ia, ia + 1.0), xp.where(lower, ib, ib + 1.0))
    v2 = (xp.where(lower, ia, ia + 1.0), xp.where(lower, ib + 1.0, ib))
    v3 = (xp.where(lower, ia + 1.0, ia), xp.where(lower, ib, ib + 1.0))
    return [v1, v2, v3], [w1, w2, w3]


def vertex_transforms(i: Any, j: Any, seed: int, xp: Any = NUMPY) -> tuple[Any, Any, Any]:
    """Random tile offset (du, dv) in [0, 1) and rotation [rad] of grid vertex (i, j).

    Three draws from the lowbias32 hash of the vertex and ``seed``: the same
    vertex and seed always give the same transform.

    >>> a = vertex_transforms(np.array([3.0]), np.array([-5.0]), 7)
    >>> b = vertex_transforms(np.array([3.0]), np.array([-5.0]), 7)
    >>> c = vertex_transforms(np.array([3.0]), np.array([-5.0]), 8)
    >>> bool(a[0][0] == b[0][0]), bool(a[0][0] != c[0][0])
    (True, True)
    """
    h = _mix(xp.uint(i + VERTEX_OFFSET) * _M3 ^ _mix(xp.uint(j + VERTEX_OFFSET) ^ _seed_key(seed)))
    h2 = _mix(h ^ _M1)
    h3 = _mix(h2 ^ _M2)
    return xp.unit(h), xp.unit(h2), xp.unit(h3) * (2.0 * np.pi)


def tile_coordinates(u: Any, v: Any, seed: int, xp: Any = NUMPY) -> list[tuple[Any, Any, Any]]:
    """The three tile lookups (u_k, v_k, w_k) of step 2 for points (u, v) [tile units]."""
    vertices, weights = skewed_grid(u, v, xp)
    out = []
    for (i, j), w in zip(vertices, weights, strict=True):
        du, dv, angle = vertex_transforms(i, j, seed, xp)
        c, s = xp.cos(angle), xp.sin(angle)
        out.append((c * u - s * v + du, s * u + c * v + dv, w))
    return out


def _normal_cdf(x: Any, xp: Any) -> Any:
    return 0.5 * (1.0 + xp.erf(x * (1.0 / np.sqrt(2.0))))


def inverse_transform(gauss: Any, lut: Any, xp: Any) -> Any:
    """``T^-1``: the pattern value of a standard normal value, by linear interpolation of ``lut``."""
    n = int(LUT_SIZE)
    position = _normal_cdf(gauss, xp) * n - 0.5
    return xp.lut(lut, xp.clip(position, 0.0, n - 1.0))


def bilinear_repeat(tile: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a wrapped (n, n) tile at (u, v) [tile units], as Mitsuba's ``repeat`` bitmap.

    Row ``r`` holds v in [r / n, (r + 1) / n), column ``c`` u likewise; texel centres at half steps.

    >>> bilinear_repeat(np.arange(4.0).reshape(2, 2), np.array([0.25, 1.25]), np.array([0.25, 0.25])).tolist()
    [0.0, 0.0]
    """
    n_rows, n_cols = tile.shape
    x = np.asarray(u) * n_cols - 0.5
    y = np.asarray(v) * n_rows - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    c0, r0 = x0.astype(np.int64) % n_cols, y0.astype(np.int64) % n_rows
    c1, r1 = (c0 + 1) % n_cols, (r0 + 1) % n_rows
    top = tile[r0, c0] * (1 - fx) + tile[r0, c1] * fx
    bottom = tile[r1, c0] * (1 - fx) + tile[r1, c1] * fx
    return top * (1 - fy) + bottom * fy


NUMPY_FULL = SimpleNamespace(
    **vars(NUMPY),
    erf=erf,
    clip=np.clip,
    lut=lambda table, position: np.interp(position, np.arange(len(table)), table),
)


def stochastic_pattern(
    x_m: np.ndarray, y_m: np.ndarray, tile: GaussianTile, tile_m: float, seed: int
) -> np.ndarray:
    """The pattern ``p`` [-] at world points (x, y) [m] with stochastic tiling (steps 2 and 3).

    Examples
    --------
    The blended field keeps the histogram of a far-from-Gaussian tile (its quartiles), where a
    plain average of three tiles would pull it towards the mean:

    >>> g = np.linspace(0.0, 1.0, 64, endpoint=False)
    >>> p = (1.0 + np.sin(2 * np.pi * g)[:, None] * np.sin(4 * np.pi * g)[None, :]) / 2
    >>> x, y = np.random.default_rng(1).uniform(-50, 50, (2, 40000))
    >>> q = stochastic_pattern(x, y, gaussianize(p), 0.5, seed=3)
    >>> r = repeated_pattern(x, y, p, 0.5)
    >>> bool(np.abs(np.quantile(q, [0.25, 0.5, 0.75]) - np.quantile(r, [0.25, 0.5, 0.75])).max() < 0.02)
    True
    """
    u, v = np.asarray(x_m) / tile_m, np.asarray(y_m) / tile_m
    gauss = 0.0
    norm = 0.0
    for uk, vk, wk in tile_coordinates(u, v, seed):
        gauss = gauss + wk * bilinear_repeat(tile.gauss, uk, vk)
        norm = norm + wk * wk
    return inverse_transform(gauss / np.sqrt(norm), tile.lut, NUMPY_FULL)


def repeated_pattern(x_m: np.ndarray, y_m: np.ndarray, pattern: np.ndarray, tile_m: float) -> np.ndarray:
    """The pattern at world points (x, y) [m] with plain ``repeat`` tiling (the former textures)."""
    return bilinear_repeat(pattern, np.asarray(x_m) / tile_m, np.asarray(y_m) / tile_m)


@cache
def gaussian_tile(pattern_key: tuple[str, int]) -> GaussianTile:
    """The Gaussianized tile of a named ground pattern (``("gravel", seed)``...), computed once."""
    from polarwater_simulator import materials

    return gaussianize(materials.pattern(*pattern_key))


# ---------------------------------------------------------------- the Mitsuba plugin


def _drjit_namespace() -> SimpleNamespace:
    import drjit as dr
    import mitsuba as mi

    def lut(table: Any, position: Any) -> Any:
        index = mi.UInt32(dr.floor(position))
        upper = dr.minimum(index + 1, LUT_SIZE - 1)
        t = position - mi.Float(index)
        return dr.lerp(dr.gather(mi.Float, table, index), dr.gather(mi.Float, table, upper), t)

    functions = {"floor": dr.floor, "where": dr.select, "sqrt": dr.sqrt, "sin": dr.sin, "cos": dr.cos}
    functions |= {"erf": dr.erf, "clip": dr.clip, "lut": lut}
    functions["uint"] = lambda x: mi.UInt32(x)
    functions["unit"] = lambda h: mi.Float(h) * (1.0 / 4294967296.0)
    return SimpleNamespace(**functions)


def _get(props: Any, name: str, default: Any = None) -> Any:
    value: Any = props.get(name, default)
    return value


def register() -> None:
    """Register the texture plugin ``stochastic_tiles`` for the current variant."""
    import drjit as dr
    import mitsuba as mi

    class StochasticTiles(mi.Texture):
        """``base (1 + spread (2 p - 1))`` with ``p`` stochastically tiled (plugin ``stochastic_tiles``).

        Properties
        ----------
        gauss : texture
            The Gaussianized tile: a raw, repeating, bilinear ``bitmap`` in tile units.
        lut : str
            ``T^-1`` as :data:`LUT_SIZE` comma-separated quantiles of ``p``.
        base : texture
            The base colour (an ``srgb`` texture: spectral variants upsample it).
        spread : float
            Relative albedo swing of the pattern [-].
        tile_m : float
            Tile size [m]; the surface's uv are world (x, y) [m].
        seed : int
            Seed of the vertex transforms.
        """

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self.gauss: Any = _get(props, "gauss")
            self.base: Any = _get(props, "base")
            values = np.array([float(v) for v in str(_get(props, "lut")).split(",")])
            if values.size != LUT_SIZE:
                raise ValueError(f"lut must hold {LUT_SIZE} values, got {values.size}")
            self.lut_values = values
            self.lut = mi.Float(values)
            self.spread = float(_get(props, "spread", 0.5))
            self.tile_m = float(_get(props, "tile_m", 1.0))
            self.seed = int(_get(props, "seed", 0))
            self.xp = _drjit_namespace()

        def _factor(self, si: Any, active: Any) -> Any:
            uv = mi.Point2f(si.uv)
            u, v = uv.x * (1.0 / self.tile_m), uv.y * (1.0 / self.tile_m)
            gauss: Any = mi.Float(0.0)
            norm: Any = mi.Float(0.0)
            for uk, vk, wk in tile_coordinates(u, v, self.seed, self.xp):
                si.uv = mi.Point2f(uk, vk)
                gauss += wk * self.gauss.eval_1(si, active)
                norm += wk * wk
            si.uv = uv
            p = inverse_transform(gauss / dr.sqrt(norm), self.lut, self.xp)
            return 1.0 + self.spread * (2.0 * p - 1.0)

        def eval(self, si: Any, active: Any = True) -> Any:
            factor = self._factor(si, active)
            return self.base.eval(si, active) * factor

        def eval_1(self, si: Any, active: Any = True) -> Any:
            factor = self._factor(si, active)
            return self.base.eval_1(si, active) * factor

        def eval_3(self, si: Any, active: Any = True) -> Any:
            factor = self._factor(si, active)
            return self.base.eval_3(si, active) * factor

        def mean(self) -> Any:
            return self.base.mean() * (1.0 + self.spread * (2.0 * float(self.lut_values.mean()) - 1.0))

        def is_spatially_varying(self) -> bool:
            return True

        def traverse(self, callback: Any) -> None:
            pass

        def parameters_changed(self, keys: Any = None) -> None:
            pass

        def to_string(self) -> str:
            return f"StochasticTiles[tile_m={self.tile_m}, spread={self.spread}, seed={self.seed}]"

    mi.register_texture("stochastic_tiles", lambda props: StochasticTiles(props))


def texture_dict(
    tile: GaussianTile, base: tuple[float, float, float], spread: float, tile_m: float, seed: int
) -> dict[str, Any]:
    """The ``stochastic_tiles`` texture of a Gaussianized tile, base colour, spread, tile size and seed."""
    import mitsuba as mi

    return {
        "type": "stochastic_tiles",
        "gauss": {
            "type": "bitmap",
            "data": mi.TensorXf(np.ascontiguousarray(tile.gauss[..., None], dtype=np.float32)),
            "raw": True,
            "wrap_mode": "repeat",
            "filter_type": "bilinear",
        },
        "base": {"type": "srgb", "color": [float(c) for c in base]},
        "lut": ",".join(f"{v:.9g}" for v in tile.lut),
        "spread": float(spread),
        "tile_m": float(tile_m),
        "seed": int(seed) & 0x7FFFFFFF,
    }
