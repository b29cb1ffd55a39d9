"""The finish's speed polish (``speed_polish.polish_speeds``) under a weather limit and an arrival time.

A rough sea rises at 6.5-7 h over the part of the route from 55 to 75 nm.
A ship that passes it first keeps the 2 m limit; a ship at the one speed
that arrives just on time meets it. Starting from a constant speed that
keeps the limit but arrives early, the polish must slow down where the
limit allows (after the rough patch), keep every piece within the limit and
arrive in time, for less energy than any single speed that keeps the limit.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from shiproute_jax import create_problem
from shiproute_jax.evaluation import evaluate_exact
from shiproute_jax.speed_polish import polish_speeds

ARRIVAL_HOURS = 9.0
LIMIT_M = 2.0


def rising_patch_problem():
    x, y = np.arange(-10.0, 115.0, 5.0), np.array([-20.0, 0.0, 20.0])
    hours = np.array([0.0, 6.5, 7.0, 30.0])
    t, _, xx = np.meshgrid(hours, y, x, indexing="ij")
    height = np.where((t >= 7.0) & (xx >= 55.0) & (xx <= 75.0), 4.0, 0.5)
    field = xr.Dataset(
        {"wave_u": (("time", "y", "x"), -height), "wave_v": (("time", "y", "x"), np.zeros_like(height))},
        coords={"time": hours, "y": y, "x": x},
    )
    return create_problem(
        [0.0, 0.0],
        [100.0, 0.0],
        field=field,
        speed=12.0,
        spacing=10.0,
        arrival=ARRIVAL_HOURS,
        ship={"power": "swopp3", "speed_range": [6.0, 16.0]},
        objective={"energy": 1.0},
        limits={"max_wave_height": LIMIT_M},
    )


def test_the_speed_polish_slows_after_the_rough_patch_within_the_limit_and_on_time():
    problem = rising_patch_problem()
    route = np.column_stack([np.linspace(0.0, 100.0, 11), np.zeros(11)])
    start = np.full(10, 14.0)
    before = evaluate_exact(problem, route, speeds=start)
    assert before.feasible and before.T < ARRIVAL_HOURS - 1.0  # keeps the limit, but early
    on_time = evaluate_exact(problem, route, speeds=np.full(10, 100.0 / ARRIVAL_HOURS))
    assert on_time.on_time and not on_time.within_limits  # the on-time single speed meets the rough sea

    speeds, _ = polish_speeds(problem, route, start)
    after = evaluate_exact(problem, route, speeds=speeds)
    assert after.feasible, after.reasons
    assert float(np.max(after.pieces["wave_height_m"])) <= LIMIT_M
    assert after.T <= ARRIVAL_HOURS and after.T > ARRIVAL_HOURS - 0.01  # the spare time is spent
    assert np.max(speeds[-2:]) < np.min(speeds[:6]) - 1.0  # slow once past the patch, not before

    # Cheaper than the cheapest single speed that keeps the limit (bisection between the start and on time).
    keeps, breaks = 14.0, 100.0 / ARRIVAL_HOURS
    for _ in range(40):
        middle = 0.5 * (keeps + breaks)
        if evaluate_exact(problem, route, speeds=np.full(10, middle)).within_limits:
            keeps = middle
        else:
            breaks = middle
    single = evaluate_exact(problem, route, speeds=np.full(10, keeps))
    assert after.energy_MWh < 0.99 * single.energy_MWh, (after.energy_MWh, single.energy_MWh)
