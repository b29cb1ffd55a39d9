"""Bypass families and the exact visibility shortest path (shiproute_jax.geography.families)."""

from __future__ import annotations

import heapq
import math
import time
from types import SimpleNamespace

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, Polygon, box

from shiproute_jax.errors import ShiprouteError
from shiproute_jax.geography.exact import crossed_obstacles, route_meets_obstacles
from shiproute_jax.geography.families import bypass_families
from shiproute_jax.geography.visibility import route_length_nm, visibility_shortest_path


def problem(start, end, obstacles, geometry="plane"):
    return SimpleNamespace(
        start=np.asarray(start, dtype=float),
        end=np.asarray(end, dtype=float),
        obstacles=tuple(obstacles),
        geometry=geometry,
    )


def feasible(polyline, obstacles):
    union = shapely.union_all(list(obstacles))
    for a, b in zip(polyline[:-1], polyline[1:]):
        if shapely.relate_pattern(LineString([a, b]), union, "T********"):
            return False
    return True


def check_families(prob, families):
    assert families, "at least one family"
    names = [name for name, _ in families]
    assert len(set(names)) == len(names), names
    lengths = [route_length_nm(poly, prob.geometry) for _, poly in families]
    assert all(a <= b + 1e-9 for a, b in zip(lengths, lengths[1:]))
    for name, poly in families:
        assert np.array_equal(poly[0], prob.start) and np.array_equal(poly[-1], prob.end), name
        assert feasible(poly, prob.obstacles), name
    return lengths


def brute_force_length(start, end, polygons):
    """Full visibility graph (every vertex pair, every polygon, no shortcuts) and a heapq Dijkstra."""
    nodes = [tuple(start), tuple(end)] + [tuple(c) for p in polygons for c in np.asarray(p.exterior.coords)[:-1]]
    n = len(nodes)
    adjacency = [[] for _ in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            segment = LineString([nodes[i], nodes[j]])
            if not any(shapely.relate_pattern(segment, p, "T********") for p in polygons):
                w = math.dist(nodes[i], nodes[j])
                adjacency[i].append((j, w))
                adjacency[j].append((i, w))
    best = [math.inf] * n
    best[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > best[u]:
            continue
        for v, w in adjacency[u]:
            if d + w < best[v]:
                best[v] = d + w
                heapq.heappush(heap, (d + w, v))
    return best[1]


def random_islands(seed, count=7, span=40.0):
    """Disjoint random convex polygons scattered about the segment (-span/2, 0)-(span/2, 0)."""
    rng = np.random.default_rng(seed)
    polygons = []
    while len(polygons) < count:
        centre = np.array([rng.uniform(-0.4, 0.4) * span, rng.normal(0.0, 2.0)])
        radius = rng.uniform(0.8, 3.0)
        angles = np.sort(rng.uniform(0, 2 * np.pi, rng.integers(4, 9)))
        ring = centre + radius * np.stack([np.cos(angles), np.sin(angles) * rng.uniform(0.4, 1.0)], axis=1)
        polygon = Polygon(ring).convex_hull
        if polygon.area > 0.2 and all(polygon.distance(q) > 0.3 for q in polygons):
            polygons.append(polygon)
    return polygons


# --------------------------------------------------------------------------- visibility_shortest_path


def test_square_on_the_plane_has_the_analytic_length():
    path, length = visibility_shortest_path((-10.0, 0.0), (10.0, 0.0), [box(-1, -1, 1, 1)])
    assert length == pytest.approx(2 * math.sqrt(9**2 + 1**2) + 2, rel=1e-12)
    assert path.shape == (4, 2)
    assert np.array_equal(path[0], [-10, 0]) and np.array_equal(path[-1], [10, 0])
    assert {tuple(path[1]), tuple(path[2])} in ({(-1.0, 1.0), (1.0, 1.0)}, {(-1.0, -1.0), (1.0, -1.0)})


def test_clear_line_and_empty_obstacles_give_the_straight_segment():
    path, length = visibility_shortest_path((0, 0), (3, 4), [box(10, 10, 11, 11)])
    assert length == pytest.approx(5.0) and path.shape == (2, 2)
    path, length = visibility_shortest_path((0, 0), (3, 4), [])
    assert length == pytest.approx(5.0)


def test_path_may_run_along_a_boundary():
    # The end lies on the square's top edge: the path runs along it, touching only.
    path, length = visibility_shortest_path((-3.0, 1.0), (0.5, 1.0), [box(-1, -1, 1, 1)])
    assert length == pytest.approx(3.5)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_convex_polygons_exact_and_no_longer_than_any_family(seed):
    polygons = random_islands(seed)
    start, end = np.array([-22.0, 0.3]), np.array([22.0, -0.2])
    path, length = visibility_shortest_path(start, end, polygons)
    assert feasible(path, polygons)
    assert length == pytest.approx(route_length_nm(path))
    assert length == pytest.approx(brute_force_length(start, end, polygons), rel=1e-9)
    prob = problem(start, end, polygons)
    lengths = check_families(prob, bypass_families(prob))
    assert all(length <= other + 1e-9 for other in lengths)
    # All obstacles are (convex) islands: the best family is the shortest path.
    assert lengths[0] == pytest.approx(length, rel=1e-9)


def test_no_path_and_start_inside_raise_one_line_errors():
    ring = box(-5, -5, 5, 5).difference(box(-4, -4, 4, 4))  # start enclosed in a lagoon
    with pytest.raises(ShiprouteError) as error:
        visibility_shortest_path((0, 0), (10, 0), [ring])
    assert "\n" not in str(error.value)
    with pytest.raises(ShiprouteError, match="inside an obstacle"):
        visibility_shortest_path((0, 0), (10, 0), [box(-1, -1, 1, 1)])
    with pytest.raises(ShiprouteError):
        bypass_families(problem((0, 0), (10, 0), [ring]))


def test_large_polygon_is_simplified_conservatively():
    disk = Point(0, 0).buffer(10.0, quad_segs=500)  # 2000 vertices
    start, end = (-30.0, 0.5), (30.0, -0.5)
    exact_path, exact = visibility_shortest_path(start, end, [disk], max_nodes=100_000)
    path, length = visibility_shortest_path(start, end, [disk], max_nodes=200)
    assert feasible(path, [disk]) and feasible(exact_path, [disk])
    assert len(path) < len(exact_path)
    assert exact <= length <= exact * 1.01


def test_port_close_to_a_large_coast_survives_simplification():
    disk = Point(0, 0).buffer(10.0, quad_segs=1000)
    start, end = (10.001, 0.0), (-10.001, 0.0)  # 0.001 nm off the coast
    path, length = visibility_shortest_path(start, end, [disk], max_nodes=200)
    assert feasible(path, [disk])
    assert length == pytest.approx(math.pi * 10.0, rel=0.02)


# --------------------------------------------------------------------------- crossed_obstacles


def test_crossed_obstacles_counts_interiors_only():
    polygons = [box(-1, -1, 1, 1), box(3, 0, 4, 1), box(6, 2, 7, 3), box(8, -1, 9, 1)]
    # box 1 only touches the line along its bottom edge; box 2 is off the line.
    assert crossed_obstacles((-5, 0), (12, 0), polygons) == [0, 3]


# --------------------------------------------------------------------------- bypass_families


def test_direct_when_nothing_is_crossed():
    prob = problem((0, 0), (10, 0), [box(2, 1, 3, 2)])
    families = bypass_families(prob)
    assert [name for name, _ in families] == ["direct"]
    assert np.array_equal(families[0][1], [[0, 0], [10, 0]])


def test_paper_fig2_small_obstacle_gives_two_families_shorter_on_its_small_side():
    obstacle = box(-1.0, -0.5, 1.0, 2.0)  # mostly to the left (+y) of A->B
    prob = problem((-10.0, 0.0), (10.0, 0.0), [obstacle])
    families = bypass_families(prob)
    lengths = check_families(prob, families)
    assert [name for name, _ in families] == ["R0", "L0"]
    assert lengths[0] == pytest.approx(2 * math.hypot(9, 0.5) + 2)
    assert lengths[1] == pytest.approx(2 * math.hypot(9, 2.0) + 2)
    assert np.all(families[0][1][:, 1] <= 0) and np.all(families[1][1][:, 1] >= 0)


def test_three_islands_give_eight_distinct_feasible_families():
    islands = [Point(x, y).buffer(1.0, quad_segs=6) for x, y in ((-8, 0.2), (0, -0.3), (8, 0.1))]
    prob = problem((-15.0, 0.0), (15.0, 0.0), islands)
    families = bypass_families(prob)
    check_families(prob, families)
    assert len(families) == 8
    assert {name for name, _ in families} == {f"{a}0-{b}1-{c}2" for a in "LR" for b in "LR" for c in "LR"}


def test_max_families_keeps_every_side_choice():
    islands = [Point(x, y).buffer(1.0, quad_segs=6) for x, y in ((-8, 0.2), (0, -0.3), (8, 0.1))]
    prob = problem((-15.0, 0.0), (15.0, 0.0), islands)
    families = bypass_families(prob, max_families=2)
    check_families(prob, families)
    assert len(families) == 2
    sides = [name.split("-") for name, _ in families]
    for k in range(3):
        assert {s[k][0] for s in sides} == {"L", "R"}
    # The best family is still the overall shortest.
    assert route_length_nm(families[0][1]) == pytest.approx(route_length_nm(bypass_families(prob)[0][1]))


def test_many_islands_in_a_row_are_fast_with_pruning():
    islands = [Point(x, 0.4 * (-1) ** k).buffer(1.0, quad_segs=4) for k, x in enumerate(np.linspace(-50, 50, 14))]
    prob = problem((-60.0, 0.0), (60.0, 0.0), islands)
    assert len(crossed_obstacles(prob.start, prob.end, islands)) == 14
    begin = time.perf_counter()
    families = bypass_families(prob, max_families=32)
    elapsed = time.perf_counter() - begin
    assert elapsed < 2.0
    assert 1 <= len(families) <= 32
    check_families(prob, families)
    _, best = visibility_shortest_path(prob.start, prob.end, islands)
    assert route_length_nm(families[0][1]) == pytest.approx(best, rel=1e-9)


def test_route_around_a_crossed_island_avoids_an_uncrossed_one():
    crossed = box(-1, -1, 1, 1)
    beside = box(-5.0, 0.3, -4.0, 2.0)  # off the line, but across the left bypass's tangent
    prob = problem((-10.0, 0.0), (10.0, 0.0), [crossed, beside])
    assert crossed_obstacles(prob.start, prob.end, prob.obstacles) == [0]
    families = bypass_families(prob)
    lengths = check_families(prob, families)
    assert [name for name, _ in families] == ["R0", "L0"]
    left = families[1][1]
    assert (-4.0, 0.3) in {tuple(p) for p in left}  # it slips under the second box
    expected = math.hypot(6, 0.3) + math.hypot(3, 0.7) + 2 + math.hypot(9, 1)
    assert lengths[1] == pytest.approx(expected)


def test_infeasible_side_choices_are_dropped():
    # Two overlapping crossed obstacles: no route passes between them.
    a, b = box(-2, -1, 0.5, 1), box(0, -3, 2, 3)
    prob = problem((-10.0, 0.0), (10.0, 0.0), [a, b])
    families = bypass_families(prob)
    check_families(prob, families)
    assert sorted(name for name, _ in families) == ["L0-L1", "R0-R1"]


def test_gulf_route_leaves_through_the_mouth_not_round_the_hull():
    gulf = box(-5, 0, 5, 10).difference(box(-4, 1, 4, 11))  # a U opening north
    start, end = (0.0, 5.0), (0.0, -10.0)
    prob = problem(start, end, [gulf])
    families = bypass_families(prob)
    lengths = check_families(prob, families)
    assert len(families) == 2
    expected = math.hypot(4, 5) + 1 + 10 + math.hypot(5, 10)  # mouth corner, arm tip, down the outside
    assert lengths == pytest.approx([expected, expected])
    for _, poly in families:
        assert np.max(poly[:, 1]) <= 10.0 + 1e-12
    _, shortest = visibility_shortest_path(start, end, [gulf])
    assert shortest == pytest.approx(expected)


def test_sphere_smoke_near_37n_25e():
    islands = [Point(lon, lat).buffer(0.04, quad_segs=4) for lon, lat in ((24.8, 37.02), (25.1, 36.99), (25.35, 37.0))]
    start, end = np.array([24.6, 37.0]), np.array([25.6, 37.01])
    prob = problem(start, end, islands, geometry="sphere")
    families = bypass_families(prob)
    lengths = check_families(prob, families)
    assert len(families) == 8
    direct = route_length_nm(np.array([start, end]), "sphere")
    assert direct == pytest.approx(47.9, abs=0.2)  # 1 deg of longitude at 37 N
    assert all(direct < length < direct * 1.1 for length in lengths)
    path, length = visibility_shortest_path(start, end, islands, geometry="sphere")
    assert feasible(path, islands) and length == pytest.approx(lengths[0])
    assert route_meets_obstacles(path, islands) == []


def test_concave_island_is_passed_along_its_hull():
    # A C-shaped island opening north, crossed by the direct line; A and B outside its hull.
    island = box(-3, -2, 3, 2).difference(box(-2, -1, 2, 3))
    start, end = (-10.0, 0.5), (10.0, 0.5)
    prob = problem(start, end, [island])
    families = bypass_families(prob)
    lengths = check_families(prob, families)
    assert [name for name, _ in families] == ["L0", "R0"]
    assert lengths[0] == pytest.approx(2 * math.hypot(7, 1.5) + 6)  # over the arm tips
    assert lengths[1] == pytest.approx(2 * math.hypot(7, 2.5) + 6)  # under the base
    _, shortest = visibility_shortest_path(start, end, [island])
    assert shortest == pytest.approx(lengths[0])


def test_route_meets_obstacles_reports_legs():
    square = box(-1, -1, 1, 1)
    assert route_meets_obstacles([(-5, 0), (5, 0), (5, 5)], [square]) == [0]
    assert route_meets_obstacles([(-5, 1), (5, 1)], [square]) == []  # along the edge: touching only
