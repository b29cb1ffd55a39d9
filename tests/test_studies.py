"""Batch studies and device sharding."""

import os
import pathlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from benchmarks.baselines.reference_cost import closed_form_beam
from shiproute_jax import OptimiserConfig, create_problem
from shiproute_jax.studies import sweep_alpha, sweep_departure

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_alpha_sweep_reaches_every_closed_form_and_traces_a_pareto_front():
    problem = create_problem(
        [0, 0],
        [100, 0],
        wave=[0.0, 1.2],
        speed=10.0,
        alpha=0.5,
        comfort_model="beam",
        spacing=5.0,
        optimiser=OptimiserConfig(rounds=16),
    )
    alphas = [0.6, 0.75, 0.88]
    study = sweep_alpha(problem, alphas, seed=0)
    assert [e.alpha for e in study.entries] == alphas
    for entry in study.entries:
        _, s_star = closed_form_beam(100.0, entry.alpha, 10.0, 1.2)
        assert entry.feasible and entry.cost["S"] == pytest.approx(s_star, rel=3e-3)
    front = study.pareto()
    # More weight on time: shorter voyages, less comfort.
    assert np.all(np.diff(front[:, 0]) < 0) and np.all(np.diff(front[:, 1]) > 0)


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_departure_sweep_in_a_time_dependent_field():
    import xarray as xr

    hours = np.arange(0.0, 49.0, 6.0)
    x = np.linspace(-10, 110, 13)
    y = np.linspace(-60, 60, 13)
    growing = np.broadcast_to((0.2 + hours / 24.0)[:, None, None], (hours.size, y.size, x.size))
    ds = xr.Dataset(
        {"wave_u": (("time", "y", "x"), np.zeros_like(growing)), "wave_v": (("time", "y", "x"), growing.copy())},
        coords={"time": hours, "x": x, "y": y},
    )
    problem = create_problem(
        [0, 0],
        [100, 0],
        field=ds,
        speed=10.0,
        alpha=0.9,
        comfort_model="beam",
        spacing=10.0,
        optimiser=OptimiserConfig(rounds=6),
    )
    study = sweep_departure(problem, [0.0, 24.0], seed=0)
    early, late = study.entries
    assert late.departure_offset_hours == 24.0
    assert early.cost["S"] < late.cost["S"]  # waves grow with time: leaving early is better


@pytest.mark.slow
def test_two_host_devices_give_the_same_routes_as_one():
    # One round draws the same streams whatever the layout, so the routes agree
    # exactly. Over many rounds XLA's per-device programs (other batch shapes,
    # other vector remainders in log/exp) may round differently and a
    # Metropolis decision can flip, so a full run is compared by its costs.
    script = textwrap.dedent("""
        import sys
        import jax
        import numpy as np
        from shiproute_jax import OptimiserConfig, create_problem
        from shiproute_jax.kernel.route import densify
        from shiproute_jax.annealing import run_batch
        n = int(sys.argv[1])
        out = []
        for rounds, refine in ((1, 0), (4, 4)):
            config = OptimiserConfig(devices=n, replicas=2, rounds=rounds, refine_rounds=refine, polish=False)
            p = create_problem([0, 0], [100, 0], wave=[0, 1.2], speed=10, alpha=0.9, comfort_model="beam",
                               spacing=10, optimiser=config)
            init = [densify(np.array([p.start, p.end]), 10, p.geometry_object)]
            res = run_batch(p, init, [0.7, 0.9])
            out.append([np.concatenate(res.points).tolist(), np.asarray(res.energies).tolist()])
        print(len(jax.devices()), repr(out))
    """)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", SHIPROUTE_CACHE="off")
    runs = [
        subprocess.run([sys.executable, "-c", script, n], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
        for n in ("1", "2")
    ]
    (dev1, one), (dev2, two) = (r.stdout.strip().split(" ", 1) for r in runs)
    assert dev1 == dev2 == "2"
    (short1, full1), (short2, full2) = eval(one), eval(two)
    np.testing.assert_allclose(np.array(short1[0]), np.array(short2[0]), atol=1e-4)
    np.testing.assert_allclose(np.array(full1[1]), np.array(full2[1]), rtol=2e-3)


def _quick_beam_problem():
    """The beam case with a short budget: a study of a few alphas in seconds."""
    return create_problem(
        [0, 0],
        [100, 0],
        wave=[0.0, 1.2],
        speed=10.0,
        alpha=0.8,
        comfort_model="beam",
        spacing=10.0,
        optimiser=OptimiserConfig(rounds=8, refine_rounds=1, steps_per_round=10, polish_steps=10),
    )


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_study_larger_than_its_memory_limit_runs_in_chunks_with_the_same_results():
    from shiproute_jax.batch import working_capacity
    from shiproute_jax.memory import study_memory_bytes
    from shiproute_jax.studies import chunk_size, run_study

    problem = _quick_beam_problem()
    alphas = [0.6, 0.75, 0.88]
    whole = run_study(problem, alphas=alphas, seed=0)
    initial = [np.array([[0.0, 0.0], [100.0, 0.0]])]
    capacity = working_capacity(problem, [11])
    limit = study_memory_bytes(problem, 2, capacity)  # room for two problems at once
    assert chunk_size(problem, [np.zeros((11, 2))], 3, limit) == 2
    assert chunk_size(problem, initial, 3, None) == 3
    chunked = run_study(problem, alphas=alphas, seed=0, memory_limit=limit)
    assert whole.chunks == 1 and chunked.chunks == 2
    assert [e.alpha for e in chunked.entries] == alphas
    for a, b in zip(whole.entries, chunked.entries):
        # The same streams and per-problem budgets: chunks change only XLA's batch shapes.
        assert b.cost["S"] == pytest.approx(a.cost["S"], rel=1e-4)
        assert b.converged_round == a.converged_round
    with pytest.raises(ValueError, match="memory estimate .* above the limit of"):
        run_study(problem, alphas=alphas, seed=0, memory_limit=limit // 4)


def test_study_axes_are_checked_before_any_work():
    from shiproute_jax.errors import ShiprouteError
    from shiproute_jax.studies import run_study

    problem = create_problem([0, 0], [100, 0], wave=[0.0, 1.2], speed=10.0, comfort_model="beam", spacing=10.0)
    with pytest.raises(ShiprouteError, match="alpha axis is empty"):
        run_study(problem, alphas=[])
    with pytest.raises(ShiprouteError, match="alpha 0.5 is given twice"):
        run_study(problem, alphas=[0.5, 0.7, 0.5])
    with pytest.raises(ShiprouteError, match="departure 3.0 is given twice"):
        run_study(problem, departure_hours=[3, 3.0])


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_a_stuck_entry_borrows_its_neighbours_route_and_says_so():
    """An entry far above its neighbours (a stuck chain) is repaired by re-pricing their routes at its alpha."""
    from dataclasses import replace

    from shiproute_jax.evaluation import evaluate_exact
    from shiproute_jax.neighbours import borrow_from_neighbours

    problem = _quick_beam_problem()
    alphas = [0.74, 0.75, 0.76]
    study = sweep_alpha(problem, alphas, seed=0)
    entries = list(study.entries)
    good = [e.cost["S"] for e in entries]
    # The middle entry as a stuck chain would leave it: a detour north and back.
    detour = np.array([[0.0, 0.0], [20.0, 15.0], [40.0, 15.0], [60.0, 0.0], [80.0, 0.0], [100.0, 0.0]])
    cost = evaluate_exact(problem, detour, alpha=0.75)
    assert cost.S > 1.05 * good[1]
    entries[1] = replace(entries[1], route=cost.route, cost=cost.cost_dict(), feasible=cost.feasible, family="stuck")
    combos = [(a, problem.departure_offset_hours, 0, None) for a in alphas]
    borrow_from_neighbours(problem, entries, combos, (3, 1, 1, 1))
    repaired = entries[1]
    assert repaired.borrowed_from in (0, 2) and repaired.family != "stuck"
    assert repaired.cost["S"] == pytest.approx(
        evaluate_exact(problem, entries[repaired.borrowed_from].route, alpha=0.75).S, rel=1e-12
    )
    # The neighbours' optimum at alpha 0.75 is within a fraction of a percent of its own closed form.
    assert repaired.cost["S"] == pytest.approx(closed_form_beam(100.0, 0.75, 10.0, 1.2)[1], rel=5e-3)
    assert repaired.to_json()["borrowed_from"] == repaired.borrowed_from


@pytest.mark.slow  # about 30 s on 2 cores: CI runs it
def test_a_study_with_land_polishes_each_problems_best_against_the_exact_coast():
    from shapely.geometry import box

    from shiproute_jax.evaluation import evaluate_exact
    from shiproute_jax.geography.obstacles import route_clear_exact
    from shiproute_jax.studies import run_study

    quick = OptimiserConfig(rounds=4, replicas=1, temperatures=4, steps_per_round=10, refine_rounds=1, corridors=2)
    problem = create_problem(
        [0, 0], [100, 0], wave=(0.0, 2.0), speed=10, spacing=5.0, obstacles=[box(42, -18, 58, 6)], optimiser=quick
    )
    alphas = [0.4, 0.8]
    raw = run_study(problem, alphas=alphas, seed=0, finish=False)
    finished = run_study(problem, alphas=alphas, seed=0)
    gains = []
    for a, b in zip(raw.entries, finished.entries):
        assert b.feasible and route_clear_exact(problem, b.route)
        assert b.cost["S"] <= a.cost["S"] * (1 + 1e-12)
        assert b.cost["S"] == pytest.approx(evaluate_exact(problem, b.route, alpha=b.alpha).S, rel=1e-12)
        gains.append(1 - b.cost["S"] / a.cost["S"])
    assert max(gains) > 1e-5  # the kernel's conservative land test left room along the coast


@pytest.mark.slow  # about 2 min on 2 cores: CI runs it
def test_a_study_of_the_demo_at_one_alpha_finishes_as_well_as_solve():
    # At alpha 0.3 solve's best is its first lattice corridor polished as it
    # is (S 33.14); its annealed best settles in a dearer basin (34.3 before
    # polishing). A study must search its corridors at its own alpha and
    # polish initial routes as well as annealed ones to find it.
    from shiproute_jax.io.shipped import demo_scenario_path
    from shiproute_jax.loading import load_problem
    from shiproute_jax.solver import solve
    from shiproute_jax.studies import run_study

    problem = load_problem(demo_scenario_path())
    alone = solve(problem.replace(alpha=0.3), seed=0)
    (entry,) = run_study(problem, alphas=[0.3], seed=0).entries
    assert entry.feasible and entry.family.startswith("corridor")
    assert entry.cost["S"] <= alone.cost["S"] * (1 + 1e-3)
