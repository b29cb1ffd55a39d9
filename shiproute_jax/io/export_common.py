"""What every export shares: JSON-safe numbers, the route and its legs, ETAs as ISO times, whole-file writes.

Also the voyage's per-leg columns (speed, power, energy) that the GeoJSON,
CSV and GPX writers add when a result has them (docs/cli.md, Exports).
"""

from __future__ import annotations

import json
import math
import pathlib

import numpy as np

from ..errors import ShiprouteError
from .outputs import write_text_whole


def finite(value):
    """A JSON-safe float: NaN and infinities become None (JSON has neither)."""
    value = float(value)
    return value if math.isfinite(value) else None


def floats(values) -> list:
    return [finite(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)]


def geometry_name(problem, geometry=None) -> str:
    if geometry is not None:
        name = str(geometry)
    elif problem is not None:
        name = str(problem.geometry)
    else:
        name = "plane"
    if name not in ("plane", "sphere"):
        raise ShiprouteError(f"geometry must be 'plane' or 'sphere', got {name!r}")
    return name


def departure_of(problem):
    departure = None if problem is None else getattr(problem, "departure", None)
    if departure is None:
        return None
    return np.datetime64(departure, "ms")


def eta_iso(departure, eta_hours) -> list[str] | None:
    """ETAs as ISO-8601 UTC strings (``...Z``, whole seconds), or None without a departure.

    ``departure`` is a ``numpy.datetime64`` (or anything it accepts), taken as
    UTC; ``eta_hours`` are hours since departure.
    """
    if departure is None:
        return None
    start = np.datetime64(departure, "ms")
    stamps = []
    for hours in np.asarray(eta_hours, dtype=np.float64).reshape(-1):
        if not math.isfinite(hours):
            stamps.append(None)
            continue
        milliseconds = int(round(hours * 3_600_000.0))
        moment = start + np.timedelta64(milliseconds, "ms")
        # Round to the nearest second (astype truncates towards the epoch).
        moment = (moment + np.timedelta64(500, "ms")).astype("datetime64[s]")
        stamps.append(np.datetime_as_string(moment, unit="s") + "Z")
    return stamps


def route_array(result) -> np.ndarray:
    route = np.asarray(result.route, dtype=np.float64)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 1:
        raise ShiprouteError(f"result route must be an (n, 2) array of positions, got shape {route.shape}")
    return route


def leg_arrays(result, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Leg lengths and costs, each ``(n - 1,)`` (NaN where the result lacks them)."""
    out = []
    for name in ("leg_length_nm", "leg_cost"):
        values = np.asarray(getattr(result, name, np.zeros(0)), dtype=np.float64).reshape(-1)
        padded = np.full(max(n - 1, 0), np.nan)
        k = min(values.size, padded.size)
        padded[:k] = values[:k]
        out.append(padded)
    return out[0], out[1]


def cost_parts(result) -> dict:
    """The cost parts, S, T, C, length_nm first, as JSON-safe floats."""
    order = [k for k in ("S", "T", "C", "length_nm") if k in result.cost]
    order += [k for k in result.cost if k not in order]
    return {key: finite(result.cost[key]) for key in order}


def write_document(path, text: str, what: str, newline=None) -> pathlib.Path:
    """Write ``text`` to ``path`` whole; an OS error becomes a one-line ShiprouteError naming the path."""
    return write_text_whole(path, text, what, newline=newline)


def _non_finite_entry(value, where: str = "") -> tuple[str, float] | None:
    """The first NaN or infinity in a JSON-like value: ``(dotted path, number)``, or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else (where or "(the value)", value)
    if isinstance(value, dict):
        items = ((f"{where}.{key}" if where else str(key), item) for key, item in value.items())
    elif isinstance(value, (list, tuple)):
        items = ((f"{where}[{index}]", item) for index, item in enumerate(value))
    else:
        return None
    for path, item in items:
        found = _non_finite_entry(item, path)
        if found is not None:
            return found
    return None


def json_text(payload, what: str = "result", indent: int | None = 2) -> str:
    """``payload`` as JSON text (with a final newline); a NaN or infinity is a ShiprouteError naming it.

    JSON has no NaN or infinities (Python would write the non-standard
    ``NaN``), so a non-finite number is an error that says where it was.
    """
    try:
        return json.dumps(payload, indent=indent, allow_nan=False) + "\n"
    except ValueError:
        found = _non_finite_entry(payload)
        if found is None:
            raise
        where, number = found
        raise ShiprouteError(
            f"{what}: {where} is {number!r}, not a finite number, so it cannot be written as JSON"
        ) from None


def voyage_legs(result, n: int) -> dict:
    """Per-leg voyage columns, each ``(n - 1,)``: ``speed_kn``, ``power_kW``, ``energy_MWh`` where the result has them.

    ``speed_kn`` (through the water, before speed loss) comes with free
    speeds; power and energy with a power model (from the result's exact
    evaluation). A result without either gives an empty dict.
    """
    columns = {}
    exact = getattr(result, "exact", None)
    speeds = getattr(result, "speeds_kn", None)
    for name, values in (
        ("speed_kn", speeds),
        ("power_kW", None if exact is None else exact.leg_power_kW),
        ("energy_MWh", None if exact is None else exact.leg_energy_MWh),
    ):
        if values is None:
            continue
        padded = np.full(max(n - 1, 0), np.nan)
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        k = min(values.size, padded.size)
        padded[:k] = values[:k]
        columns[name] = padded
    return columns


def voyage_properties(result) -> dict:
    """The voyage's settings for an export's properties: objective weights and arrival, where set."""
    properties = {}
    if getattr(result, "objective", None) is not None:
        properties["objective"] = {key: finite(value) for key, value in result.objective.items()}
    if getattr(result, "arrival_hours", None) is not None:
        properties["arrival_hours"] = finite(result.arrival_hours)
    return properties
