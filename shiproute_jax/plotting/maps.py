"""Maps: the wave height and direction at a time, obstacles, initial and optimal routes (matplotlib only, no tiles)."""

from __future__ import annotations

import math

import numpy as np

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


def new_axes(ax, figsize=(8, 6)):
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


def route_polylines(problem, result, families: bool, extra=()) -> list:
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


def voyage_box(lines, geometry: str):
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
    vx0, vx1, vy0, vy1 = voyage_box(lines, geometry)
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


def draw_obstacles(ax, obstacles, label="obstacles") -> None:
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


def draw_endpoints(ax, start, end) -> None:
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


def decorate(ax, geometry: str, view) -> None:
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


def when(problem, hours: float) -> str:
    departure = getattr(problem, "departure", None)
    if departure is None:
        return f"departure + {hours:g} h"
    moment = np.datetime64(departure, "s") + np.timedelta64(int(round(hours * 3600.0)), "s")
    return f"{np.datetime_as_string(moment, unit='m')}Z (departure + {hours:g} h)"


def short_number(value) -> str:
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
    ax = new_axes(ax, figsize=(9, 7))
    view = _draw_sea(ax, problem, route_polylines(problem, result, families), hours)
    title = f"waves at {when(problem, hours)}"
    if result is not None:
        title = _draw_routes(ax, result, families, title)
    draw_endpoints(ax, problem.start, problem.end)
    decorate(ax, problem.geometry, view)
    ax.set_title(title, fontsize=10)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    return ax


def _draw_sea(ax, problem, lines, hours: float):
    """The waves at ``hours`` after departure and the obstacles, over a view that holds ``lines``; returns the view."""
    field = problem.field
    geometry = problem.geometry
    all_x = np.concatenate([line[:, 0] for line in lines])
    centre_x = 0.5 * (float(np.nanmin(all_x)) + float(np.nanmax(all_x)))
    field_x = np.asarray(field.x, dtype=np.float64) + _longitude_shift(field.x, centre_x, geometry)
    field_y = np.asarray(field.y, dtype=np.float64)
    view = _view(field_x, field_y, lines, geometry)
    slab = field_slab(field, problem.departure_offset_hours + hours)[..., 0:2]
    _draw_waves(ax, field_x, field_y, slab, view)
    _draw_arrows(ax, field_x, field_y, slab, view)
    draw_obstacles(ax, problem.obstacles)
    return view


# Colours of the routes of a comparison, in the order given (matplotlib's tab10, without its blue).
COMPARE_COLOURS = ("#d62728", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")


def plot_routes(problem, routes: dict, ax=None, hours: float = 0.0):
    """Several routes of one problem on one map, each in its own colour and named in the legend; returns the Axes.

    ``routes`` maps a label (e.g. ``"a.json: S = 40.4"``) to an ``(n, 2)``
    route in the problem's coordinates. The sea is drawn as :func:`plot_map` draws it.
    """
    ax = new_axes(ax, figsize=(9, 7))
    lines = [np.asarray(route, dtype=np.float64).reshape(-1, 2) for route in routes.values()]
    view = _draw_sea(ax, problem, route_polylines(problem, None, False, extra=lines), hours)
    for i, (label, line) in enumerate(zip(routes, lines)):
        colour = COMPARE_COLOURS[i % len(COMPARE_COLOURS)]
        ax.plot(line[:, 0], line[:, 1], linewidth=2.2, color=colour, zorder=5 + i, label=label)
    draw_endpoints(ax, problem.start, problem.end)
    decorate(ax, problem.geometry, view)
    ax.set_title(f"{len(lines)} routes; waves at {when(problem, hours)}", fontsize=10)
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
        f"S = {short_number(cost.get('S'))}, T = {short_number(cost.get('T'))} h, C = {short_number(cost.get('C'))}, "
        f"{short_number(cost.get('length_nm'))} nm{feasible}\n{title}"
    )
    return title
