"""Scenarios: distributions over scenes, and the worlds drawn from them.

A scenario file is a scene file whose values may be distributions. It names a ``base`` scene
(a shipped scene or a file) and, under ``scene:``, the keys to draw, walked against the scene
schema (:class:`~polarwater_simulator.scene_config.SceneConfig`), so that an unknown key or a
range outside a key's bounds is an error naming the key. Each value is one of:

================================  ===========================================================
``3.0``                           a value, the same in every world
``{min: 1.0, max: 4.0}``          uniform on [min, max] (integers inclusive for an integer key)
``[asphalt, gravel]``             a uniform choice among the values
``{dist: NAME, ...}``             a named distribution of :data:`DISTRIBUTIONS`
================================  ===========================================================

A key whose scene type is itself a range (``puddles.diameter_m``, the spread of puddle sizes
*within* a world) takes ``{min: ..., max: ...}`` as its value; to vary the range between
worlds, give its ends distributions: ``{min: {min: 0.2, max: 0.6}, max: {min: 2, max: 6}}``.

Worlds are drawn from children of one ``numpy.random.SeedSequence(seed)``: world ``i`` draws
each key from its own stream, ``SeedSequence(seed, spawn_key=(i, 0, crc32(key)))``, and its scene
seed (puddle positions, textures, noise) from ``(i, 1)``. So world ``i`` does not depend on how
many worlds are drawn, nor on the other keys of the file: drawing 10 worlds and then 50 keeps
the first 10, and adding a key to the file leaves the other keys' draws as they were.

Worlds are sequences of one dataset folder, named ``<scenario>_<letters>`` (``on_road_aaa``,
``on_road_aab``, ...): the published loaders take the first number in a path as the frame
number, so a sequence name holds no digit. Each world has a role, ``train`` or ``test``, fixed
by its index so that any prefix of the worlds holds ``test_worlds`` of them for testing
(:func:`world_role`); held-out-world protocols train on the one and score on the other.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, date, datetime, timedelta
from pathlib import Path
from typing import Annotated, Any, ClassVar, get_args

import numpy as np
from polarwater_detector.errors import ConfigError
from polarwater_detector.fileio import load_yaml_text, read_text
from polarwater_simulator.scene_config import SceneConfig, _sun_kind, merge, parse_scene
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

LETTERS = "abcdefghijklmnopqrstuvwxyz"
NAME_LETTERS = 3
MAX_WORLDS = len(LETTERS) ** NAME_LETTERS
SCENE_SEED_BOUND = 2**31
"""World scene seeds lie in [0, 2**31)."""
_PARAMETER_STREAM, _SEED_STREAM = 0, 1


def world_name(scenario: str, index: int) -> str:
    """The sequence name of world ``index``: the scenario's name and the index in base-26 letters.

    >>> world_name("on_road", 0), world_name("on_road", 27)
    ('on_road_aaa', 'on_road_abb')
    """
    if not 0 <= index < MAX_WORLDS:
        raise ConfigError(f"world index {index}: a scenario has at most {MAX_WORLDS} worlds")
    letters = []
    for _ in range(NAME_LETTERS):
        index, digit = divmod(index, len(LETTERS))
        letters.append(LETTERS[digit])
    return f"{scenario}_{''.join(reversed(letters))}"


def world_role(index: int, test_share: float) -> str:
    """``test`` or ``train``: world ``index`` tests when ``floor((i + 1) p) > floor(i p)``.

    Every prefix of ``n`` worlds then holds ``floor(n p)`` test worlds, spread evenly.

    >>> [world_role(i, 0.5) for i in range(4)], [world_role(i, 1 / 3) for i in range(3)]
    (['train', 'test', 'train', 'test'], ['train', 'train', 'test'])
    """
    return (
        "test"
        if math.floor((index + 1) * test_share + 1e-9) > math.floor(index * test_share + 1e-9)
        else "train"
    )


def _stream(seed: int, index: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(index), *key)))


def key_stream(seed: int, index: int, path: str) -> np.random.Generator:
    """The random generator of one scenario key in world ``index`` (independent of every other key)."""
    return _stream(seed, index, _PARAMETER_STREAM, zlib.crc32(path.encode()))


def scene_seed(seed: int, index: int) -> int:
    """The scene seed of world ``index``, in [0, 2**31).

    >>> scene_seed(0, 3) == scene_seed(0, 3), scene_seed(0, 3) == scene_seed(1, 3)
    (True, False)
    """
    return int(_stream(seed, index, _SEED_STREAM).integers(SCENE_SEED_BOUND))


# -- distributions ------------------------------------------------------------------------------


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


@dataclass(frozen=True)
class Draw:
    """One key's distribution: ``sample(rng)`` draws a value; ``reference()`` is its law for tests.

    ``reference()`` is a frozen :mod:`scipy.stats` distribution for a continuous law, or
    ``(values, probabilities)`` for a discrete one.
    """

    kind: ClassVar[str] = "constant"
    value: Any = None

    def sample(self, rng: np.random.Generator) -> Any:
        """Draw one value."""
        return self.value

    def candidates(self) -> list[Any]:
        """Values that bound what ``sample`` gives (checked against the key's type up front)."""
        return [self.value]

    def reference(self) -> Any:
        """The law ``sample`` follows (see the class docstring)."""
        return [self.value], [1.0]

    def describe(self) -> dict[str, Any]:
        """The distribution as plain data, for ``dataset.json``."""
        return {"dist": self.kind, "value": self.value}


@dataclass(frozen=True)
class Uniform(Draw):
    """Uniform on [low, high]; integers inclusive when ``integer``."""

    kind: ClassVar[str] = "uniform"
    low: float = 0.0
    high: float = 1.0
    integer: bool = False

    def sample(self, rng: np.random.Generator) -> Any:
        """Draw one value."""
        if self.integer:
            return int(rng.integers(int(self.low), int(self.high) + 1))
        return float(rng.uniform(self.low, self.high))

    def candidates(self) -> list[Any]:
        """The two ends."""
        return [int(self.low), int(self.high)] if self.integer else [self.low, self.high]

    def reference(self) -> Any:
        """Scipy's uniform, or the equally likely integers."""
        from scipy import stats

        if self.integer:
            values = list(range(int(self.low), int(self.high) + 1))
            return values, [1.0 / len(values)] * len(values)
        return stats.uniform(self.low, self.high - self.low)

    def describe(self) -> dict[str, Any]:
        """The distribution as plain data."""
        return {"dist": self.kind, "min": self.low, "max": self.high, "integer": self.integer}


@dataclass(frozen=True)
class LogUniform(Draw):
    """Log-uniform on [low, high], both > 0: for scale parameters (extinction, sizes)."""

    kind: ClassVar[str] = "loguniform"
    low: float = 1.0
    high: float = 10.0

    def sample(self, rng: np.random.Generator) -> Any:
        """Draw one value."""
        return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))

    def candidates(self) -> list[Any]:
        """The two ends."""
        return [self.low, self.high]

    def reference(self) -> Any:
        """Scipy's loguniform."""
        from scipy import stats

        return stats.loguniform(self.low, self.high)

    def describe(self) -> dict[str, Any]:
        """The distribution as plain data."""
        return {"dist": self.kind, "min": self.low, "max": self.high}


@dataclass(frozen=True)
class TruncatedNormal(Draw):
    """A normal law of ``mean`` and ``sd``, truncated to [low, high]."""

    kind: ClassVar[str] = "normal"
    mean: float = 0.0
    sd: float = 1.0
    low: float = -math.inf
    high: float = math.inf

    def sample(self, rng: np.random.Generator) -> Any:
        """Draw one value (inverse transform on the truncated CDF, so one uniform per draw)."""
        return float(self.reference().ppf(rng.uniform()))

    def candidates(self) -> list[Any]:
        """The finite ends, else mean +- 6 sd."""
        low = self.low if math.isfinite(self.low) else self.mean - 6 * self.sd
        high = self.high if math.isfinite(self.high) else self.mean + 6 * self.sd
        return [low, high]

    def reference(self) -> Any:
        """Scipy's truncnorm."""
        from scipy import stats

        a, b = (self.low - self.mean) / self.sd, (self.high - self.mean) / self.sd
        return stats.truncnorm(a, b, loc=self.mean, scale=self.sd)

    def describe(self) -> dict[str, Any]:
        """The distribution as plain data."""
        ends = {k: v for k, v in (("min", self.low), ("max", self.high)) if math.isfinite(v)}
        return {"dist": self.kind, "mean": self.mean, "sd": self.sd, **ends}


@dataclass(frozen=True)
class Choice(Draw):
    """One of ``values``, with ``weights`` (equal by default)."""

    kind: ClassVar[str] = "choice"
    values: tuple[Any, ...] = ()
    weights: tuple[float, ...] = ()

    def sample(self, rng: np.random.Generator) -> Any:
        """Draw one value."""
        return self.values[int(rng.choice(len(self.values), p=np.asarray(self.probabilities())))]

    def probabilities(self) -> list[float]:
        """The normalized weights."""
        weights = np.asarray(self.weights or [1.0] * len(self.values), dtype=float)
        return (weights / weights.sum()).tolist()

    def candidates(self) -> list[Any]:
        """Every value."""
        return list(self.values)

    def reference(self) -> Any:
        """The values and their probabilities."""
        return list(self.values), self.probabilities()

    def describe(self) -> dict[str, Any]:
        """The distribution as plain data."""
        return {"dist": self.kind, "values": list(self.values), "weights": self.probabilities()}


@dataclass(frozen=True)
class SolarTime(Draw):
    """A UTC time on a uniform day of ``[first, last]`` at a uniform local solar hour of [h0, h1].

    For ``sky.sun.time_utc`` with a site: the local solar time is UTC + longitude / 15 h, so
    ``solar_hours: {min: 9, max: 15}`` keeps the sun within three hours of its noon.
    """

    kind: ClassVar[str] = "solar_time"
    first: date = date(2016, 1, 1)
    last: date = date(2016, 12, 31)
    hour_low: float = 9.0
    hour_high: float = 15.0
    longitude_deg: float = 0.0

    def sample(self, rng: np.random.Generator) -> Any:
        """Draw one time, as an ISO 8601 string."""
        days = (self.last - self.first).days
        day = self.first + timedelta(days=int(rng.integers(0, days + 1)))
        hour = float(rng.uniform(self.hour_low, self.hour_high)) - self.longitude_deg / 15.0
        start = datetime(day.year, day.month, day.day, tzinfo=UTC)
        return (start + timedelta(seconds=round(hour * 3600.0))).isoformat()

    def candidates(self) -> list[Any]:
        """The first and the last day's noon, UTC."""
        return [datetime(d.year, d.month, d.day, 12, tzinfo=UTC).isoformat() for d in (self.first, self.last)]

    def reference(self) -> Any:
        """The solar hour's law (uniform); see :func:`solar_hour`."""
        from scipy import stats

        return stats.uniform(self.hour_low, self.hour_high - self.hour_low)

    def describe(self) -> dict[str, Any]:
        """The distribution as plain data."""
        return {
            "dist": self.kind,
            "dates": {"min": self.first.isoformat(), "max": self.last.isoformat()},
            "solar_hours": {"min": self.hour_low, "max": self.hour_high},
        }


def solar_hour(time_utc: str, longitude_deg: float) -> float:
    """Local solar hour [h] of a UTC time at ``longitude_deg`` (the quantity :class:`SolarTime` draws).

    >>> round(solar_hour("2016-06-21T02:00:00+00:00", 150.0), 6)
    12.0
    """
    moment = datetime.fromisoformat(time_utc)
    hours = moment.hour + moment.minute / 60.0 + moment.second / 3600.0
    return (hours + longitude_deg / 15.0) % 24.0


class _UniformSpec(_Spec):
    dist: str = "uniform"
    min: float
    max: float


class _NormalSpec(_Spec):
    dist: str = "normal"
    mean: float
    sd: Annotated[float, Field(gt=0.0)]
    min: float = -math.inf
    max: float = math.inf


class _ChoiceSpec(_Spec):
    dist: str = "choice"
    values: Annotated[list[Any], Field(min_length=1)]
    weights: list[Annotated[float, Field(ge=0.0)]] | None = None


class _DateRange(_Spec):
    min: date
    max: date


class _HourRange(_Spec):
    min: Annotated[float, Field(ge=0.0, le=24.0)]
    max: Annotated[float, Field(ge=0.0, le=24.0)]


class _SolarTimeSpec(_Spec):
    dist: str = "solar_time"
    dates: _DateRange
    solar_hours: _HourRange


def _ordered(low: float, high: float) -> None:
    if low > high:
        raise ValueError(f"min ({low}) must be <= max ({high})")


def _uniform(spec: dict, integer: bool, context: Mapping[str, Any]) -> Draw:
    s = _UniformSpec.model_validate(spec)
    _ordered(s.min, s.max)
    if integer and (s.min != int(s.min) or s.max != int(s.max)):
        raise ValueError(f"an integer key's range needs integer ends, got [{s.min}, {s.max}]")
    return Uniform(low=s.min, high=s.max, integer=integer)


def _loguniform(spec: dict, integer: bool, context: Mapping[str, Any]) -> Draw:
    s = _UniformSpec.model_validate(spec)
    _ordered(s.min, s.max)
    if s.min <= 0 or integer:
        raise ValueError("loguniform needs a real key and min > 0")
    return LogUniform(low=s.min, high=s.max)


def _normal(spec: dict, integer: bool, context: Mapping[str, Any]) -> Draw:
    s = _NormalSpec.model_validate(spec)
    _ordered(s.min, s.max)
    if integer:
        raise ValueError("normal needs a real key")
    return TruncatedNormal(mean=s.mean, sd=s.sd, low=s.min, high=s.max)


def _choice(spec: dict, integer: bool, context: Mapping[str, Any]) -> Draw:
    s = _ChoiceSpec.model_validate(spec)
    if s.weights is not None and (len(s.weights) != len(s.values) or sum(s.weights) <= 0):
        raise ValueError(f"weights: expected {len(s.values)} non-negative weights with a positive sum")
    return Choice(values=tuple(s.values), weights=tuple(s.weights or ()))


def _solar_time(spec: dict, integer: bool, context: Mapping[str, Any]) -> Draw:
    s = _SolarTimeSpec.model_validate(spec)
    _ordered(s.dates.min.toordinal(), s.dates.max.toordinal())
    _ordered(s.solar_hours.min, s.solar_hours.max)
    longitude = context.get("longitude_deg")
    if not isinstance(longitude, int | float):
        raise ValueError("solar_time needs a fixed longitude_deg beside it")
    return SolarTime(
        first=s.dates.min,
        last=s.dates.max,
        hour_low=s.solar_hours.min,
        hour_high=s.solar_hours.max,
        longitude_deg=float(longitude),
    )


DISTRIBUTIONS: dict[str, Callable[[dict, bool, Mapping[str, Any]], Draw]] = {
    "uniform": _uniform,
    "loguniform": _loguniform,
    "normal": _normal,
    "choice": _choice,
    "solar_time": _solar_time,
}
"""The named distributions ``{dist: NAME, ...}``: uniform and loguniform (``min``, ``max``), normal
(``mean``, ``sd``, optional ``min``/``max`` truncation), choice (``values``, optional ``weights``),
solar_time (``dates: {min, max}``, ``solar_hours: {min, max}``; for ``sky.sun.time_utc``)."""


def parse_draw(spec: Any, integer: bool = False, context: Mapping[str, Any] | None = None) -> Draw:
    """One key's value as a :class:`Draw`: a value, ``{min, max}``, a list, or ``{dist: NAME, ...}``.

    >>> parse_draw({"min": 1, "max": 3}, integer=True).reference()
    ([1, 2, 3], [0.3333333333333333, 0.3333333333333333, 0.3333333333333333])
    >>> parse_draw(["asphalt", "gravel"]).sample(np.random.default_rng(0)) in ("asphalt", "gravel")
    True

    Raises
    ------
    ValueError
        An unknown distribution or bad parameters (the caller names the key).
    """
    context = context or {}
    if isinstance(spec, list):
        return _choice({"values": spec}, integer, context)
    if isinstance(spec, Mapping) and "dist" in spec:
        name = spec["dist"]
        if name not in DISTRIBUTIONS:
            raise ValueError(f"unknown distribution {name!r}; choose one of {', '.join(DISTRIBUTIONS)}")
        return DISTRIBUTIONS[name](dict(spec), integer, context)
    if isinstance(spec, Mapping) and set(spec) == {"min", "max"}:
        return _uniform(dict(spec), integer, context)
    if isinstance(spec, Mapping):
        raise ValueError(f"expected a value, {{min, max}}, a list or {{dist: ...}}, got keys {sorted(spec)}")
    return Draw(value=spec)


# -- the scenario file ------------------------------------------------------------------------------


class ScenarioConfig(_Spec):
    """A whole scenario file: the worlds' name, base scene, seed, test share and drawn keys."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z_]+$")]
    extends: str | None = None
    base: str | None = None
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    test_worlds: Annotated[float, Field(ge=0.0, le=1.0)] = 0.5
    description: str = ""
    scene: dict[str, Any] = {}


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: its settings, the base scene's data, and each key's :class:`Draw`."""

    config: ScenarioConfig
    base: dict[str, Any]
    draws: dict[str, Draw]
    source: str

    @property
    def name(self) -> str:
        """The scenario's name (the worlds' prefix)."""
        return self.config.name

    def describe(self) -> dict[str, Any]:
        """The scenario as plain data for ``dataset.json``: settings, base and each key's law."""
        return {
            "name": self.name,
            "source": self.source,
            "base": self.config.base,
            **({"extends": self.config.extends} if self.config.extends else {}),
            "seed": self.config.seed,
            "test_worlds": self.config.test_worlds,
            "description": self.config.description,
            "draws": {path: draw.describe() for path, draw in self.draws.items()},
        }


def _field_model(annotation: Any, value: Any) -> type[BaseModel] | None:
    """The nested model a field holds (the sun's by its keys), or None for a plain value."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    options = [a for a in _flatten(annotation) if isinstance(a, type) and issubclass(a, BaseModel)]
    if len(options) > 1 and isinstance(value, Mapping):
        kind = _sun_kind(dict(value))
        return next((m for m in options if m.__name__ == kind), options[0])
    return options[0] if options else None


def _flatten(annotation: Any) -> list[Any]:
    args = get_args(annotation)
    if not args:
        return [annotation]
    return [leaf for arg in args for leaf in _flatten(arg)]


def _is_integer(annotation: Any) -> bool:
    leaves = [a for a in _flatten(annotation) if a is not type(None)]
    return bool(leaves) and all(a is int for a in leaves)


def _is_list(annotation: Any) -> bool:
    return getattr(annotation, "__origin__", None) is list


def compile_draws(
    spec: Mapping[str, Any],
    model: type[BaseModel] = SceneConfig,
    source: str = "<scenario>",
    prefix: str = "",
) -> dict[str, Draw]:
    """Walk ``spec`` against the scene schema; returns each leaf key's :class:`Draw` by dotted path.

    Every value a draw can give at its ends is checked against the key's type and bounds.

    >>> draws = compile_draws({"sky": {"eta_max": {"min": 0.6, "max": 0.9}}, "ground": {"kind": "gravel"}})
    >>> sorted(draws), draws["sky.eta_max"].candidates()
    (['ground.kind', 'sky.eta_max'], [0.6, 0.9])
    >>> compile_draws({"sky": {"eta_max": {"min": 0.6, "max": 1.5}}}, source="s.yaml")
    ...                                           # doctest: +ELLIPSIS
    Traceback (most recent call last):
    polarwater_detector.errors.ConfigError: s.yaml: scene.sky.eta_max: 1.5 is not allowed (...)

    Raises
    ------
    ConfigError
        An unknown key, a bad distribution, or a value outside the key's bounds; one line naming
        ``source`` and the key path.
    """
    draws: dict[str, Draw] = {}
    for key, value in spec.items():
        path = f"{prefix}{key}"
        where = f"{source}: scene.{path}"
        if key not in model.model_fields:
            raise ConfigError(f"{where}: unknown key")
        info = model.model_fields[key]
        nested = _field_model(info.annotation, value)
        is_dist = isinstance(value, Mapping) and "dist" in value
        if nested is not None and isinstance(value, Mapping) and not is_dist:
            draws.update(compile_draws(value, nested, source, f"{path}."))
            continue
        try:
            if _is_list(info.annotation) and isinstance(value, list):
                draw: Draw = Draw(value=value)
            else:
                draw = parse_draw(value, _is_integer(info.annotation), spec)
        except (ValueError, ValidationError) as exc:
            raise ConfigError(f"{where}: {_first_line(exc)}") from None
        _check_candidates(draw, info, where, getattr(model, "bounds", None))
        draws[path] = draw
    return draws


def _first_line(exc: Exception) -> str:
    if isinstance(exc, ValidationError):
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        return f"{loc}: {first['msg']}" if loc else first["msg"]
    return str(exc).splitlines()[0]


def _check_candidates(draw: Draw, info: Any, where: str, bounds: tuple[float, float] | None = None) -> None:
    """Check every value that bounds ``draw`` against the key's type, metadata and a range's ``bounds``."""
    if isinstance(draw, Draw) and type(draw) is Draw and isinstance(draw.value, Mapping | list):
        return  # a whole section or list as a value: checked when the world is validated
    if bounds is not None:
        for candidate in draw.candidates():
            if isinstance(candidate, int | float) and not bounds[0] <= candidate <= bounds[1]:
                raise ConfigError(
                    f"{where}: {candidate!r} is not allowed (ranges lie in [{bounds[0]:g}, {bounds[1]:g}])"
                )
    annotation = Annotated[info.annotation, *info.metadata] if info.metadata else info.annotation
    adapter: TypeAdapter = TypeAdapter(annotation)  # type: ignore[arg-type]
    for candidate in draw.candidates():
        try:
            adapter.validate_python(candidate, strict=False)
        except ValidationError as exc:
            msg = exc.errors()[0]["msg"].removeprefix("Value error, ")
            raise ConfigError(f"{where}: {candidate!r} is not allowed ({msg})") from None


def parse_scenario(data: object, source: str, base_dir: Path | None = None) -> Scenario:
    """Validate a scenario mapping; the base scene is resolved by name or relative to ``base_dir``."""
    from polarwater_scenes import resolve

    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a scenario must be a YAML mapping of keys")
    data = extended(data, source, base_dir)
    try:
        config = ScenarioConfig.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first["loc"]) or "<root>"
        message = "unknown key" if first["type"] == "extra_forbidden" else first["msg"]
        raise ConfigError(f"{source}: {loc}: {message}") from None
    base: dict[str, Any] = {}
    if config.base is not None:
        candidate = (base_dir / config.base) if base_dir is not None else Path(config.base)
        base_path = resolve(str(candidate) if candidate.suffix else config.base)
        base = _yaml_mapping(base_path)
    draws = compile_draws(config.scene, SceneConfig, source)
    return Scenario(config, base, draws, source)


INHERITED = ("base", "seed", "test_worlds", "description")
"""The settings a scenario takes from the one it ``extends`` unless it gives its own."""


def _is_draw(value: Any) -> bool:
    """Whether a mapping is one key's draw (a named distribution or a range), not a section of keys."""
    return isinstance(value, Mapping) and ("dist" in value or (bool(value) and set(value) <= {"min", "max"}))


def extend_draws(parent: Mapping[str, Any], child: Mapping[str, Any]) -> dict[str, Any]:
    """The parent's ``scene:`` draws with the child's over them: sections merge, a key's draw is replaced.

    >>> extend_draws({"sky": {"eta_max": {"min": 0.6, "max": 0.9}, "model": "rayleigh"}},
    ...              {"sky": {"eta_max": {"dist": "choice", "values": [0.7]}}})
    {'sky': {'eta_max': {'dist': 'choice', 'values': [0.7]}, 'model': 'rayleigh'}}
    """
    out = dict(parent)
    for key, value in child.items():
        current = out.get(key)
        if (
            isinstance(current, Mapping)
            and isinstance(value, Mapping)
            and not (_is_draw(current) or _is_draw(value))
        ):
            out[key] = extend_draws(current, value)
        else:
            out[key] = value
    return out


def extended(
    data: dict[str, Any], source: str, base_dir: Path | None, seen: tuple[str, ...] = ()
) -> dict[str, Any]:
    """A scenario mapping with the scenario it ``extends`` (a shipped name or a file) resolved.

    The child keeps its ``name`` and ``extends``; it takes :data:`INHERITED` from the parent unless
    it gives them, and its ``scene:`` draws go over the parent's (:func:`extend_draws`). With the
    parent's seed, world ``i`` of the child draws every key it does not give as world ``i`` of
    the parent does (each key its own stream), and the same scene seed (the same puddles).

    Raises
    ------
    ConfigError
        ``extends`` is not a name or file, or the chain comes back to a scenario it passed.
    """
    from polarwater_scenes import resolve_scenario

    parent_name = data.get("extends")
    if parent_name is None:
        return data
    if not isinstance(parent_name, str):
        raise ConfigError(f"{source}: extends: expected a scenario name or file, got {parent_name!r}")
    candidate = (base_dir / parent_name) if base_dir is not None and Path(parent_name).suffix else parent_name
    file = resolve_scenario(candidate)
    if str(file.resolve()) in seen or str(Path(source).resolve()) == str(file.resolve()):
        raise ConfigError(f"{source}: extends: {parent_name} extends this scenario again (a cycle)")
    parent = _yaml_mapping(file)
    parent = extended(parent, str(file), file.parent, (*seen, str(Path(source).resolve())))
    out = {key: parent[key] for key in INHERITED if key in parent and key not in data}
    if "base" in out and parent.get("base") is not None and Path(str(parent["base"])).suffix:
        out["base"] = str((file.parent / str(parent["base"])).resolve())  # a file relative to the parent
    out.update({k: v for k, v in data.items() if k != "scene"})
    out["scene"] = extend_draws(parent.get("scene") or {}, data.get("scene") or {})
    return out


def _yaml_mapping(path: Path) -> dict[str, Any]:
    data = load_yaml_text(read_text(path, "YAML file"), path, "YAML file")  # duplicate keys are errors
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a YAML mapping of keys")
    return data


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file, or a shipped scenario by name (``on_road``, ``off_road``).

    Raises
    ------
    MissingFileError
        No such file or shipped scenario.
    ConfigError
        Not YAML, an unknown key, a bad distribution or a range outside a key's bounds.
    """
    from polarwater_scenes import resolve_scenario

    file = resolve_scenario(path)
    return parse_scenario(_yaml_mapping(file), str(file), file.parent)


# -- worlds -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class World:
    """One drawn world: its index, role, scene and the values drawn for it (by key path)."""

    index: int
    role: str
    config: SceneConfig
    drawn: dict[str, Any]

    @property
    def name(self) -> str:
        """The world's sequence name."""
        return self.config.name

    def describe(self) -> dict[str, Any]:
        """The world for ``dataset.json``: index, role, scene seed and drawn values."""
        return {"index": self.index, "role": self.role, "seed": self.config.seed, "drawn": self.drawn}


def _nest(path: str, value: Any) -> dict[str, Any]:
    head, _, rest = path.partition(".")
    return {head: _nest(rest, value) if rest else value}


def draw_world(
    scenario: Scenario, index: int, seed: int | None = None, overrides: Mapping[str, Any] | None = None
) -> World:
    """Draw world ``index`` of ``scenario`` (root ``seed``: the scenario's by default).

    ``overrides`` (nested, as for :func:`~polarwater_simulator.scene_config.load_scene`) apply
    last: the command line's ``--frames``, ``--spp`` and ``--resolution``.

    Raises
    ------
    ConfigError
        The drawn scene is not valid; the message names the scenario, the world and the key.
    """
    root = scenario.config.seed if seed is None else int(seed)
    drawn = {path: draw.sample(key_stream(root, index, path)) for path, draw in scenario.draws.items()}
    data: dict[str, Any] = _without_replaced(scenario.base, drawn)
    for path, value in drawn.items():
        data = merge(data, _nest(path, value), scenario.source)
    name = world_name(scenario.name, index)
    data = merge(data, {"name": name, "seed": scene_seed(root, index)}, scenario.source)
    data = merge(data, dict(overrides or {}), scenario.source)
    config = parse_scene(data, f"{scenario.source} (world {name})")
    return World(index, world_role(index, scenario.config.test_worlds), config, _plain(drawn))


REPLACED_SECTIONS = ("sky.sun",)
"""Sections a scenario replaces whole when it draws any key in them (the sun: angles or a site)."""


def _without_replaced(base: Mapping[str, Any], drawn: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` without the :data:`REPLACED_SECTIONS` that ``drawn`` sets keys of."""
    out = dict(base)
    for section in REPLACED_SECTIONS:
        if any(path.startswith(f"{section}.") or path == section for path in drawn):
            head, _, leaf = section.rpartition(".")
            parent = out
            for key in head.split(".") if head else []:
                parent[key] = dict(parent.get(key) or {})
                parent = parent[key]
            parent.pop(leaf, None)
    return out


def _plain(drawn: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in drawn.items()}


def scaled_overrides(
    resolution: tuple[int, int] | None = None,
    spp: int | None = None,
    frames: int | None = None,
    history: int | None = None,
) -> dict[str, Any]:
    """Overrides that scale a drawn world down: per-view resolution, spp, listed and history frames.

    The focal length follows the resolution as the ZED's does (:func:`zed_focal_px`); a value
    left None keeps the scenario's.

    >>> scaled_overrides((640, 360), spp=4)
    {'camera': {'width': 640, 'height': 360, 'focal_px': 360.0}, 'render': {'spp': 4}}
    >>> scaled_overrides(frames=3, history=0)
    {'drive': {'frames': 3, 'history_frames': 0}}
    """
    from polarwater_detector.intrinsics import zed_focal_px

    out: dict[str, Any] = {}
    if resolution is not None:
        width, height = resolution
        out["camera"] = {"width": width, "height": height, "focal_px": zed_focal_px(width)}
    drive = {k: v for k, v in (("frames", frames), ("history_frames", history)) if v is not None}
    if drive:
        out["drive"] = drive
    if spp is not None:
        out["render"] = {"spp": spp}
    return out


def draw_worlds(
    scenario: Scenario, count: int, seed: int | None = None, overrides: Mapping[str, Any] | None = None
) -> list[World]:
    """Worlds ``0 .. count - 1`` of ``scenario`` (:func:`draw_world`)."""
    if not 1 <= count <= MAX_WORLDS:
        raise ConfigError(f"--worlds {count}: expected 1 to {MAX_WORLDS}")
    return [draw_world(scenario, i, seed, overrides) for i in range(count)]


def scenario_record(scenario: Scenario, worlds: list[World], seed: int | None = None) -> dict[str, Any]:
    """``dataset.json``'s ``scenario`` entry: the scenario, the root seed and every world drawn."""
    return {
        **scenario.describe(),
        "seed": scenario.config.seed if seed is None else int(seed),
        "worlds": {w.name: w.describe() for w in worlds},
    }
