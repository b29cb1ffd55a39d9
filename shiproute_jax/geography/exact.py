"""The one exact obstacle test (docs/model.md, obstacles).

A leg is feasible when its straight line in the route coordinates does not
meet the *interior* of any (grown) obstacle: touching a boundary or running
along it is allowed. The test is shapely's ``relate_pattern(line, polygon,
"T********")``, asked only of the polygon parts an STRtree finds near each
line, vectorised over many legs at once.
"""

from __future__ import annotations

import numpy as np
import shapely

from .polygons import as_polygons

INTERIOR = "T********"
MAX_TILE_VERTICES = 200


def _tiles(polygon, limit: int = MAX_TILE_VERTICES) -> list:
    """``polygon`` cut into quadrants until no piece has more than ``limit`` vertices.

    A leg meets the interior of the polygon exactly when it meets the interior
    of one of the pieces, except along a cut line inside the polygon, where
    the leg would have had to enter through the coast first (so through a
    piece's interior). Small pieces make the exact tests fast.
    """
    count = len(polygon.exterior.coords) + sum(len(r.coords) for r in polygon.interiors)
    if count <= limit:
        return [polygon]
    x0, y0, x1, y1 = polygon.bounds
    # Cut slightly off the centre: lattice coordinates never sit exactly on a cut.
    xm, ym = x0 + 0.5031 * (x1 - x0), y0 + 0.4969 * (y1 - y0)
    pieces = []
    for box in (
        shapely.box(x0, y0, xm, ym),
        shapely.box(xm, y0, x1, ym),
        shapely.box(x0, ym, xm, y1),
        shapely.box(xm, ym, x1, y1),
    ):
        clipped = polygon.intersection(box)
        for part in getattr(clipped, "geoms", [clipped]):
            if part.geom_type == "Polygon" and not part.is_empty and part.area > 0:
                pieces.extend(_tiles(part, limit))
    return pieces


def meets_interior(polygons, lines) -> np.ndarray:
    """Elementwise: True where ``lines[i]`` (or a point) meets the interior of ``polygons[i]``.

    The DE-9IM test ``relate_pattern(line, polygon, "T********")``, asked as
    "intersects and does not only touch": prepared polygons answer those two
    fast. Touching a boundary or running along it is not meeting the interior.
    """
    polygons, lines = np.broadcast_arrays(np.asarray(polygons, dtype=object), np.asarray(lines, dtype=object))
    near = np.asarray(shapely.intersects(polygons, lines), bool)
    hit = np.zeros(near.shape, bool)
    if np.any(near):
        hit[near] = ~shapely.touches(polygons[near], lines[near])
    return hit


class ObstacleIndex:
    """Polygons split into small pieces and indexed once, for exact leg tests."""

    def __init__(self, polygons):
        parts = []
        for polygon in polygons:
            for part in getattr(polygon, "geoms", [polygon]):
                if part.geom_type == "Polygon" and not part.is_empty:
                    parts.extend(_tiles(part))
        self.parts = np.array(parts, dtype=object)
        self.tree = shapely.STRtree(self.parts)
        for part in self.parts:
            shapely.prepare(part)

    def legs_blocked(self, a, b) -> np.ndarray:
        """``(m,)`` True where the leg ``a[i] -> b[i]`` meets an obstacle's interior."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
        blocked = np.zeros(a.shape[0], bool)
        if not a.shape[0] or not self.parts.size:
            return blocked
        same = np.all(a == b, axis=1)
        lines = np.empty(a.shape[0], dtype=object)
        lines[same] = shapely.points(a[same])
        lines[~same] = shapely.linestrings(np.stack([a[~same], b[~same]], axis=1))
        leg, part = self.tree.query(lines)
        if leg.size:
            blocked[np.unique(leg[meets_interior(self.parts[part], lines[leg])])] = True
        return blocked

    def points_inside(self, points) -> np.ndarray:
        """``(m,)`` True where a point lies strictly inside an obstacle."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        inside = np.zeros(points.shape[0], bool)
        if points.shape[0] and self.parts.size:
            hit, _ = self.tree.query(shapely.points(points), predicate="within")
            inside[hit] = True
        return inside

    def blocked_legs(self, route) -> list[int]:
        """Indices of the legs of ``route[(n, 2)]`` that meet an obstacle's interior."""
        route = np.asarray(route, dtype=np.float64)
        if route.shape[0] < 2:
            return []
        return [int(k) for k in np.flatnonzero(self.legs_blocked(route[:-1], route[1:]))]

    def containing(self, point):
        """The polygon part whose interior holds ``point``, or None."""
        found = self.tree.query(shapely.Point(point), predicate="within")
        return self.parts[found[0]] if found.size else None


def route_meets_obstacles(polyline, polygons) -> list[int]:
    """Indices of the legs of ``polyline`` that meet the interior of a polygon (exact, shapely)."""
    points = np.asarray(polyline, dtype=float)
    polys = [p if p.is_valid else p.buffer(0) for p in as_polygons(polygons)]
    if len(points) < 2 or not polys:
        return []
    return ObstacleIndex([shapely.union_all(polys)]).blocked_legs(points)


def crossed_obstacles(start, end, polygons) -> list[int]:
    """Indices of the polygons whose interior the straight segment ``start``-``end`` meets."""
    polys = list(polygons)
    if not polys:
        return []
    segment = shapely.linestrings([start, end])
    tree = shapely.STRtree(np.array(polys, dtype=object))
    candidates = tree.query(segment, predicate="intersects")
    near = np.asarray(candidates, dtype=int)
    hit = meets_interior(np.array([polys[i] for i in near], dtype=object), segment)
    return sorted(int(i) for i in near[hit])


_INDEXES: dict = {}


def obstacle_index(obstacles) -> ObstacleIndex:
    """The index of an obstacle tuple, built once (obstacle tuples are immutable)."""
    key = id(obstacles)
    cached = _INDEXES.get(key)
    if cached is None or cached[0] is not obstacles:
        cached = (obstacles, ObstacleIndex(obstacles))
        _INDEXES.clear()
        _INDEXES[key] = cached
    return cached[1]
