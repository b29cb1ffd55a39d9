"""A study's figures (the Pareto front of an alpha sweep, its routes) and the cost of each leg."""

from __future__ import annotations

import numpy as np

from .maps import (
    decorate,
    draw_endpoints,
    draw_obstacles,
    new_axes,
    route_polylines,
    short_number,
    voyage_box,
)


def sweep_rows(sweep_results) -> list[dict]:
    """Rows ``{alpha, arrival_hours, cost, route, feasible}`` in alpha order, from dicts, entries or a sweep object.

    ``alpha`` is None under ``[objective]`` and ``arrival_hours`` None without an arrival.
    """
    if isinstance(sweep_results, dict):
        sweep_results = sweep_results.get("results", [])
    rows = []
    for item in sweep_results:
        get = (
            item.get if isinstance(item, dict) else (lambda name, default=None, item=item: getattr(item, name, default))
        )
        alpha, arrival = get("alpha"), get("arrival_hours")
        rows.append(
            {
                "alpha": None if alpha is None else float(alpha),
                "arrival_hours": None if arrival is None else float(arrival),
                "cost": dict(get("cost", {}) or {}),
                "route": get("route"),
                "feasible": bool(get("feasible", True)),
            }
        )
    return sorted(rows, key=lambda row: (row["alpha"] or 0.0, row["arrival_hours"] or 0.0))


def arrival_study(rows) -> bool:
    """True when the rows differ in their arrival time (an arrival axis): they are coloured and plotted by it."""
    return len({row["arrival_hours"] for row in rows}) > 1


def plot_pareto(sweep_results, ax=None):
    """Voyage time T (h) against discomfort C for each alpha, joined in alpha order; returns the Axes.

    ``sweep_results`` is the ``results`` list of a sweep JSON (dicts with
    ``alpha`` and ``cost``), the whole sweep object, or a list of Results.
    """
    ax = new_axes(ax, figsize=(7, 5))
    rows = [row for row in sweep_rows(sweep_results) if "T" in row["cost"] and "C" in row["cost"]]
    rows = [row for row in rows if row["alpha"] is not None]
    if rows:
        T = np.array([float(row["cost"]["T"]) for row in rows])
        C = np.array([float(row["cost"]["C"]) for row in rows])
        alphas = np.array([row["alpha"] for row in rows])
        ax.plot(T, C, color="0.5", linewidth=1.0, zorder=1)
        points = ax.scatter(T, C, c=alphas, cmap="viridis", vmin=0.0, vmax=1.0, s=40, edgecolors="k", zorder=2)
        ax.figure.colorbar(points, ax=ax, label="alpha")
        for t, c, a in zip(T, C, alphas):
            ax.annotate(f"α={a:g}", (t, c), textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.set_xlabel("T, voyage time (h)")
    ax.set_ylabel("C, discomfort")
    ax.set_title("time / comfort trade-off by alpha", fontsize=10)
    ax.grid(alpha=0.3)
    return ax


def plot_sweep_routes(problem, sweep_results, ax=None):
    """Every study problem's route over the obstacles, coloured by alpha (or by arrival, for an arrival axis)."""
    import matplotlib
    from matplotlib.colors import Normalize

    ax = new_axes(ax, figsize=(8, 6))
    rows = [row for row in sweep_rows(sweep_results) if row["route"] is not None]
    routes = [np.asarray(row["route"], dtype=np.float64).reshape(-1, 2) for row in rows]
    lines = route_polylines(problem, None, False, extra=routes)
    view = voyage_box(lines, problem.geometry)
    draw_obstacles(ax, problem.obstacles)
    cmap = matplotlib.colormaps["viridis"]
    key, label = ("arrival_hours", "latest arrival (h)") if arrival_study(rows) else ("alpha", "alpha")
    values = [row[key] if row[key] is not None else 0.5 for row in rows]
    norm = Normalize(0.0, 1.0) if key == "alpha" else Normalize(min(values), max(values))
    for value, route in zip(values, routes):
        ax.plot(route[:, 0], route[:, 1], color=cmap(norm(value)), linewidth=1.8, zorder=4)
    mappable = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    ax.figure.colorbar(mappable, ax=ax, label=label, shrink=0.8)
    draw_endpoints(ax, problem.start, problem.end)
    decorate(ax, problem.geometry, view)
    ax.set_title(f"routes of {len(rows)} {'arrival times' if key != 'alpha' else 'alpha values'}", fontsize=10)
    ax.legend(loc="best", fontsize=8)
    return ax


# --------------------------------------------------------------------------
# Legs


def plot_leg_costs(result, ax=None):
    """Cost of each leg as a bar spanning its stretch of cumulative distance (nm); returns the Axes."""
    ax = new_axes(ax, figsize=(8, 3.5))
    lengths = np.asarray(result.leg_length_nm, dtype=np.float64).reshape(-1)
    costs = np.asarray(result.leg_cost, dtype=np.float64).reshape(-1)
    n = min(lengths.size, costs.size)
    lengths, costs = lengths[:n], costs[:n]
    if n:
        starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        colours = np.where(costs >= 0, "#1f77b4", "#9467bd")
        ax.bar(starts, costs, width=lengths, align="edge", color=colours, edgecolor="white", linewidth=0.4)
        ax.set_xlim(0.0, max(float(starts[-1] + lengths[-1]), 1e-9))
    ax.axhline(0.0, color="0.3", linewidth=0.6)
    ax.set_xlabel("distance along route (nm)")
    ax.set_ylabel("leg cost")
    ax.set_title(f"cost per leg ({n} legs, sum S = {short_number(np.sum(costs)) if n else '0'})", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    return ax
