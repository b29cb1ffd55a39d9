"""Loops (legs doubling back) on reported routes: detection, removal, its price, and the constrained polish."""

import numpy as np
import pytest

from shiproute_jax import create_problem
from shiproute_jax.evaluation import evaluate_exact
from shiproute_jax.exact_polish import tighten
from shiproute_jax.finishing import ruled, straightened
from shiproute_jax.straightening import backtracking_legs, backtracking_mask, loop_note, remove_loops


def _line(n=12, length=120.0):
    return np.stack([np.linspace(0.0, length, n), np.zeros(n)], 1)


def test_a_straight_route_and_a_tacking_zigzag_have_no_loop():
    straight = _line()
    tacks = straight.copy()
    tacks[1:-1:2, 1] = 4.0  # every other waypoint off the line: each leg still goes forward
    assert backtracking_legs(straight) == []
    assert backtracking_legs(tacks) == []


def test_a_z_in_the_middle_of_a_route_is_one_loop():
    route = _line()
    # Waypoints 5 and 6 swapped: the leg 5 -> 6 points backwards.
    route[[5, 6]] = route[[6, 5]]
    route[5:7, 1] = [3.0, -3.0]
    assert backtracking_legs(route) == [5]


def test_legs_leaving_and_reaching_port_never_count():
    route = np.array([[0.0, 0.0], [-5.0, 0.0], [50.0, 0.0], [100.0, 0.0], [105.0, 0.0], [100.0, 1.0]])
    mask = backtracking_mask(route)
    assert not mask[0] and not mask[-1]


def test_the_sphere_scales_longitudes_by_the_cosine_of_latitude():
    # Near 61 N the leg 2 -> 3 (1 degree east, 0.2 north) against the course
    # (2 degrees west, 3 north) goes backward in raw degrees, forward in nm.
    route = np.array([[0.0, 60.0], [-1.0, 60.8], [-1.5, 61.2], [-0.5, 61.4], [-1.2, 62.0], [-1.6, 62.5], [-2.0, 63.0]])
    assert 2 in backtracking_legs(route, "plane")
    assert 2 not in backtracking_legs(route, "sphere")


def test_batched_masks_agree_with_single_routes():
    rng = np.random.default_rng(3)
    routes = _line()[None] + rng.normal(0.0, 6.0, (5, 12, 2))
    mask = backtracking_mask(routes)
    for route, row in zip(routes, mask):
        assert list(np.flatnonzero(row)) == backtracking_legs(route)


@pytest.fixture(scope="module")
def beam_problem():
    return create_problem([0, 0], [120, 0], wave=[0.0, 2.0], speed=10.0, alpha=0.6, spacing=10.0)


def _exact(problem):
    return lambda route: evaluate_exact(problem, ruled(problem, route))


def _polished(problem):
    return lambda route: evaluate_exact(problem, ruled(problem, tighten(problem, route, keep_loops=False)))


def test_a_loop_in_a_steady_field_is_removed_and_the_route_gets_cheaper(beam_problem):
    route = _line(13)
    route[[5, 6]] = route[[6, 5]]
    route[5:7, 1] = [3.0, -3.0]
    looped = evaluate_exact(beam_problem, route)
    assert looped.feasible and backtracking_legs(looped.route) == [5]
    out, report = remove_loops(beam_problem, looped, _exact(beam_problem), _polished(beam_problem), 0.0)
    assert report["loops_found"] == 1 and report["loops_removed"] == 1
    assert report["S_without_loops"] < looped.S and out.S == report["S_without_loops"]
    assert backtracking_legs(out.route) == [] and out.feasible


def test_a_loop_worth_more_than_the_tolerance_stays_and_its_price_is_reported(beam_problem):
    route = _line(13)
    route[[5, 6]] = route[[6, 5]]
    looped = evaluate_exact(beam_problem, route)

    def pricey(route):  # a polish that makes every loop-free route dearer by 2 %
        cost = _polished(beam_problem)(route)
        return cost.__class__(**{**cost.__dict__, "S": looped.S * 1.02})

    out, report = remove_loops(beam_problem, looped, _exact(beam_problem), pricey, 0.01)
    assert out is looped and report["loops_removed"] == 0
    assert report["S_without_loops"] == pytest.approx(looped.S * 1.02)
    note = loop_note(report)
    assert "doubles back 1 time " in note and "+2.00 %" in note and "optimiser.loop_tolerance = 0.01" in note


def test_a_loop_that_cannot_be_dropped_clear_of_land_is_kept(beam_problem):
    route = _line(13)
    route[[5, 6]] = route[[6, 5]]
    looped = evaluate_exact(beam_problem, route)

    def blocked(route):  # as if land stood wherever a removal would take the route
        cost = _exact(beam_problem)(route)
        return cost.__class__(**{**cost.__dict__, "clear_of_land": False})

    out, report = remove_loops(beam_problem, looped, blocked, _polished(beam_problem), 1.0)
    assert out is looped and report["loops_removed"] == 0 and report["S_without_loops"] is None
    assert "no route clear of land was found without these loops" in loop_note(report)


def test_the_constrained_polish_creates_no_new_loop(beam_problem):
    rng = np.random.default_rng(0)
    route = _line(13) + np.concatenate([[[0, 0]], rng.normal(0.0, 2.0, (11, 2)), [[0, 0]]])
    before = backtracking_mask(route)
    after = backtracking_mask(tighten(beam_problem, route, keep_loops=False))
    assert not (after & ~before).any()


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_solve_reports_what_it_found_about_loops(beam_problem):
    from shiproute_jax import solve

    problem = create_problem(
        [0, 0], [120, 0], wave=[0.0, 2.0], speed=10.0, alpha=0.6, spacing=10.0, optimiser={"rounds": 2}
    )
    result = solve(problem, seed=0)
    loops = result.diagnostics.summary()["loops"]
    assert loops["loops_found"] == len(backtracking_legs(result.route)) + loops["loops_removed"]
    assert loops["S_with_loops"] >= result.cost["S"] - 1e-12
    assert "loops" in result.diagnostics.stage_seconds


def test_straightened_keeps_a_loop_free_route_as_it_is(beam_problem):
    route = evaluate_exact(beam_problem, ruled(beam_problem, _line(13)))
    out, report = straightened(beam_problem, route)
    assert out is route and report["loops_found"] == 0 and report["S_without_loops"] is None
