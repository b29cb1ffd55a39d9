"""Scenario files (TOML, docs/scenario.md): parsing, defaults and validation.

:func:`load_scenario` and :func:`parse_scenario` turn a TOML scenario into a
frozen :class:`Scenario` whose values are already checked and normalised
(floats, tuples, ``datetime64[s]``, resolved paths). Every problem with the
user's input is a :class:`~shiproute_jax.errors.ShiprouteError` with a
one-line message that names the source, the key and the value at fault.
"""

from __future__ import annotations

import dataclasses
import datetime
import difflib
import math
import os
import pathlib
from dataclasses import dataclass
from typing import Any

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..config import SETTINGS
from ..errors import ShiprouteError
from ..kernel.earth import haversine_nm

GEOMETRIES = ("plane", "sphere")
COMFORT_MODELS = ("linear", "beam")
BUILTIN_COASTLINES = ("aegean",)
SPEED_LOSS_MODELS = ("none", "kwon")
SHIP_LOADINGS = ("laden", "ballast")
SHIP_HULLS = ("general", "container")

DEFAULT_GEOMETRY = "plane"
DEFAULT_SPEED_KNOTS = 10.0
DEFAULT_ALPHA = 0.5
DEFAULT_COMFORT_MODEL = "beam"
DEFAULT_CAPACITY = 256
MIN_CAPACITY = 4
# The default waypoint spacing L_d is this fraction of the straight line.
DEFAULT_SPACING_DIVISIONS = 20

DEFAULT_SAMPLES_PER_LEG = 4
MAX_SAMPLES_PER_LEG = 64
# A ship's speed through the water, knots: below or above is a typo.
MIN_SPEED_KNOTS = 0.1
MAX_SPEED_KNOTS = 100.0
# Physical limits of a forecast (docs/model.md, Fields: absurd values are refused).
MAX_WAVE_HEIGHT_M = 30.0
MAX_WIND_MS = 100.0
MAX_CURRENT_KNOTS = 15.0

# Counts beyond int32 cannot be array sizes in JAX; seeds are 32-bit (docs/scenario.md).
_MAX_COUNT = 2**31 - 1
_MAX_SEED = 2**32 - 1
# Start and end closer than this (nm) are the same point.
_SAME_POINT_NM = 1e-9

TOP_LEVEL_KEYS = (
    "geometry",
    "start",
    "end",
    "speed",
    "alpha",
    "departure",
    "comfort",
    "field",
    "currents",
    "obstacles",
    "waypoints",
    "ship",
    "optimiser",
)
TABLE_KEYS = {
    "comfort": ("model", "Zw", "Zv"),
    "field": ("file", "wave", "wind", "current", "ensemble", "member_weights"),
    "currents": ("file",),
    "obstacles": ("file", "builtin", "clearance", "snap"),
    "waypoints": ("spacing", "capacity", "samples_per_leg"),
    "ship": ("speed_loss", "length_m", "block_coefficient", "displacement_m3", "loading", "hull"),
}


@dataclass(frozen=True)
class FieldSpec:
    """Where the forecast comes from: a file, or a uniform field given inline.

    Attributes:
      file: absolute path of the field file (NetCDF), or None for inline.
      wave: inline uniform wave propagation vector (east, north), m; |w| = Hs.
      wind: inline uniform wind (east, north), m/s; None means no wind.
      ensemble: for a file with a member (or number) dimension, what is
        optimised: "mean" (the expected cost, the default when None), "worst" (the
        largest cost over the members) or an integer member index (that
        member alone).
      member_weights: optional member probabilities for "mean" (and which
        members count for "worst": those of non-zero weight).
      current: inline uniform current (east, north), knots, the direction
        the water moves TO (docs/model.md, Currents); only with an inline ``wave``.
      current_file: absolute path of the ``[currents]`` file, or None.
        Without either, currents come from ``file`` when it holds them.
    """

    file: pathlib.Path | None
    wave: tuple[float, float] | None
    wind: tuple[float, float] | None
    ensemble: str | int | None = None
    member_weights: tuple[float, ...] | None = None
    current: tuple[float, float] | None = None
    current_file: pathlib.Path | None = None


@dataclass(frozen=True)
class ShipSpec:
    """The ship (scenario table ``[ship]``; docs/model.md, Speed loss).

    Attributes:
      speed_loss: the speed-loss model in waves and wind, one of
        ``SPEED_LOSS_MODELS``; "none" keeps the paper's constant speed.
      length_m: length between perpendiculars (waterline length), m, in (10, 500].
      block_coefficient: C_B, in [0.5, 0.9] (the range of Kwon's 2008 tables).
      displacement_m3: volume of displacement, m^3, > 0.
      loading: "laden" or "ballast".
      hull: "general" (tankers, bulk carriers, general cargo) or "container".
    The particulars are what Kwon's (2008) model needs; other models may use
    a subset.
    """

    speed_loss: str = "none"
    length_m: float = 150.0
    block_coefficient: float = 0.70
    displacement_m3: float = 20000.0
    loading: str = "laden"
    hull: str = "general"


@dataclass(frozen=True)
class ObstacleSpec:
    """Obstacles: a GeoJSON file or a shipped coastline, grown by ``clearance``.

    Attributes:
      file: absolute path of a GeoJSON file, or None.
      clearance: nm (>= 0) by which every polygon is grown.
      snap: move a start/end inside an obstacle to the nearest open water.
      builtin: name of a shipped coastline (one of ``BUILTIN_COASTLINES``).
    Exactly one of ``file`` and ``builtin`` is set.
    """

    file: pathlib.Path | None
    clearance: float
    snap: bool
    builtin: str | None


@dataclass(frozen=True)
class Scenario:
    """A validated routing problem (docs/scenario.md).

    Positions are (x, y) nm on the plane or (lon, lat) degrees on the sphere;
    ``speed`` in knots; ``spacing`` in nm; ``samples_per_leg`` is the
    quadrature ``Q`` of docs/model.md, Quadrature; ``departure`` is ``datetime64[s]``
    (UTC when the input carried a time zone) or None. ``Zw`` and ``Zv`` are
    read-only ``(2, 2)`` float64 arrays. ``optimiser`` holds only the keys the
    user gave, already checked. Build variants with :func:`with_overrides`.
    """

    source: str
    geometry: str
    start: tuple[float, float]
    end: tuple[float, float]
    speed: float
    alpha: float
    departure: np.datetime64 | None
    comfort_model: str
    Zw: np.ndarray
    Zv: np.ndarray
    field: FieldSpec
    obstacles: ObstacleSpec | None
    spacing: float
    capacity: int
    optimiser: dict
    samples_per_leg: int = DEFAULT_SAMPLES_PER_LEG
    ship: ShipSpec = ShipSpec()

    # Arrays make the generated __eq__/__hash__ unusable.
    def __eq__(self, other):
        if not isinstance(other, Scenario):
            return NotImplemented
        for item in dataclasses.fields(self):
            mine, theirs = getattr(self, item.name), getattr(other, item.name)
            if isinstance(mine, np.ndarray) or isinstance(theirs, np.ndarray):
                if not np.array_equal(mine, theirs):
                    return False
            elif mine != theirs:
                return False
        return True

    def __hash__(self):
        return hash((self.source, self.geometry, self.start, self.end, self.speed, self.alpha))


# --------------------------------------------------------------------------
# Messages and scalar checks


def _fail(source: str, message: str) -> ShiprouteError:
    """An error whose text is ``source: message`` on exactly one line."""
    return ShiprouteError(" ".join(f"{source}: {message}".splitlines()))


def _show(value: Any) -> str:
    """A short one-line rendering of a user's value, TOML-like."""
    if isinstance(value, (bool, np.bool_)):
        text = "true" if value else "false"
    elif isinstance(value, dict):
        text = "a table {" + ", ".join(repr(k) for k in value) + "}"
    elif isinstance(value, np.ndarray):
        text = np.array2string(value, separator=", ", threshold=8)
    else:
        text = repr(value)
    text = " ".join(text.splitlines())
    return text if len(text) <= 80 else text[:77] + "..."


def _suggest(name: str, choices) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _as_float(value: Any) -> float:
    try:
        return float(value)
    except OverflowError:  # integers too large for a double
        return math.inf


def _interval(low, high, low_open=False, high_open=False) -> str:
    left = "(" if low_open or low is None else "["
    right = ")" if high_open or high is None else "]"
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return f"{left}{lo}, {hi}{right}"


MAX_CLEARANCE_NM = 1000.0  # a clearance beyond this grows islands over whole seas: a typo, not a margin


def _number(value, source, key, what, low=None, high=None, low_open=False) -> float:
    """A finite real in the given range, as float; ``what`` describes it."""
    if not _is_real(value):
        raise _fail(source, f"{key} must be {what}, got {_show(value)}")
    number = _as_float(value)
    if not math.isfinite(number):
        raise _fail(source, f"{key} must be {what}, got {_show(value)}")
    below = low is not None and (number <= low if low_open else number < low)
    above = high is not None and number > high
    if below or above:
        if low is not None and high is not None:
            raise _fail(source, f"{key} = {_show(value)} is outside {_interval(low, high, low_open)}")
        raise _fail(source, f"{key} must be {what}, got {_show(value)}")
    return number


def _integer(value, source, key, low, high=_MAX_COUNT) -> int:
    """An int (not a bool, not a float) in [low, high]."""
    what = f"an integer >= {low}"
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise _fail(source, f"{key} must be {what}, got {_show(value)}")
    if value < low:
        raise _fail(source, f"{key} must be {what}, got {_show(value)}")
    if value > high:
        raise _fail(source, f"{key} = {_show(value)} is too large (at most {high})")
    return int(value)


def _boolean(value, source, key) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise _fail(source, f"{key} must be true or false, got {_show(value)}")
    return bool(value)


def _choice(value, choices, source, key) -> str:
    listed = ", ".join(repr(c) for c in choices)
    if not isinstance(value, str):
        raise _fail(source, f"{key} must be one of {listed}, got {_show(value)}")
    if value not in choices:
        hint = _suggest(value, choices)
        raise _fail(source, f"{key} = {_show(value)} is not one of {listed}{hint}")
    return value


def _pair(value, source, key, what) -> tuple[float, float]:
    """Two finite reals as a tuple of floats."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(map(_is_real, value)):
        raise _fail(source, f"{key} must be {what}, got {_show(value)}")
    pair = (_as_float(value[0]), _as_float(value[1]))
    if not all(map(math.isfinite, pair)):
        raise _fail(source, f"{key} must be finite, got {_show(value)}")
    return pair


def _matrix(value, source, key) -> np.ndarray:
    """A finite 2x2 real matrix as a read-only float64 array."""
    rows = value.tolist() if isinstance(value, np.ndarray) else value
    shaped = (
        isinstance(rows, (list, tuple))
        and len(rows) == 2
        and all(isinstance(r, (list, tuple)) and len(r) == 2 for r in rows)
        and all(_is_real(v) for r in rows for v in r)
    )
    if not shaped:
        raise _fail(source, f"{key} must be a 2x2 array of numbers like [[1.0, 0.0], [0.0, 1.0]], got {_show(value)}")
    matrix = np.array([[_as_float(v) for v in r] for r in rows], dtype=np.float64)
    if not np.all(np.isfinite(matrix)):
        raise _fail(source, f"{key} must be finite, got {_show(value)}")
    matrix.setflags(write=False)
    return matrix


# --------------------------------------------------------------------------
# Domain checks


def _speed(value, source, key="speed") -> float:
    speed = _number(value, source, key, "a positive number of knots", low=0.0, low_open=True)
    if not MIN_SPEED_KNOTS <= speed <= MAX_SPEED_KNOTS:
        raise _fail(
            source,
            f"{key} = {_show(value)} kn is outside [{MIN_SPEED_KNOTS:g}, {MAX_SPEED_KNOTS:g}] kn "
            "(a ship's speed through the water)",
        )
    return speed


def _alpha(value, source, key="alpha") -> float:
    return _number(value, source, key, "a number in [0, 1]", low=0.0, high=1.0)


def _spacing(value, source, key="waypoints.spacing") -> float:
    return _number(value, source, key, "a positive number of nm", low=0.0, low_open=True)


def _capacity(value, source, key="waypoints.capacity") -> int:
    return _integer(value, source, key, low=MIN_CAPACITY)


def _samples_per_leg(value, source, key="waypoints.samples_per_leg") -> int:
    return _integer(value, source, key, low=1, high=MAX_SAMPLES_PER_LEG)


def waypoints_needed(length_nm: float, spacing_nm: float) -> int | None:
    """Waypoints of the straight route split at ``spacing_nm``: ``ceil(length / spacing) + 1``.

    None when the count would not fit in an int32 (a spacing that is tiny
    next to the route), so that callers never build such an array.
    """
    legs = length_nm / spacing_nm
    if not math.isfinite(legs) or legs >= _MAX_COUNT:
        return None
    return max(int(math.ceil(legs)), 1) + 1


def _check_capacity(
    length_nm: float, spacing: float, capacity: int, source: str, names=("waypoints.capacity", "waypoints.spacing")
) -> None:
    """Refuse a capacity that cannot hold the straight route at the given spacing (``names``: the two keys)."""
    needed = waypoints_needed(length_nm, spacing)
    if needed is not None and needed <= capacity:
        return
    count = f"more than {_MAX_COUNT:,}" if needed is None else f"{needed:,}"
    capacity_key, spacing_key = names
    raise _fail(
        source,
        f"{capacity_key} = {capacity} is too small: the straight route of {length_nm:.6g} nm at "
        f"{spacing_key} = {spacing:.6g} nm needs {count} waypoints (ceil(length / spacing) + 1); "
        f"raise {capacity_key} or {spacing_key}",
    )


def _point(value, geometry, source, key) -> tuple[float, float]:
    """A position: (x, y) nm, or (lon, lat) degrees with lon in [-180, 360]."""
    axes = "[lon, lat]" if geometry == "sphere" else "[x, y]"
    point = _pair(value, source, key, f"2 numbers {axes}")
    if geometry == "sphere":
        lon, lat = point
        if not -180.0 <= lon <= 360.0:
            raise _fail(source, f"{key} longitude = {_show(value[0])} is outside [-180, 360]")
        if not -90.0 <= lat <= 90.0:
            raise _fail(source, f"{key} latitude = {_show(value[1])} is outside [-90, 90]")
    return point


def straight_line_nm(start, end, geometry: str) -> float:
    """Length in nm of the straight line (plane) or great circle (sphere)."""
    if geometry == "sphere":
        return float(haversine_nm(start, end))
    return math.hypot(end[0] - start[0], end[1] - start[1])


def _distinct(start, end, geometry, source) -> float:
    """The start-end distance in nm; an error when they are the same point."""
    length = straight_line_nm(start, end, geometry)
    if length <= _SAME_POINT_NM:
        raise _fail(source, f"start {_show(list(start))} and end {_show(list(end))} are the same point")
    return length


def to_datetime64(value, source: str, key: str = "departure") -> np.datetime64 | None:
    """A departure time as ``datetime64[s]`` (UTC when a zone is given), or None.

    Accepts None, an ISO-8601 string (``2026-01-01T00:00:00``, a ``Z`` or
    ``+hh:mm`` suffix, or a date alone), a TOML datetime or date
    (``datetime.datetime``/``datetime.date``) or a ``numpy.datetime64``.
    """
    if value is None:
        return None
    bad = _fail(source, f'{key} must be an ISO-8601 date-time like "2026-01-01T00:00:00", got {_show(value)}')
    if isinstance(value, np.datetime64):
        if np.isnat(value):
            raise bad
        return value.astype("datetime64[s]")
    try:
        moment = _to_datetime(value)
        if moment is None:
            raise bad
        if moment.tzinfo is not None:
            moment = moment.astimezone(datetime.UTC).replace(tzinfo=None)
        return np.datetime64(moment.replace(microsecond=0), "s")
    except (ValueError, OverflowError):
        raise bad from None


def _to_datetime(value) -> datetime.datetime | None:
    if isinstance(value, datetime.datetime):
        return value
    if isinstance(value, datetime.date):
        return datetime.datetime(value.year, value.month, value.day)
    if isinstance(value, str):
        text = value.strip()
        # Python 3.10's fromisoformat does not accept a "Z" suffix.
        if text[-1:] in ("Z", "z"):
            text = text[:-1] + "+00:00"
        return datetime.datetime.fromisoformat(text)
    return None


# --------------------------------------------------------------------------
# Tables


def _check_keys(table: dict, allowed, source: str, prefix: str = "") -> None:
    """An error naming the first key of ``table`` not in ``allowed``."""
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, list(allowed), n=1)
            hint = f" (did you mean {prefix + close[0]!r}?)" if close else f"; allowed keys: {', '.join(allowed)}"
            raise _fail(source, f"unknown key {prefix + key!r}{hint}")


def _table(raw: dict, name: str, source: str, allowed) -> dict:
    """The sub-table ``[name]`` (empty when absent), with its keys checked."""
    table = raw.get(name, {})
    if not isinstance(table, dict):
        raise _fail(source, f"{name} must be a table ([{name}]), got {_show(table)}")
    _check_keys(table, allowed, source, prefix=f"{name}.")
    return table


def _existing_file(value, base_dir: pathlib.Path, source: str, key: str) -> pathlib.Path:
    """``value`` resolved against ``base_dir``; an error unless it is a file."""
    if not isinstance(value, str) or not value.strip():
        raise _fail(source, f"{key} must be a file path (a string), got {_show(value)}")
    try:
        path = pathlib.Path(value).expanduser()
        path = pathlib.Path(os.path.abspath(base_dir / path))
        exists = path.is_file()
    except (OSError, ValueError, RuntimeError):
        exists = False
        path = base_dir / value
    if not exists:
        raise _fail(source, f"{key} = {_show(value)}: no such file {str(path)!r}")
    return path


def _bounded_vector(value, source, key, units, limit, what) -> tuple[float, float]:
    """An inline (east, north) vector whose length is at most ``limit`` (a physical bound)."""
    vector = _pair(value, source, key, f"2 numbers [east, north] in {units}")
    size = math.hypot(*vector)
    if size > limit:
        raise _fail(
            source, f"{key} = {_show(value)}: {what} {size:.6g} {units} is above {limit:g} {units} (not physical)"
        )
    return vector


def _inline_wave(value, source, key="field.wave"):
    return _bounded_vector(value, source, key, "m", MAX_WAVE_HEIGHT_M, "a wave height |w| =")


def _inline_wind(value, source, key="field.wind"):
    return _bounded_vector(value, source, key, "m/s", MAX_WIND_MS, "a wind speed of")


def _inline_current(value, source, key="field.current"):
    return _bounded_vector(value, source, key, "kn", MAX_CURRENT_KNOTS, "a current of")


def _currents_file(raw: dict, source: str, base_dir: pathlib.Path) -> pathlib.Path | None:
    if "currents" not in raw:
        return None
    table = _table(raw, "currents", source, TABLE_KEYS["currents"])
    if "file" not in table:
        raise _fail(source, '[currents] needs currents.file = "..." (a NetCDF file with current_u/current_v or uo/vo)')
    return _existing_file(table["file"], base_dir, source, "currents.file")


def _field_spec(raw: dict, source: str, base_dir: pathlib.Path) -> FieldSpec:
    if "field" not in raw:
        raise _fail(source, 'no [field] given: add a [field] table with file = "..." or wave = [east, north]')
    table = _table(raw, "field", source, TABLE_KEYS["field"])
    if ("file" in table) == ("wave" in table):
        given = "both" if "file" in table else "neither"
        raise _fail(source, f"[field] needs exactly one of field.file or field.wave, got {given}")
    current_file = _currents_file(raw, source, base_dir)
    if "current" in table and current_file is not None:
        raise _fail(source, "field.current and [currents] file both give currents: keep one")
    if "file" in table:
        if "wind" in table:
            raise _fail(
                source, "field.wind is only allowed with an inline field.wave (a field file carries its own wind)"
            )
        if "current" in table:
            raise _fail(
                source,
                "field.current is only allowed with an inline field.wave "
                "(with a field file, currents come from that file or from a [currents] file)",
            )
        ensemble = table.get("ensemble")
        index = isinstance(ensemble, int) and not isinstance(ensemble, bool) and ensemble >= 0
        if not (index or ensemble is None or ensemble in ("mean", "worst")):
            raise _fail(
                source, f'field.ensemble = {_show(ensemble)}: expected "mean", "worst" or a member index (0, 1, ...)'
            )
        weights = table.get("member_weights")
        if weights is not None:
            if (
                not isinstance(weights, list)
                or not weights
                or not all(isinstance(w, (int, float)) and not isinstance(w, bool) and w >= 0 for w in weights)
                or sum(weights) <= 0
            ):
                raise _fail(
                    source,
                    f"field.member_weights = {_show(weights)}: expected a list of non-negative numbers, not all zero",
                )
            weights = tuple(float(w) for w in weights)
        return FieldSpec(
            file=_existing_file(table["file"], base_dir, source, "field.file"),
            wave=None,
            wind=None,
            ensemble=ensemble,
            member_weights=weights,
            current_file=current_file,
        )
    for key in ("ensemble", "member_weights"):
        if key in table:
            raise _fail(source, f"field.{key} is only allowed with a field file (an inline field has no members)")
    wave = _inline_wave(table["wave"], source)
    wind = _inline_wind(table["wind"], source) if "wind" in table else None
    current = _inline_current(table["current"], source) if "current" in table else None
    return FieldSpec(file=None, wave=wave, wind=wind, current=current, current_file=current_file)


def _ship_number(value, source, key, low, high, low_open=False):
    return _number(
        value, source, key, f"a number in {_interval(low, high, low_open)}", low=low, high=high, low_open=low_open
    )


def _ship(raw: dict, source: str) -> ShipSpec:
    """The ``[ship]`` table, with defaults for what is not given."""
    table = _table(raw, "ship", source, TABLE_KEYS["ship"])
    default = ShipSpec()
    return ShipSpec(
        speed_loss=_choice(table.get("speed_loss", default.speed_loss), SPEED_LOSS_MODELS, source, "ship.speed_loss"),
        length_m=_ship_number(
            table.get("length_m", default.length_m), source, "ship.length_m", 10.0, 500.0, low_open=True
        ),
        block_coefficient=_ship_number(
            table.get("block_coefficient", default.block_coefficient), source, "ship.block_coefficient", 0.5, 0.9
        ),
        displacement_m3=_number(
            table.get("displacement_m3", default.displacement_m3),
            source,
            "ship.displacement_m3",
            "a positive number of m^3",
            low=0.0,
            low_open=True,
        ),
        loading=_choice(table.get("loading", default.loading), SHIP_LOADINGS, source, "ship.loading"),
        hull=_choice(table.get("hull", default.hull), SHIP_HULLS, source, "ship.hull"),
    )


def _obstacle_spec(raw: dict, source: str, base_dir: pathlib.Path) -> ObstacleSpec | None:
    if "obstacles" not in raw:
        return None
    table = _table(raw, "obstacles", source, TABLE_KEYS["obstacles"])
    if ("file" in table) == ("builtin" in table):
        given = "both" if "file" in table else "neither"
        raise _fail(source, f"[obstacles] needs exactly one of obstacles.file or obstacles.builtin, got {given}")
    file = _existing_file(table["file"], base_dir, source, "obstacles.file") if "file" in table else None
    builtin = _choice(table["builtin"], BUILTIN_COASTLINES, source, "obstacles.builtin") if "builtin" in table else None
    clearance = _number(
        table.get("clearance", 0.0),
        source,
        "obstacles.clearance",
        "a number of nm in [0, 1000]",
        low=0.0,
        high=MAX_CLEARANCE_NM,
    )
    snap = _boolean(table.get("snap", False), source, "obstacles.snap")
    return ObstacleSpec(file=file, clearance=clearance, snap=snap, builtin=builtin)


def check_seed(value, source: str, key: str = "seed") -> int:
    """A seed: an integer in [0, 2^32) (docs/scenario.md), so that every PRNG takes it as it is."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)) or not 0 <= value <= _MAX_SEED:
        raise _fail(source, f"{key} must be an integer in [0, {_MAX_SEED}], got {_show(value)}")
    return int(value)


def _rule(setting):
    """The check of one optimiser setting, from its declaration in ``config.SETTINGS`` (kind, range, choices)."""
    meta = setting.metadata
    kind, low, high, low_open = meta["kind"], meta["low"], meta["high"], meta["low_open"]
    if setting.name == "seed":
        return check_seed
    if kind == "bool":
        return _boolean
    if kind == "choice":
        return lambda value, source, key: _choice(value, meta["choices"], source, key)
    if kind == "int":
        return lambda value, source, key: _integer(value, source, key, low, high)
    what = f"a number in {_interval(low, high, low_open)}"
    return lambda value, source, key: _number(value, source, key, what, low=low, high=high, low_open=low_open)


# One source of truth: the settings, their defaults and ranges are declared once, in config.OptimiserConfig.
OPTIMISER_RULES = {name: _rule(setting) for name, setting in SETTINGS.items()}


def _optimiser(table, source: str) -> dict:
    """The given ``[optimiser]`` keys, each checked against ``OPTIMISER_RULES``."""
    if not isinstance(table, dict):
        raise _fail(source, f"optimiser must be a table ([optimiser]), got {_show(table)}")
    _check_keys(table, tuple(OPTIMISER_RULES), source, prefix="optimiser.")
    checked = {key: OPTIMISER_RULES[key](value, source, f"optimiser.{key}") for key, value in table.items()}
    _check_temperatures(checked, source)
    return checked


def _check_temperatures(optimiser: dict, source: str) -> None:
    """The ladder runs from t_cold up to t_hot: refuse a hot end below the cold one."""
    if "t_hot" not in optimiser and "t_cold" not in optimiser:
        return
    if "t_hot" in optimiser and "t_cold" in optimiser:
        hot, cold, given = optimiser["t_hot"], optimiser["t_cold"], ""
    else:
        from ..problem import OptimiserConfig  # the defaults live with the optimiser's settings

        hot = optimiser.get("t_hot", OptimiserConfig.t_hot)
        cold = optimiser.get("t_cold", OptimiserConfig.t_cold)
        given = " (the default)"
    if hot < cold:
        hot_text = f"{hot:g}" + ("" if "t_hot" in optimiser else given)
        cold_text = f"{cold:g}" + ("" if "t_cold" in optimiser else given)
        raise _fail(
            source,
            f"optimiser.t_hot = {hot_text} is below optimiser.t_cold = {cold_text}: "
            "the hottest temperature must be at least the coldest",
        )


# --------------------------------------------------------------------------
# Public API


def load_scenario(path) -> Scenario:
    """Read and validate the TOML scenario at ``path``.

    Relative paths inside it (field, obstacles) resolve against its folder.
    A missing or unreadable file is a ShiprouteError naming the path.
    """
    path = pathlib.Path(path)
    try:
        data = path.read_bytes()
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise _fail(str(path), f"cannot read scenario file: {reason}") from None
    return parse_scenario(data, source=str(path), base_dir=path.parent)


def parse_scenario(text, source: str = "<string>", base_dir=None) -> Scenario:
    """Validate scenario TOML ``text`` (str or UTF-8 bytes).

    ``source`` names the scenario in messages; relative paths resolve against
    ``base_dir`` (default: the current folder). Raises ShiprouteError only.
    """
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise _fail(source, f"not UTF-8 text: {exc.reason} at byte {exc.start}") from None
    # Editors on Windows often start UTF-8 files with a byte-order mark, which TOML does not allow.
    text = text.removeprefix("\ufeff")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _fail(source, f"invalid TOML: {exc}") from None
    except RecursionError:
        raise _fail(source, "invalid TOML: nested too deeply") from None
    base = pathlib.Path.cwd() if base_dir is None else pathlib.Path(base_dir)
    return _build(raw, source, base)


def _build(raw: dict, source: str, base_dir: pathlib.Path) -> Scenario:
    _check_keys(raw, TOP_LEVEL_KEYS, source)
    for name in TABLE_KEYS:
        _table(raw, name, source, TABLE_KEYS[name])
    geometry = _choice(raw.get("geometry", DEFAULT_GEOMETRY), GEOMETRIES, source, "geometry")
    for key in ("start", "end"):
        if key not in raw:
            raise _fail(source, f"missing required key {key!r}")
    start = _point(raw["start"], geometry, source, "start")
    end = _point(raw["end"], geometry, source, "end")
    length = _distinct(start, end, geometry, source)
    comfort = raw.get("comfort", {})
    waypoints = raw.get("waypoints", {})
    spacing = (
        length / DEFAULT_SPACING_DIVISIONS if "spacing" not in waypoints else _spacing(waypoints["spacing"], source)
    )
    capacity = _capacity(waypoints.get("capacity", DEFAULT_CAPACITY), source)
    _check_capacity(length, spacing, capacity, source)
    return Scenario(
        source=source,
        geometry=geometry,
        start=start,
        end=end,
        speed=_speed(raw.get("speed", DEFAULT_SPEED_KNOTS), source),
        alpha=_alpha(raw.get("alpha", DEFAULT_ALPHA), source),
        departure=to_datetime64(raw.get("departure"), source),
        comfort_model=_choice(comfort.get("model", DEFAULT_COMFORT_MODEL), COMFORT_MODELS, source, "comfort.model"),
        Zw=_matrix(comfort.get("Zw", [[1.0, 0.0], [0.0, 1.0]]), source, "comfort.Zw"),
        Zv=_matrix(comfort.get("Zv", [[0.0, 0.0], [0.0, 0.0]]), source, "comfort.Zv"),
        field=_field_spec(raw, source, base_dir),
        obstacles=_obstacle_spec(raw, source, base_dir),
        spacing=spacing,
        capacity=capacity,
        optimiser=_optimiser(raw.get("optimiser", {}), source),
        samples_per_leg=_samples_per_leg(waypoints.get("samples_per_leg", DEFAULT_SAMPLES_PER_LEG), source),
        ship=_ship(raw, source),
    )


def _spec_of(kind):
    def check(value, source, key):
        if not isinstance(value, kind):
            raise _fail(source, f"{key} must be a {kind.__name__}, got {_show(value)}")
        return value

    return check


def _optional_obstacles(value, source, key):
    return None if value is None else _spec_of(ObstacleSpec)(value, source, key)


def _source(value, source, key):
    if not isinstance(value, str):
        raise _fail(source, f"{key} must be a string, got {_show(value)}")
    return value


# Scenario attribute -> (scenario key named in messages, check).
_OVERRIDES = {
    "source": ("source", _source),
    "geometry": ("geometry", lambda v, s, k: _choice(v, GEOMETRIES, s, k)),
    "start": ("start", None),
    "end": ("end", None),
    "speed": ("speed", _speed),
    "alpha": ("alpha", _alpha),
    "departure": ("departure", to_datetime64),
    "comfort_model": ("comfort.model", lambda v, s, k: _choice(v, COMFORT_MODELS, s, k)),
    "Zw": ("comfort.Zw", _matrix),
    "Zv": ("comfort.Zv", _matrix),
    "field": ("field", _spec_of(FieldSpec)),
    "obstacles": ("obstacles", _optional_obstacles),
    "spacing": ("waypoints.spacing", _spacing),
    "capacity": ("waypoints.capacity", _capacity),
    "optimiser": ("optimiser", lambda v, s, k: _optimiser(v, s)),
    "samples_per_leg": ("waypoints.samples_per_leg", _samples_per_leg),
    "ship": ("ship", _spec_of(ShipSpec)),
}


def with_overrides(scenario: Scenario, **changes) -> Scenario:
    """A copy of ``scenario`` with ``changes`` applied and checked like the file.

    Keys are Scenario attribute names (``alpha=0.3``, ``optimiser={...}``).
    The spacing is kept as it was even when start or end change.
    """
    source = scenario.source
    unknown = [name for name in changes if name not in _OVERRIDES]
    if unknown:
        raise _fail(source, f"unknown scenario setting {unknown[0]!r}{_suggest(unknown[0], _OVERRIDES)}")
    checked = {}
    for name, value in changes.items():
        key, check = _OVERRIDES[name]
        checked[name] = value if check is None else check(value, source, key)
    updated = dataclasses.replace(scenario, **checked)
    if {"start", "end", "geometry"} & set(changes):
        start = _point(updated.start, updated.geometry, source, "start")
        end = _point(updated.end, updated.geometry, source, "end")
        updated = dataclasses.replace(updated, start=start, end=end)
    if {"start", "end", "geometry", "spacing", "capacity"} & set(changes):
        length = _distinct(updated.start, updated.end, updated.geometry, source)
        _check_capacity(length, updated.spacing, updated.capacity, source)
    return updated
