"""Bypass families (Kosmas & Vlachos, section 4): each island passed on either side, each family its shortest route.

When the straight route from A to B crosses islands, each island may be
passed on either side; the paper tries all ``2^n`` resulting initial routes.
This module builds them, each as the *shortest* route of its family, on the
reduced visibility graph of ``geography.visibility``.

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
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import shapely
from shapely.geometry import LineString, Point

from .exact import INTERIOR, ObstacleIndex, crossed_obstacles
from .polygons import polygon_parts
from .visibility import (
    DEFAULT_MAX_NODES,
    build_graph,
    check_endpoints,
    leg_lengths,
    no_route,
    route_length_nm,
)

__all__ = ["bypass_families"]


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
    leg_lengths(start, end, geometry)
    polys = [p if p.is_valid else p.buffer(0) for p in (problem_like.obstacles or ())]
    crossed = crossed_obstacles(start, end, polys)
    if not crossed:
        return [("direct", np.array([start, end]))]
    max_families = max(int(max_families), 1)
    union = shapely.union_all(polys)
    check_endpoints(start, end, union)

    blockers, island = _classify(polys, start, end)
    truth = polygon_parts(union)
    graph = build_graph(start, end, polygon_parts(shapely.union_all(blockers)), geometry, max_nodes, truth)

    bases, labels = _side_bases(start, end, crossed, polys, blockers, island)
    if len(bases) == 0:
        length, path = graph.shortest()
        if path is None:
            raise no_route(start, end, graph)
        return [("shortest", graph.polyline(path))]
    lo = np.minimum(graph.nodes.min(axis=0), bases.min(axis=0))
    hi = np.maximum(graph.nodes.max(axis=0), bases.max(axis=0))
    reach = 4.0 * float(np.hypot(*(hi - lo))) + 1.0  # rays end far beyond every node

    search = _FamilySearch(graph, bases, _perpendicular(start, end, geometry), reach)
    found = search.best({}, max_families)
    if not found:
        raise no_route(start, end, graph)
    chosen = _with_every_side(search, found, max_families) if len(found) == max_families else found
    out = _feasible_families(
        graph, chosen, labels, search.n, ObstacleIndex(polygon_parts(union)), start, end, geometry, reach
    )
    if not out:
        raise no_route(start, end, graph)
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
        if np.any(checker.legs_blocked(polyline[:-1], polyline[1:])):
            continue  # cannot happen (hulls cover islands); never hand out an infeasible route
        polyline[0], polyline[-1] = start, end
        kept.append(polyline)
        name = "-".join(f"{family[p]}{labels[p]}" for p in range(n))
        out.append((route_length_nm(polyline, geometry), name, polyline))
    return out
