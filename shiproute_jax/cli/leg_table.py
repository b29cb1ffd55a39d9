"""The per-leg table of ``shiproute evaluate --legs``: one row per leg, as JSON rows and as text (docs/cli.md)."""

from __future__ import annotations

import math

import numpy as np

# Text columns: (JSON key, heading, format).
TEXT_COLUMNS = (
    ("leg", "leg", "{:d}"),
    ("length_nm", "nm", "{:.2f}"),
    ("hours", "hours", "{:.3f}"),
    ("speed_kn", "water kn", "{:.2f}"),
    ("over_ground_kn", "ground kn", "{:.2f}"),
    ("departs", "departs", "{}"),
    ("cost", "cost", "{:.4g}"),
    ("energy_MWh", "MWh", "{:.3f}"),
    ("max_wave_height_m", "max Hs m", "{:.2f}"),
    ("note", "note", "{}"),
)


def _rule_note(k: int, verdict: dict, blocked: set) -> str | None:
    notes = []
    if k in blocked:
        notes.append("meets an obstacle")
    if k in verdict["long_legs"]:
        notes.append("over 2 L_d")
    if k in verdict["short_legs"]:
        notes.append("under L_d / 2")
    return "; ".join(notes) or None


def leg_rows(problem, route, cost, verdict: dict) -> list[dict]:
    """One dict per leg of ``route`` (reported coordinates) priced as ``cost`` (an exact ``RouteCost``).

    Keys: ``leg``, ``from``, ``to``, ``length_nm``, ``hours``, ``speed_kn``
    (through the water), ``over_ground_kn``, ``departs_hours``,
    ``arrives_hours``, ``cost`` (the leg's share of S), with a departure
    date-time ``departs``/``arrives`` (ISO 8601 UTC), with a power model
    ``energy_MWh``, with weather limits ``max_wave_height_m`` and
    ``max_wind_ms``, and ``note`` (the waypoint rule, an obstacle met; None when clean).
    """
    from ..io.export_common import departure_of, eta_iso

    eta = np.asarray(cost.eta_hours, dtype=np.float64)
    iso = eta_iso(departure_of(problem), eta)
    blocked = {int(k) for k in cost.blocked_legs}
    rows = []
    for k in range(route.shape[0] - 1):
        hours = float(cost.leg_hours[k])
        row = {
            "leg": k,
            "from": [float(v) for v in route[k]],
            "to": [float(v) for v in route[k + 1]],
            "length_nm": float(cost.leg_length_nm[k]),
            "hours": hours,
            "speed_kn": float(cost.speeds[k]),
            "over_ground_kn": float(cost.leg_length_nm[k]) / hours if hours > 0 else None,
            "departs_hours": float(eta[k]),
            "arrives_hours": float(eta[k + 1]),
            "cost": float(cost.leg_cost[k]),
        }
        if iso is not None:
            row.update(departs=iso[k], arrives=iso[k + 1])
        row.update(_leg_voyage(cost, k))
        row["note"] = _rule_note(k, verdict, blocked)
        rows.append(row)
    return rows


def _leg_voyage(cost, k: int) -> dict:
    """The leg's energy and its sampled weather maxima, where the evaluation has them."""
    extra = {}
    if cost.leg_energy_MWh is not None:
        extra["energy_MWh"] = float(cost.leg_energy_MWh[k])
    if cost.pieces is not None:
        for name, key in (("max_wave_height_m", "wave_height_m"), ("max_wind_ms", "wind_ms")):
            values = np.asarray(cost.pieces[key][k], dtype=np.float64)
            values = values[np.isfinite(values)]
            extra[name] = float(values.max()) if values.size else None
    return extra


def _cell(value, form: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    return form.format(value)


def aligned(rows: list[dict], columns, first_left: bool = False) -> list[str]:
    """``rows`` as aligned text lines under ``columns`` ((key, heading, format)); a column shows where any row has it."""
    shown = [c for c in columns if any(row.get(c[0]) is not None for row in rows)]
    table = [[head for _, head, _ in shown]]
    table += [[_cell(row.get(key), form) for key, _, form in shown] for row in rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(shown))]

    def justified(i, cell, width):
        return cell.ljust(width) if first_left and i == 0 else cell.rjust(width)

    return ["  ".join(justified(i, c, w) for i, (c, w) in enumerate(zip(line, widths))).rstrip() for line in table]


def leg_table_text(rows: list[dict]) -> str:
    """The rows as an aligned text table (only the columns that any row has)."""
    return "\n".join(aligned(rows, TEXT_COLUMNS))
