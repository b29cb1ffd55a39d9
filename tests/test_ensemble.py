"""Forecast ensembles: the expected and the worst-case cost over members.

References are independent of the kernel: the closed form of SPEC section 4
(a uniform beam sea of several heights is, in expectation, one sea of the
mean squared height), the NumPy reference evaluator run member by member,
and a linear programme over direction mixtures for the worst case.
"""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

from benchmarks.baselines.reference_cost import closed_form_beam, route_cost
from benchmarks.common import reference_problem
from shiproute_jax import OptimiserConfig, ShiprouteError, create_problem, load_problem
from shiproute_jax.evaluation import evaluate, evaluate_exact
from shiproute_jax.kernel.moves import Context, make_chain, shift_deltas
from shiproute_jax.solver import solve
from shiproute_jax.studies import sweep_members

HEIGHTS = (0.6, 1.2, 1.8)


def beam_members(heights=HEIGHTS, directions=None):
    """A steady, uniform ensemble: member m has waves of height heights[m] towards directions[m] (deg from east)."""
    x = np.linspace(-60.0, 160.0, 6)
    y = np.linspace(-120.0, 120.0, 7)
    directions = [90.0] * len(heights) if directions is None else directions
    ds = xr.Dataset(
        {
            "wave_u": (
                ("member", "y", "x"),
                np.stack([np.full((y.size, x.size), h * np.cos(np.radians(d))) for h, d in zip(heights, directions)]),
            ),
            "wave_v": (
                ("member", "y", "x"),
                np.stack([np.full((y.size, x.size), h * np.sin(np.radians(d))) for h, d in zip(heights, directions)]),
            ),
        },
        coords={"member": np.arange(len(heights)), "x": x, "y": y},
    )
    return ds


def varying_members(members=3, seed=0):
    """A time-dependent ensemble with waves and wind that differ from member to member."""
    rng = np.random.default_rng(seed)
    hours = np.array([0.0, 6.0, 12.0, 24.0])
    x = np.linspace(-10.0, 110.0, 9)
    y = np.linspace(-40.0, 40.0, 7)
    shape = (members, hours.size, y.size, x.size)
    data = {
        name: (("member", "time", "y", "x"), rng.normal(0.0, 1.0, shape))
        for name in ("wave_u", "wave_v", "wind_u", "wind_v")
    }
    return xr.Dataset(data, coords={"member": np.arange(members), "time": hours, "x": x, "y": y})


QUICK = OptimiserConfig(rounds=10, temperatures=6, replicas=1, steps_per_round=30)


def test_a_field_with_members_loads_as_an_expected_cost_ensemble():
    problem = create_problem([0, 0], [100, 0], field=beam_members(), alpha=0.9, speed=10.0)
    assert problem.ensemble == "mean" and problem.members == 3
    np.testing.assert_allclose(problem.weights(), [1 / 3] * 3)
    assert problem.kernel_field().values.shape == (3, 1, 7, 6, 2)
    single = problem.with_ensemble(2)
    assert single.members == 1 and single.ensemble is None
    np.testing.assert_allclose(single.field.values[..., 1], 1.8)


@pytest.mark.parametrize("mode", ["mean", "worst"])
def test_ensemble_cost_matches_the_reference_evaluator_member_by_member(mode):
    weights = [0.5, 0.3, 0.2]
    problem = create_problem(
        [0, 0],
        [100, 0],
        field=varying_members(),
        alpha=0.6,
        speed=10.0,
        Zw=[[1.0, 0.2], [0.0, 0.8]],
        Zv=[[0.05, 0.0], [0.01, 0.04]],
        comfort_model="linear",
        ensemble=mode,
        member_weights=weights,
    )
    rng = np.random.default_rng(1)
    route = np.column_stack([np.linspace(0, 100, 12), np.r_[0.0, rng.uniform(-20, 20, 10), 0.0]])
    cost = evaluate_exact(problem, route)
    member_S = [route_cost(reference_problem(problem.with_ensemble(m)), route)["S"] for m in range(3)]
    np.testing.assert_allclose(cost.member_S, member_S, rtol=1e-9)
    expected = np.dot(weights, member_S) if mode == "mean" else max(member_S)
    assert cost.S == pytest.approx(expected, rel=1e-9)
    assert cost.S == pytest.approx(problem.alpha * cost.T + (1 - problem.alpha) * cost.C, rel=1e-9)
    assert cost.leg_cost.sum() == pytest.approx(cost.S, rel=1e-9)
    assert evaluate(problem, route)["member_S"] == pytest.approx(member_S, rel=1e-9)


def test_zero_weight_members_do_not_count_in_the_worst_case():
    problem = create_problem(
        [0, 0], [100, 0], field=beam_members(), alpha=0.9, speed=10.0, ensemble="worst", member_weights=[1.0, 1.0, 0.0]
    )
    route = np.array([[0.0, 0.0], [50.0, 10.0], [100.0, 0.0]])
    cost = evaluate_exact(problem, route)
    assert cost.S == pytest.approx(cost.member_S[1], rel=1e-12) and cost.member_S[2] > cost.S


@pytest.mark.parametrize("mode", ["mean", "worst"])
@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_sweep_delta_of_one_shift_is_the_exact_change_of_the_combined_cost(mode):
    """In a steady field, moving one waypoint changes the combined cost by exactly the kernel's delta."""
    problem = create_problem(
        [0, 0], [100, 0], field=beam_members(directions=[90.0, 60.0, 130.0]), alpha=0.7, speed=10.0, ensemble=mode
    )
    model = problem.cost_model()
    field = problem.kernel_field().astype(jnp.float32)
    from shiproute_jax.kernel.land import empty_land

    land = type(empty_land())(*(jnp.asarray(np.asarray(a), jnp.float32) for a in empty_land()))
    params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float32), problem.cost_params())
    context = Context(params=params, field=field, land=land)
    rng = np.random.default_rng(2)
    points = np.column_stack([np.linspace(0, 100, 11), np.r_[0.0, rng.uniform(-8, 8, 9), 0.0]])
    padded = jnp.asarray(np.vstack([points, np.repeat(points[-1:], 5, 0)]), jnp.float32)
    count = jnp.int32(11)
    chain = make_chain(padded, count, context, model, False)
    proposal = padded + jnp.asarray(rng.normal(0, 1.5, padded.shape), jnp.float32)
    delta = np.asarray(shift_deltas(chain, proposal, context, model, False).delta)
    for k in range(1, 10):
        moved = make_chain(padded.at[k].set(proposal[k]), count, context, model, False)
        assert delta[k] == pytest.approx(float(moved.energy - chain.energy), abs=2e-4)


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_expected_cost_optimum_is_the_closed_form_of_the_mean_squared_sea():
    problem = create_problem(
        [0, 0], [100, 0], field=beam_members(), alpha=0.9, speed=10.0, spacing=5.0, optimiser=QUICK
    )
    result = solve(problem, seed=0)
    z_rms = float(np.sqrt(np.mean(np.square(HEIGHTS))))
    _, s_star = closed_form_beam(100.0, 0.9, 10.0, z_rms)
    assert result.feasible and result.cost["S"] == pytest.approx(s_star, rel=3e-3)
    assert result.cost["S"] >= s_star * (1 - 1e-6)
    assert result.to_json()["ensemble"]["mode"] == "mean"


def _worst_case_lp(alpha, u, L, members, n_directions=721):
    """min over direction mixtures of alpha T + (1-alpha) max_m C_m (a linear programme, uniform beam members)."""
    from scipy.optimize import linprog

    theta = np.linspace(-np.pi / 2, np.pi / 2, n_directions)
    t = np.stack([np.cos(theta), np.sin(theta)], 1)
    # Variables: length along each direction, then the epigraph s of the worst comfort.
    comfort = np.stack([np.square(z[0] * t[:, 1] - z[1] * t[:, 0]) for z in members])
    c = np.r_[np.full(n_directions, alpha / u), 1 - alpha]
    a_ub = np.hstack([comfort, -np.ones((len(members), 1))])
    a_eq = np.vstack([np.r_[t[:, 0], 0.0], np.r_[t[:, 1], 0.0]])
    res = linprog(
        c, A_ub=a_ub, b_ub=np.zeros(len(members)), A_eq=a_eq, b_eq=[L, 0.0], bounds=[(0, None)] * (n_directions + 1)
    )
    assert res.status == 0
    return res.fun


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_worst_case_optimum_matches_a_linear_programme_and_beats_every_single_member_route():
    heights, directions = (1.2, 1.2), (90.0, 45.0)
    members = [h * np.array([np.cos(np.radians(d)), np.sin(np.radians(d))]) for h, d in zip(heights, directions)]
    problem = create_problem(
        [0, 0],
        [100, 0],
        field=beam_members(heights, directions),
        alpha=0.85,
        speed=10.0,
        spacing=5.0,
        ensemble="worst",
        optimiser=QUICK,
    )
    result = solve(problem, seed=0)
    lp = _worst_case_lp(0.85, 10.0, 100.0, members)
    assert result.feasible and result.cost["S"] == pytest.approx(lp, rel=3e-3)
    assert result.cost["S"] >= lp * (1 - 1e-3)  # the LP is a lower bound up to its direction grid
    # The minimax route is not the optimum of either member alone: each of those does worse in the worst case.
    study = sweep_members(problem, seed=0)
    assert [e.member for e in study.entries] == [0, 1]
    for entry in study.entries:
        worst_of_member_route = evaluate_exact(problem, entry.route).S
        assert worst_of_member_route > result.cost["S"] * (1 + 1e-3)
        own = closed_form_beam(100.0, 0.85, 10.0, 1.2)[1] if entry.member == 0 else None
        if own is not None:
            assert entry.cost["S"] == pytest.approx(own, rel=3e-3)
        assert entry.member_S[entry.member] == pytest.approx(entry.cost["S"], rel=1e-9)


def test_bad_ensemble_requests_are_refused_with_the_value():
    with pytest.raises(ShiprouteError, match="member 5 does not exist"):
        create_problem([0, 0], [100, 0], field=beam_members(), ensemble=5)
    with pytest.raises(ShiprouteError, match="'median'"):
        create_problem([0, 0], [100, 0], field=beam_members(), ensemble="median")
    with pytest.raises(ShiprouteError, match=r"member \(or number\) dimension"):
        create_problem([0, 0], [100, 0], wave=[0.0, 1.0], ensemble="worst")
    with pytest.raises(ShiprouteError, match="3 non-negative numbers"):
        create_problem([0, 0], [100, 0], field=beam_members(), member_weights=[1.0, -1.0, 0.5])


def _scenario(tmp_path, extra=""):
    beam_members().to_netcdf(tmp_path / "ens.nc")
    text = f"""
geometry = "plane"
start = [0.0, 0.0]
end = [100.0, 0.0]
speed = 10.0
alpha = 0.9
[comfort]
model = "beam"
[field]
file = "ens.nc"
{extra}
[waypoints]
spacing = 10.0
[optimiser]
rounds = 4
temperatures = 4
replicas = 1
steps_per_round = 10
"""
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_scenario_keys_choose_the_ensemble_objective(tmp_path):
    assert load_problem(_scenario(tmp_path)).ensemble == "mean"
    worst = load_problem(_scenario(tmp_path, 'ensemble = "worst"\nmember_weights = [1, 1, 0]'))
    assert worst.ensemble == "worst"
    np.testing.assert_allclose(worst.weights(), [0.5, 0.5, 0.0])
    assert load_problem(_scenario(tmp_path, "ensemble = 1")).members == 1
    with pytest.raises(ShiprouteError, match="field.ensemble"):
        load_problem(_scenario(tmp_path, 'ensemble = "max"'))
    with pytest.raises(ShiprouteError, match="field.member_weights"):
        load_problem(_scenario(tmp_path, "member_weights = [1, true]"))


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_cli_reports_the_members_and_sweeps_them(tmp_path):
    scenario = _scenario(tmp_path, 'ensemble = "worst"')
    out = tmp_path / "r.json"
    cmd = [sys.executable, "-m", "shiproute_jax.cli"]
    env = {"SHIPROUTE_CACHE": "off", "PATH": "/usr/bin:/bin"}
    proc = subprocess.run(
        cmd + ["solve", str(scenario), "--out", str(out), "-q"], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["ensemble"]["mode"] == "worst" and len(result["ensemble"]["member_S"]) == 3
    assert result["cost"]["S"] == pytest.approx(max(result["ensemble"]["member_S"]), rel=1e-9)
    sweep = tmp_path / "m.json"
    proc = subprocess.run(
        cmd + ["sweep", str(scenario), "--members", "0,2", "--out", str(sweep), "-q"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    entries = json.loads(sweep.read_text())["results"]
    assert [e["member"] for e in entries] == [0, 2]
    assert entries[0]["cost"]["S"] < entries[1]["cost"]["S"]  # calmer member, cheaper voyage
    proc = subprocess.run(
        cmd + ["sweep", str(scenario), "--members", "7", "--out", str(sweep)], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 2 and "member 7 does not exist" in proc.stderr and "Traceback" not in proc.stderr
