"""Bypass families (Kosmas & Vlachos, section 4) and exact shortest paths among polygons.

When the straight route from A to B crosses islands, each island may be
passed on either side; the paper tries all ``2^n`` resulting initial routes.
This module builds them, each as the *shortest* route of its family.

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

    The interior test is shapely's ``relate_pattern(segment, part,
    "T********")`` (parts found by an STRtree), the definition of
    docs/model.md, Obstacles. For speed, the many vertex-to-vertex candidates are screened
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

Families (:func:`bypass_families`)
    The obstacles whose interior the segment AB meets are ordered along AB.
    A family assigns a side, L or R of the directed line A->B, to each. The
    side constraint "pass obstacle i on the left" is enforced by a blocking
    ray: a long segment from a point of AB inside the obstacle, perpendicular
    to AB, to the (non-chosen) right, far beyond every node; a graph edge that
    meets a blocked ray is dropped. Every other obstacle (including those a
    family's route meets on its way around) stays in the graph, so each
    family's route is the exact shortest route among all obstacles that
    respects the family's sides.

    Islands (whose convex hull holds neither A nor B and meets no other
    obstacle's hull) enter the graph as their convex hulls, the tangent-line
    construction of the paper: fewer nodes, and the same shortest paths, since
    a shortest path never enters the hull of such an island. Coasts (A or B in
    the hull: a gulf or a mainland; or a hull that reaches another obstacle)
    enter as the polygons themselves, so a route leaves a gulf through its
    mouth and does not go round the hull.

    Enumeration is Lawler's k-best partitioning with lazy evaluation: a
    subspace of families (some sides fixed) is keyed by the length of its
    shortest route (a lower bound for all its families, and exact for the one
    its route belongs to); the best subspace is popped, its route's family
    recorded, and the rest of the subspace split into at most ``n`` disjoint
    subspaces (flip the first free side; keep it and flip the next; ...).
    Families come out in increasing length, so the best ``K = max_families``
    cost at most ``K * n`` Dijkstra runs instead of ``2^n``; infeasible
    families (sides that cannot all be met) never come out. When the
    enumeration stops at ``K``, the best family for every single side choice
    (obstacle i on side s) is found too (one more short search each) and kept
    in the answer where there is room.
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, MultiPolygon, Point, box
from shapely.geometry.polygon import orient

from ..errors import ShiprouteError
from ..kernel.earth import haversine_nm
from .exact import INTERIOR
from .polygons import as_polygons, polygon_parts

DEFAULT_MAX_NODES = 1000

__all__ = [
    "visibility_shortest_path",
    "crossed_obstacles",
    "bypass_families",
    "route_length_nm",
    "route_meets_obstacles",
]


# ---------------------------------------------------------------------------
# small geometry helpers


def _leg_lengths(a, b, geometry: str):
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
    return float(np.sum(_leg_lengths(points[:-1], points[1:], geometry)))


def _polygons(polygons) -> list:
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


class _Checker:
    """Exact test "segment meets the interior of an obstacle": shapely, near parts found by an STRtree."""

    def __init__(self, parts):
        self.parts = np.array(list(parts), dtype=object)
        for part in self.parts:
            shapely.prepare(part)
        self.tree = shapely.STRtree(self.parts) if len(self.parts) else None

    def blocked(self, a, b):
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        bad = np.zeros(len(a), dtype=bool)
        if self.tree is None or len(a) == 0:
            return bad
        segments = _segment_geometries(a, b)
        for lo in range(0, len(segments), 100_000):  # bounded memory for the pair arrays
            chunk = segments[lo : lo + 100_000]
            i, j = self.tree.query(chunk, predicate="intersects")
            if len(i):
                hit = shapely.relate_pattern(chunk[i], self.parts[j], INTERIOR)
                bad[lo + i[hit]] = True
        return bad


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


def route_meets_obstacles(polyline, polygons) -> list[int]:
    """Indices of the legs of ``polyline`` that meet the interior of a polygon (exact, shapely)."""
    points = np.asarray(polyline, dtype=float)
    polys = _polygons(polygons)
    if len(points) < 2 or not polys:
        return []
    checker = _Checker(polygon_parts(shapely.union_all(polys)))
    return [int(k) for k in np.flatnonzero(checker.blocked(points[:-1], points[1:]))]


def crossed_obstacles(start, end, polygons) -> list[int]:
    """Indices of the polygons whose interior the straight segment ``start``-``end`` meets."""
    polys = list(polygons)
    if not polys:
        return []
    segment = _segment_geometries(start, end)[0]
    tree = shapely.STRtree(np.array(polys, dtype=object))
    candidates = tree.query(segment, predicate="intersects")
    return sorted(int(i) for i in candidates if shapely.relate_pattern(segment, polys[int(i)], INTERIOR))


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
        self.exact = _Checker(parts)
        # Legs are also checked against the true polygons when ``parts`` only cover them (a cover
        # built with floating-point overlays may miss the truth by a rounding error).
        self.truth = None if truth is None or truth is parts else _Checker(truth)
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
        bad[loose] = self.exact.blocked(nodes[i[loose]], nodes[j[loose]])
        tight = np.flatnonzero(~loose)
        deep = _deep_inside(self.land, nodes[i[tight]], nodes[j[tight]])
        bad[tight[deep]] = True
        tight = tight[~deep]
        blocked, doubtful = screen.screen(nodes[i[tight]], nodes[j[tight]])
        bad[tight[blocked]] = True
        check = tight[doubtful]
        bad[check] = self.exact.blocked(nodes[i[check]], nodes[j[check]])
        i, j = i[~bad], j[~bad]
        weights = _leg_lengths(nodes[i], nodes[j], self.geometry)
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
                bad = self.exact.blocked(a, b)
                if self.truth is not None:
                    bad |= self.truth.blocked(a, b)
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


def _build_graph(start, end, parts, geometry, max_nodes, truth=None):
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


def _no_route(start, end, graph):
    note = (
        f" among the simplified obstacles ({len(graph.nodes)} nodes; a larger max_nodes may find one)"
        if getattr(graph, "simplified", False)
        else ""
    )
    return ShiprouteError(
        f"no obstacle-free route from {tuple(float(v) for v in start)} to {tuple(float(v) for v in end)}{note}"
    )


def _check_endpoints(start, end, union):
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
    _leg_lengths(start, end, geometry)  # validates the geometry name
    polys = _polygons(polygons)
    if not polys:
        return np.array([start, end]), float(_leg_lengths(start, end, geometry))
    union = shapely.union_all(polys)
    _check_endpoints(start, end, union)
    if np.array_equal(start, end):
        return np.array([start, end]), 0.0
    graph = _build_graph(start, end, polygon_parts(union), geometry, max_nodes)
    length, path = graph.shortest()
    if path is None:
        raise _no_route(start, end, graph)
    return graph.polyline(path), length


# ---------------------------------------------------------------------------
# bypass families


def _segments_meet(p0, p1, q0, q1):
    """(E, R) bool: closed segment p0[e]-p1[e] meets closed segment q0[r]-q1[r]."""
    p0, p1 = p0[:, None, :], p1[:, None, :]
    q0, q1 = q0[None, :, :], q1[None, :, :]

    def cross(o, a, b):
        return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])

    o1, o2 = cross(p0, p1, q0), cross(p0, p1, q1)
    o3, o4 = cross(q0, q1, p0), cross(q0, q1, p1)
    meet = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    collinear = (o1 == 0) & (o2 == 0)
    if np.any(collinear):
        overlap = np.ones(collinear.shape, dtype=bool)
        for axis in (0, 1):
            lo_p, hi_p = np.minimum(p0[..., axis], p1[..., axis]), np.maximum(p0[..., axis], p1[..., axis])
            lo_q, hi_q = np.minimum(q0[..., axis], q1[..., axis]), np.maximum(q0[..., axis], q1[..., axis])
            overlap &= (lo_p <= hi_q) & (lo_q <= hi_p)
        meet = np.where(collinear, overlap, meet)
    return meet


def _interior_point_on(segment, polygon):
    """A point of ``segment`` in the interior of ``polygon`` (the middle of its longest such piece)."""
    common = segment.intersection(polygon)
    pieces = sorted((g for g in getattr(common, "geoms", [common]) if g.length > 0), key=lambda g: -g.length)
    for piece in pieces:
        for fraction in (0.5, 0.25, 0.75, 0.1, 0.9, 0.4, 0.6):
            point = piece.interpolate(fraction, normalized=True)
            if polygon.contains(point):
                return np.array([point.x, point.y])
    return None


def _classify(polys, start, end):
    """Blocking geometry per obstacle: its convex hull for an island, else the polygon itself."""
    hulls = [p.convex_hull for p in polys]
    tree = shapely.STRtree(np.array(hulls, dtype=object))
    left, right = tree.query(np.array(hulls, dtype=object), predicate="intersects")
    meets_other = np.zeros(len(polys), dtype=bool)
    for i, j in zip(left, right):
        if i != j and not meets_other[i] and shapely.relate_pattern(hulls[i], hulls[j], INTERIOR):
            meets_other[i] = True
    a, b = Point(start), Point(end)
    island = [not meets_other[i] and not h.contains(a) and not h.contains(b) for i, h in enumerate(hulls)]
    return [hulls[i] if island[i] else polys[i] for i in range(len(polys))], island


def _perpendicular(start, end, geometry):
    """Unit normal to the left of start->end (in coordinates), in a local metric frame on the sphere."""
    scale = math.cos(math.radians(0.5 * (start[1] + end[1]))) if geometry == "sphere" else 1.0
    d = np.array([(end[0] - start[0]) * scale, end[1] - start[1]])
    d /= np.hypot(*d)
    normal = np.array([-d[1] / scale, d[0]])
    return normal / np.hypot(*normal)


class _FamilySearch:
    """Lawler k-best enumeration of side assignments, each solved on one shared graph."""

    def __init__(self, graph, bases, normal, reach):
        self.graph = graph
        self.n = len(bases)
        # Ray 2p points left from base p (blocks passing on the left: used for side R); 2p+1 points right.
        starts = np.repeat(bases, 2, axis=0)
        signs = np.tile([1.0, -1.0], self.n)[:, None]
        self.ray0, self.ray1 = starts, starts + signs * normal[None, :] * reach
        nodes = graph.nodes
        self.edge_rays = _segments_meet(nodes[graph.edges[:, 0]], nodes[graph.edges[:, 1]], self.ray0, self.ray1)
        self.cache = {}
        self.evaluations = 0

    def solve(self, fixed):
        """(length, path) of the shortest route with the sides in ``fixed`` ((position, side) pairs)."""
        key = tuple(sorted(fixed))
        if key not in self.cache:
            blocked = [2 * p + (1 if s == "L" else 0) for p, s in key]
            usable = ~np.any(self.edge_rays[:, blocked], axis=1) if blocked else None
            self.cache[key] = self.graph.shortest(usable)
            self.evaluations += 1
        return self.cache[key]

    def sides(self, path):
        """Side ('L', 'R' or None if ambiguous) on which ``path`` passes each obstacle."""
        points = self.graph.nodes[np.asarray(path)]
        meets = _segments_meet(points[:-1], points[1:], self.ray0, self.ray1).any(axis=0)
        out = []
        for p in range(self.n):
            on_left, on_right = bool(meets[2 * p]), bool(meets[2 * p + 1])
            out.append("L" if on_left and not on_right else "R" if on_right and not on_left else None)
        return out

    def best(self, root, limit):
        """Up to ``limit`` families extending ``root`` (dict position -> side), shortest first."""
        counter = itertools.count()
        heap = [(0.0, next(counter), tuple(sorted(root.items())), False)]
        found = []
        cap = self.evaluations + 20 * (limit + 1) * (self.n + 1)  # a guard; never reached in practice
        while heap and len(found) < limit and self.evaluations < cap:
            bound, _, fixed, evaluated = heapq.heappop(heap)
            length, path = self.solve(fixed)
            if path is None:
                continue  # these sides cannot all be met
            if not evaluated:
                heapq.heappush(heap, (length, next(counter), fixed, True))
                continue
            chosen = dict(fixed)
            sides = self.sides(path)
            free = [p for p in range(self.n) if p not in chosen]
            unclear = [p for p in free if sides[p] is None]
            if unclear:  # the route weaves across both rays of an obstacle: split on it
                p = unclear[0]
                for side in "LR":
                    heapq.heappush(heap, (length, next(counter), tuple(sorted({**chosen, p: side}.items())), False))
                continue
            family = {**chosen, **{p: sides[p] for p in free}}
            found.append((length, family, path))
            prefix = dict(chosen)
            for p in free:  # Lawler: the rest of this subspace, as disjoint subspaces
                flipped = {**prefix, p: "R" if family[p] == "L" else "L"}
                heapq.heappush(heap, (length, next(counter), tuple(sorted(flipped.items())), False))
                prefix[p] = family[p]
        return found


def bypass_families(problem_like, max_families: int = 64, max_nodes: int = DEFAULT_MAX_NODES):
    """Named initial polylines, one per bypass family, shortest first.

    ``problem_like`` has ``start``, ``end`` ((2,) arrays), ``obstacles``
    (shapely polygons, already grown by the clearance) and ``geometry``
    ("plane" or "sphere"). Returns ``[(name, polyline (m, 2)), ...]`` with
    exact endpoints, at least one entry and at most ``max_families``; every
    polyline is feasible (no leg meets an obstacle's interior). The name is
    ``"direct"`` when the straight line is clear, else one ``L``/``R`` plus
    the obstacle's index in ``problem_like.obstacles`` per crossed obstacle,
    in order along A->B (``"L0-R3-L2"``). Raises :class:`ShiprouteError` when
    no feasible route exists.
    """
    start = np.asarray(problem_like.start, dtype=float).reshape(2)
    end = np.asarray(problem_like.end, dtype=float).reshape(2)
    geometry = getattr(problem_like, "geometry", "plane")
    _leg_lengths(start, end, geometry)
    polys = [p if p.is_valid else p.buffer(0) for p in (problem_like.obstacles or ())]
    crossed = crossed_obstacles(start, end, polys)
    if not crossed:
        return [("direct", np.array([start, end]))]
    max_families = max(int(max_families), 1)
    union = shapely.union_all(polys)
    _check_endpoints(start, end, union)

    blockers, island = _classify(polys, start, end)
    truth = polygon_parts(union)
    graph = _build_graph(start, end, polygon_parts(shapely.union_all(blockers)), geometry, max_nodes, truth)

    bases, labels = _side_bases(start, end, crossed, polys, blockers, island)
    if len(bases) == 0:
        length, path = graph.shortest()
        if path is None:
            raise _no_route(start, end, graph)
        return [("shortest", graph.polyline(path))]
    lo = np.minimum(graph.nodes.min(axis=0), bases.min(axis=0))
    hi = np.maximum(graph.nodes.max(axis=0), bases.max(axis=0))
    reach = 4.0 * float(np.hypot(*(hi - lo))) + 1.0  # rays end far beyond every node

    search = _FamilySearch(graph, bases, _perpendicular(start, end, geometry), reach)
    found = search.best({}, max_families)
    if not found:
        raise _no_route(start, end, graph)
    chosen = _with_every_side(search, found, max_families) if len(found) == max_families else found
    out = _feasible_families(
        graph, chosen, labels, search.n, _Checker(polygon_parts(union)), start, end, geometry, reach
    )
    if not out:
        raise _no_route(start, end, graph)
    out.sort(key=lambda item: item[0])  # stable: ties keep the search's order
    return [(name, polyline) for _, name, polyline in out]


def _side_bases(start, end, crossed, polys, blockers, island):
    """Per crossed obstacle with a side to choose: a point of it on the straight line, in order along A->B."""
    segment = LineString([start, end])
    bases, labels = [], []
    for index in crossed:
        base = _interior_point_on(segment, blockers[index]) if island[index] else None
        base = base if base is not None else _interior_point_on(segment, polys[index])
        if base is None:  # degenerate (the segment only grazes it): no side to choose
            continue
        bases.append(base)
        labels.append(index)
    if not bases:
        return bases, labels
    along = [float(np.dot(b - start, end - start)) for b in bases]
    order = np.argsort(along, kind="stable")
    return np.array([bases[k] for k in order]), [labels[k] for k in order]


def _with_every_side(search, found, max_families: int):
    """A search that was not exhaustive, completed by the best family of each single side choice.

    Keeps the overall best, then the best of each side choice, then the next best overall.
    """
    have = {(p, f[p]) for _, f, _ in found for p in range(search.n)}
    extra = []
    for p in range(search.n):
        for side in "LR":
            if (p, side) not in have:
                best = search.best({p: side}, 1)
                if best:
                    extra.append(best[0])
                    have |= {(q, best[0][1][q]) for q in range(search.n)}
    extra = sorted(extra, key=lambda item: item[0])[: max_families - 1]
    rest = found[1 : max_families - len(extra)]
    return sorted([found[0], *extra, *rest], key=lambda item: item[0])


def _feasible_families(graph, chosen, labels, n, checker, start, end, geometry, reach):
    """``(length, name, polyline)`` of each chosen family, distinct and checked clear of the exact obstacles."""
    out, kept = [], []
    for _length, family, path in chosen:
        polyline = graph.polyline(path)
        if any(len(k) == len(polyline) and np.allclose(k, polyline, rtol=0, atol=1e-9 * reach) for k in kept):
            continue  # the same route as a shorter family's
        if np.any(checker.blocked(polyline[:-1], polyline[1:])):
            continue  # cannot happen (hulls cover islands); never hand out an infeasible route
        polyline[0], polyline[-1] = start, end
        kept.append(polyline)
        name = "-".join(f"{family[p]}{labels[p]}" for p in range(n))
        out.append((route_length_nm(polyline, geometry), name, polyline))
    return out
