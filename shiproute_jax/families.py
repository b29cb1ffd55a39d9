"""Bypass families (Kosmas & Vlachos, section 4) and exact shortest paths among polygons.

When the straight route from A to B crosses islands, each island may be
passed on either side; the paper tries all ``2^n`` resulting initial routes.
This module builds them, each as the *shortest* route of its family.

Shortest paths (:func:`visibility_shortest_path`)
    A reduced visibility graph: its nodes are A, B and the convex vertices of
    the obstacles (a shortest path bends only there); an edge joins two nodes
    when it is *tangent* at each polygon end (both neighbours of the vertex on
    one side of the line: a cheap vectorised NumPy filter) and the straight
    segment does not meet the interior of any obstacle (shapely
    ``relate_pattern(segment, part, "T********")`` against the parts of the
    union that an STRtree finds near it). Paths may touch boundaries and run
    along them. Dijkstra (``scipy.sparse.csgraph``) then gives the exact
    shortest path. Segments are straight lines in the coordinates (on the
    sphere: lon/lat, SPEC section 5); edge weights are Euclidean nm on the
    plane, haversine nm (R = 3440.065) on the sphere.

    Cost: ``V`` nodes give ``V^2/2`` candidate pairs (NumPy, ``O(V^2)``
    memory), of which the tangent ones (``E``) are checked with shapely at
    ``O(log P + k * m)`` each (``k`` parts near the segment, ``m`` their
    vertices); Dijkstra is ``O(E + V log V)``. Above ``max_nodes`` nodes the
    obstacles are first simplified *conservatively* (see
    :func:`_conservative_parts`): every simplified part covers the true one,
    so a path that avoids the simplified parts avoids the true polygons;
    channels narrower than about twice the tolerance may close (the route is
    then longer than the true optimum, never infeasible). If that leaves no
    path, the exact polygons are used instead.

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
from shapely.geometry import LineString, MultiPolygon, Point, Polygon, box
from shapely.geometry.polygon import orient

from .errors import ShiprouteError

EARTH_RADIUS_NM = 3440.065  # SPEC section 1 (same as geometry.EARTH_RADIUS_NM, without importing JAX)
INTERIOR = "T********"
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


def _haversine_nm(a, b):
    a = np.radians(np.asarray(a, dtype=float))
    b = np.radians(np.asarray(b, dtype=float))
    h = np.sin((b[..., 1] - a[..., 1]) / 2) ** 2 + np.cos(a[..., 1]) * np.cos(b[..., 1]) * np.sin(
        (b[..., 0] - a[..., 0]) / 2
    ) ** 2
    return 2.0 * EARTH_RADIUS_NM * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0)))


def _leg_lengths(a, b, geometry: str):
    if geometry == "sphere":
        return _haversine_nm(a, b)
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
    """Shapely polygons from polygons, multipolygons or rings of points (empty ones dropped)."""
    out = []
    for item in polygons:
        if isinstance(item, MultiPolygon):
            out.extend(item.geoms)
        elif isinstance(item, Polygon):
            out.append(item)
        else:
            try:
                out.append(Polygon(np.asarray(item, dtype=float)))
            except Exception as error:  # noqa: BLE001 - a malformed ring is the caller's input
                raise ShiprouteError(f"an obstacle is neither a polygon nor a ring of points ({error})") from None
    return [p if p.is_valid else p.buffer(0) for p in out if not p.is_empty]


def _polygon_parts(geometry) -> list:
    """The polygons of a (multi)polygon or collection."""
    if geometry is None or geometry.is_empty:
        return []
    if isinstance(geometry, Polygon):
        return [geometry]
    return [g for part in getattr(geometry, "geoms", []) for g in _polygon_parts(part)]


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
    """Exact test "segment meets the interior of an obstacle", vectorised with an STRtree."""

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
        for lo in range(0, len(segments), 200_000):  # bounded memory for the pair arrays
            chunk = segments[lo : lo + 200_000]
            i, j = self.tree.query(chunk, predicate="intersects")
            if len(i):
                hit = shapely.relate_pattern(chunk[i], self.parts[j], INTERIOR)
                bad[lo + i[hit]] = True
        return bad


def route_meets_obstacles(polyline, polygons) -> list[int]:
    """Indices of the legs of ``polyline`` that meet the interior of a polygon (exact, shapely)."""
    points = np.asarray(polyline, dtype=float)
    polys = _polygons(polygons)
    if len(points) < 2 or not polys:
        return []
    checker = _Checker(_polygon_parts(shapely.union_all(polys)))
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

    ``edges`` (E, 2) node indices, ``weights`` (E,) nm, ``nodes`` (V, 2).
    """

    def __init__(self, start, end, parts, geometry: str):
        self.geometry = geometry
        start = np.asarray(start, dtype=float)
        end = np.asarray(end, dtype=float)
        vertices, before, after = _convex_vertices(parts)
        # A vertex at an endpoint is the endpoint itself (no tangent condition there).
        keep = ~(np.all(vertices == start, axis=1) | np.all(vertices == end, axis=1))
        vertices, before, after = vertices[keep], before[keep], after[keep]
        vertices, unique = np.unique(vertices, axis=0, return_index=True)
        before, after = before[unique], after[unique]
        self.nodes = np.vstack([start, end, vertices])
        nan = np.full((2, 2), np.nan)
        self.before = np.vstack([nan, before])
        self.after = np.vstack([nan, after])
        self.checker = _Checker(parts)
        self.edges, self.weights = self._edges()

    def _edges(self):
        nodes, count = self.nodes, len(self.nodes)
        # Ring neighbours relative to each node, and the tolerances of the tangent test.
        to_before, to_after = self.before - nodes, self.after - nodes
        free = np.isnan(to_before[:, 0])  # start and end: no tangent condition
        to_before[free] = 0.0
        to_after[free] = 0.0
        reach_before, reach_after = np.hypot(*to_before.T), np.hypot(*to_after.T)
        rows = max(1, 1_000_000 // max(count, 1))  # pairs are built a block of rows at a time
        pairs = []
        for first in range(0, count, rows):
            i, j = np.nonzero(np.arange(first, min(count, first + rows))[:, None] < np.arange(count)[None, :])
            i += first
            if count > 2:
                d = nodes[j] - nodes[i]
                length = np.hypot(d[:, 0], d[:, 1])
                keep = _tangent(d, length, to_before[i], to_after[i], reach_before[i], reach_after[i])
                keep &= _tangent(d, length, to_before[j], to_after[j], reach_before[j], reach_after[j])
                i, j = i[keep], j[keep]
            pairs.append((i, j))
        i = np.concatenate([p[0] for p in pairs])
        j = np.concatenate([p[1] for p in pairs])
        clear = ~self.checker.blocked(nodes[i], nodes[j])
        i, j = i[clear], j[clear]
        weights = _leg_lengths(nodes[i], nodes[j], self.geometry)
        positive = weights > 0  # csgraph treats explicit zeros as missing edges
        weights = np.where(positive, weights, 1e-12)
        return np.stack([i, j], axis=1), weights

    def shortest(self, usable=None):
        """(length, node path) of the shortest start->end path over the usable edges, or (inf, None)."""
        edges, weights = self.edges, self.weights
        if usable is not None:
            edges, weights = edges[usable], weights[usable]
        count = len(self.nodes)
        matrix = csr_matrix((weights, (edges[:, 0], edges[:, 1])), shape=(count, count))
        distance, previous = dijkstra(matrix, directed=False, indices=0, return_predecessors=True)
        if not np.isfinite(distance[1]):
            return math.inf, None
        path = [1]
        while path[-1] != 0:
            path.append(int(previous[path[-1]]))
        return float(distance[1]), path[::-1]

    def polyline(self, path):
        return self.nodes[np.asarray(path)].copy()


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


def _tangent(d, length, to_before, to_after, reach_before, reach_after):
    """True where the line along ``d`` through a vertex leaves both its ring neighbours on one side.

    ``to_before``/``to_after`` are the neighbours relative to the vertex (zero
    for start and end, which always pass). Permissive within a relative
    tolerance: the exact shapely test decides doubtful pairs.
    """
    cross_before = d[:, 0] * to_before[:, 1] - d[:, 1] * to_before[:, 0]
    cross_after = d[:, 0] * to_after[:, 1] - d[:, 1] * to_after[:, 0]
    tol = 1e-9 * length
    tol_before, tol_after = tol * reach_before, tol * reach_after
    opposite = ((cross_before > tol_before) & (cross_after < -tol_after)) | (
        (cross_before < -tol_before) & (cross_after > tol_after)
    )
    return ~opposite


# ---------------------------------------------------------------------------
# conservative simplification (only above max_nodes)


def _node_count(parts) -> int:
    return len(_convex_vertices(parts)[0]) + 2


def _covering_simplification(part, tol):
    """A polygon with fewer vertices that covers ``part`` (outward buffer, then simplify)."""
    for grow in (1.0, 2.0, 4.0):
        candidate = part.buffer(grow * tol, quad_segs=2).simplify(tol, preserve_topology=True)
        candidate = candidate if candidate.is_valid else candidate.buffer(0)
        if not candidate.is_empty and candidate.covers(part):
            return candidate
    return part.convex_hull


def _conservative_parts(parts, start, end, max_nodes):
    """Parts simplified until at most ``max_nodes`` nodes, each covering the true geometry.

    Near ``start`` and ``end`` (within a few tolerances) the true geometry is
    put back, so a port close to the coast is not swallowed by the growth.
    """
    if _node_count(parts) <= max_nodes:
        return parts, False
    union = shapely.union_all(parts)
    minx, miny, maxx, maxy = union.bounds
    tol = max(maxx - minx, maxy - miny, 1e-9) * 1e-4
    simplified = parts
    for _ in range(40):
        pieces = [_covering_simplification(p, tol) if len(p.exterior.coords) > 8 else p for p in parts]
        merged = shapely.union_all(pieces)
        for point in (start, end):
            disk = Point(point).buffer(6 * tol, quad_segs=4)
            if merged.intersects(disk):
                merged = shapely.union_all([merged.difference(disk), union.intersection(disk)])
        simplified = _polygon_parts(merged)
        if _node_count(simplified) <= max_nodes:
            break
        tol *= 2.0
    return simplified, True


def _build_graph(start, end, parts, geometry, max_nodes):
    """The visibility graph, on conservatively simplified parts when there are too many nodes."""
    reduced, simplified = _conservative_parts(parts, start, end, max_nodes)
    graph = _Graph(start, end, reduced, geometry)
    if simplified and not np.isfinite(graph.shortest()[0]):
        graph = _Graph(start, end, parts, geometry)  # the growth closed every passage: be exact
    return graph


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
    graph = _build_graph(start, end, _polygon_parts(union), geometry, max_nodes)
    length, path = graph.shortest()
    if path is None:
        raise ShiprouteError(
            f"no obstacle-free route from {tuple(float(v) for v in start)} to {tuple(float(v) for v in end)}"
        )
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
    pieces = sorted(
        (g for g in getattr(segment.intersection(polygon), "geoms", [segment.intersection(polygon)]) if g.length > 0),
        key=lambda g: -g.length,
    )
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
        while heap and len(found) < limit:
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
    polys = list(problem_like.obstacles or ())
    crossed = crossed_obstacles(start, end, polys)
    if not crossed:
        return [("direct", np.array([start, end]))]
    max_families = max(int(max_families), 1)
    union = shapely.union_all(polys)
    _check_endpoints(start, end, union)

    blockers, island = _classify(polys, start, end)
    graph = _build_graph(start, end, _polygon_parts(shapely.union_all(blockers)), geometry, max_nodes)

    segment = LineString([start, end])
    direction = end - start
    bases, labels = [], []
    for index in crossed:
        base = _interior_point_on(segment, blockers[index]) if island[index] else None
        base = base if base is not None else _interior_point_on(segment, polys[index])
        if base is None:  # degenerate (the segment only grazes it): no side to choose
            continue
        bases.append(base)
        labels.append(index)
    if not bases:
        length, path = graph.shortest()
        if path is None:
            raise ShiprouteError(f"no obstacle-free route from {tuple(start)} to {tuple(end)}")
        return [("shortest", graph.polyline(path))]
    along = [float(np.dot(b - start, direction)) for b in bases]
    order = np.argsort(along, kind="stable")
    bases = np.array([bases[k] for k in order])
    labels = [labels[k] for k in order]
    lo = np.minimum(graph.nodes.min(axis=0), bases.min(axis=0))
    hi = np.maximum(graph.nodes.max(axis=0), bases.max(axis=0))
    reach = 4.0 * float(np.hypot(*(hi - lo))) + 1.0  # rays end far beyond every node

    search = _FamilySearch(graph, bases, _perpendicular(start, end, geometry), reach)
    found = search.best({}, max_families)
    if not found:
        raise ShiprouteError(f"no obstacle-free route from {tuple(start)} to {tuple(end)}")
    chosen = found
    if len(found) == max_families:
        # Not exhaustive: also find the best family for each single side choice.
        have = {(p, f[p]) for _, f, _ in found for p in range(search.n)}
        extra = []
        for p in range(search.n):
            for side in "LR":
                if (p, side) not in have:
                    best = search.best({p: side}, 1)
                    if best:
                        extra.append(best[0])
                        have |= {(q, best[0][1][q]) for q in range(search.n)}
        extra.sort(key=lambda item: item[0])
        extra = extra[:max_families]
        keys = {tuple(sorted(f.items())) for _, f, _ in extra}
        rest = [item for item in found if tuple(sorted(item[1].items())) not in keys]
        chosen = sorted(extra + rest[: max_families - len(extra)], key=lambda item: item[0])

    checker = _Checker(_polygon_parts(union))
    out, kept = [], []
    for length, family, path in chosen:
        polyline = graph.polyline(path)
        if any(len(k) == len(polyline) and np.allclose(k, polyline, rtol=0, atol=1e-9 * reach) for k in kept):
            continue  # the same route as a shorter family's
        if np.any(checker.blocked(polyline[:-1], polyline[1:])):
            continue  # cannot happen (hulls cover islands); never hand out an infeasible route
        polyline[0], polyline[-1] = start, end
        kept.append(polyline)
        name = "-".join(f"{family[p]}{labels[p]}" for p in range(search.n))
        out.append((route_length_nm(polyline, geometry), name, polyline))
    if not out:
        raise ShiprouteError(f"no obstacle-free route from {tuple(start)} to {tuple(end)}")
    out.sort(key=lambda item: item[0])  # stable: ties keep the search's order
    return [(name, polyline) for _, name, polyline in out]
