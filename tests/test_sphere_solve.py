"""A fast solve on the sphere, open sea: with alpha = 1 and a calm sea the optimum is the great circle.

The initial route is straight in (lon, lat), i.e. along a parallel here,
2.8 % longer than the great circle; so a solver that does not optimise on
the sphere (or measures it wrongly) fails the 0.05 % tolerance.
"""

import numpy as np
import pytest

import shiproute_jax as sr
from shiproute_jax.kernel.geometry import make_geometry

SPEED = 15.0
FAST = sr.OptimiserConfig(rounds=2, steps_per_round=5, temperatures=4, refine_rounds=1, polish=False, seed=0)
SPHERE = make_geometry("sphere")


def _great_circle_nm(a, b):
    lon0, lat0, lon1, lat1 = np.radians([*a, *b])
    h = np.sin((lat1 - lat0) / 2) ** 2 + np.cos(lat0) * np.cos(lat1) * np.sin((lon1 - lon0) / 2) ** 2
    return 2.0 * 3440.065 * np.arcsin(np.sqrt(h))


@pytest.mark.parametrize(
    "start, end",
    [((-30.0, 50.0), (30.0, 50.0)), ((170.0, -10.0), (-170.0, 10.0))],
    ids=["along-50N", "across-the-antimeridian"],
)
@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_open_sea_solve_matches_the_great_circle_time(start, end):
    problem = sr.create_problem(start, end, geometry="sphere", wave=[0.0, 0.0], speed=SPEED, alpha=1.0, optimiser=FAST)
    result = sr.solve(problem)
    great_circle_hours = _great_circle_nm(start, end) / SPEED
    assert result.feasible
    # Never shorter than the great circle (the cost is measured right) ...
    assert result.cost["T"] >= great_circle_hours * (1.0 - 1e-9)
    # ... and the optimiser finds it: within 0.05 % (the parallel is 2.8 % longer on the first case).
    assert result.cost["T"] == pytest.approx(great_circle_hours, rel=5e-4)
    assert result.cost["S"] == pytest.approx(result.cost["T"], rel=1e-12)
    assert result.cost["length_nm"] == pytest.approx(_great_circle_nm(start, end), rel=5e-4)
    # Start and end exact (the end may be written a turn of longitude away: the same point).
    np.testing.assert_array_equal(result.route[0], start)
    assert result.route[-1][1] == end[1] and (result.route[-1][0] - end[0]) % 360.0 == 0.0
    # Arrival times are the cumulative leg times, ending at T.
    assert np.all(np.diff(result.eta_hours) > 0)
    assert result.eta_hours[-1] == pytest.approx(result.cost["T"], rel=1e-9)
    # The waypoint rule: no leg above 2 L_d.
    legs = SPHERE.distance_np(result.route[:-1], result.route[1:])
    assert legs.max() <= 2.0 * problem.spacing * (1 + 1e-6)


def test_the_initial_parallel_is_longer_than_the_great_circle():
    """The premise of the test above: the tolerance is tight enough to tell the two apart."""
    start, end = (-30.0, 50.0), (30.0, 50.0)
    parallel = np.column_stack([np.linspace(-30.0, 30.0, 41), np.full(41, 50.0)])
    along = SPHERE.distance_np(parallel[:-1], parallel[1:]).sum()
    assert along > 1.02 * _great_circle_nm(start, end)
