"""Reliability: the antimeridian, longitude conventions, the Python API's checks, obstacle messages, ``reasons``.

Each test is a case that once went wrong: a voyage from 179 E to
179 W that went the long way round, a start at -10 refused by a 0..355
field, ``create_problem(spacing=-1)`` accepted, a start on a coastline
reported "0.000 nm" inside it, an infeasible result without a reason.
"""

from __future__ import annotations

import json
import math
import pathlib
import warnings

import numpy as np
import pytest
import xarray as xr
from shapely.geometry import Polygon

from shiproute_jax import OptimiserConfig, create_problem
from shiproute_jax.cli import main
from shiproute_jax.errors import ShiprouteError
from shiproute_jax.evaluation import evaluate_exact
from shiproute_jax.io.longitudes import continuous, is_periodic, reported_longitudes, widen_periodic
from shiproute_jax.kernel.earth import EARTH_RADIUS_NM
from shiproute_jax.kernel.route import straight_route
from shiproute_jax.solver import check_endpoints

# Two degrees of the equator: the short way from 179 E to 179 W.
SHORT_WAY_NM = EARTH_RADIUS_NM * math.radians(2.0)


def global_field(path: pathlib.Path, lons) -> pathlib.Path:
    """A steady global wave field (Hs 1 m, from the north) on longitudes ``lons``, written to ``path``."""
    lat = np.arange(-60.0, 61.0, 5.0)
    hs = np.ones((lat.size, len(lons)))
    xr.Dataset(
        {"VHM0": (("latitude", "longitude"), hs), "VMDR": (("latitude", "longitude"), np.zeros_like(hs))},
        coords={"latitude": lat, "longitude": np.asarray(lons, dtype=float)},
    ).to_netcdf(path)
    return path


@pytest.fixture(scope="module")
def fields(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("longitudes")
    return {
        "inline": None,
        "0..360": global_field(root / "g0360.nc", np.arange(0.0, 360.0, 5.0)),
        "-180..180": global_field(root / "g180.nc", np.arange(-180.0, 180.0, 5.0)),
        "0..355 closed": global_field(root / "g0355.nc", np.arange(0.0, 356.0, 5.0)),
        "-180..180 closed": global_field(root / "g180c.nc", np.arange(-180.0, 181.0, 5.0)),
    }


def sphere_problem(fields, kind, start, end, **options):
    field = fields[kind]
    wave = [0.0, 1.0] if field is None else None
    return create_problem(
        start, end, geometry="sphere", field=None if field is None else str(field), wave=wave, **options
    )


def straight(problem):
    return straight_route(problem.start, problem.end, problem.spacing, problem.geometry_object)


# --------------------------------------------------------------------------
# The antimeridian and longitude conventions (one rule for every check)


@pytest.mark.parametrize("kind", ["inline", "0..360", "-180..180", "0..355 closed", "-180..180 closed"])
@pytest.mark.parametrize(
    "start, end",
    [
        ((179.0, 0.0), (-179.0, 0.0)),
        ((-179.0, 0.0), (179.0, 0.0)),
        ((179.0, 0.0), (181.0, 0.0)),
        ((359.0, 10.0), (1.0, 10.0)),
    ],
)
def test_a_voyage_across_the_antimeridian_takes_the_short_way(fields, kind, start, end):
    problem = sphere_problem(fields, kind, start, end)
    check_endpoints(problem)  # both ends lie inside the (widened) field
    route = straight(problem)
    cost = evaluate_exact(problem, route)
    expected = EARTH_RADIUS_NM * math.radians(2.0) * math.cos(math.radians(start[1]))
    assert cost.length_nm == pytest.approx(expected, rel=2e-3)
    assert cost.feasible, cost.reasons
    reported = problem.reported_route(route)
    assert tuple(reported[0]) == start and tuple(reported[-1]) == end
    low = -180.0 if max(start[0], end[0]) <= 180.0 else 0.0
    assert np.all((reported[:, 0] >= low) & (reported[:, 0] <= low + 360.0))


@pytest.mark.parametrize("kind", ["inline", "0..355 closed", "-180..180"])
def test_a_start_in_either_convention_is_inside_a_global_field(fields, kind):
    problem = sphere_problem(fields, kind, (-10.0, 0.0), (-5.0, 1.0))
    check_endpoints(problem)
    cost = evaluate_exact(problem, straight(problem))
    assert cost.feasible, cost.reasons
    assert np.array_equal(problem.reported_route(straight(problem))[[0, -1]], [[-10.0, 0.0], [-5.0, 1.0]])


def _evaluate_cli(tmp_path, capsys, scenario_lines, route):
    scenario = tmp_path / "s.toml"
    scenario.write_text("\n".join(scenario_lines) + "\n")
    route_file = tmp_path / "r.json"
    route_file.write_text(json.dumps({"route": route}))
    code = main(["evaluate", str(scenario), str(route_file)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize("kind", ["inline", "0..360", "-180..180"])
def test_evaluate_reads_a_route_in_any_convention_the_same_way(fields, kind, tmp_path, capsys):
    field = "wave = [0.0, 1.0]" if fields[kind] is None else f'file = "{fields[kind]}"'
    lines = ['geometry = "sphere"', "start = [10.0, 0.0]", "end = [30.0, 0.0]", "[field]", field]
    outputs = []
    for route in (
        [[10.0, 0.0], [20.0, 1.0], [30.0, 0.0]],
        [[370.0, 0.0], [380.0, 1.0], [390.0, 0.0]],
        [[10.0, 0.0], [-340.0, 1.0], [30.0, 0.0]],
    ):
        code, out, err = _evaluate_cli(tmp_path, capsys, lines, route)
        assert code == 0, err
        outputs.append(json.loads(out))
    assert all(o["feasible"] for o in outputs)
    assert outputs[0]["S"] == pytest.approx(outputs[1]["S"], rel=1e-9) == pytest.approx(outputs[2]["S"], rel=1e-9)


def test_evaluate_across_the_antimeridian_is_the_short_way(fields, tmp_path, capsys):
    lines = [
        'geometry = "sphere"',
        "start = [179.0, 0.0]",
        "end = [-179.0, 0.0]",
        "[field]",
        f'file = "{fields["-180..180"]}"',
    ]
    code, out, err = _evaluate_cli(tmp_path, capsys, lines, [[179.0, 0.0], [180.0, 0.0], [-179.0, 0.0]])
    assert code == 0, err
    assert json.loads(out)["length_nm"] == pytest.approx(SHORT_WAY_NM, rel=1e-6)


def test_a_coastline_in_the_other_convention_still_blocks_the_voyage():
    island = Polygon([(-10.5, -1.0), (-9.5, -1.0), (-9.5, 1.0), (-10.5, 1.0)])  # written in -180..180
    problem = create_problem((348.0, 0.0), (352.0, 0.0), geometry="sphere", wave=[0.0, 1.0], obstacles=[island])
    cost = evaluate_exact(problem, straight(problem))
    assert not cost.clear_of_land
    assert any("meets an obstacle" in reason for reason in cost.reasons)


def test_longitude_helpers():
    assert is_periodic(np.arange(0.0, 360.0, 0.25)) and is_periodic(np.arange(-180.0, 180.1, 5.0))
    assert not is_periodic(np.arange(0.0, 300.0, 5.0)) and not is_periodic(np.array([0.0, 200.0]))
    assert not is_periodic(np.array([-1e7, 1e7]))  # an inline field's axis, wider than the globe
    axis, columns = widen_periodic(np.arange(-180.0, 180.0, 5.0), 170.0, 190.0)
    assert np.all(np.diff(axis) == 5.0) and axis[0] == -180.0 and axis[-1] >= 190.0
    assert np.array_equal((axis - axis[0]) % 360.0, ((np.arange(-180.0, 180.0, 5.0)[columns]) - axis[0]) % 360.0)
    assert np.allclose(continuous([179.0, -179.5, 179.5, 540.0], 0.0), [179.0, 180.5, 179.5, 180.0])
    assert np.array_equal(
        reported_longitudes(np.array([179.0, 180.5, 181.0]), -180.0, [-179.0]), [179.0, -179.5, -179.0]
    )


# --------------------------------------------------------------------------
# The Python API checks its arguments as the scenario file does


GOOD = {"start": (0.0, 0.0), "end": (100.0, 0.0), "wave": (0.0, 1.0)}


@pytest.mark.parametrize(
    "changes, named",
    [
        ({"spacing": -1.0}, "spacing"),
        ({"spacing": 0.0}, "spacing"),
        ({"spacing": float("nan")}, "spacing"),
        ({"spacing": 1e-4, "capacity": 256}, "capacity"),
        ({"capacity": 2}, "capacity"),
        ({"capacity": 10.5}, "capacity"),
        ({"speed": -3.0}, "speed"),
        ({"speed": 1e-300}, "speed"),
        ({"speed": float("inf")}, "speed"),
        ({"speed": "fast"}, "speed"),
        ({"alpha": 1.5}, "alpha"),
        ({"alpha": float("nan")}, "alpha"),
        ({"samples_per_leg": 0}, "samples_per_leg"),
        ({"samples_per_leg": 2.0}, "samples_per_leg"),
        ({"start": ("0", "0")}, "start"),
        ({"end": (100.0, "north")}, "end"),
        ({"end": (0.0, 0.0)}, "same point"),
        ({"geometry": "sphere", "start": (10.0, 100.0), "end": (12.0, 40.0)}, "latitude"),
        ({"geometry": "torus"}, "geometry"),
        ({"comfort_model": "quadratic"}, "comfort_model"),
        ({"clearance": -1.0}, "clearance"),
        ({"wave": (0.0, 1e300)}, "wave"),
        ({"wind": (500.0, 0.0)}, "wind"),
        ({"Zw": [[1.0, 0.0]]}, "Zw"),
        ({"departure": "yesterday"}, "departure"),
        ({"optimiser": {"seed": -1}}, "optimiser.seed"),
        ({"optimiser": {"seed": 2**32}}, "optimiser.seed"),
        ({"optimiser": {"t_hot": 1e-6, "t_cold": 1e-3}}, "t_hot"),
        ({"optimiser": {"move": "foo"}}, "optimiser.move"),
        ({"optimiser": {"rounds": 0}}, "optimiser.rounds"),
        ({"optimiser": {"roundz": 3}}, "roundz"),
        ({"optimiser": "fast"}, "optimiser"),
    ],
)
def test_create_problem_refuses_bad_arguments_naming_them(changes, named):
    with pytest.raises(ShiprouteError) as caught:
        create_problem(**{**GOOD, **changes})
    message = str(caught.value)
    assert isinstance(caught.value, ValueError)
    assert named in message and "\n" not in message, message


@pytest.mark.parametrize(
    "settings, named",
    [
        ({"move": "foo"}, "optimiser.move"),
        ({"seed": -1}, "optimiser.seed"),
        ({"seed": 2**32}, "optimiser.seed"),
        ({"t_hot": 1e-6, "t_cold": 1e-3}, "t_hot"),
        ({"cooling": 0.0}, "optimiser.cooling"),
        ({"replicas": 1.5}, "optimiser.replicas"),
    ],
)
def test_optimiser_config_refuses_bad_settings(settings, named):
    with pytest.raises(ValueError, match=named.replace(".", r"\.")):
        OptimiserConfig(**settings)


def test_create_problem_accepts_what_the_scenario_accepts():
    problem = create_problem(
        **GOOD, speed=12, alpha=1, spacing=5, capacity=64, samples_per_leg=2, optimiser={"seed": 2**32 - 1, "rounds": 3}
    )
    assert (problem.speed, problem.alpha, problem.samples_per_leg, problem.optimiser.seed) == (12.0, 1.0, 2, 2**32 - 1)


# --------------------------------------------------------------------------
# Obstacle messages


RING = Polygon([(-20, -20), (20, -20), (20, 20), (-20, 20)], holes=[[(-5, -5), (5, -5), (5, 5), (-5, 5)]])


def test_a_start_in_a_hole_names_the_obstacle_and_the_reason():
    with pytest.raises(ShiprouteError, match=r"start \(0\.0, 0\.0\) lies in water enclosed by obstacle 1 of 1"):
        create_problem((0.0, 0.0), (50.0, 0.0), wave=(0.0, 1.0), obstacles=[RING])


def test_start_and_end_in_the_same_hole_are_fine():
    problem = create_problem((-2.0, 0.0), (2.0, 0.0), wave=(0.0, 1.0), obstacles=[RING])
    assert evaluate_exact(problem, straight(problem)).feasible


def test_a_start_on_an_edge_says_so(tmp_path):
    path = tmp_path / "square.geojson"
    path.write_text(json.dumps({"type": "Polygon", "coordinates": [[[0, -5], [10, -5], [10, 5], [0, 5], [0, -5]]]}))
    with pytest.raises(ShiprouteError) as caught:
        create_problem((0.0, 0.0), (-50.0, 0.0), wave=(0.0, 1.0), obstacles=str(path))
    message = str(caught.value)
    assert f"on the edge of an obstacle (obstacle 1 of 1 in {path})" in message and "nm away" not in message


def test_a_nan_in_geojson_is_one_clean_error_without_warnings(tmp_path):
    path = tmp_path / "nan.geojson"
    path.write_text('{"type": "Polygon", "coordinates": [[[0, 0], [1, NaN], [1, 1], [0, 0]]]}')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ShiprouteError, match="non-finite"):
            create_problem((-5.0, 0.0), (5.0, 3.0), wave=(0.0, 1.0), obstacles=str(path))


# --------------------------------------------------------------------------
# reasons


def test_evaluate_of_an_infeasible_route_says_why(tmp_path, capsys):
    (tmp_path / "wall.geojson").write_text(
        json.dumps({"type": "Polygon", "coordinates": [[[40, -10], [60, -10], [60, 10], [40, 10], [40, -10]]]})
    )
    lines = [
        "start = [0.0, 0.0]",
        "end = [100.0, 0.0]",
        "[field]",
        "wave = [0.0, 1.0]",
        "[obstacles]",
        'file = "wall.geojson"',
    ]
    code, out, err = _evaluate_cli(tmp_path, capsys, lines, [[0.0, 0.0], [100.0, 0.0]])
    assert code == 0, err
    payload = json.loads(out)
    assert payload["feasible"] is False
    assert payload["reasons"] == ["leg 0 (waypoint 0 to 1) meets an obstacle"]


@pytest.mark.slow
def test_solve_across_the_antimeridian_and_an_infeasible_solve(tmp_path):
    """End to end through the installed command: the short way, then exit 1 with reasons."""
    import subprocess
    import sys

    scenario = tmp_path / "am.toml"
    scenario.write_text(
        'geometry = "sphere"\nstart = [179.0, 0.0]\nend = [-179.0, 0.0]\n[field]\nwave = [1.0, 0.0]\n'
        "[optimiser]\nrounds = 2\nsteps_per_round = 5\n"
    )
    run = subprocess.run(
        [sys.executable, "-m", "shiproute_jax.cli", "solve", str(scenario), "--out", str(tmp_path / "am.json"), "-q"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    result = json.loads((tmp_path / "am.json").read_text())
    assert result["cost"]["length_nm"] == pytest.approx(SHORT_WAY_NM, rel=0.02)
    assert result["route"][0] == [179.0, 0.0] and result["route"][-1] == [-179.0, 0.0]
    assert all(-180.0 <= lon <= 180.0 for lon, _ in result["route"])

    hours = np.array([0.0, 2.0])
    xr.Dataset(
        {"wave_u": (("time", "y", "x"), np.zeros((2, 2, 2))), "wave_v": (("time", "y", "x"), np.ones((2, 2, 2)))},
        coords={"time": hours, "x": [-10.0, 110.0], "y": [-50.0, 50.0]},
    ).to_netcdf(tmp_path / "short.nc")
    late = tmp_path / "late.toml"
    late.write_text(
        'start = [0.0, 0.0]\nend = [100.0, 0.0]\n[field]\nfile = "short.nc"\n[optimiser]\nrounds = 1\nsteps_per_round = 2\n'
    )
    run = subprocess.run(
        [sys.executable, "-m", "shiproute_jax.cli", "solve", str(late), "--out", str(tmp_path / "late.json"), "-q"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 1, run.stderr
    result = json.loads((tmp_path / "late.json").read_text())
    assert result["feasible"] is False and result["reasons"]
    assert any("after the forecast's last step" in reason for reason in result["reasons"])


# --------------------------------------------------------------------------
# Ctrl-C through the console script, at every stage (imports, compilation, annealing)


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.5, 1.5, 4.0, 8.0])
def test_ctrl_c_through_the_shiproute_command_exits_130_and_leaves_the_old_result(tmp_path, delay):
    import os
    import signal
    import subprocess
    import sys
    import time

    command = pathlib.Path(sys.executable).with_name("shiproute")
    if not command.exists():
        pytest.skip("the shiproute console script is not installed next to this Python")
    scenario = tmp_path / "long.toml"
    scenario.write_text(
        "start = [0.0, 0.0]\nend = [100.0, 0.0]\n[field]\nwave = [0.0, 2.0]\n[optimiser]\nrounds = 2000\npatience = 0\n"
    )
    out = tmp_path / "r.json"
    out.write_text("previous result\n")
    proc = subprocess.Popen(
        [str(command), "solve", str(scenario), "--out", str(out), "-q"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, SHIPROUTE_CACHE="off"),
    )
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err == "shiproute: interrupted\n", err
    assert out.read_text() == "previous result\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml", "r.json"]


def test_importing_the_package_or_its_command_line_does_not_load_jax():
    """So that the command's Ctrl-C guard is in place before jax's long import begins."""
    import subprocess
    import sys

    code = (
        "import sys, shiproute_jax, shiproute_jax.cli; assert 'jax' not in sys.modules, 'jax imported'; "
        "shiproute_jax.create_problem; assert 'jax' in sys.modules"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr


# --------------------------------------------------------------------------
# A wall far longer than the voyage: a clear message, not a hang


WALL = Polygon([(49.0, -1e6), (51.0, -1e6), (51.0, 1e6), (49.0, 1e6)])


def test_a_wall_far_longer_than_the_voyage_is_rasterised_near_the_voyage_only():
    import time

    started = time.perf_counter()
    problem = create_problem((0.0, 0.0), (100.0, 0.0), wave=(0.0, 1.0), spacing=5.0, obstacles=[WALL])
    assert time.perf_counter() - started < 60.0
    assert problem.land.distance_nm.size <= 6_000_000
    assert not evaluate_exact(problem, straight(problem)).clear_of_land


def test_a_detour_that_needs_more_waypoints_than_the_capacity_is_refused_naming_the_count():
    from shiproute_jax.problem_checks import routes_within_capacity

    problem = create_problem((0.0, 0.0), (100.0, 0.0), wave=(0.0, 1.0), spacing=5.0, capacity=256)
    round_the_wall = [(0.0, 0.0), (49.0, 1e6), (51.0, 1e6), (100.0, 0.0)]
    with pytest.raises(ShiprouteError) as caught:
        routes_within_capacity(problem, [round_the_wall, [(0.0, 0.0), (49.0, -1e6), (51.0, -1e6), (100.0, 0.0)]])
    message = str(caught.value)
    assert (
        "400,004 waypoints" in message
        and "waypoints.capacity = 256" in message
        and "times the straight line" in message
    )
    assert routes_within_capacity(problem, [round_the_wall, [(0.0, 0.0), (50.0, 30.0), (100.0, 0.0)]]) == [1]


# --------------------------------------------------------------------------
# Batch invariance with land: each problem's land weight is its own


@pytest.mark.slow
def test_a_problem_with_land_alone_equals_it_inside_a_batch_of_another_cost_scale():
    from shiproute_jax.annealing import run_batch
    from shiproute_jax.kernel.route import densify

    island = Polygon([(40.0, -10.0), (60.0, -10.0), (60.0, 10.0), (40.0, 10.0)])
    small = OptimiserConfig(temperatures=4, replicas=1, rounds=3, steps_per_round=5, polish=False, refine_rounds=1)
    problem = create_problem(
        (0.0, 0.0), (100.0, 0.0), wave=(0.0, 6.0), spacing=10.0, obstacles=[island], optimiser=small
    )
    initial = [densify(np.array([(0.0, 0.0), (50.0, 25.0), (100.0, 0.0)]), problem.spacing, problem.geometry_object)]
    # alpha 1: S is the voyage's 12 hours or so; alpha 0: the beam seas' comfort, a hundred times more.
    alone = run_batch(problem, initial, [1.0], seed=5, problem_ids=[1])
    batch = run_batch(problem, initial, [0.0, 1.0], seed=5, problem_ids=[0, 1])
    assert float(batch.energies[0]) > 50.0 * float(batch.energies[1])
    np.testing.assert_allclose(alone.points[0], batch.points[1], rtol=0, atol=1e-5)
    assert float(alone.energies[0]) == pytest.approx(float(batch.energies[1]), rel=1e-6)


# --------------------------------------------------------------------------
# The scenario's [optimiser] table follows OptimiserConfig's declarations


def test_the_scenario_reads_every_optimiser_setting_with_the_configs_ranges():
    from shiproute_jax.config import SETTINGS
    from shiproute_jax.io.scenario import parse_scenario

    base = "start = [0.0, 0.0]\nend = [100.0, 0.0]\n[field]\nwave = [0.0, 1.0]\n[optimiser]\n"
    defaults = "".join(f"{name} = {json.dumps(item.default)}\n" for name, item in SETTINGS.items())
    scenario = parse_scenario(base + defaults)
    assert OptimiserConfig.from_table(scenario.optimiser) == OptimiserConfig()
    for text, named in (
        ("temperatures = 65", "optimiser.temperatures"),
        ("corridors = -1", "optimiser.corridors"),
        ("lattice_nm = -2.0", "optimiser.lattice_nm"),
        ('move = "foo"', "optimiser.move"),
    ):
        with pytest.raises(ShiprouteError, match=named):
            parse_scenario(base + text + "\n")


def test_a_route_whose_chains_cannot_fit_in_memory_is_refused_before_solving():
    from shiproute_jax.problem_checks import check_memory

    problem = create_problem((0.0, 0.0), (100.0, 0.0), wave=(0.0, 1.0), spacing=1e-3, capacity=2**31 - 1)
    with pytest.raises(
        ShiprouteError, match=r"100,001 waypoints .* about 2\.08 GB of memory, more than the 1 GB available"
    ):
        check_memory(problem, available=10**9)
    check_memory(problem, available=10**12)


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_the_ill_posed_warning_is_said_once_and_not_at_all_with_quiet(tmp_path, capsys):
    scenario = tmp_path / "linear.toml"
    scenario.write_text(
        'start = [0.0, 0.0]\nend = [100.0, 0.0]\nalpha = 0.1\n[comfort]\nmodel = "linear"\n'
        "[field]\nwave = [0.0, 5.0]\n[optimiser]\nrounds = 1\nsteps_per_round = 2\nrefine_rounds = 0\n"
    )
    assert main(["solve", str(scenario), "--out", str(tmp_path / "a.json")]) == 0
    assert capsys.readouterr().err.count("linear comfort model") == 1
    assert main(["solve", str(scenario), "--out", str(tmp_path / "b.json"), "-q"]) == 0
    assert capsys.readouterr().err == ""


def test_an_absurd_clearance_is_refused_naming_it():
    # Found by the mutated-scenario test: a clearance of 4e154 nm reached the rasteriser and broke it.
    import pytest as _pytest
    from shapely.geometry import box as _box

    import shiproute_jax as _sr

    with _pytest.raises(_sr.ShiprouteError, match="clearance"):
        _sr.create_problem([0, 0], [100, 0], wave=[0.0, 1.0], obstacles=[_box(40, -10, 60, 10)], clearance=4.1e154)
