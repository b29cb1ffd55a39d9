"""Figures: every plotting function runs headless (Agg) and writes a non-empty PNG."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402
from builders import make_diagnostics  # noqa: E402
from shapely.geometry import Polygon  # noqa: E402

from shiproute_jax import plotting  # noqa: E402
from shiproute_jax.errors import ShiprouteError  # noqa: E402
from shiproute_jax.loading import create_problem  # noqa: E402
from shiproute_jax.results import Result  # noqa: E402

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def make_result(route, initial=None, alpha=0.5) -> Result:
    route = np.asarray(route, dtype=np.float64)
    lengths = np.hypot(*np.diff(route, axis=0).T)  # plausible numbers are enough here
    hours = lengths / 10.0
    leg_cost = alpha * hours + (1 - alpha) * 0.05 * lengths * np.linspace(0.5, 1.5, lengths.size)
    initial = initial if initial is not None else [np.array([route[0], route[-1]])]
    return Result(
        route=route,
        eta_hours=np.concatenate([[0.0], np.cumsum(hours)]),
        cost={"S": float(leg_cost.sum()), "T": float(hours.sum()), "C": 1.23, "length_nm": float(lengths.sum())},
        feasible=True,
        initial_routes=len(initial),
        evaluations=10,
        wall_seconds=0.1,
        seed=0,
        leg_length_nm=lengths,
        leg_cost=leg_cost,
        families=[{"name": "direct", "S": 1.0, "feasible": True, "initial_S": 1.0}],
        best_family="direct",
        diagnostics=make_diagnostics(rounds=4, problems=3, levels=5, seed=1),
        initial_polylines=initial,
        alpha=alpha,
    )


def check_png(path):
    data = path.read_bytes()
    assert len(data) > 1000
    assert data.startswith(PNG_MAGIC)


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def plane():
    problem = create_problem([0, 0], [100, 0], wave=[0, 2])
    x = np.linspace(0, 100, 11)
    route = np.stack([x, 8 * np.sin(np.pi * x / 100)], -1)
    initial = [np.array([[0.0, 0.0], [100.0, 0.0]]), np.array([[0.0, 0.0], [50.0, -20.0], [100.0, 0.0]])]
    return problem, make_result(route, initial)


LON = np.arange(22.0, 26.01, 0.25)
LAT = np.arange(35.0, 41.01, 0.25)
SPHERE_ROUTE = np.array([[23.0, 40.0], [23.3, 39.0], [23.6, 38.0], [24.8, 36.8], [25.5, 35.5]])


@pytest.fixture(scope="module")
def sphere():
    hours = np.array([0.0, 12.0, 24.0])
    ly, lx = np.meshgrid(LAT, LON, indexing="ij")
    u = np.stack([np.cos(ly) * (1 + t / 12) for t in hours])
    v = np.stack([np.sin(lx) * (1 + t / 12) for t in hours])
    ds = xr.Dataset(
        {"wave_u": (("time", "latitude", "longitude"), u), "wave_v": (("time", "latitude", "longitude"), v)},
        coords={"time": hours, "latitude": LAT, "longitude": LON},
    )
    island = Polygon([(24.0, 37.6), (24.6, 37.8), (24.5, 38.4), (23.9, 38.2)])
    problem = create_problem(SPHERE_ROUTE[0], SPHERE_ROUTE[-1], field=ds, geometry="sphere", obstacles=[island])
    assert problem.obstacles
    return problem, make_result(SPHERE_ROUTE)


def test_field_slab_time_interpolation(sphere):
    problem, _ = sphere
    field = problem.field
    mid = plotting.field_slab(field, 6.0)
    np.testing.assert_allclose(mid, 0.5 * (field.values[0] + field.values[1]))
    np.testing.assert_allclose(plotting.field_slab(field, 1e6), field.values[-1])
    np.testing.assert_allclose(plotting.field_slab(field, -5.0), field.values[0])


def test_plot_map_uniform_field_crops_to_route(plane, tmp_path):
    problem, result = plane
    ax = plotting.plot_map(problem, result)
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert -50 < x0 < 0 and 100 < x1 < 150  # not the 1e7 extent of the uniform field
    assert y0 < -20 and y1 > 8
    assert ax.collections  # the colour mesh and arrows
    assert "S =" in ax.get_title()
    path = tmp_path / "uniform.png"
    plotting.save_figure(ax.figure, path)
    check_png(path)


def test_plot_map_without_result(plane, tmp_path):
    problem, _ = plane
    ax = plotting.plot_map(problem)
    check_png(plotting.save_figure(ax.figure, tmp_path / "bare.png"))


def test_plot_map_sphere_obstacle_and_hours(sphere, tmp_path):
    problem, result = sphere
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    plotting.plot_map(problem, result, ax=axes[0])
    plotting.plot_map(problem, result, ax=axes[1], hours=18.0, families=False)
    assert axes[0].patches  # the obstacle
    assert "18 h" in axes[1].get_title()
    assert axes[0].get_xlabel().startswith("longitude")
    check_png(plotting.save_figure(fig, tmp_path / "sphere.png"))


def test_plot_convergence_and_ladder(plane, tmp_path):
    _, result = plane
    fig = plotting.plot_convergence(result.diagnostics)
    assert len(fig.axes) >= 2
    check_png(plotting.save_figure(fig, tmp_path / "convergence.png"))
    fig, ax = plt.subplots()
    assert plotting.plot_convergence(result.diagnostics, ax=ax) is fig  # one slot split in two
    assert len(fig.axes) == 2
    # With a refinement phase, its history continues each problem's line (dashed).
    import dataclasses

    refined = dataclasses.replace(
        result.diagnostics, refine_energy=result.diagnostics.best_energy[-1:] * np.linspace(1.2, 1.0, 5)[:, None]
    )
    fig = plotting.plot_convergence(refined)
    top = fig.axes[0]
    assert len(top.lines) == 2 * refined.best_energy.shape[1]
    assert top.lines[1].get_xdata()[0] == refined.best_energy.shape[0] - 1 and top.lines[1].get_linestyle() == "--"
    ax = plotting.plot_ladder(result.diagnostics)
    assert ax.get_yscale() == "log"
    check_png(plotting.save_figure(ax.figure, tmp_path / "ladder.png"))


def test_plot_leg_costs(plane, tmp_path):
    _, result = plane
    ax = plotting.plot_leg_costs(result)
    assert len(ax.patches) == len(result.leg_cost)
    assert ax.get_xlim()[1] == pytest.approx(result.leg_length_nm.sum())
    check_png(plotting.save_figure(ax.figure, tmp_path / "legs.png"))


def sweep(problem):
    rows = []
    for alpha in (0.9, 0.1, 0.5):  # unordered on purpose
        route = [[0, 0], [50, 30 * (1 - alpha)], [100, 0]]
        rows.append({"alpha": alpha, "cost": {"T": 10 + 5 * (1 - alpha), "C": 3 * alpha, "S": 1.0}, "route": route})
    return rows


def test_plot_pareto_and_sweep_routes(plane, tmp_path):
    problem, _ = plane
    rows = sweep(problem)
    ax = plotting.plot_pareto(rows)
    line = ax.get_lines()[0]
    np.testing.assert_allclose(line.get_xdata(), [10 + 5 * 0.9, 12.5, 10 + 5 * 0.1])  # alpha order
    assert len(ax.texts) == 3
    check_png(plotting.save_figure(ax.figure, tmp_path / "pareto.png"))
    ax = plotting.plot_sweep_routes(problem, {"results": rows})
    check_png(plotting.save_figure(ax.figure, tmp_path / "sweep.png"))
    check_png(plotting.sweep_plot(problem, rows, tmp_path / "sweep_cli.png"))


def test_result_plot(plane, sphere, tmp_path):
    for name, (problem, result) in (("plane", plane), ("sphere", sphere)):
        path = plotting.result_plot(problem, result, tmp_path / f"{name}.png")
        check_png(path)


def test_save_figure_unwritable(plane, tmp_path):
    _, result = plane
    ax = plotting.plot_leg_costs(result)
    for bad in (tmp_path / "no-such-dir" / "x.png", tmp_path):
        with pytest.raises(ShiprouteError) as info:
            plotting.save_figure(ax.figure, bad)
        assert str(bad) in str(info.value)
        assert len(str(info.value).splitlines()) == 1
    with pytest.raises(ShiprouteError):
        plotting.result_plot(*plane, tmp_path / "no-such-dir" / "x.png")


def _voyage_result(tmp_path):
    """A 100 nm voyage with free speeds, priced exactly (no solve): the speeds slow down half-way."""
    from types import SimpleNamespace

    from shiproute_jax.evaluation import evaluate_exact

    x, y = np.linspace(-10.0, 110.0, 7), np.linspace(-40.0, 40.0, 5)
    field = xr.Dataset(
        {"wave_u": (("y", "x"), np.full((5, 7), -1.5)), "wave_v": (("y", "x"), np.zeros((5, 7)))},
        coords={"x": x, "y": y},
    )
    problem = create_problem(
        [0, 0], [100, 0], field=field, speed=10.0, spacing=10.0, ship={"power": "swopp3", "speed_range": [8.0, 12.0]},
        objective={"energy": 1.0}, arrival=12.0, limits={"max_wave_height": 2.0},
    )  # fmt: skip
    route = np.stack([np.linspace(0.0, 100.0, 11), np.zeros(11)], axis=1)
    speeds = np.array([11.0] * 5 + [9.0] * 5)
    exact = evaluate_exact(problem, route, speeds=speeds)
    cost = {"T": exact.T, "length_nm": exact.length_nm, "energy_MWh": exact.energy_MWh}
    result = SimpleNamespace(route=route, speeds_kn=speeds, eta_hours=exact.eta_hours, cost=cost, exact=exact,
                             arrival_hours=12.0, feasible=exact.feasible, initial_polylines=[], families=[])  # fmt: skip
    return problem, result


def test_speed_map_colours_each_leg_by_its_speed_on_a_scale_of_the_speeds_sailed(tmp_path):
    from matplotlib.collections import LineCollection

    problem, result = _voyage_result(tmp_path)
    ax = plotting.plot_speed_map(problem, result)
    (lines,) = [c for c in ax.collections if isinstance(c, LineCollection) and c.get_array() is not None
                and len(c.get_array()) == 10]  # fmt: skip
    np.testing.assert_allclose(lines.get_array(), result.speeds_kn)
    assert lines.norm.vmin <= 9.0 and lines.norm.vmax >= 11.0 and lines.norm.vmax - lines.norm.vmin < 4.0
    ax.figure.savefig(tmp_path / "speed.png")
    assert (tmp_path / "speed.png").stat().st_size > 1000
    plt.close("all")


def test_voyage_profile_is_in_time_order_and_marks_the_limit_and_the_arrival(tmp_path):
    problem, result = _voyage_result(tmp_path)
    profile = plotting.voyage_profile(result)
    assert np.all(np.diff(profile["hours"]) >= 0) and profile["hours"].size == 10 * problem.samples_per_leg
    np.testing.assert_allclose(profile["wave_height_m"], 1.5)
    speed_ax, power_ax, sea_ax = plotting.plot_voyage_profile(result, problem)
    steps = speed_ax.lines[0].get_ydata()
    assert set(np.round(steps, 6)) == {11.0, 9.0}
    assert any(line.get_ydata()[0] == 2.0 for line in sea_ax.lines)  # the limit
    assert any(line.get_xdata()[0] == 12.0 for line in power_ax.lines)  # the arrival
    assert power_ax.lines[0].get_ydata().max() > power_ax.lines[0].get_ydata().min()  # faster legs need more power
    plt.close("all")
