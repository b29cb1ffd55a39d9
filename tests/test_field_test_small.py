"""A small field test of the Aegean's kind: islands, a time-dependent sea, the default solver against the
independent reference optimiser (benchmarks/reference: a lattice search and a polish, written apart from
the solver), both priced by the independent evaluator benchmarks/baselines/reference_cost.py."""

import os
import sys

import numpy as np
import pytest
import xarray as xr
from shapely.geometry import Polygon, box

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO_ROOT)

import shiproute_jax as sr  # noqa: E402
from benchmarks.baselines.reference_cost import route_cost  # noqa: E402
from benchmarks.reference import reference_route  # noqa: E402
from benchmarks.reference.coast import CoastIndex  # noqa: E402
from benchmarks.reference.optimise import inputs_from_problem  # noqa: E402
from benchmarks.reference.polish import waypoint_rule_violations  # noqa: E402

ISLANDS = [
    box(22.0, -7.0, 31.0, 6.0),
    box(44.0, -4.0, 52.0, 10.0),
    Polygon([(34.0, 9.0), (40.0, 11.0), (38.0, 22.0), (33.0, 16.0)]),
    box(58.0, -16.0, 64.0, -2.0),
]


def _storm():
    """Waves from the south-west, strongest in a band that drifts north during the voyage."""
    x = np.linspace(-10.0, 90.0, 51)
    y = np.linspace(-35.0, 35.0, 36)
    hours = np.arange(0.0, 16.0, 2.0)
    gy, gx = np.meshgrid(y, x, indexing="ij")
    height = np.stack(
        [0.6 + 3.0 * np.exp(-(((gy + 10.0 - 2.5 * h) / 9.0) ** 2)) * (0.6 + 0.4 * np.cos(gx / 15.0)) for h in hours]
    )
    direction = np.radians(60.0)
    return xr.Dataset(
        {
            "wave_u": (("time", "y", "x"), height * np.cos(direction)),
            "wave_v": (("time", "y", "x"), height * np.sin(direction)),
        },
        coords={"time": hours, "x": x, "y": y},
    )


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_default_solve_is_within_one_percent_of_the_independent_reference(tmp_path):
    problem = sr.create_problem(
        [0.0, 0.0],
        [80.0, 0.0],
        field=_storm(),
        speed=10.0,
        alpha=0.5,
        comfort_model="beam",
        spacing=5.0,
        obstacles=ISLANDS,
        optimiser=sr.OptimiserConfig(rounds=4, steps_per_round=10, temperatures=6),
    )
    result = sr.solve(problem, seed=0)
    inputs = inputs_from_problem(problem)
    reference = reference_route(inputs, polish_seconds=5.0, cache_dir=tmp_path)
    assert reference["feasible"] and reference["waypoint_rule"]["ok"]
    ours = route_cost(inputs.problem, np.asarray(result.route))
    assert ours["feasible"] and result.feasible
    assert ours["S"] == np.float64(ours["S"]) and abs(ours["S"] - result.cost["S"]) <= 1e-6 * ours["S"]
    coast = CoastIndex(inputs.polygons, tile=5.0)
    assert waypoint_rule_violations(inputs.problem, coast, np.asarray(result.route), problem.spacing) == []
    assert ours["S"] <= 1.01 * reference["cost"]["S"], (ours["S"], reference["cost"]["S"])
