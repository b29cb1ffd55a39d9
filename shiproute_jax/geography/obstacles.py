"""Obstacles (docs/model.md, Obstacles): polygons, clearance, snapping, exact validation.

Polygons live in the scenario's coordinates. They are grown by the clearance
once, rasterised once for the kernel (``geography.raster``), and used exactly,
with shapely, to validate every route the solver reports.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import Point, Polygon

from ..errors import ShiprouteError
from .exact import obstacle_index
from .polygons import as_polygons
from .raster import metric_scale, rasterise

SNAP_PUSH_NM = 0.05


def _local_frame(geometry: str, latitude: float):
    """Scale factors (x, y) from coordinates to nm, near ``latitude``."""
    if geometry == "sphere":
        return 60.0 * np.cos(np.radians(latitude)), 60.0
    return 1.0, 1.0


def grow(polygons, clearance_nm: float, geometry: str) -> list:
    """Polygons grown by ``clearance_nm`` (in a local metric frame on the sphere)."""
    if clearance_nm <= 1e-9:  # below a micro-nm (1e-300 was seen): no growth; GEOS mishandles such buffers
        return [p.buffer(0) if not p.is_valid else p for p in polygons]
    grown = []
    for polygon in polygons:
        sx, sy = _local_frame(geometry, polygon.centroid.y)
        metric = affinity.scale(polygon, sx, sy, origin=(0, 0))
        # A little extra growth covers the frame's variation over the polygon.
        grown.append(affinity.scale(metric.buffer(clearance_nm * 1.02, 16), 1 / sx, 1 / sy, origin=(0, 0)))
    return grown


def distance_to_water_nm(point, union, geometry: str) -> tuple[float, np.ndarray]:
    """Distance (nm) from ``point`` on land to the nearest open water, and that water point."""
    sx, sy = _local_frame(geometry, point[1])
    metric_union = affinity.scale(union, sx, sy, origin=(0, 0))
    p = Point(point[0] * sx, point[1] * sy)
    nearest = shapely.ops.nearest_points(metric_union.boundary, p)[0]
    direction = np.array([nearest.x - p.x, nearest.y - p.y])
    distance = float(np.hypot(*direction))
    unit = direction / distance if distance > 0 else np.array([1.0, 0.0])
    target = np.array([nearest.x, nearest.y]) + unit * SNAP_PUSH_NM
    water = np.array([target[0] / sx, target[1] / sy])
    return distance, water


def attach_obstacles(
    problem, obstacles, clearance: float = 0.0, snap: bool = False, origin: str | None = None, file: str | None = None
):
    """Return ``problem`` with grown obstacles, its land raster, and snapped endpoints.

    ``obstacles`` are shapely polygons (or what ``polygons.as_polygons``
    takes); ``file`` names them in messages. On the sphere, each polygon is moved by whole
    turns to the voyage's longitudes (a coastline in -180..180 serves a
    voyage written in 0..360).
    """
    import shapely.ops  # noqa: F401 - nearest_points

    origin = origin or problem.source
    polygons = as_polygons(obstacles, origin)
    if problem.geometry == "sphere":
        polygons = on_voyage_turn(polygons, problem.start, problem.end)
    polygons = grow(polygons, clearance, problem.geometry)
    if not polygons:
        return problem
    union = shapely.union_all(polygons)
    named = f"in {file}" if file else "among the obstacles"
    start, end, snapped = problem.start.copy(), problem.end.copy(), []
    for name, point in (("start", start), ("end", end)):
        where = Point(point)
        if not union.contains(where) and not union.boundary.contains(where):
            continue
        distance, water = distance_to_water_nm(point, union, problem.geometry)
        if not snap:
            shown = tuple(float(v) for v in point)
            hint = "(set snap = true under [obstacles] or pass --snap to move it to open water)"
            index = _obstacle_at(polygons, where)
            if union.boundary.distance(where) <= 1e-9:
                raise ShiprouteError(
                    f"{origin}: {name} {shown} lies on the edge of an obstacle (obstacle {index} of "
                    f"{len(polygons)} {named}) {hint}"
                )
            raise ShiprouteError(
                f"{origin}: {name} {shown} lies inside an obstacle (obstacle {index} of {len(polygons)} {named}); the "
                f"nearest open water is {distance:.3f} nm away {hint}"
            )
        point[:] = water
        snapped.append({"point": name, "moved_nm": distance + SNAP_PUSH_NM, "to": water.tolist()})
    _check_same_water(polygons, start, end, origin, named)
    problem = problem.replace(
        start=start, end=end, obstacles=tuple(polygons), clearance=float(clearance), snapped=tuple(snapped)
    )
    return problem.replace(land=land_raster(problem))


def on_voyage_turn(polygons, start, end) -> list:
    """Each polygon moved by the whole turns (360 degrees) that bring it nearest the voyage's longitudes."""
    middle = 0.5 * (float(start[0]) + float(end[0]))
    moved = []
    for polygon in polygons:
        low, _, high, _ = polygon.bounds
        turns = round((middle - 0.5 * (low + high)) / 360.0)
        moved.append(affinity.translate(polygon, xoff=360.0 * turns) if turns else polygon)
    return moved


def _obstacle_at(polygons, where) -> int:
    """The 1-based number of the first polygon that holds ``where`` (inside or on its edge)."""
    for number, polygon in enumerate(polygons, start=1):
        if polygon.intersects(where):
            return number
    return 0


def _enclosures(polygons, point) -> set:
    """The holes (obstacle number, hole number) whose water holds ``point``."""
    where = Point(point)
    found = set()
    for number, polygon in enumerate(polygons, start=1):
        for hole_number, hole in enumerate(polygon.interiors, start=1):
            if Polygon(hole).contains(where):
                found.add((number, hole_number))
    return found


def _check_same_water(polygons, start, end, origin: str, named: str) -> None:
    """Refuse a start or end in a hole of an obstacle (a lake, a lagoon) that the other end is not in."""
    if not any(polygon.interiors for polygon in polygons):
        return
    at_start, at_end = _enclosures(polygons, start), _enclosures(polygons, end)
    for name, point, mine, theirs in (("start", start, at_start, at_end), ("end", end, at_end, at_start)):
        apart = sorted(mine - theirs)
        if apart:
            number, hole = apart[0]
            other = "end" if name == "start" else "start"
            raise ShiprouteError(
                f"{origin}: {name} {tuple(float(v) for v in point)} lies in water enclosed by obstacle {number} of "
                f"{len(polygons)} {named} (inside its hole {hole}), and the {other} does not, so no route can join them"
            )


def raster_extent(problem) -> tuple:
    """The region the kernel may visit: the field's extent clipped around the voyage."""
    field = problem.field
    lo = np.minimum(problem.start, problem.end)
    hi = np.maximum(problem.start, problem.end)
    span = float(np.max(hi - lo))
    pad = max(0.6 * span, 1e-3)
    xmin = max(float(field.x[0]), lo[0] - pad)
    xmax = min(float(field.x[-1]), hi[0] + pad)
    ymin = max(float(field.y[0]), lo[1] - pad)
    ymax = min(float(field.y[-1]), hi[1] + pad)
    if problem.geometry == "sphere":
        ymin, ymax = max(ymin, -89.0), min(ymax, 89.0)
    return xmin, xmax, ymin, ymax


def land_raster(problem):
    """The kernel's signed-distance land raster for ``problem`` (computed once)."""
    if getattr(problem, "land", None) is not None:
        return problem.land
    span_nm = problem.straight_length_nm
    cell = float(np.clip(span_nm / 1500.0, 0.05, 1.0))
    ports = np.stack([problem.start, problem.end])
    extent = raster_extent(problem)
    polygons, reach = _near_the_raster(problem.obstacles, extent)
    land = rasterise(polygons, extent, problem.geometry, ports, cell_nm=cell)
    if reach is None:
        return land
    # Land cut away lies at least `reach` from every node: no distance above it is known to be true.
    reach_nm = reach * float(np.min(metric_scale(problem.geometry, extent[2:])))
    return land._replace(distance_nm=np.minimum(land.distance_nm, reach_nm))


def _near_the_raster(polygons, extent):
    """The polygons cut to the raster's extent grown by its diagonal, and that diagonal (None when nothing is cut).

    A coastline far larger than the voyage (a wall a million nm long) would
    otherwise be sampled along its whole length.
    """
    xmin, xmax, ymin, ymax = extent
    reach = float(np.hypot(xmax - xmin, ymax - ymin))
    window = shapely.box(xmin - reach, ymin - reach, xmax + reach, ymax + reach)
    inside = [window.contains(polygon) for polygon in polygons]
    if all(inside):
        return tuple(polygons), None
    cut = []
    for polygon, whole in zip(polygons, inside):
        part = polygon if whole else polygon.intersection(window)
        cut.extend(p for p in getattr(part, "geoms", [part]) if p.geom_type == "Polygon" and not p.is_empty)
    return tuple(cut), reach


def segment_crossings(problem, route) -> list[int]:
    """Indices of segments whose straight line meets the interior of an obstacle (the exact test of ``exact``)."""
    if not problem.obstacles:
        return []
    return obstacle_index(problem.obstacles).blocked_legs(route)


def route_clear_exact(problem, route) -> bool:
    """True when no segment of ``route`` meets the interior of any (grown) obstacle."""
    return not segment_crossings(problem, route)


def covering_obstacles(problem, max_vertices: int = 1500) -> tuple:
    """Fewer-vertex polygons that cover the obstacles, for planning initial routes.

    A real coastline has tens of thousands of vertices; a visibility graph on
    it is slow. Each polygon is grown by a tolerance and simplified by it, so
    the result covers the original and a route that avoids it avoids the
    true coast. Near the ports, where the snapped start and end sit just off
    the coast, the exact polygons are kept so the ports stay outside.
    """
    polygons = list(problem.obstacles)
    if sum(len(p.exterior.coords) for p in polygons) <= max_vertices:
        return tuple(polygons)
    sx, _ = _local_frame(problem.geometry, float(np.mean([problem.start[1], problem.end[1]])))
    tolerance = 0.004 * problem.straight_length_nm / (60.0 if problem.geometry == "sphere" else 1.0)
    grown = shapely.union_all([p.buffer(tolerance, quad_segs=2).simplify(tolerance) for p in polygons])
    ports = shapely.union_all([Point(problem.start).buffer(3 * tolerance), Point(problem.end).buffer(3 * tolerance)])
    exact = shapely.union_all(polygons).intersection(ports)
    covering = grown.difference(ports).union(exact)
    parts = list(getattr(covering, "geoms", [covering]))
    return tuple(p for p in parts if p.geom_type == "Polygon" and not p.is_empty)
