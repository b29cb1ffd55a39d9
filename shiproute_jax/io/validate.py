"""The checks every scenario key and every ``create_problem`` argument goes through (docs/scenario.md).

Each check takes the value, the ``source`` named in messages (the scenario
file, or ``create_problem``) and the ``key``; it returns the value normalised
(floats, tuples, ``datetime64[s]``) or raises a
:class:`~shiproute_jax.errors.ShiprouteError` whose one line names the source,
the key and the value at fault. The scenario reader and the Python API both
call these, so the same input gets the same message either way.
"""

from __future__ import annotations

import datetime
import difflib
import math
import os
import pathlib
from typing import Any

import numpy as np

from ..errors import ShiprouteError
from ..kernel.earth import haversine_nm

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
MAX_COUNT = 2**31 - 1
MAX_SEED = 2**32 - 1
# Start and end closer than this (nm) are the same point.
SAME_POINT_NM = 1e-9


def fail(source: str, message: str) -> ShiprouteError:
    """An error whose text is ``source: message`` on exactly one line."""
    return ShiprouteError(" ".join(f"{source}: {message}".splitlines()))


def show(value: Any) -> str:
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


def suggest(name: str, choices) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def as_float(value: Any) -> float:
    try:
        return float(value)
    except OverflowError:  # integers too large for a double
        return math.inf


def interval(low, high, low_open=False, high_open=False) -> str:
    left = "(" if low_open or low is None else "["
    right = ")" if high_open or high is None else "]"
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return f"{left}{lo}, {hi}{right}"


FLOAT32_MAX = float(np.finfo(np.float32).max)  # every number the scenario gives reaches the kernel as float32
FLOAT32_TINY = float(np.finfo(np.float32).tiny)  # ... and a nonzero one below this would become 0 or lose its digits
MAX_CLEARANCE_NM = 1000.0  # a clearance beyond this grows islands over whole seas: a typo, not a margin


def number(value, source, key, what, low=None, high=None, low_open=False, own_range=False) -> float:
    """A finite real in the given range, as float; ``what`` describes it.

    ``own_range``: the caller checks a range of its own that excludes the
    magnitudes float32 cannot hold, and words the refusal itself.
    """
    if not is_real(value):
        raise fail(source, f"{key} must be {what}, got {show(value)}")
    number = as_float(value)
    if not math.isfinite(number):
        raise fail(source, f"{key} must be {what}, got {show(value)}")
    if abs(number) > FLOAT32_MAX:
        raise fail(
            source,
            f"{key} = {show(value)} does not fit the 32-bit floats the optimiser computes in "
            f"(magnitude at most {FLOAT32_MAX:.7g})",
        )
    below = low is not None and (number <= low if low_open else number < low)
    above = high is not None and number > high
    if below or above:
        if low is not None and high is not None:
            raise fail(source, f"{key} = {show(value)} is outside {interval(low, high, low_open)}")
        raise fail(source, f"{key} must be {what}, got {show(value)}")
    if 0.0 < abs(number) < FLOAT32_TINY and not own_range:
        raise fail(
            source,
            f"{key} = {show(value)} is too small for the 32-bit floats the optimiser computes in "
            f"(a nonzero magnitude must be at least {FLOAT32_TINY:.7g})",
        )
    return number


def integer(value, source, key, low, high=MAX_COUNT) -> int:
    """An int (not a bool, not a float) in [low, high]."""
    what = f"an integer >= {low}"
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise fail(source, f"{key} must be {what}, got {show(value)}")
    if value < low:
        raise fail(source, f"{key} must be {what}, got {show(value)}")
    if value > high:
        raise fail(source, f"{key} = {show(value)} is too large (at most {high})")
    return int(value)


def boolean(value, source, key) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise fail(source, f"{key} must be true or false, got {show(value)}")
    return bool(value)


def choice(value, choices, source, key) -> str:
    listed = ", ".join(repr(c) for c in choices)
    if not isinstance(value, str):
        raise fail(source, f"{key} must be one of {listed}, got {show(value)}")
    if value not in choices:
        hint = suggest(value, choices)
        raise fail(source, f"{key} = {show(value)} is not one of {listed}{hint}")
    return value


def pair(value, source, key, what) -> tuple[float, float]:
    """Two finite reals as a tuple of floats."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(map(is_real, value)):
        raise fail(source, f"{key} must be {what}, got {show(value)}")
    pair = (as_float(value[0]), as_float(value[1]))
    if not all(map(math.isfinite, pair)):
        raise fail(source, f"{key} must be finite, got {show(value)}")
    return pair


def matrix(value, source, key) -> np.ndarray:
    """A finite 2x2 real matrix as a read-only float64 array."""
    rows = value.tolist() if isinstance(value, np.ndarray) else value
    shaped = (
        isinstance(rows, (list, tuple))
        and len(rows) == 2
        and all(isinstance(r, (list, tuple)) and len(r) == 2 for r in rows)
        and all(is_real(v) for r in rows for v in r)
    )
    if not shaped:
        raise fail(source, f"{key} must be a 2x2 array of numbers like [[1.0, 0.0], [0.0, 1.0]], got {show(value)}")
    matrix = np.array([[as_float(v) for v in r] for r in rows], dtype=np.float64)
    if not np.all(np.isfinite(matrix)):
        raise fail(source, f"{key} must be finite, got {show(value)}")
    matrix.setflags(write=False)
    return matrix


# --------------------------------------------------------------------------
# Domain checks


def speed(value, source, key="speed") -> float:
    speed = number(value, source, key, "a positive number of knots", low=0.0, low_open=True, own_range=True)
    if not MIN_SPEED_KNOTS <= speed <= MAX_SPEED_KNOTS:
        raise fail(
            source,
            f"{key} = {show(value)} kn is outside [{MIN_SPEED_KNOTS:g}, {MAX_SPEED_KNOTS:g}] kn "
            "(a ship's speed through the water)",
        )
    return speed


def alpha(value, source, key="alpha") -> float:
    return number(value, source, key, "a number in [0, 1]", low=0.0, high=1.0)


def spacing(value, source, key="waypoints.spacing") -> float:
    return number(value, source, key, "a positive number of nm", low=0.0, low_open=True)


def capacity(value, source, key="waypoints.capacity") -> int:
    return integer(value, source, key, low=MIN_CAPACITY)


def samples_per_leg(value, source, key="waypoints.samples_per_leg") -> int:
    return integer(value, source, key, low=1, high=MAX_SAMPLES_PER_LEG)


def waypoints_needed(length_nm: float, spacing_nm: float) -> int | None:
    """Waypoints of the straight route split at ``spacing_nm``: ``ceil(length / spacing) + 1``.

    None when the count would not fit in an int32 (a spacing that is tiny
    next to the route), so that callers never build such an array.
    """
    legs = length_nm / spacing_nm
    if not math.isfinite(legs) or legs >= MAX_COUNT:
        return None
    return max(int(math.ceil(legs)), 1) + 1


def capacity_fits(
    length_nm: float, spacing: float, capacity: int, source: str, names=("waypoints.capacity", "waypoints.spacing")
) -> None:
    """Refuse a capacity that cannot hold the straight route at the given spacing (``names``: the two keys)."""
    needed = waypoints_needed(length_nm, spacing)
    if needed is not None and needed <= capacity:
        return
    count = f"more than {MAX_COUNT:,}" if needed is None else f"{needed:,}"
    capacity_key, spacing_key = names
    raise fail(
        source,
        f"{capacity_key} = {capacity} is too small: the straight route of {length_nm:.6g} nm at "
        f"{spacing_key} = {spacing:.6g} nm needs {count} waypoints (ceil(length / spacing) + 1); "
        f"raise {capacity_key} or {spacing_key}",
    )


def point(value, geometry, source, key) -> tuple[float, float]:
    """A position: (x, y) nm, or (lon, lat) degrees with lon in [-180, 360]."""
    axes = "[lon, lat]" if geometry == "sphere" else "[x, y]"
    point = pair(value, source, key, f"2 numbers {axes}")
    if geometry == "sphere":
        lon, lat = point
        if not -180.0 <= lon <= 360.0:
            raise fail(source, f"{key} longitude = {show(value[0])} is outside [-180, 360]")
        if not -90.0 <= lat <= 90.0:
            raise fail(source, f"{key} latitude = {show(value[1])} is outside [-90, 90]")
    return point


def straight_line_nm(start, end, geometry: str) -> float:
    """Length in nm of the straight line (plane) or great circle (sphere)."""
    if geometry == "sphere":
        return float(haversine_nm(start, end))
    return math.hypot(end[0] - start[0], end[1] - start[1])


def distinct_ends(start, end, geometry, source) -> float:
    """The start-end distance in nm; an error when they are the same point."""
    length = straight_line_nm(start, end, geometry)
    if length <= SAME_POINT_NM:
        raise fail(source, f"start {show(list(start))} and end {show(list(end))} are the same point")
    return length


def to_datetime64(value, source: str, key: str = "departure") -> np.datetime64 | None:
    """A departure time as ``datetime64[s]`` (UTC when a zone is given), or None.

    Accepts None, an ISO-8601 string (``2026-01-01T00:00:00``, a ``Z`` or
    ``+hh:mm`` suffix, or a date alone), a TOML datetime or date
    (``datetime.datetime``/``datetime.date``) or a ``numpy.datetime64``.
    """
    if value is None:
        return None
    bad = fail(source, f'{key} must be an ISO-8601 date-time like "2026-01-01T00:00:00", got {show(value)}')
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


def known_keys(table: dict, allowed, source: str, prefix: str = "") -> None:
    """An error naming the first key of ``table`` not in ``allowed``."""
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, list(allowed), n=1)
            hint = f" (did you mean {prefix + close[0]!r}?)" if close else f"; allowed keys: {', '.join(allowed)}"
            raise fail(source, f"unknown key {prefix + key!r}{hint}")


def existing_file(value, base_dir: pathlib.Path, source: str, key: str) -> pathlib.Path:
    """``value`` resolved against ``base_dir``; an error unless it is a file."""
    if not isinstance(value, str) or not value.strip():
        raise fail(source, f"{key} must be a file path (a string), got {show(value)}")
    try:
        path = pathlib.Path(value).expanduser()
        path = pathlib.Path(os.path.abspath(base_dir / path))
        exists = path.is_file()
    except (OSError, ValueError, RuntimeError):
        exists = False
        path = base_dir / value
    if not exists:
        raise fail(source, f"{key} = {show(value)}: no such file {str(path)!r}")
    return path


def bounded_vector(value, source, key, units, limit, what) -> tuple[float, float]:
    """An inline (east, north) vector whose length is at most ``limit`` (a physical bound)."""
    vector = pair(value, source, key, f"2 numbers [east, north] in {units}")
    size = math.hypot(*vector)
    if size > limit:
        raise fail(
            source, f"{key} = {show(value)}: {what} {size:.6g} {units} is above {limit:g} {units} (not physical)"
        )
    return vector


def inline_wave(value, source, key="field.wave"):
    return bounded_vector(value, source, key, "m", MAX_WAVE_HEIGHT_M, "a wave height |w| =")


def inline_wind(value, source, key="field.wind"):
    return bounded_vector(value, source, key, "m/s", MAX_WIND_MS, "a wind speed of")


def inline_current(value, source, key="field.current"):
    return bounded_vector(value, source, key, "kn", MAX_CURRENT_KNOTS, "a current of")


def check_seed(value, source: str, key: str = "seed") -> int:
    """A seed: an integer in [0, 2^32) (docs/scenario.md), so that every PRNG takes it as it is."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)) or not 0 <= value <= MAX_SEED:
        raise fail(source, f"{key} must be an integer in [0, {MAX_SEED}], got {show(value)}")
    return int(value)


# A moment further from departure than this (ten thousand years), or not finite, is given in hours, not as a
# date-time: far enough out, its seconds overflow numpy's 64-bit timedelta.
MAX_DATED_HOURS = 24.0 * 366.0 * 10_000


def moment_after(departure: np.datetime64 | None, hours: float) -> np.datetime64 | None:
    """``departure`` plus ``hours``, to the second; None without a departure or beyond ``MAX_DATED_HOURS``."""
    if departure is None or not abs(hours) < MAX_DATED_HOURS:
        return None
    return departure + np.timedelta64(int(round(hours * 3600.0)), "s")


def describe_departure(departure: np.datetime64 | None, hours: float) -> str:
    """A departure ``hours`` after ``departure`` (the scenario's), as a date-time when there is one, else ``+h h``."""
    moment = moment_after(departure, hours)
    return f"{hours:+g} h" if moment is None else str(moment.astype("datetime64[m]"))


# --------------------------------------------------------------------------
# The voyage: power, fuel, speeds, arrival, objective and limits (docs/scenario.md)

MAX_POWER_COEFFICIENT = 1e6  # beyond this a coefficient is a typo, and would overflow the kernel's float32
MAX_SFOC_G_PER_KWH = 1000.0
MAX_OBJECTIVE_WEIGHT = 1e6
POWER_COEFFICIENT_NAMES = ("K_h", "K_a", "A_w", "K_w")


def power_model(value, source, key="ship.power", models=("swopp3",), defaults=None):
    """A power model: its name (``"swopp3"``), or a table with ``model`` and any of the four coefficients.

    Returns ``(model, {name: coefficient})`` with every coefficient filled
    from ``defaults``; ``K_h`` must be positive, the others at least 0.
    """
    if isinstance(value, str):
        return choice(value, models, source, key), dict(defaults or {})
    if not isinstance(value, dict):
        raise fail(source, f'{key} must be a model name such as "swopp3" or a table, got {show(value)}')
    known_keys(value, ("model",) + POWER_COEFFICIENT_NAMES, source, prefix=f"{key}.")
    model = choice(value.get("model", models[0]), models, source, f"{key}.model")
    coefficients = dict(defaults or {})
    for name in POWER_COEFFICIENT_NAMES:
        if name in value:
            low_open = name == "K_h"
            what = f"a number in {interval(0.0, MAX_POWER_COEFFICIENT, low_open)}"
            coefficients[name] = number(
                value[name], source, f"{key}.{name}", what, low=0.0, high=MAX_POWER_COEFFICIENT, low_open=low_open
            )
    return model, coefficients


def sfoc(value, source, key="ship.sfoc") -> float:
    """Specific fuel oil consumption, g/kWh, in (0, 1000]."""
    what = f"a number of g/kWh in {interval(0.0, MAX_SFOC_G_PER_KWH, True)}"
    return number(value, source, key, what, low=0.0, high=MAX_SFOC_G_PER_KWH, low_open=True)


def fuel_type(value, factors: dict, source, key="ship.fuel") -> str:
    """One of IMO's fuel types (the keys of ``factors``); an unknown one is refused, listing the known."""
    return choice(value, tuple(factors), source, key)


def speed_range(value, speed_knots: float, source, key="ship.speed_range") -> tuple[float, float]:
    """``[v_min, v_max]`` knots with ``0 < v_min <= speed <= v_max <= 100``."""
    low, high = pair(value, source, key, "2 numbers [v_min, v_max] in knots")
    if low <= 0:
        raise fail(source, f"{key} = {show(value)}: v_min = {low:g} kn must be positive")
    if low > high:
        raise fail(source, f"{key} = {show(value)} is not ordered: v_min = {low:g} kn is above v_max = {high:g} kn")
    if high > MAX_SPEED_KNOTS:
        raise fail(source, f"{key} = {show(value)}: v_max = {high:g} kn is above {MAX_SPEED_KNOTS:g} kn")
    if not low <= speed_knots <= high:
        raise fail(
            source,
            f"{key} = {show(value)} does not contain speed = {speed_knots:g} kn (the speed the optimiser starts from)",
        )
    return low, high


def arrival(value, source, key="arrival"):
    """The latest arrival: a date-time (``datetime64[s]``) or a positive number of hours after departure (float)."""
    if is_real(value):
        return number(value, source, key, "a positive number of hours after departure, or a date-time", low=0.0,
                      low_open=True)  # fmt: skip
    return to_datetime64(value, source, key)


def objective_weights(table, source, key="objective") -> tuple[float, float, float]:
    """``[objective]``: ``(time, comfort, energy)`` weights, each in [0, 1e6], not all zero (a missing one is 0)."""
    if not isinstance(table, dict):
        raise fail(source, f"{key} must be a table ([{key}]), got {show(table)}")
    known_keys(table, ("time", "comfort", "energy"), source, prefix=f"{key}.")
    what = f"a number in {interval(0.0, MAX_OBJECTIVE_WEIGHT)}"
    weights = tuple(
        number(table.get(name, 0.0), source, f"{key}.{name}", what, low=0.0, high=MAX_OBJECTIVE_WEIGHT)
        for name in ("time", "comfort", "energy")
    )
    if not any(weights):
        raise fail(source, f"{key}: the weights time, comfort and energy are all zero; give at least one above 0")
    return weights


def weather_limit(value, source, key, units: str, high: float) -> float:
    """A weather limit: a positive number of ``units`` at most ``high`` (the field's own physical bound)."""
    what = f"a positive number of {units} (at most {high:g})"
    if is_real(value) and math.isfinite(as_float(value)) and as_float(value) <= 0:
        raise fail(source, f"{key} = {show(value)} must be positive (a limit of {units})")
    return number(value, source, key, what, low=0.0, high=high, low_open=True)
