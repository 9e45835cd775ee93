"""Road wear: cracks, sealed patches, tyre tracks, manhole and drain covers, damp patches, faded paint.

Each wear mark is a flat polygon a fraction of a millimetre above the road (each kind at its
own height, :data:`WEAR_KINDS`, so that marks that cross do not flicker), with a material of
the ground models of :mod:`~polarwater_simulator.materials`, so it polarizes as the road does:

``crack``
    A thin dark line (a random walk 0.5 to 3 m long, 1 to 2 cm wide): the ground material
    darkened to 0.35, rough.
``sealed``
    A rectangular repair of fresh, darker and smoother asphalt or gravel (``pplastic``).
``damp``
    An irregular damp patch without standing water: darker (0.75) and a little glossier than
    dry ground, much less than the wet rim of a puddle.
``manhole``, ``drain``
    A round cover 0.6 m across in the lane, or a 0.5 x 0.3 m grating by the road edge, of
    cast iron (``roughconductor``; Mitsuba has no iron table, so chromium, whose n and k are close).

Tyre tracks (``ground.wear.tyre_tracks`` > 0) are two strips 0.35 m wide in each lane,
polished by tyres: darker by that fraction and glossier, cut around the puddles and their
rims as the road is. Faded markings (``ground.wear.marking_fade``) take paint off the lane
markings (:func:`polarwater_simulator.materials.lane_markings`).

Marks are drawn from the ``road_wear`` stream, clear of the puddles and their rims (not of the
confusers' patches, so that turning confusers on moves no wear mark).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from polarwater_simulator import materials, shapes
from polarwater_simulator.confusers import rectangle
from polarwater_simulator.scene_config import SceneConfig

WEAR_KINDS = {"crack": 0.0014, "sealed": 0.0006, "damp": 0.0008, "manhole": 0.0016, "drain": 0.0016}
"""Each wear kind and its height above the road [m]."""
TRACK_HEIGHT_M = 0.0004
TRACK_WIDTH_M = 0.35
TRACK_STEP_M = 0.25
WEAR_CLEARANCE_M = 0.15
PLACEMENT_TRIES = 100


@dataclass(frozen=True)
class Mark:
    """A wear mark: kind, centre (world xy) and outline relative to it [m]."""

    kind: str
    centre: tuple[float, float]
    outline: np.ndarray

    def describe(self) -> dict[str, Any]:
        """Describe the mark for the frame metadata."""
        return {
            "kind": self.kind,
            "centre_m": list(self.centre),
            "area_m2": shapes.polygon_area(self.outline),
        }


def crack_outline(rng: np.random.Generator) -> np.ndarray:
    """A crack's outline: a random-walk polyline, thickened to a strip 1 to 2 cm wide.

    >>> o = crack_outline(np.random.default_rng(0))
    >>> o.shape[1], bool(shapes.polygon_area(o) < 0.1)
    (2, True)
    """
    steps = int(rng.integers(6, 20))
    heading = rng.uniform(0, np.pi) + np.cumsum(rng.normal(0, 0.35, steps))
    step = rng.uniform(0.1, 0.18)
    points = np.vstack(
        [[0.0, 0.0], np.cumsum(step * np.stack([np.cos(heading), np.sin(heading)], 1), axis=0)]
    )
    points -= points.mean(axis=0)
    tangent = np.gradient(points, axis=0)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], 1) / np.linalg.norm(tangent, axis=1, keepdims=True)
    width = rng.uniform(0.005, 0.01) * (1 - 0.6 * np.abs(np.linspace(-1, 1, len(points))))
    return np.vstack([points + normal * width[:, None], (points - normal * width[:, None])[::-1]])


def _outline(kind: str, rng: np.random.Generator) -> np.ndarray:
    if kind == "crack":
        return crack_outline(rng)
    if kind == "sealed":
        return rectangle(
            float(rng.uniform(0.8, 4.0)), float(rng.uniform(0.5, 2.0)), float(rng.normal(0, 0.05))
        )
    if kind == "damp":
        return shapes.puddle_outline(float(rng.uniform(0.3, 1.5)), 0.35, rng)
    if kind == "manhole":
        t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        return 0.3 * np.stack([np.cos(t), np.sin(t)], 1)
    return rectangle(0.5, 0.3, 0.0)


def place_marks(
    config: SceneConfig, obstacles: list[tuple[np.ndarray, float]], rng: np.random.Generator
) -> list[Mark]:
    """Wear marks on the road (``ground.wear``), clear of ``obstacles`` (puddles: centre, reach)."""
    w, g = config.ground.wear, config.ground
    half = g.road_width_m / 2
    start = config.drive.start_m
    placed = list(obstacles)
    marks: list[Mark] = []
    counts = {
        "crack": w.cracks,
        "sealed": w.sealed_patches,
        "damp": w.damp_patches,
        "manhole": w.manholes,
        "drain": w.drains,
    }
    for kind, count in counts.items():
        for _ in range(count):
            for _try in range(PLACEMENT_TRIES):
                outline = _outline(kind, rng)
                x = float(rng.uniform(start + 1.0, min(g.length_m, start + w.distance_m)))
                if kind == "drain":
                    y = float(rng.choice([1.0, -1.0])) * (half - 0.3)
                else:
                    y = float(rng.uniform(-half + 0.3, half - 0.3))
                centre = np.array([x, y])
                reach = float(np.max(np.hypot(*outline.T)))
                clear = not any(np.hypot(*(centre - c)) < reach + WEAR_CLEARANCE_M + r for c, r in placed)
                if clear and kind != "crack":  # cracks may cross other marks; they lie above them
                    placed.append((centre, reach))
                if clear:
                    marks.append(Mark(kind, (x, y), outline))
                    break
    return marks


def material(kind: str, ground_kind: str, textures: materials.TextureSeeds) -> dict[str, Any]:
    """The BSDF of a wear kind on a ground kind (see the module docstring)."""
    factory = {"asphalt": materials.asphalt, "gravel": materials.gravel}[ground_kind]
    if kind == "crack":
        return factory(darken=0.35, alpha=0.5, seeds=textures)
    if kind == "sealed":
        return factory(darken=0.7, alpha=0.2, seeds=textures)
    if kind == "damp":
        return factory(darken=0.75, alpha=0.15, seeds=textures)
    if kind in ("manhole", "drain"):
        return {
            "type": "roughconductor",
            "material": "Cr",
            "alpha": 0.35,
        }  # Mitsuba ships no Fe table; Cr is close (n ~ 3, k ~ 3.3)
    raise ValueError(f"unknown wear kind {kind!r}; choose one of {', '.join(WEAR_KINDS)}")


def track_material(ground_kind: str, strength: float, textures: materials.TextureSeeds) -> dict[str, Any]:
    """Tyre-polished ground: darker by ``strength`` and glossier."""
    factory = {"asphalt": materials.asphalt, "gravel": materials.gravel}[ground_kind]
    return factory(darken=1.0 - 0.5 * strength, alpha=0.35 - 0.2 * strength, seeds=textures)


def tracks(
    config: SceneConfig, obstacles: list[tuple[np.ndarray, float]], x_range: tuple[float, float]
) -> shapes.Mesh | None:
    """The tyre-track strips of both lanes as one mesh, stopped short of ``obstacles``; None when off.

    Each strip is cut into :data:`TRACK_STEP_M` pieces, and a piece whose centre lies within an
    obstacle's reach (a puddle and its rim) plus half the piece's diagonal is left out, so no
    track covers water; the remaining runs are merged into quads.
    """
    if config.ground.wear.tyre_tracks <= 0:
        return None
    quarter = config.ground.road_width_m / 4
    edges = np.arange(x_range[0], x_range[1] + TRACK_STEP_M, TRACK_STEP_M)
    mids = (edges[:-1] + edges[1:]) / 2
    margin = np.hypot(TRACK_STEP_M, TRACK_WIDTH_M) / 2
    quads = []
    for y in (quarter - 0.8, quarter + 0.8, -quarter - 0.8, -quarter + 0.8):
        free = np.ones(len(mids), bool)
        for centre, reach in obstacles:
            free &= np.hypot(mids - centre[0], y - centre[1]) > reach + margin
        change = np.flatnonzero(np.diff(np.concatenate([[0], free.astype(int), [0]])))
        for first, stop in zip(change[::2], change[1::2], strict=True):
            x0, x1 = edges[first], edges[stop]
            quads.append(_quad(x0, x1, y - TRACK_WIDTH_M / 2, y + TRACK_WIDTH_M / 2))
    if not quads:
        return None
    from polarwater_simulator.assets import merge_meshes

    return merge_meshes(quads)


def _quad(x0: float, x1: float, y0: float, y1: float) -> shapes.Mesh:
    """An upward quad at the track height."""
    v = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]], dtype=np.float32)
    v[:, 2] = TRACK_HEIGHT_M
    return v, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
