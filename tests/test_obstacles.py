"""Obstacles in the solver: ports on land, exact validation, sheltered water."""

import numpy as np
import pytest
import xarray as xr
from shapely.geometry import LineString, Point, box

from shiproute_jax import OptimiserConfig, ShiprouteError, create_problem, solve
from shiproute_jax.geography.obstacles import route_clear_exact, segment_crossings
from shiproute_jax.geography.visibility import visibility_shortest_path

QUICK = OptimiserConfig(rounds=8, replicas=1, temperatures=6, bypass_families=4)


def test_start_on_land_is_refused_with_the_distance_to_water():
    island = box(-5, -5, 5, 5)
    with pytest.raises(ShiprouteError) as error:
        create_problem([0.0, 1.0], [100.0, 0.0], wave=[0, 1], obstacles=[island])
    message = str(error.value)
    assert "start" in message and "4.000 nm" in message and "snap" in message and "\n" not in message


def test_snap_moves_a_port_to_open_water_and_reports_it():
    coast = box(90, -10, 110, 10)
    problem = create_problem([0.0, 0.0], [91.0, 0.0], wave=[0, 1], obstacles=[coast], snap=True)
    assert not coast.contains(Point(problem.end))
    (snapped,) = problem.snapped
    assert snapped["point"] == "end" and snapped["moved_nm"] == pytest.approx(1.05, abs=1e-6)
    np.testing.assert_allclose(problem.end, [89.95, 0.0], atol=1e-6)


def test_clearance_grows_obstacles():
    problem = create_problem([0.0, 0.0], [100.0, 0.0], wave=[0, 1], obstacles=[box(40, 3, 60, 10)], clearance=4.0)
    assert not route_clear_exact(problem, np.array([[0.0, 0.0], [100.0, 0.0]]))  # 3 nm < 4 nm clearance
    assert segment_crossings(problem, np.array([[0.0, -2.0], [100.0, -2.0]])) == []


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_shortest_path_among_islands_at_alpha_one():
    islands = [box(30, -8, 40, 5), box(60, -3, 68, 10)]
    problem = create_problem(
        [0, 0], [100, 0], wave=[0, 0], speed=10, alpha=1.0, spacing=5.0, obstacles=islands, optimiser=QUICK
    )
    result = solve(problem, seed=0)
    _, exact = visibility_shortest_path(problem.start, problem.end, problem.obstacles)
    families = [f for f in result.families if f["origin"] == "family"]
    corridors = [f for f in result.families if f["origin"] == "corridor"]
    assert result.feasible and len(families) == 4 and 1 <= len(corridors) <= QUICK.corridors
    assert result.cost["length_nm"] == pytest.approx(exact, rel=1e-3)
    assert result.cost["length_nm"] >= exact * (1 - 1e-9)
    line = LineString(result.route)
    assert all(not line.crosses(i) and not line.within(i) for i in islands)


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_comfort_makes_the_longer_sheltered_side_the_optimum():
    island = box(42, -18, 58, 6)  # the south side is the longer way round
    x = np.arange(-10.0, 111.0, 2.0)
    y = np.arange(-40.0, 41.0, 2.0)
    exposed = (y[:, None] > 0) & (x[None, :] > 30) & (x[None, :] < 70)
    hs = np.where(exposed, 1.0, 0.4)
    ds = xr.Dataset({"wave_u": (("y", "x"), np.zeros_like(hs)), "wave_v": (("y", "x"), hs)}, coords={"x": x, "y": y})
    problem = create_problem(
        [0, 0],
        [100, 0],
        field=ds,
        speed=10,
        alpha=0.5,
        comfort_model="beam",
        spacing=5.0,
        obstacles=[island],
        optimiser=QUICK,
    )
    result = solve(problem, seed=0)
    north = next(f for f in result.families if f["name"].startswith("L"))
    south = next(f for f in result.families if f["name"].startswith("R"))
    assert result.feasible and south["S"] < north["S"]
    assert result.cost["S"] <= south["S"] + 1e-9
    assert np.min(result.route[:, 1]) < -18  # it really went round the south
    assert route_clear_exact(problem, result.route)


@pytest.mark.slow
def test_demo_route_crosses_no_land_of_the_shipped_coastline(tmp_path):
    import json

    import shapely

    from shiproute_jax.cli import main
    from shiproute_jax.io.coastline import load_builtin

    out = tmp_path / "demo.json"
    assert main(["demo", "--out", str(out), "-q"]) == 0
    result = json.loads(out.read_text())
    assert result["feasible"] and result["initial_routes"] >= 2
    route = np.array(result["route"])
    land = shapely.union_all(load_builtin("aegean"))
    for a, b in zip(route[:-1], route[1:]):
        assert not shapely.relate_pattern(LineString([a, b]), land, "T********")
    # Thessaloniki and Agios Nikolaos lie on GSHHS-h land: both were snapped.
    assert {s["point"] for s in result["snapped"]} == {"start", "end"}


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_fig2_small_obstacle_traps_one_route_and_the_families_find_the_shorter_side():
    obstacle = box(45, -3, 52, 6)  # its south side is the shorter way round
    problem = create_problem(
        [0, 0], [100, 0], wave=[0, 0], speed=10, alpha=1.0, spacing=5.0, obstacles=[obstacle], optimiser=QUICK
    )
    _, exact = visibility_shortest_path(problem.start, problem.end, problem.obstacles)
    trapped = solve(problem.replace(families=(("north", np.array([[0, 0], [48, 25], [100, 0]])),)), seed=0)
    assert trapped.feasible and np.min(trapped.route[1:-1, 1]) > 0  # stays on the side it started
    assert trapped.cost["length_nm"] > exact * 1.004
    full = solve(problem.replace(optimiser=QUICK.replace(corridors=0)), seed=0)
    assert full.initial_routes == 2 and full.cost["length_nm"] == pytest.approx(exact, rel=1e-3)
    assert np.max(full.route[:, 1]) <= 1e-9  # the south side
