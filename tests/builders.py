"""Helpers shared by several test modules (imported as ``builders``; pytest puts tests/ on the path)."""

from __future__ import annotations

import jax
import numpy as np

from shiproute_jax.kernel.cost import evaluate_route
from shiproute_jax.results import Diagnostics


def make_diagnostics(rounds=3, problems=2, levels=4, seed=0) -> Diagnostics:
    """Plausible optimiser diagnostics built by hand (no solver)."""
    rng = np.random.default_rng(seed)
    return Diagnostics(
        best_energy=np.sort(rng.uniform(5.0, 6.0, (rounds + 1, problems)), axis=0)[::-1].copy(),
        acceptance=rng.uniform(0.1, 0.6, (rounds, levels)),
        bump_acceptance=rng.uniform(0.1, 0.6, (rounds, levels)),
        swap_acceptance=rng.uniform(0.2, 0.9, (rounds, levels - 1)),
        temperatures=np.geomspace(1e-5, 3e-2, levels)[None, :] * 0.85 ** np.arange(rounds + 1)[:, None],
        round_trips=3,
        barrier=1.2,
        proposals=1000,
        exact_evaluations=2000,
        compile_seconds=1.0,
        kernel_seconds=0.5,
    )


def _cost_and_evaluation(points, count, params, field, model):
    ev = evaluate_route(points, count, params, field, model)
    return ev.S, ev


# One compiled program per static configuration gives the evaluation and dS/dpoints.
evaluate_and_grad = jax.jit(jax.value_and_grad(_cost_and_evaluation, has_aux=True), static_argnames=("model",))


# Budgets small enough that each golden solve takes a few seconds (the routes need not be optimal, only reproducible).
GOLDEN_OPTIMISER = {"rounds": 3, "steps_per_round": 8, "temperatures": 4, "refine_rounds": 1, "patience": 0}


def _golden_open_sea():
    """Beam comfort in a uniform head sea: the closed-form case (a zig-zag at |cos theta| = c*)."""
    from shiproute_jax import create_problem

    return create_problem(
        [0, 0], [100, 0], wave=[0.0, 1.2], speed=10.0, alpha=0.85, spacing=5.0, optimiser=GOLDEN_OPTIMISER
    )


def _golden_island():
    """One island across the straight line, exposed water on its north side: corridors, families and the finish."""
    import xarray as xr
    from shapely.geometry import box

    from shiproute_jax import create_problem

    x = np.arange(-10.0, 111.0, 2.0)
    y = np.arange(-40.0, 41.0, 2.0)
    exposed = (y[:, None] > 0) & (x[None, :] > 30) & (x[None, :] < 70)
    hs = np.where(exposed, 1.0, 0.4)
    ds = xr.Dataset({"wave_u": (("y", "x"), np.zeros_like(hs)), "wave_v": (("y", "x"), hs)}, coords={"x": x, "y": y})
    optimiser = {**GOLDEN_OPTIMISER, "corridors": 2, "bypass_families": 2}
    return create_problem(
        [0, 0], [100, 0], field=ds, alpha=0.5, spacing=5.0, obstacles=[box(42, -18, 58, 6)], optimiser=optimiser
    )


def _golden_time_dependent():
    """Waves and wind that change through the voyage (a smooth field, four forecast times) and a general Zw, Zv."""
    import xarray as xr

    from shiproute_jax import create_problem

    x = np.linspace(-10, 110, 25)
    y = np.linspace(-40, 40, 17)
    hours = np.array([0.0, 4.0, 8.0, 16.0])
    t, yy, xx = np.meshgrid(hours, y, x, indexing="ij")
    phase = 0.05 * xx + 0.08 * yy - 0.3 * t
    waves = {"wave_u": 0.4 * np.cos(phase), "wave_v": 0.8 + 0.5 * np.sin(phase)}
    winds = {"wind_u": 5.0 * np.sin(0.03 * xx + 0.2 * t), "wind_v": -3.0 + 0.05 * yy}
    ds = xr.Dataset(
        {name: (("time", "y", "x"), value) for name, value in {**waves, **winds}.items()},
        coords={"time": hours, "y": y, "x": x},
    )
    return create_problem(
        [0, 0],
        [100, 10],
        field=ds,
        speed=8.0,
        alpha=0.4,
        Zw=[[0.9, 0.2], [-0.1, 0.7]],
        Zv=[[0.05, 0.01], [0.0, 0.03]],
        spacing=5.0,
        optimiser=GOLDEN_OPTIMISER,
    )


# name -> (problem builder, seed): the scenarios of tests/test_golden_routes.py and scripts/make_golden_routes.py.
GOLDEN_SCENARIOS = {
    "open_sea_beam": (_golden_open_sea, 0),
    "island_sheltered_side": (_golden_island, 1),
    "time_dependent_field": (_golden_time_dependent, 2),
}


def golden_record(name: str) -> dict:
    """Solve golden scenario ``name`` with its seed: the route (full precision), S, T and C."""
    from shiproute_jax import solve

    build, seed = GOLDEN_SCENARIOS[name]
    result = solve(build(), seed=seed)
    return {
        "seed": seed,
        "route": np.asarray(result.route, dtype=np.float64).tolist(),
        **{key: float(result.cost[key]) for key in ("S", "T", "C")},
    }
