"""End-to-end quality of `solve` against closed forms and an independent optimum."""

import numpy as np
import pytest
import xarray as xr
from scipy.optimize import minimize

from benchmarks.baselines.reference_cost import ReferenceProblem, closed_form_beam, route_cost
from shiproute_jax import OptimiserConfig, create_problem, evaluate, solve
from shiproute_jax.errors import ShiprouteError


@pytest.mark.parametrize("alpha", [0.85, 0.88])
def test_beam_uniform_field_reaches_the_closed_form(alpha):
    u, hs, length = 10.0, 1.2, 100.0
    c_star, s_star = closed_form_beam(length, alpha, u, hs)
    assert 0.6 <= c_star <= 0.85
    problem = create_problem(
        [0, 0], [length, 0], wave=[0.0, hs], speed=u, alpha=alpha, comfort_model="beam", spacing=5.0
    )
    result = solve(problem, seed=0)
    assert result.feasible
    assert result.cost["S"] == pytest.approx(s_star, rel=3e-3)
    assert result.cost["S"] >= s_star * (1 - 1e-6)  # no route beats the optimum
    np.testing.assert_array_equal(result.route[0], [0, 0])
    np.testing.assert_array_equal(result.route[-1], [length, 0])
    # The optimum holds every leg at |cos theta| = c* to the straight line.
    legs = np.diff(result.route, axis=0)
    cosines = np.abs(legs[:, 0]) / np.hypot(legs[:, 0], legs[:, 1])
    weights = np.hypot(legs[:, 0], legs[:, 1])
    assert np.average(cosines, weights=weights) == pytest.approx(c_star, abs=0.02)


def test_linear_uniform_field_gives_the_straight_line():
    problem = create_problem(
        [0, 0], [100, 0], wave=[0.15, 0.2], speed=10, alpha=0.8, comfort_model="linear", spacing=5.0
    )
    result = solve(problem, seed=0)
    assert result.cost["length_nm"] == pytest.approx(100.0, rel=1e-4)
    assert result.cost["C"] == pytest.approx(0.15 * 100.0, rel=1e-6)  # z . (end - start)
    assert result.warnings == []


def inverted_field(amplitude=0.6):
    """z = (0, +a), (0, -a), (0, +a) over thirds of the voyage (the paper's Fig. 3c)."""
    x = np.arange(-10.0, 111.0, 1.0)
    y = np.arange(-60.0, 61.0, 5.0)
    sign = np.where((x > 100 / 3) & (x < 200 / 3), -1.0, 1.0)
    wave_v = np.broadcast_to(sign[None, :] * amplitude, (y.size, x.size))
    return xr.Dataset(
        {"wave_u": (("y", "x"), np.zeros_like(wave_v)), "wave_v": (("y", "x"), wave_v.copy())},
        coords={"x": x, "y": y},
    )


def _reference_optimum(ds, alpha, u, max_leg, n_interior=24):
    """Fine independent optimum: scipy over all interior waypoint coordinates.

    Legs are held to the same split limit as the solver's (2 L_d): comfort is
    sampled at each leg's start, so unlimited legs would be charged for water
    they never see.
    """
    values = np.stack([ds.wave_u.values, ds.wave_v.values], axis=-1)[None]
    ref = ReferenceProblem(
        geometry="plane",
        start=np.array([0.0, 0.0]),
        end=np.array([100.0, 0.0]),
        speed=u,
        alpha=alpha,
        model="linear",
        Zw=np.eye(2),
        Zv=np.zeros((2, 2)),
        x=ds.x.values,
        y=ds.y.values,
        hours=np.array([0.0]),
        values=values,
    )
    xs = np.linspace(0, 100, n_interior + 2)

    def cost(flat):
        route = np.vstack([[0, 0], flat.reshape(-1, 2), [100, 0]])
        legs = np.hypot(*np.diff(route, axis=0).T)
        return route_cost(ref, route)["S"] + 1e3 * np.sum(np.maximum(legs - max_leg, 0.0) ** 2)

    # L-BFGS-B (finite differences) from a straight and two bowed starts, then Powell from the best:
    # Powell alone from the three starts took six minutes and stopped 8 % above this.
    runs = []
    for shape in (0.0, 1.0, -1.0):
        guess = np.stack([xs[1:-1], shape * 10 * np.sin(np.pi * xs[1:-1] / 100)], axis=1).ravel()
        runs.append(minimize(cost, guess, method="L-BFGS-B", options={"maxiter": 5000, "ftol": 1e-13, "gtol": 1e-9}))
    best = min(runs, key=lambda run: run.fun)
    polished = minimize(cost, best.x, method="Powell", options={"maxiter": 20000, "xtol": 1e-4, "ftol": 1e-10})
    return min(best.fun, polished.fun)


@pytest.mark.slow
def test_inverted_linear_field_matches_a_fine_reference_optimum():
    alpha, u = 0.9, 10.0
    ds = inverted_field()
    problem = create_problem([0, 0], [100, 0], field=ds, speed=u, alpha=alpha, comfort_model="linear", spacing=4.0)
    result = solve(problem, seed=0)
    reference = _reference_optimum(ds, alpha, u, max_leg=2 * problem.spacing)
    straight = alpha * 100 / u + (1 - alpha) * 0.0
    assert reference < straight  # the field really bends the route
    assert result.cost["S"] <= reference * (1 + 3e-3) + 1e-9


def test_refinement_optimises_the_reported_route_not_its_long_legged_draft():
    """The first phase lets legs stretch to 3 L_d (so the split rule can fire); the reported route holds
    every leg to 2 L_d, and the refinement phase optimises exactly such routes.

    With one sample per leg the draft's long legs were under-priced and the
    refinement won several percent; with leg quadrature (four pieces per leg)
    a long leg is priced honestly, so the refinement must simply never lose
    and its kernel energy must be the reported cost.
    """
    problem = create_problem(
        [0, 0],
        [100, 0],
        field=inverted_field(),
        speed=10.0,
        alpha=0.9,
        comfort_model="linear",
        spacing=5.0,
        optimiser=OptimiserConfig(rounds=12),
    )
    refined = solve(problem, seed=0)
    draft = solve(problem.replace(optimiser=problem.optimiser.replace(refine_rounds=0)), seed=0)
    assert refined.feasible and draft.feasible
    assert refined.cost["S"] <= draft.cost["S"] * (1 + 1e-4)
    assert max(draft.leg_length_nm) <= 2 * problem.spacing + 1e-6
    assert max(refined.leg_length_nm) <= 2 * problem.spacing + 1e-6
    # The refinement's kernel energy is that of a reportable route: the float64 cost agrees with it.
    assert refined.cost["S"] == pytest.approx(float(refined.diagnostics.refine_energy[-1].min()), rel=2e-3)


def test_evaluate_agrees_with_the_independent_reference_on_a_time_dependent_field():
    x = np.linspace(-5, 105, 23)
    y = np.linspace(-30, 30, 13)
    hours = np.array([0.0, 3.0, 7.0, 12.0, 20.0])
    rng = np.random.default_rng(1)
    shape = (hours.size, y.size, x.size)
    ds = xr.Dataset(
        {name: (("time", "y", "x"), rng.normal(0, 1, shape)) for name in ("wave_u", "wave_v", "wind_u", "wind_v")},
        coords={"time": hours, "x": x, "y": y},
    )
    Zw = np.array([[0.9, 0.2], [-0.1, 0.7]])
    Zv = np.array([[0.05, 0.01], [0.0, 0.03]])
    problem = create_problem([0, 0], [100, 5], field=ds, speed=8.0, alpha=0.4, comfort_model="beam", Zw=Zw, Zv=Zv)
    route = np.column_stack([np.linspace(0, 100, 17), 5 * np.sin(np.linspace(0, 3, 17))])
    route[-1] = [100, 5]
    ours = evaluate(problem, route)
    values = np.stack([ds[v].values for v in ("wave_u", "wave_v", "wind_u", "wind_v")], axis=-1)
    ref = ReferenceProblem(
        geometry="plane",
        start=route[0],
        end=route[-1],
        speed=8.0,
        alpha=0.4,
        model="beam",
        Zw=Zw,
        Zv=Zv,
        x=x,
        y=y,
        hours=hours,
        values=values,
    )
    expected = route_cost(ref, route)
    for key in ("S", "T", "C", "length_nm"):
        assert ours[key] == pytest.approx(expected[key], rel=1e-9)
    assert ours["feasible"] == expected["feasible"]


def test_start_outside_the_field_is_refused():
    problem = create_problem([500, 0], [10, 0], field=inverted_field(), speed=10, alpha=0.5)
    with pytest.raises(ShiprouteError, match="start"):
        solve(problem)


def test_ill_posed_linear_problem_warns():
    problem = create_problem([0, 0], [100, 0], wave=[0.0, 2.0], speed=10, alpha=0.5, comfort_model="linear")
    with pytest.warns(UserWarning, match="unbounded"):
        result = solve(problem, seed=0)
    assert any("unbounded" in w for w in result.warnings)
