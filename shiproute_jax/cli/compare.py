"""``shiproute compare``: several routes of one scenario priced exactly as given, side by side, and on one map.

Each route is read and checked as ``evaluate`` reads it (any format of
:mod:`shiproute_jax.io.route_files`, ends within 0.01 nm or moved by
``--snap-ends``), priced in float64, and printed as one row of a table on
standard output, in the order given, with its difference in S from the
first route. ``--out`` writes the rows as JSON; ``--plot`` draws every route
on one map of the scenario's waves and obstacles.
"""

from __future__ import annotations

import math
import pathlib

from ..errors import ShiprouteError
from ..io.route_files import read_route_file
from .evaluate import evaluation_payload, priced_route
from .leg_table import aligned
from .outputs import PendingOutputs, check_output_paths, scenario_files, stage_plot
from .solve import load_problem_from

# Text columns: (JSON key, heading, format); a column shows when any row has its key.
COLUMNS = (
    ("name", "route", "{}"),
    ("waypoints", "points", "{:d}"),
    ("length_nm", "nm", "{:.2f}"),
    ("T", "T h", "{:.3f}"),
    ("C", "C", "{:.4g}"),
    ("S", "S", "{:.6g}"),
    ("S_vs_first", "S vs first", "{:+.2%}"),
    ("energy_MWh", "MWh", "{:.3f}"),
    ("fuel_t", "fuel t", "{:.3f}"),
    ("co2_t", "CO2 t", "{:.3f}"),
    ("feasible", "feasible", "{}"),
)


def _names(paths) -> list[str]:
    """Each route's label: its file name, or the path as given where two files share a name."""
    names = [pathlib.Path(path).name for path in paths]
    return [name if names.count(name) == 1 else str(path) for name, path in zip(names, paths)]


def _check_outputs(args) -> None:
    inputs = [("the scenario", args.scenario)] + [(f"route file {path}", path) for path in args.routes]
    check_output_paths([("--out", args.out), ("--plot", args.plot)], inputs + scenario_files(args.scenario))


def compare_rows(args, problem) -> tuple[list[dict], dict]:
    """One row per route of ``args.routes`` (its cost parts, ``feasible``, ``reasons``) and the routes by label."""
    rows, routes = [], {}
    for name, path in zip(_names(args.routes), args.routes):
        route, speeds = priced_route(args, problem, path)
        payload = evaluation_payload(problem, route, speeds)
        rows.append({"name": name, "file": str(path), "waypoints": int(route.shape[0]), **payload})
        routes[f"{name}: S = {payload['S']:.6g}"] = route
    first = rows[0]["S"]
    for row in rows:
        row["S_vs_first"] = row["S"] / first - 1.0 if first and math.isfinite(first) else None
    return rows, routes


def table_text(rows: list[dict]) -> str:
    """The rows as an aligned text table, then each infeasible route's reasons."""
    lines = aligned(rows, COLUMNS, first_left=True)
    for row in rows:
        lines += [f"{row['name']}: infeasible: {reason}" for reason in row.get("reasons", [])]
    return "\n".join(line.rstrip() for line in lines) + "\n"


def cmd_compare(args) -> int:
    if len(args.routes) < 2:
        raise ShiprouteError("shiproute compare: give two or more routes (for one route, use shiproute evaluate)")
    _check_outputs(args)
    for path in args.routes:  # a broken route file is named before the scenario is loaded
        read_route_file(path, None)
    if args.snap_ends:
        args.snap = True
    problem = load_problem_from(args)
    rows, routes = compare_rows(args, problem)
    from ..io.export import json_text

    with PendingOutputs(make_parents=True) as pending:
        if args.out is not None:
            pending.stage_text(args.out, json_text({"routes": rows}, "compare"), "JSON")
        if args.plot is not None:
            from ..plotting import compare_plot

            stage_plot(pending, args.plot, lambda temporary: compare_plot(problem, routes, temporary))
        pending.commit()
    print(table_text(rows), end="")
    return 0
