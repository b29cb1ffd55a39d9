"""Figures of a routing problem and its solution (matplotlib only, no map tiles).

Functions draw into a given Axes, or into a new pyplot figure when ``ax`` is
None (handy in notebooks). :func:`result_plot`, the ``--plot`` PNG of
``shiproute solve``, builds its figure without pyplot (an Agg canvas), so it
works headless and leaves no figure behind. Nothing here selects a backend.

- :func:`plot_map`: wave height colour map and direction arrows at a time,
  obstacles, initial and optimal routes.
- :func:`plot_convergence`, :func:`plot_ladder`: tempering diagnostics.
- :func:`plot_pareto`, :func:`plot_sweep_routes`: an alpha sweep.
- :func:`plot_leg_costs`: cost per leg along the route.
- :func:`save_figure`, :func:`result_plot`, :func:`sweep_plot`: PNG output
  (the ``--plot`` of ``shiproute solve`` and ``shiproute sweep``).
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from .errors import ShiprouteError

ROUTE_COLOUR = "#d62728"
INITIAL_COLOUR = "0.15"
LAND_FACE = "0.62"
LAND_EDGE = "0.35"
WAVE_CMAP = "Blues"
ARROWS_PER_AXIS = 20
# A field wider than this many times the voyage's box is cropped to the voyage.
CROP_RATIO = 4.0
MIN_NATIVE_POINTS = 8
DISPLAY_POINTS = 120

__all__ = [
    "plot_map",
    "plot_convergence",
    "plot_ladder",
    "plot_pareto",
    "plot_sweep_routes",
    "plot_leg_costs",
    "save_figure",
    "result_plot",
    "sweep_plot",
    "field_slab",
]


# --------------------------------------------------------------------------
# Helpers


def _axes(ax, figsize=(8, 6)):
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, ax = plt.subplots(figsize=figsize)
    return ax


def field_slab(field, field_hours: float) -> np.ndarray:
    """``values[(ny, nx, C)]`` at ``field_hours`` on the field's own time axis.

    Linear in time between the bracketing steps, clamped to the first/last
    step outside the axis; a steady field returns its only step.
    """
    values = np.asarray(field.values, dtype=np.float64)
    hours = np.asarray(field.hours, dtype=np.float64)
    if values.shape[0] == 1 or hours.size < 2:
        return values[0]
    t = float(np.clip(field_hours, hours[0], hours[-1]))
    i = int(np.clip(np.searchsorted(hours, t, side="right") - 1, 0, hours.size - 2))
    f = (t - hours[i]) / (hours[i + 1] - hours[i])
    return values[i] + f * (values[i + 1] - values[i])


def _bilinear(x_axis, y_axis, slab, X, Y):
    """Bilinear samples of ``slab[(ny, nx, C)]`` at positions ``X, Y``; and an inside mask."""
    x_axis = np.asarray(x_axis, dtype=np.float64)
    y_axis = np.asarray(y_axis, dtype=np.float64)

    def bracket(axis, p):
        i = np.clip(np.searchsorted(axis, p, side="right") - 1, 0, axis.size - 2)
        f = np.clip((p - axis[i]) / (axis[i + 1] - axis[i]), 0.0, 1.0)
        return i, f

    ix, fx = bracket(x_axis, X)
    iy, fy = bracket(y_axis, Y)
    fx, fy = fx[..., None], fy[..., None]
    bottom = slab[iy, ix] + fx * (slab[iy, ix + 1] - slab[iy, ix])
    top = slab[iy + 1, ix] + fx * (slab[iy + 1, ix + 1] - slab[iy + 1, ix])
    inside = (X >= x_axis[0]) & (X <= x_axis[-1]) & (Y >= y_axis[0]) & (Y <= y_axis[-1])
    return bottom + fy * (top - bottom), inside


def _polylines(problem, result, families: bool, extra=()) -> list:
    lines = [np.asarray([problem.start, problem.end], dtype=np.float64)]
    if result is not None:
        lines.append(np.asarray(result.route, dtype=np.float64).reshape(-1, 2))
        if families:
            lines += [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in (result.initial_polylines or [])]
    lines += [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in extra]
    return [line for line in lines if line.size]


def _x_scale(geometry: str, latitude: float) -> float:
    """Screen width of one x unit relative to one y unit (cos(lat) on the sphere)."""
    if geometry == "sphere":
        return max(math.cos(math.radians(float(np.clip(latitude, -85.0, 85.0)))), 0.05)
    return 1.0


def _voyage_box(lines, geometry: str):
    points = np.concatenate(lines, axis=0)
    points = points[np.all(np.isfinite(points), axis=1)]
    x0, y0 = points.min(axis=0)
    x1, y1 = points.max(axis=0)
    scale = _x_scale(geometry, 0.5 * (y0 + y1))
    span = max((x1 - x0) * scale, y1 - y0, 1e-6)
    margin_y = 0.15 * span
    margin_x = margin_y / scale
    x0, x1, y0, y1 = x0 - margin_x, x1 + margin_x, y0 - margin_y, y1 + margin_y
    # Keep the box from becoming a sliver: at least half as tall as wide (on screen).
    width, height = (x1 - x0) * scale, y1 - y0
    if height < 0.5 * width:
        grow = 0.5 * (0.5 * width - height)
        y0, y1 = y0 - grow, y1 + grow
    elif width < 0.5 * height:
        grow = 0.5 * (0.5 * height - width) / scale
        x0, x1 = x0 - grow, x1 + grow
    if geometry == "sphere":
        y0, y1 = max(y0, -90.0), min(y1, 90.0)
    return x0, x1, y0, y1


def _longitude_shift(field_x, centre_x: float, geometry: str) -> float:
    """A multiple of 360 that moves a sphere field's longitudes next to the voyage."""
    if geometry != "sphere":
        return 0.0
    field_centre = 0.5 * (float(field_x[0]) + float(field_x[-1]))
    return 360.0 * round((centre_x - field_centre) / 360.0)


def _view(field_x, field_y, lines, geometry: str):
    """``(x0, x1, y0, y1)`` to show: the whole field, or the voyage's box when the field is far larger."""
    vx0, vx1, vy0, vy1 = _voyage_box(lines, geometry)
    fx0, fx1, fy0, fy1 = float(field_x[0]), float(field_x[-1]), float(field_y[0]), float(field_y[-1])
    if (fx1 - fx0) > CROP_RATIO * (vx1 - vx0) or (fy1 - fy0) > CROP_RATIO * (vy1 - vy0):
        return vx0, vx1, vy0, vy1
    return min(fx0, vx0), max(fx1, vx1), min(fy0, vy0), max(fy1, vy1)


def _native_window(axis, low: float, high: float):
    """Index slice of ``axis`` covering ``[low, high]`` plus one point each side."""
    i0 = max(int(np.searchsorted(axis, low, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(axis, high, side="left")) + 1, axis.size)
    return slice(i0, max(i1, i0 + 2))


def _polygon_path(polygon):
    from matplotlib.path import Path

    vertices, codes = [], []
    for ring in [polygon.exterior, *polygon.interiors]:
        coords = np.asarray(ring.coords, dtype=np.float64)
        if coords.shape[0] < 3:
            continue
        vertices.append(coords)
        codes += [Path.MOVETO] + [Path.LINETO] * (coords.shape[0] - 2) + [Path.CLOSEPOLY]
    if not vertices:
        return None
    return Path(np.concatenate(vertices), codes)


def _draw_obstacles(ax, obstacles, label="obstacles") -> None:
    from matplotlib.patches import PathPatch

    first = True
    for item in obstacles or ():
        for polygon in getattr(item, "geoms", [item]):
            if polygon.is_empty or polygon.geom_type != "Polygon":
                continue
            path = _polygon_path(polygon)
            if path is None:
                continue
            patch = PathPatch(
                path, facecolor=LAND_FACE, edgecolor=LAND_EDGE, linewidth=0.5, zorder=3, label=label if first else None
            )
            ax.add_patch(patch)
            first = False


def _endpoints(ax, start, end) -> None:
    ax.plot(
        *start,
        marker="o",
        markersize=9,
        color="#2ca02c",
        markeredgecolor="k",
        linestyle="none",
        zorder=6,
        label="start",
    )
    ax.plot(
        *end, marker="s", markersize=9, color="#ff7f0e", markeredgecolor="k", linestyle="none", zorder=6, label="end"
    )


def _decorate(ax, geometry: str, view) -> None:
    x0, x1, y0, y1 = view
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    if geometry == "sphere":
        ax.set_xlabel("longitude (deg E)")
        ax.set_ylabel("latitude (deg N)")
        ax.set_aspect(1.0 / _x_scale(geometry, 0.5 * (y0 + y1)), adjustable="box")
    else:
        ax.set_xlabel("x (nm)")
        ax.set_ylabel("y (nm)")
        ax.set_aspect("equal", adjustable="box")


def _when(problem, hours: float) -> str:
    departure = getattr(problem, "departure", None)
    if departure is None:
        return f"departure + {hours:g} h"
    moment = np.datetime64(departure, "s") + np.timedelta64(int(round(hours * 3600.0)), "s")
    return f"{np.datetime_as_string(moment, unit='m')}Z (departure + {hours:g} h)"


def _fmt(value) -> str:
    try:
        return f"{float(value):.4g}"
    except (TypeError, ValueError):
        return "?"


# --------------------------------------------------------------------------
# Map


def plot_map(problem, result=None, ax=None, hours: float = 0.0, families: bool = True):
    """The problem's waves, obstacles and routes on one map; returns the Axes.

    The colour map is the wave height ``|w|`` (m, channels 0 and 1 of the
    field) at ``hours`` after departure, i.e. at
    ``problem.departure_offset_hours + hours`` on the field's time axis,
    linearly interpolated in time; arrows (about 20 x 20) point where the
    waves go. Obstacles are filled grey, the initial family routes dashed
    (``families``), the optimal route bold with start and end markers. A
    field far larger than the voyage (an inline uniform field covers 1e7
    units) is cropped to the voyage's box plus a margin.
    """
    ax = _axes(ax, figsize=(9, 7))
    field = problem.field
    geometry = problem.geometry
    lines = _polylines(problem, result, families)
    all_x = np.concatenate([line[:, 0] for line in lines])
    centre_x = 0.5 * (float(np.nanmin(all_x)) + float(np.nanmax(all_x)))
    field_x = np.asarray(field.x, dtype=np.float64) + _longitude_shift(field.x, centre_x, geometry)
    field_y = np.asarray(field.y, dtype=np.float64)
    view = _view(field_x, field_y, lines, geometry)
    slab = field_slab(field, problem.departure_offset_hours + hours)[..., 0:2]
    _draw_waves(ax, field_x, field_y, slab, view)
    _draw_arrows(ax, field_x, field_y, slab, view)
    _draw_obstacles(ax, problem.obstacles)
    title = f"waves at {_when(problem, hours)}"
    if result is not None:
        title = _draw_routes(ax, result, families, title)
    _endpoints(ax, problem.start, problem.end)
    _decorate(ax, geometry, view)
    ax.set_title(title, fontsize=10)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    return ax


def _draw_waves(ax, field_x, field_y, slab, view) -> None:
    """The wave height as a colour map: the native grid where it resolves the view, else a resampled grid."""
    x0, x1, y0, y1 = view
    sx, sy = _native_window(field_x, x0, x1), _native_window(field_y, y0, y1)
    inside_x = np.count_nonzero((field_x >= x0) & (field_x <= x1))
    inside_y = np.count_nonzero((field_y >= y0) & (field_y <= y1))
    if inside_x >= MIN_NATIVE_POINTS and inside_y >= MIN_NATIVE_POINTS:
        X, Y = np.meshgrid(field_x[sx], field_y[sy])
        height = np.hypot(slab[sy, sx, 0], slab[sy, sx, 1])
    else:
        gx = np.linspace(max(x0, field_x[0]), min(x1, field_x[-1]), DISPLAY_POINTS)
        gy = np.linspace(max(y0, field_y[0]), min(y1, field_y[-1]), DISPLAY_POINTS)
        X, Y = np.meshgrid(gx, gy)
        sampled, _ = _bilinear(field_x, field_y, slab, X, Y)
        height = np.hypot(sampled[..., 0], sampled[..., 1])
    vmax = float(np.nanmax(height)) if height.size else 1.0
    if height.size and float(np.nanmin(height)) > 0.97 * vmax:
        vmax *= 2.0  # a (nearly) uniform field: a mid-range colour keeps routes and arrows visible
    mesh = ax.pcolormesh(X, Y, height, shading="gouraud", cmap=WAVE_CMAP, vmin=0.0, vmax=max(vmax, 1e-9), zorder=1)
    ax.figure.colorbar(mesh, ax=ax, label="wave height |w| (m)", shrink=0.85)


def _draw_arrows(ax, field_x, field_y, slab, view) -> None:
    """Unit arrows of where the waves go, on a regular grid over the view, where the field has data."""
    x0, x1, y0, y1 = view
    ax_x = np.linspace(x0, x1, ARROWS_PER_AXIS + 2)[1:-1]
    ax_y = np.linspace(y0, y1, ARROWS_PER_AXIS + 2)[1:-1]
    AX, AY = np.meshgrid(ax_x, ax_y)
    vectors, inside = _bilinear(field_x, field_y, slab, AX, AY)
    magnitude = np.hypot(vectors[..., 0], vectors[..., 1])
    show = inside & (magnitude > 0)
    if np.any(show):
        # Direction only: unit arrows of one length, the colour map gives the height.
        U = vectors[..., 0][show] / magnitude[show]
        V = vectors[..., 1][show] / magnitude[show]
        ax.quiver(
            AX[show],
            AY[show],
            U,
            V,
            angles="uv",
            pivot="middle",
            color="0.15",
            alpha=0.8,
            zorder=2,
            scale=ARROWS_PER_AXIS * 1.6,
            width=0.0025,
            headwidth=4,
            edgecolor="white",
            linewidth=0.3,
        )


def _draw_routes(ax, result, families: bool, title: str) -> str:
    """The initial routes (dashed, ``families``) and the optimal route; returns the title with the route's cost."""
    if families:
        for i, polyline in enumerate(result.initial_polylines or []):
            poly = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
            ax.plot(
                poly[:, 0],
                poly[:, 1],
                linestyle="--",
                linewidth=0.9,
                color=INITIAL_COLOUR,
                alpha=0.8,
                zorder=4,
                label="initial routes" if i == 0 else None,
            )
    route = np.asarray(result.route, dtype=np.float64).reshape(-1, 2)
    ax.plot(
        route[:, 0],
        route[:, 1],
        linewidth=2.6,
        color=ROUTE_COLOUR,
        zorder=5,
        label="optimal route",
        marker="." if route.shape[0] <= 80 else None,
        markersize=4,
    )
    cost = result.cost
    feasible = "" if result.feasible else "  (INFEASIBLE)"
    title = (
        f"S = {_fmt(cost.get('S'))}, T = {_fmt(cost.get('T'))} h, C = {_fmt(cost.get('C'))}, "
        f"{_fmt(cost.get('length_nm'))} nm{feasible}\n{title}"
    )
    return title


# --------------------------------------------------------------------------
# Diagnostics


def _two_axes(ax):
    """Two Axes: new ones, the pair given, or the given Axes' slot split in two."""
    if ax is None:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        return fig, axes[0], axes[1]
    if isinstance(ax, (list, tuple, np.ndarray)):
        first, second = list(np.ravel(ax))[:2]
        return first.figure, first, second
    fig = ax.figure
    spec = ax.get_subplotspec()
    if spec is None:
        return fig, ax, ax.twinx()
    ax.remove()
    inner = spec.subgridspec(2, 1, hspace=0.35)
    return fig, fig.add_subplot(inner[0]), fig.add_subplot(inner[1])


def _matrix(values) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = values[:, None] if values.size else values.reshape(0, 0)
    return values


def plot_convergence(diagnostics, ax=None):
    """Best cost per problem by round (top) and acceptance rates by round (bottom); returns the figure.

    ``ax`` may be None (a new figure), a pair of Axes, or one Axes whose slot
    is split in two. The bottom axes shows the swap acceptance of each
    neighbouring level pair (solid) and the move acceptance of each level
    (dashed), coloured from the coldest level (blue) to the hottest (red).
    """
    from matplotlib.ticker import MaxNLocator

    fig, top, bottom = _two_axes(ax)
    _plot_best_energy(top, diagnostics)
    top.xaxis.set_major_locator(MaxNLocator(integer=True))
    bottom.xaxis.set_major_locator(MaxNLocator(integer=True))
    top.set_ylabel("best kernel energy\n(S + land penalty; dashed: refinement)", fontsize=8)
    top.set_title("convergence", fontsize=10)
    top.grid(alpha=0.3)
    _plot_acceptance(bottom, diagnostics)
    return fig


def _plot_best_energy(ax, diagnostics) -> None:
    """Best kernel energy per problem by round on ``ax``; the refinement phase dashed after the main phase."""
    best = _matrix(diagnostics.best_energy)
    if not best.size:
        return
    rounds = np.arange(best.shape[0])
    many = best.shape[1] > 8
    refine = getattr(diagnostics, "refine_energy", None)
    refine = _matrix(refine) if refine is not None else np.zeros((0, best.shape[1]))
    for p in range(best.shape[1]):
        (line,) = ax.plot(
            rounds,
            best[:, p],
            linewidth=1.0 if many else 1.5,
            alpha=0.7 if many else 1.0,
            label=None if many else f"problem {p}",
        )
        if refine.size:
            # The refinement restarts from the best routes split to 2 L_d (legs held there).
            ax.plot(
                rounds[-1] + np.arange(refine.shape[0]),
                refine[:, p],
                linestyle="--",
                color=line.get_color(),
                linewidth=1.0,
                alpha=line.get_alpha(),
            )
    if not many:
        ax.legend(fontsize=7, loc="upper right")


def _plot_acceptance(ax, diagnostics) -> None:
    """Swap acceptance per level pair (solid) and move acceptance per level (dashed) by round, cold blue to hot red."""
    import matplotlib
    from matplotlib.lines import Line2D

    acceptance = _matrix(diagnostics.acceptance)
    swaps = _matrix(diagnostics.swap_acceptance)
    levels = max(acceptance.shape[1] if acceptance.size else 0, swaps.shape[1] + 1 if swaps.size else 0, 1)
    cmap = matplotlib.colormaps["coolwarm"]
    colour = lambda k: cmap(k / max(levels - 1, 1))  # noqa: E731
    if swaps.size:
        rounds = np.arange(1, swaps.shape[0] + 1)
        for k in range(swaps.shape[1]):
            ax.plot(rounds, swaps[:, k], color=colour(k + 0.5), linewidth=1.3)
    if acceptance.size:
        rounds = np.arange(1, acceptance.shape[0] + 1)
        for k in range(acceptance.shape[1]):
            ax.plot(rounds, acceptance[:, k], color=colour(k), linewidth=1.0, linestyle="--")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("round")
    ax.set_ylabel("acceptance")
    ax.grid(alpha=0.3)
    ax.legend(
        handles=[
            Line2D([], [], color="0.3", linewidth=1.3, label="swap, level pair k/k+1"),
            Line2D([], [], color="0.3", linewidth=1.0, linestyle="--", label="move, level k"),
            Line2D([], [], color=cmap(0.0), label="cold"),
            Line2D([], [], color=cmap(1.0), label="hot"),
        ],
        fontsize=7,
        loc="best",
        ncol=2,
    )


def plot_ladder(diagnostics, ax=None):
    """The temperature ladder (relative to the cost scale) per round, log scale; returns the Axes."""
    import matplotlib

    ax = _axes(ax, figsize=(7, 4.5))
    temperatures = _matrix(diagnostics.temperatures)
    if temperatures.size:
        rounds = np.arange(temperatures.shape[0])
        levels = temperatures.shape[1]
        cmap = matplotlib.colormaps["coolwarm"]
        for k in range(levels):
            ax.plot(
                rounds,
                temperatures[:, k],
                color=cmap(k / max(levels - 1, 1)),
                marker="." if rounds.size < 60 else None,
                label=f"level {k}" if levels <= 10 else None,
            )
        if np.all(temperatures[np.isfinite(temperatures)] > 0):
            ax.set_yscale("log")
        if levels <= 10:
            ax.legend(fontsize=7, ncol=2, loc="best")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("round")
    ax.set_ylabel("temperature / cost scale")
    ax.set_title("temperature ladder", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    return ax


# --------------------------------------------------------------------------
# Sweeps


def _sweep_rows(sweep_results) -> list[dict]:
    """Rows ``{alpha, cost, route}`` sorted by alpha, from dicts, Results or a sweep JSON object."""
    if isinstance(sweep_results, dict):
        sweep_results = sweep_results.get("results", [])
    rows = []
    for item in sweep_results:
        if isinstance(item, dict):
            rows.append({"alpha": float(item["alpha"]), "cost": dict(item.get("cost", {})), "route": item.get("route")})
        else:
            rows.append({"alpha": float(item.alpha), "cost": dict(item.cost), "route": getattr(item, "route", None)})
    return sorted(rows, key=lambda row: row["alpha"])


def plot_pareto(sweep_results, ax=None):
    """Voyage time T (h) against discomfort C for each alpha, joined in alpha order; returns the Axes.

    ``sweep_results`` is the ``results`` list of a sweep JSON (dicts with
    ``alpha`` and ``cost``), the whole sweep object, or a list of Results.
    """
    ax = _axes(ax, figsize=(7, 5))
    rows = [row for row in _sweep_rows(sweep_results) if "T" in row["cost"] and "C" in row["cost"]]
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
    """Every alpha's route, coloured by alpha, over the obstacles; returns the Axes."""
    import matplotlib
    from matplotlib.colors import Normalize

    ax = _axes(ax, figsize=(8, 6))
    rows = [row for row in _sweep_rows(sweep_results) if row["route"] is not None]
    routes = [np.asarray(row["route"], dtype=np.float64).reshape(-1, 2) for row in rows]
    lines = _polylines(problem, None, False, extra=routes)
    view = _voyage_box(lines, problem.geometry)
    _draw_obstacles(ax, problem.obstacles)
    cmap = matplotlib.colormaps["viridis"]
    norm = Normalize(0.0, 1.0)
    for row, route in zip(rows, routes):
        ax.plot(route[:, 0], route[:, 1], color=cmap(norm(row["alpha"])), linewidth=1.8, zorder=4)
    mappable = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    ax.figure.colorbar(mappable, ax=ax, label="alpha", shrink=0.8)
    _endpoints(ax, problem.start, problem.end)
    _decorate(ax, problem.geometry, view)
    ax.set_title(f"routes of {len(rows)} alpha values", fontsize=10)
    ax.legend(loc="best", fontsize=8)
    return ax


# --------------------------------------------------------------------------
# Legs


def plot_leg_costs(result, ax=None):
    """Cost of each leg as a bar spanning its stretch of cumulative distance (nm); returns the Axes."""
    ax = _axes(ax, figsize=(8, 3.5))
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
    ax.set_title(f"cost per leg ({n} legs, sum S = {_fmt(np.sum(costs)) if n else '0'})", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    return ax


# --------------------------------------------------------------------------
# Output


def save_figure(fig, path, dpi: int = 130) -> pathlib.Path:
    """Save ``fig`` (a Figure, or an Axes of one) as PNG; an unwritable path is a ShiprouteError."""
    figure = getattr(fig, "figure", fig) if not hasattr(fig, "savefig") else fig
    target = pathlib.Path(path)
    try:
        figure.savefig(target, format="png", dpi=dpi)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise ShiprouteError(f"cannot write PNG file {str(target)!r}: {reason}") from None
    return target


def result_plot(problem, result, path, hours: float = 0.0, dpi: int = 130) -> pathlib.Path:
    """The ``--plot`` PNG of ``shiproute solve``: map (left), leg costs and convergence (right).

    Drawn on an Agg canvas without pyplot, so it needs no display and keeps
    no figure open.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(16, 9), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2, width_ratios=[1.6, 1.0])
    plot_map(problem, result, ax=fig.add_subplot(grid[:, 0]), hours=hours)
    plot_leg_costs(result, ax=fig.add_subplot(grid[0, 1]))
    diagnostics = getattr(result, "diagnostics", None)
    if diagnostics is not None:
        plot_convergence(diagnostics, ax=[fig.add_subplot(grid[1, 1]), fig.add_subplot(grid[2, 1])])
    return save_figure(fig, path, dpi=dpi)


def sweep_plot(problem, sweep_results, path, dpi: int = 130) -> pathlib.Path:
    """The ``--plot`` PNG of ``shiproute sweep``: every alpha's route (left) and the T/C trade-off (right).

    ``sweep_results`` is the sweep JSON's ``results`` list (or the whole
    object); drawn on an Agg canvas without pyplot, like :func:`result_plot`.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1, 2, width_ratios=[1.3, 1.0])
    plot_sweep_routes(problem, sweep_results, ax=fig.add_subplot(grid[0, 0]))
    plot_pareto(sweep_results, ax=fig.add_subplot(grid[0, 1]))
    return save_figure(fig, path, dpi=dpi)
