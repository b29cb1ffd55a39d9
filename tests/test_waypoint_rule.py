"""The waypoint rule on reported routes: no leg over 2 L_d, none under L_d / 2 unless a merge meets land.

The rule is checked by the independent checker of the reference optimiser
(benchmarks/reference/polish.py), which shares no code with the package.
"""

import os
import sys

import numpy as np
import pytest
from shapely.geometry import box

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO_ROOT)

import shiproute_jax as sr  # noqa: E402
from benchmarks.baselines.reference_cost import uniform_problem  # noqa: E402
from benchmarks.reference.coast import CoastIndex  # noqa: E402
from benchmarks.reference.polish import waypoint_rule_violations  # noqa: E402
from shiproute_jax.geography.exact import obstacle_index  # noqa: E402
from shiproute_jax.geography.waypoint_rule import apply_waypoint_rule, rule_violations  # noqa: E402
from shiproute_jax.kernel.geometry import Plane, Sphere  # noqa: E402

SPACING = 10.0
ISLAND = box(40.0, -10.0, 60.0, 10.0)
EXTENT = (-10.0, 110.0, -40.0, 40.0)


def _independent_violations(route, polygons=(ISLAND,)):
    problem = uniform_problem(
        start=route[0],
        end=route[-1],
        speed=10.0,
        alpha=1.0,
        model="beam",
        wave=(0.0, 0.0),
        extent=EXTENT,
        obstacles=[np.asarray(p.exterior.coords) for p in polygons],
    )
    return waypoint_rule_violations(problem, CoastIndex(list(polygons), tile=10.0), route, SPACING)


def _island_problem():
    return sr.create_problem(
        [0, 0],
        [100, 0],
        wave=[0.0, 0.0],
        alpha=1.0,
        speed=10.0,
        spacing=SPACING,
        obstacles=[ISLAND],
        optimiser=sr.OptimiserConfig(rounds=2, steps_per_round=5, temperatures=4),
    )


def test_rule_splits_long_legs_and_merges_short_ones():
    rng = np.random.default_rng(3)
    # A route with legs from 0.3 nm to 45 nm, away from the island.
    x = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 100.0, 14)), [100.0]])
    x[5] = x[4] + 0.3
    route = np.column_stack([x, np.full_like(x, 25.0)])
    route[0, 1] = route[-1, 1] = 25.0
    assert _independent_violations(route)  # the raw route breaks it
    fixed = apply_waypoint_rule(route, SPACING, Plane(), None)
    assert _independent_violations(fixed) == []
    np.testing.assert_array_equal(fixed[[0, -1]], route[[0, -1]])
    # The polyline is unchanged as a set of points: every new waypoint lies on the old line.
    assert np.allclose(fixed[:, 1], 25.0)


def test_a_short_leg_stays_where_every_merge_would_cut_the_land():
    # Over the top of a 1-nm wall: the 1.1-nm leg across it cannot merge either way.
    wall = box(40.0, -10.0, 41.0, 10.0)
    route = np.array([[30.0, 0.0], [39.95, 0.0], [39.95, 10.05], [41.05, 10.05], [41.05, 0.0], [51.0, 0.0]])
    problem = sr.create_problem([30, 0], [51, 0], wave=[0.0, 0.0], spacing=SPACING, obstacles=[wall])
    index = obstacle_index(problem.obstacles)
    fixed = apply_waypoint_rule(route, SPACING, Plane(), index)
    np.testing.assert_array_equal(fixed, route)  # nothing may change
    assert _independent_violations(fixed, (wall,)) == []
    assert rule_violations(fixed, SPACING, Plane(), index) == {"long": [], "short": []}
    # Without the wall the same leg merges away.
    free = apply_waypoint_rule(route, SPACING, Plane(), None)
    assert np.hypot(*np.diff(free, axis=0).T).min() >= SPACING / 2


def test_rule_on_the_sphere_keeps_legs_on_their_coordinate_lines():
    route = np.array([[22.0, 40.0], [22.05, 40.02], [22.6, 39.7], [24.5, 37.0], [24.51, 36.99], [25.7, 35.15]])
    fixed = apply_waypoint_rule(route, SPACING, Sphere(), None)
    d = Sphere().distance_np(fixed[:-1], fixed[1:])
    assert d.max() <= 2 * SPACING and d.min() >= SPACING / 2
    np.testing.assert_array_equal(fixed[[0, -1]], route[[0, -1]])


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_solved_routes_keep_the_rule(seed):
    problem = _island_problem()
    result = sr.solve(problem, seed=seed)
    assert result.feasible
    assert _independent_violations(np.asarray(result.route)) == []
