"""Exact shortest paths among polygons: a reduced visibility graph (used by the bypass families and the seeding).

Shortest paths (:func:`visibility_shortest_path`)
    A reduced visibility graph: its nodes are A, B and the convex vertices of
    the obstacles (a shortest path bends only there); an edge joins two nodes
    when it is *tangent* at each polygon end (both ring neighbours of the
    vertex on one side of the line) and the straight segment does not meet
    the interior of any obstacle. Paths may touch boundaries and run along
    them. Dijkstra (``scipy.sparse.csgraph``) then gives the shortest path.
    Segments are straight lines in the coordinates (on the sphere: lon/lat,
    docs/model.md, Obstacles); edge weights are Euclidean nm on the plane, haversine nm
    (R = 3440.065) on the sphere.

    The interior test is the one exact obstacle test of ``geography.exact``
    (the definition of docs/model.md, Obstacles). For speed, the many vertex-to-vertex candidates are screened
    first in NumPy: rejected at once when a sample point lies inside an
    obstacle on both sides of the segment (``contains_xy``), else when they
    properly cross a boundary edge (edges grouped in runs, matched by an
    STRtree); a segment that passes exactly through a ring vertex goes to
    shapely. Candidates with a free end (A, B) always go to shapely. Every
    leg of a returned path is then checked with shapely (and against the
    true polygons where the graph uses covers of them); a leg that fails
    (possible only in floating-point ties) is removed and the search rerun.

    Cost: ``V`` nodes give ``V^2/2`` candidate pairs (NumPy, done in blocks
    of rows), about ``E`` of them tangent, each screened at ``O(log R + r)``
    (``r`` runs of edges near it); Dijkstra is ``O(E + V log V)``. Above
    ``max_nodes`` nodes the obstacles are first simplified *conservatively*
    (:func:`_conservative_parts`): each polygon is simplified, grown by twice
    the tolerance and simplified again, and kept only if it covers the
    original (else grown more, else its convex hull); around A and B the
    tolerance shrinks fourfold per ring down to the true geometry, so a port
    close to the coast stays in open water. Since the covers contain the true
    polygons, a path that avoids them avoids the truth; channels narrower
    than a few tolerances may close (a route is then longer than the true
    optimum, never infeasible). If that leaves no path, the fine zone round
    the endpoints is widened, then the budget raised, then the exact polygons
    used. On the shipped Aegean coastline (94 k vertices) this gives about
    1000 nodes and takes about two seconds.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import MultiPolygon, Point, box
from shapely.geometry.polygon import orient

from ..errors import ShiprouteError
from ..kernel.earth import haversine_nm
from .exact import ObstacleIndex
from .polygons import as_polygons, polygon_parts

DEFAULT_MAX_NODES = 1000

# ---------------------------------------------------------------------------
# small geometry helpers


def leg_lengths(a, b, geometry: str):
    if geometry == "sphere":
        return haversine_nm(a, b)
    if geometry == "plane":
        return np.hypot(*(np.asarray(b, float) - np.asarray(a, float)).T)
    raise ShiprouteError(f"unknown geometry {geometry!r} (expected 'plane' or 'sphere')")


def route_length_nm(polyline, geometry: str = "plane") -> float:
    """Length (nm) of a polyline: Euclidean on the plane, haversine legs on the sphere."""
    points = np.asarray(polyline, dtype=float)
    if len(points) < 2:
        return 0.0
    return float(np.sum(leg_lengths(points[:-1], points[1:], geometry)))


def valid_polygons(polygons) -> list:
    """Valid shapely polygons from polygons, multipolygons or rings of points (empty ones dropped)."""
    return [p if p.is_valid else p.buffer(0) for p in as_polygons(polygons)]


def _segment_geometries(a, b):
    """LineStrings a[i]-b[i] (a Point where the two coincide)."""
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    same = np.all(a == b, axis=1)
    if np.any(same):
        lines[same] = shapely.points(a[same])
    return lines


class _EdgeTest:
    """Fast NumPy screen of vertex-to-vertex segments against the parts' boundary edges.

    For a segment whose ends are convex vertices it leaves tangentially (the
    visibility graph's candidates), meeting an obstacle's interior means
    crossing its boundary: a proper crossing of an edge (``blocked``), or a
    pass through a ring vertex lying exactly on it (``doubtful``: the exact
    shapely test decides). Edges are grouped in runs of ``run`` consecutive
    edges whose bounding boxes an STRtree matches against the segments'.
    """

    def __init__(self, parts, run: int = 8):
        starts, stops = [], []
        for part in parts:
            for ring in [part.exterior, *part.interiors]:
                coords = np.asarray(ring.coords, dtype=float)
                keep = np.any(coords[1:] != coords[:-1], axis=1)
                starts.append(coords[:-1][keep])
                stops.append(coords[1:][keep])
        self.e0 = np.vstack(starts) if starts else np.zeros((0, 2))
        self.e1 = np.vstack(stops) if stops else np.zeros((0, 2))
        count = len(self.e0)
        self.first = np.arange(0, count, run)
        self.last = np.minimum(self.first + run, count)
        if count:
            lo = np.minimum.reduceat(np.minimum(self.e0, self.e1), self.first)
            hi = np.maximum.reduceat(np.maximum(self.e0, self.e1), self.first)
            self.tree = shapely.STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
            self.corners = np.stack([lo, np.stack([lo[:, 0], hi[:, 1]], 1), hi, np.stack([hi[:, 0], lo[:, 1]], 1)], 1)
        else:
            self.tree = None

    def screen(self, a, b, batch: int = 512):
        """(blocked, doubtful) bool arrays for the segments a[k]-b[k].

        Work is done a batch of segments at a time: small arrays are much
        cheaper than large ones to allocate.
        """
        blocked = np.zeros(len(a), dtype=bool)
        doubtful = np.zeros(len(a), dtype=bool)
        if self.tree is None or len(a) == 0:
            return blocked, doubtful
        for lo in range(0, len(a), batch):
            hi = min(len(a), lo + batch)
            blocked[lo:hi], doubtful[lo:hi] = self._screen(a[lo:hi], b[lo:hi])
        return blocked, doubtful & ~blocked

    def _screen(self, a, b):
        blocked = np.zeros(len(a), dtype=bool)
        doubtful = np.zeros(len(a), dtype=bool)
        segment, run = self.tree.query(_segment_geometries(a, b))
        # Drop runs whose box lies wholly on one side of the segment's line.
        d = (b - a)[segment]
        rel = self.corners[run] - a[segment][:, None, :]
        side = d[:, None, 0] * rel[..., 1] - d[:, None, 1] * rel[..., 0]
        near = ~(np.all(side > 0, axis=1) | np.all(side < 0, axis=1))
        segment, run = segment[near], run[near]
        size = self.last[run] - self.first[run]
        offsets = np.repeat(np.cumsum(size) - size, size)
        edge = np.repeat(self.first[run], size) + (np.arange(int(size.sum())) - offsets)
        seg = np.repeat(segment, size)
        ax, ay, bx, by = a[seg, 0], a[seg, 1], b[seg, 0], b[seg, 1]
        px, py, qx, qy = self.e0[edge, 0], self.e0[edge, 1], self.e1[edge, 0], self.e1[edge, 1]
        dx, dy = bx - ax, by - ay
        o1 = dx * (py - ay) - dy * (px - ax)
        o2 = dx * (qy - ay) - dy * (qx - ax)
        ex, ey = qx - px, qy - py
        o3 = ex * (ay - py) - ey * (ax - px)
        o4 = ex * (by - py) - ey * (bx - px)
        blocked[seg[(o1 * o2 < 0) & (o3 * o4 < 0)]] = True
        along = dx * (px - ax) + dy * (py - ay)
        passes = (o1 == 0) & (along > 0) & (along < dx * dx + dy * dy)
        doubtful[seg[passes]] = True
        return blocked, doubtful


# ---------------------------------------------------------------------------
# the reduced visibility graph


class _Graph:
    """Reduced visibility graph over ``parts`` with nodes 0 = start, 1 = end.

    ``nodes`` (V, 2), ``edges`` (E, 2) node indices, ``weights`` (E,) nm.
    Every leg of a path that :meth:`shortest` returns has passed the exact
    shapely test; a leg the NumPy screen let through wrongly (only possible
    in floating-point ties) is removed and the path searched again.
    """

    def __init__(self, start, end, parts, geometry: str, truth=None):
        self.geometry = geometry
        start = np.asarray(start, dtype=float)
        end = np.asarray(end, dtype=float)
        vertices, before, after = _convex_vertices(parts)
        keep = ~(np.all(vertices == start, axis=1) | np.all(vertices == end, axis=1))
        vertices, before, after = vertices[keep], before[keep], after[keep]
        vertices, first, repeats = np.unique(vertices, axis=0, return_index=True, return_counts=True)
        self.nodes = np.vstack([start, end, vertices])
        # Ring neighbours relative to each node. Start, end and vertices shared by two rings are
        # "free": no tangent test, and their segments go to the exact test.
        to_before = np.vstack([np.zeros((2, 2)), before[first] - vertices])
        to_after = np.vstack([np.zeros((2, 2)), after[first] - vertices])
        free = np.concatenate([[True, True], repeats > 1])
        to_before[free] = 0.0
        to_after[free] = 0.0
        self.exact = ObstacleIndex(parts)
        # Legs are also checked against the true polygons when ``parts`` only cover them (a cover
        # built with floating-point overlays may miss the truth by a rounding error).
        self.truth = None if truth is None or truth is parts else ObstacleIndex(truth)
        self.land = MultiPolygon(list(parts)) if parts else MultiPolygon()
        shapely.prepare(self.land)
        self.edges, self.weights = self._edges(to_before, to_after, free, _EdgeTest(parts))
        self.alive = np.ones(len(self.edges), dtype=bool)
        self.verified = np.zeros(len(self.edges), dtype=bool)
        self.lookup = {(int(u), int(v)): k for k, (u, v) in enumerate(self.edges)}

    def _edges(self, to_before, to_after, free, screen):
        nodes, count = self.nodes, len(self.nodes)
        rows = max(1, 1_000_000 // max(count, 1))  # pairs are built a block of rows at a time
        pairs = []
        for first in range(0, count, rows):
            i, j = np.nonzero(np.arange(first, min(count, first + rows))[:, None] < np.arange(count)[None, :])
            i += first
            d = nodes[j] - nodes[i]
            keep = _tangent(d, to_before[i], to_after[i]) & _tangent(d, to_before[j], to_after[j])
            pairs.append((i[keep], j[keep]))
        i = np.concatenate([p[0] for p in pairs])
        j = np.concatenate([p[1] for p in pairs])
        loose = free[i] | free[j]
        bad = np.zeros(len(i), dtype=bool)
        bad[loose] = self.exact.legs_blocked(nodes[i[loose]], nodes[j[loose]])
        tight = np.flatnonzero(~loose)
        deep = _deep_inside(self.land, nodes[i[tight]], nodes[j[tight]])
        bad[tight[deep]] = True
        tight = tight[~deep]
        blocked, doubtful = screen.screen(nodes[i[tight]], nodes[j[tight]])
        bad[tight[blocked]] = True
        check = tight[doubtful]
        bad[check] = self.exact.legs_blocked(nodes[i[check]], nodes[j[check]])
        i, j = i[~bad], j[~bad]
        weights = leg_lengths(nodes[i], nodes[j], self.geometry)
        weights = np.where(weights > 0, weights, 1e-12)  # csgraph reads explicit zeros as no edge
        return np.stack([i, j], axis=1).reshape(-1, 2), weights

    def shortest(self, usable=None):
        """(length, node path) of the shortest start->end path over the usable edges, or (inf, None)."""
        count = len(self.nodes)
        while True:
            mask = self.alive if usable is None else self.alive & usable
            edges, weights = self.edges[mask], self.weights[mask]
            matrix = csr_matrix((weights, (edges[:, 0], edges[:, 1])), shape=(count, count))
            distance, previous = dijkstra(matrix, directed=False, indices=0, return_predecessors=True)
            if not np.isfinite(distance[1]):
                return math.inf, None
            path = [1]
            while path[-1] != 0:
                path.append(int(previous[path[-1]]))
            path = path[::-1]
            legs = np.array([self.lookup[(min(u, v), max(u, v))] for u, v in zip(path[:-1], path[1:])])
            fresh = legs[~self.verified[legs]]
            if len(fresh):
                a, b = self.nodes[self.edges[fresh, 0]], self.nodes[self.edges[fresh, 1]]
                bad = self.exact.legs_blocked(a, b)
                if self.truth is not None:
                    bad |= self.truth.legs_blocked(a, b)
                self.verified[fresh] = True
                self.alive[fresh[bad]] = False
                if np.any(bad):
                    continue
            return float(distance[1]), path

    def polyline(self, path):
        return self.nodes[np.asarray(path)].copy()


def _deep_inside(land, a, b, samples: int = 4):
    """True for segments with a sample point inside ``land`` on both sides (a quick, sure rejection).

    Each sample point is tested a hair to either side of the segment, so a
    segment that runs along a boundary is never rejected here.
    """
    if len(a) == 0:
        return np.zeros(0, dtype=bool)
    d = b - a
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1)
    hair = 1e-9 + 64 * np.finfo(float).eps * np.max(np.abs(a)) / np.maximum(np.hypot(*d.T), 1e-300)
    fractions = (np.arange(samples) + 0.5) / samples
    points = a[:, None, :] + fractions[None, :, None] * d[:, None, :]
    result = np.ones((len(a), samples), dtype=bool)
    for sign in (1.0, -1.0):
        shifted = points + sign * (hair[:, None] * normal)[:, None, :]
        result &= shapely.contains_xy(land, shifted[..., 0].ravel(), shifted[..., 1].ravel()).reshape(len(a), samples)
    return result.any(axis=1)


def _convex_vertices(parts):
    """Convex ring vertices of ``parts`` (where a shortest path may bend), with their ring neighbours."""
    vertices, before, after = [], [], []
    for part in parts:
        part = orient(part, sign=1.0)  # interior on the left of every ring
        for ring in [part.exterior, *part.interiors]:
            coords = np.asarray(ring.coords, dtype=float)[:-1]
            if len(coords) < 3:
                continue
            step = np.diff(np.vstack([coords, coords[:1]]), axis=0)
            coords = coords[np.any(step != 0, axis=1)]  # no repeated points
            if len(coords) < 3:
                continue
            prev, nxt = np.roll(coords, 1, axis=0), np.roll(coords, -1, axis=0)
            u, v = coords - prev, nxt - coords
            turn = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
            scale = np.hypot(*u.T) * np.hypot(*v.T)
            convex = turn > 1e-12 * scale
            vertices.append(coords[convex])
            before.append(prev[convex])
            after.append(nxt[convex])
    if not vertices:
        empty = np.zeros((0, 2))
        return empty, empty, empty
    return np.vstack(vertices), np.vstack(before), np.vstack(after)


def _tangent(d, to_before, to_after):
    """True where the line along ``d`` through a vertex leaves both its ring neighbours on one side.

    ``to_before``/``to_after`` are the neighbours relative to the vertex
    (zero for free nodes, which always pass). A neighbour on the line passes.
    """
    cross_before = d[:, 0] * to_before[:, 1] - d[:, 1] * to_before[:, 0]
    cross_after = d[:, 0] * to_after[:, 1] - d[:, 1] * to_after[:, 0]
    return ~(((cross_before > 0) & (cross_after < 0)) | ((cross_before < 0) & (cross_after > 0)))


# ---------------------------------------------------------------------------
# conservative simplification (only above max_nodes)


def _node_count(parts) -> int:
    return len(_convex_vertices(parts)[0]) + 2


def _covering_pieces(geometry, tol) -> list:
    """Polygons with fewer vertices that together cover ``geometry`` (outward buffer, then simplify)."""
    out = []
    for part in polygon_parts(geometry):
        if len(part.exterior.coords) <= 9 and not part.interiors:
            out.append(part)
            continue
        coarse = part.simplify(tol, preserve_topology=True)  # within about tol of the part
        for grow in (2.0, 4.0):
            candidate = coarse.buffer(grow * tol, quad_segs=2).simplify(tol, preserve_topology=True)
            candidate = candidate if candidate.is_valid else candidate.buffer(0)
            if not candidate.is_empty and candidate.covers(part):
                out.append(candidate)
                break
        else:
            out.append(part.convex_hull)
    return out


def _disk(point, radius):
    return Point(point).buffer(radius, quad_segs=4)


def _multiscale_cover(union, parts, tol, points, extent, zoom=4.0):
    """A cover of ``union``: simplified at ``tol``, and ever finer towards ``points``.

    Around each point, disk ``D_k`` (radius ``4 zoom t_k``) holds the geometry
    simplified at ``t_k = tol / 4^k``, down to the true geometry once
    ``t_k`` is below an eighth of the point's distance to it; so a port
    near the coast is never swallowed by the growth. Each piece covers the
    true geometry where it is used, so the whole covers it.
    """
    cover = shapely.union_all([piece for part in parts for piece in _covering_pieces(part, tol)])
    for point in points:
        where = Point(point)
        if cover.distance(where) > zoom * tol:
            continue  # the point is well clear already
        distance = union.distance(where)
        floor = distance / 8 if distance > 0 else 1e-7 * extent
        radius, t = zoom * tol, tol / 4
        cover = cover.difference(_disk(point, radius))
        while True:
            disk = _disk(point, radius)
            if t <= floor or radius <= 1e-9 * extent:
                cover = cover.union(union.intersection(disk))
                break
            inner = _disk(point, zoom * t)
            local = union.intersection(box(*Point(point).buffer(radius + 4 * t).bounds))
            pieces = shapely.union_all(_covering_pieces(local, t))
            cover = cover.union(pieces.intersection(disk.difference(inner)))
            radius, t = zoom * t, t / 4
    return cover


def _conservative_parts(parts, start, end, max_nodes, zoom=4.0):
    """Parts with at most ``max_nodes`` nodes (where possible) that cover the true geometry.

    Returns ``(parts, simplified)``; the input comes back untouched when it is small enough.
    """
    if _node_count(parts) <= max_nodes:
        return parts, False
    union = shapely.union_all(parts)
    minx, miny, maxx, maxy = union.bounds
    extent = max(maxx - minx, maxy - miny, 1e-9)
    perimeter = float(sum(p.length for p in parts))
    tol = max(perimeter / (10.0 * max_nodes), 1e-6 * extent)
    reduced = parts
    for _ in range(12):
        reduced = polygon_parts(_multiscale_cover(union, parts, tol, (start, end), extent, zoom))
        count = _node_count(reduced)
        if count <= max_nodes:
            break
        tol *= min(8.0, max(1.2, 1.05 * (count / max_nodes) ** 1.25))
    return reduced, True


def build_graph(start, end, parts, geometry, max_nodes, truth=None):
    """The visibility graph, on conservatively simplified parts when there are too many nodes.

    If the simplified parts leave no path (a passage narrower than the
    tolerance closed), the fine zone around the endpoints is widened, then
    the node budget raised fourfold, twice; the exact parts are used once the
    budget covers them. ``truth`` (default ``parts``) are the polygons every
    returned leg is checked against, exactly.
    """
    truth = parts if truth is None else truth
    total, base = _node_count(parts), max(int(max_nodes), 16)
    graph = None
    for budget, zoom in ((base, 16.0), (base, 64.0), (4 * base, 64.0), (16 * base, 64.0)):
        if budget >= total:
            graph = _Graph(start, end, parts, geometry, truth=truth)
            graph.simplified = False
            return graph
        reduced, _ = _conservative_parts(parts, start, end, budget, zoom)
        graph = _Graph(start, end, reduced, geometry, truth=truth)
        graph.simplified = True
        if np.isfinite(graph.shortest()[0]):
            return graph
    return graph


def no_route(start, end, graph):
    note = (
        f" among the simplified obstacles ({len(graph.nodes)} nodes; a larger max_nodes may find one)"
        if getattr(graph, "simplified", False)
        else ""
    )
    return ShiprouteError(
        f"no obstacle-free route from {tuple(float(v) for v in start)} to {tuple(float(v) for v in end)}{note}"
    )


def check_endpoints(start, end, union):
    for name, point in (("start", start), ("end", end)):
        if union.contains(Point(point)):
            raise ShiprouteError(f"{name} {tuple(float(v) for v in point)} lies inside an obstacle; no route leaves it")


def visibility_shortest_path(start, end, polygons, geometry: str = "plane", max_nodes: int = DEFAULT_MAX_NODES):
    """Exact shortest path from ``start`` to ``end`` that avoids the polygons' interiors.

    Returns ``(polyline (m, 2), length_nm)``; the polyline starts and ends
    exactly at the endpoints and may touch boundaries. ``geometry`` "sphere"
    takes (lon, lat) degrees, straight legs in those coordinates and haversine
    lengths. Raises :class:`ShiprouteError` when no such path exists.
    """
    start = np.asarray(start, dtype=float).reshape(2)
    end = np.asarray(end, dtype=float).reshape(2)
    leg_lengths(start, end, geometry)  # validates the geometry name
    polys = valid_polygons(polygons)
    if not polys:
        return np.array([start, end]), float(leg_lengths(start, end, geometry))
    union = shapely.union_all(polys)
    check_endpoints(start, end, union)
    if np.array_equal(start, end):
        return np.array([start, end]), 0.0
    graph = build_graph(start, end, polygon_parts(union), geometry, max_nodes)
    length, path = graph.shortest()
    if path is None:
        raise no_route(start, end, graph)
    return graph.polyline(path), length
