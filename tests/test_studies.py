"""Batch studies and device sharding."""

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from benchmarks.baselines.reference_cost import closed_form_beam
from shiproute_jax import OptimiserConfig, create_problem
from shiproute_jax.studies import sweep_alpha, sweep_departure

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_alpha_sweep_reaches_every_closed_form_and_traces_a_pareto_front():
    problem = create_problem([0, 0], [100, 0], wave=[0.0, 1.2], speed=10.0, alpha=0.5, comfort_model="beam",
                             spacing=5.0, optimiser=OptimiserConfig(rounds=16))
    alphas = [0.6, 0.75, 0.88]
    study = sweep_alpha(problem, alphas, seed=0)
    assert [e.alpha for e in study.entries] == alphas
    for entry in study.entries:
        _, s_star = closed_form_beam(100.0, entry.alpha, 10.0, 1.2)
        assert entry.feasible and entry.cost["S"] == pytest.approx(s_star, rel=3e-3)
    front = study.pareto()
    # More weight on time: shorter voyages, less comfort.
    assert np.all(np.diff(front[:, 0]) < 0) and np.all(np.diff(front[:, 1]) > 0)


def test_departure_sweep_in_a_time_dependent_field():
    import xarray as xr

    hours = np.arange(0.0, 49.0, 6.0)
    x = np.linspace(-10, 110, 13)
    y = np.linspace(-60, 60, 13)
    growing = np.broadcast_to((0.2 + hours / 24.0)[:, None, None], (hours.size, y.size, x.size))
    ds = xr.Dataset({"wave_u": (("time", "y", "x"), np.zeros_like(growing)), "wave_v": (("time", "y", "x"), growing.copy())},
                    coords={"time": hours, "x": x, "y": y})
    problem = create_problem([0, 0], [100, 0], field=ds, speed=10.0, alpha=0.9, comfort_model="beam", spacing=10.0,
                             optimiser=OptimiserConfig(rounds=6))
    study = sweep_departure(problem, [0.0, 24.0], seed=0)
    early, late = study.entries
    assert late.departure_offset_hours == 24.0
    assert early.cost["S"] < late.cost["S"]  # waves grow with time: leaving early is better


@pytest.mark.slow
def test_two_host_devices_give_the_same_routes_as_one():
    script = (
        "import numpy as np, jax;"
        "from shiproute_jax import create_problem, OptimiserConfig;"
        "from shiproute_jax.solver import run_batch;"
        "from shiproute_jax.route import densify;"
        "import sys;"
        "n=int(sys.argv[1]);"
        "p=create_problem([0,0],[100,0],wave=[0,1.2],speed=10,alpha=0.9,comfort_model='beam',spacing=10,"
        "optimiser=OptimiserConfig(devices=n,replicas=2,rounds=3,polish=False));"
        "init=[densify(np.array([p.start,p.end]),10,p.geometry_object)];"
        "out=run_batch(p,init,[0.7,0.9]);"
        "print(len(jax.devices()), repr(np.concatenate(out.points).tolist()))"
    )
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", SHIPROUTE_CACHE="off")
    runs = [subprocess.run([sys.executable, "-c", script, n], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
            for n in ("1", "2")]
    (dev1, one), (dev2, two) = (r.stdout.strip().split(" ", 1) for r in runs)
    assert dev1 == dev2 == "2"
    np.testing.assert_allclose(np.array(eval(one)), np.array(eval(two)), atol=1e-3)
