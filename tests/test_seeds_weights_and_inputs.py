"""Seeds at the top of their range, member weights near the float maximum, and outputs that would overwrite inputs.

- Seeds are integers in [0, 2^32): the largest (2^32 - 1) and 2^31, the first that does not fit
  an int32, run on the command line, from the scenario and from Python, and the same seed gives
  the same route twice; 2^32 is refused.
- Member weights are normalised without overflow: ``[1e308, 1e308, 1]`` is two equal members and
  a negligible third, never all zeros; an infinite weight is refused, naming the key.
- No output may be a file the scenario reads: the field, currents or obstacles file, named by
  its role, refused before anything is loaded or written, and the input left as it was.
- A reason for a sample without a forecast names the grid that ran out (the field, or the
  currents), its file, and that grid's own extent or last step.
- A departure count is checked before the list is made: the last departure that fits the
  forecast runs, one more is refused at once, and so is a count past the study limit; departures
  on a field without a time axis run, with a note that they all meet the same sea.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_bad_input import assert_refused_in_one_line, plane, run_cli, to_toml
from test_ensemble import beam_members

from shiproute_jax import create_problem, solve
from shiproute_jax.cli import main

TOP_SEED = 2**32 - 1


X_NM, Y_NM = np.linspace(-10.0, 110.0, 7), np.linspace(-40.0, 40.0, 5)


def _grid_file(path, names, east, north, times=None, y=Y_NM):
    """Write uniform ``names = (east, north)`` components on the test grid, on ``times`` (datetime64) if given."""
    shape = (y.size, X_NM.size) if times is None else (len(times), y.size, X_NM.size)
    dims = ("y", "x") if times is None else ("time", "y", "x")
    coords = {"x": X_NM, "y": y} if times is None else {"time": times, "y": y, "x": X_NM}
    xr.Dataset(
        {names[0]: (dims, np.full(shape, east)), names[1]: (dims, np.full(shape, north))}, coords=coords
    ).to_netcdf(path)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("seeds_inputs")
    _grid_file(root / "waves.nc", ("wave_u", "wave_v"), 0.0, 1.2)
    _grid_file(root / "currents.nc", ("current_u", "current_v"), 0.0, 0.3)
    island = {"type": "Polygon", "coordinates": [[[40, -5], [60, -5], [60, 5], [40, 5], [40, -5]]]}
    (root / "island.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": island}]})
    )
    return root


def _scenario(folder, name, **changes):
    path = folder / f"{name}.toml"
    path.write_text(to_toml(plane(**changes)))
    return path


def _solve_cli(args, capsys, out) -> dict:
    code, err, warnings = run_cli(["solve", *args, "--out", out, "-q"], capsys)
    assert code == 0, err
    assert not warnings
    return json.loads(out.read_text())


@pytest.mark.parametrize("seed", [2**31, TOP_SEED], ids=["2^31", "2^32-1"])
@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_seeds_at_the_top_of_the_range_run_and_repeat(folder, tmp_path, capsys, seed):
    scenario = _scenario(folder, f"seed-{seed}", **{"optimiser.seed": seed})
    first = _solve_cli([scenario], capsys, tmp_path / "a.json")
    again = _solve_cli([scenario, "--seed", str(seed)], capsys, tmp_path / "b.json")
    assert first["seed"] == seed == again["seed"]
    assert first["route"] == again["route"]


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_the_top_seed_runs_from_python_and_the_first_seed_beyond_is_refused(folder, tmp_path, capsys):
    field = xr.open_dataset(folder / "waves.nc").load()
    problem = create_problem([0, 0], [100, 0], field=field, speed=10.0, alpha=0.5, spacing=5.0)
    problem = problem.replace(optimiser=problem.optimiser.replace(rounds=2))
    one, two = solve(problem, seed=TOP_SEED), solve(problem, seed=TOP_SEED)
    np.testing.assert_array_equal(one.route, two.route)
    assert one.feasible
    scenario = _scenario(folder, "seed-beyond")
    out = tmp_path / "x.json"
    assert_refused_in_one_line(["solve", scenario, "--out", out, "--seed", str(2**32)], capsys, ["seed"], out)


def test_member_weights_near_the_float_maximum_are_two_equal_members_and_a_third_that_does_not_count():
    problem = create_problem(
        [0, 0], [100, 0], field=beam_members(), alpha=0.9, speed=10.0, member_weights=[1e308, 1e308, 1.0]
    )
    weights = problem.weights()
    assert np.all(np.isfinite(weights)) and weights.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(weights, [0.5, 0.5, 0.0], atol=1e-300)


def test_an_infinite_member_weight_is_refused_naming_the_key(folder, tmp_path, capsys):
    members = beam_members()
    members.to_netcdf(folder / "members.nc")
    scenario = folder / "inf-weight.toml"
    text = to_toml(plane(field={"file": "members.nc"}))
    scenario.write_text(text.replace('file = "members.nc"', 'file = "members.nc"\nmember_weights = [inf, 1.0, 1.0]'))
    out = tmp_path / "x.json"
    assert_refused_in_one_line(["solve", scenario, "--out", out], capsys, ["field.member_weights", "finite"], out)


@pytest.mark.parametrize(
    "role, changes, input_name",
    [
        ("field", {"field": {"file": "waves.nc"}}, "waves.nc"),
        ("currents", {"currents": {"file": "currents.nc"}}, "currents.nc"),
        ("obstacles", {"obstacles": {"file": "island.geojson"}}, "island.geojson"),
    ],
)
@pytest.mark.parametrize("option", ["--out", "--geojson", "--plot"])
def test_an_output_that_is_a_file_the_scenario_reads_is_refused(folder, tmp_path, capsys, role, changes, input_name,
                                                                 option):  # fmt: skip
    scenario = _scenario(folder, f"reads-{role}", **changes)
    target = folder / input_name
    before = target.read_bytes()
    argv = ["solve", scenario, "--out", tmp_path / "r.json", option, target] if option != "--out" else None
    argv = argv or ["solve", scenario, "--out", target]
    code, err, _ = run_cli(argv, capsys)
    assert code == 2, err
    assert err.count("\n") == 1 and f"the scenario's {role}.file" in err and "overwrite an input" in err, err
    assert target.read_bytes() == before
    assert not (tmp_path / "r.json").exists()


def test_a_sweep_output_that_is_the_field_file_is_refused(folder, capsys):
    scenario = _scenario(folder, "sweep-reads-field", field={"file": "waves.nc"})
    target = folder / "waves.nc"
    before = target.read_bytes()
    code, err, _ = run_cli(["sweep", scenario, "--alpha", "0.2,0.8", "--out", target], capsys)
    assert code == 2 and "the scenario's field.file" in err, err
    assert target.read_bytes() == before


def _timed_scenario(folder):
    """A scenario on a forecast of 0, 12 and 24 h after its departure."""
    hours = np.array(["2026-01-01T00", "2026-01-01T12", "2026-01-02T00"], dtype="datetime64[ns]")
    _grid_file(folder / "day.nc", ("wave_u", "wave_v"), 0.0, 1.0, times=hours)
    return _scenario(folder, "timed", field={"file": "day.nc"}, departure="2026-01-01T00:00:00")


@pytest.mark.parametrize("count", ["10", "100000000"], ids=["one-past-the-forecast", "past-the-study-limit"])
def test_a_departure_count_beyond_the_forecast_or_the_study_limit_is_refused_before_any_work(folder, tmp_path,
                                                                                           capsys, count):  # fmt: skip
    """Every 3 h, 9 departures end at 24 h, the forecast's last step; the tenth would leave at 27 h."""
    scenario = _timed_scenario(folder)
    out = tmp_path / "s.json"
    named = ["outside the forecast's time range"] if count == "10" else ["--count", "100000000", "split the study"]
    argv = ["sweep", scenario, "--alpha", "0.5", "--departure-every", "3h", "--count", count, "--out", out]
    assert_refused_in_one_line(argv, capsys, named, out)


@pytest.mark.slow  # a nine-problem study: tens of seconds on two cores
def test_the_last_departure_count_that_fits_the_forecast_runs(folder, tmp_path, capsys):
    scenario = _timed_scenario(folder)
    out = tmp_path / "s.json"
    argv = ["sweep", scenario, "--alpha", "0.5", "--departure-every", "3h", "--count", "9", "--out", out, "-q"]
    code, err, _ = run_cli(argv, capsys)
    assert code == 0, err
    results = json.loads(out.read_text())["results"]
    assert sorted(r["departure_offset_hours"] for r in results) == [3.0 * i for i in range(9)]


@pytest.mark.slow  # a two-problem study
def test_departures_on_a_field_without_a_time_axis_are_said_to_meet_the_same_sea(folder, tmp_path, capsys):
    scenario = _scenario(folder, "steady-departures", field={"file": "waves.nc"})
    code, err, _ = run_cli(["sweep", scenario, "--departures", "0,6", "--out", tmp_path / "s.json"], capsys)
    assert code == 0, err
    assert "no time axis" in err


def _short_currents_scenario(folder):
    """Waves for 48 h over a wide box; currents for 2 h over a band 10 nm either side of the line."""
    times = np.array(["2026-01-01T00", "2026-01-02T00", "2026-01-03T00"], dtype="datetime64[ns]")
    _grid_file(folder / "waves48.nc", ("wave_u", "wave_v"), 0.0, 1.0, times=times)
    two_hours = times[:1] + np.array([0, 2], dtype="timedelta64[h]")
    _grid_file(folder / "cur2.nc", ("current_u", "current_v"), 0.0, 0.2, times=two_hours, y=np.linspace(-10.0, 10.0, 3))
    return _scenario(
        folder, "short-currents", field={"file": "waves48.nc"}, currents={"file": "cur2.nc"},
        departure="2026-01-01T00:00:00",
    )  # fmt: skip


@pytest.mark.parametrize(
    "via, named",
    [
        (None, ["after the currents' last step at 2.00 h (cur2.nc)"]),
        ([50.0, 30.0], ["outside the currents' extent (cur2.nc: x -10 to 110, y -10 to 10)"]),
    ],
    ids=["currents-end-in-time", "route-leaves-the-currents-grid"],
)
def test_a_reason_names_the_grid_that_ran_out_and_its_own_limit(folder, tmp_path, capsys, via, named):
    scenario = _short_currents_scenario(folder)
    points = [[0.0, 0.0], [100.0, 0.0]] if via is None else [[0.0, 0.0], via, [100.0, 0.0]]
    route = tmp_path / "route.json"
    route.write_text(json.dumps({"route": points}))
    code = main(["evaluate", str(scenario), str(route)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    result = json.loads(captured.out)
    assert not result["feasible"]
    assert any(all(fragment in reason for fragment in named) for reason in result["reasons"]), result["reasons"]
    assert not any("48.00 h" in reason or "the field's extent" in reason for reason in result["reasons"])


@pytest.mark.parametrize(
    "value, refused", [(1e308, True), (3.4e38, False), (1e-300, True), (1.2e-38, False)],
    ids=["1e308", "3.4e38", "1e-300", "1.2e-38"],
)  # fmt: skip
def test_a_number_beyond_float32_is_refused_naming_the_key_and_the_largest_runs(folder, tmp_path, capsys, value,
                                                                               refused):  # fmt: skip
    """Every number reaches the kernel as float32: 1e308 is refused in one line; 3.4e38 (below its maximum)
    runs; a nonzero 1e-300 (which float32 makes 0) is refused; 1.2e-38 (above its smallest normal) runs."""
    particulars = {"ship.speed_loss": "kwon", "ship.length_m": 200.0, "ship.block_coefficient": 0.75}
    scenario = _scenario(folder, f"float32-{value:g}", **particulars, **{"ship.displacement_m3": value})
    route = tmp_path / "route.json"
    route.write_text(json.dumps({"route": [[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]]}))
    if refused:
        out = tmp_path / "x.json"
        assert_refused_in_one_line(["solve", scenario, "--out", out], capsys, ["ship.displacement_m3", "32-bit"], out)
        return
    code, err, runtime_warnings = run_cli(["evaluate", scenario, route], capsys)
    assert code == 0 and not runtime_warnings, (err, runtime_warnings)


def test_infinite_cells_of_a_currents_file_are_filled_and_counted_in_a_warning(folder, tmp_path, capsys):
    x, y = np.linspace(-10.0, 110.0, 7), np.linspace(-40.0, 40.0, 5)
    east = np.zeros((y.size, x.size))
    east[0, 0], east[4, 6] = np.inf, -np.inf  # two faulty cells, far from the route
    xr.Dataset(
        {"current_u": (("y", "x"), east), "current_v": (("y", "x"), np.full_like(east, 0.3))},
        coords={"x": x, "y": y},
    ).to_netcdf(folder / "currents_inf.nc")
    scenario = _scenario(folder, "currents-inf", field={"file": "waves.nc"}, currents={"file": "currents_inf.nc"})
    route = tmp_path / "route.json"
    route.write_text(json.dumps({"route": [[0.0, 0.0], [50.0, 0.0], [100.0, 0.0]]}))
    code, err, runtime_warnings = run_cli(["evaluate", scenario, route], capsys)
    assert code == 0 and not runtime_warnings, err
    lines = [line for line in err.splitlines() if line.startswith("shiproute: warning: ")]
    assert len(lines) == 1 and "currents_inf.nc" in lines[0] and "2 infinite cells" in lines[0], err


INPUT_ROLES = ("scenario", "field", "currents", "obstacles")  # what solve and sweep read
OUTPUT_OPTIONS_OF = {"solve": ("--out", "--geojson", "--gpx", "--csv", "--plot"), "sweep": ("--out",)}


def _spelled(path, folder, spelling: str) -> str:
    """``path`` spelled another way that names the same file."""
    if spelling == "relative-dotted":
        return str(folder / "." / "sub" / ".." / path.name)
    if spelling == "symlink":
        link = folder / f"link-to-{path.name}"
        if not link.exists():
            link.symlink_to(path)
        return str(link)
    return str(path)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    command=st.sampled_from(["solve", "sweep"]),
    clashes=st.lists(st.tuples(st.integers(0, 4), st.sampled_from(INPUT_ROLES)), min_size=1, max_size=3),
    spelling=st.sampled_from(["plain", "relative-dotted", "symlink"]),
)
def test_no_pairing_of_an_output_with_an_input_ever_changes_the_input(folder, tmp_path_factory, capsys, command,
                                                                     clashes, spelling):  # fmt: skip
    """Any outputs aimed at any of the files a run reads, spelled any way, are refused before any work
    (exit 2, one line naming both roles), and every input keeps its bytes; no output is created."""
    (folder / "sub").mkdir(exist_ok=True)
    scenario = _scenario(
        folder, "all-inputs", field={"file": "waves.nc"}, currents={"file": "currents.nc"},
        obstacles={"file": "island.geojson"},
    )  # fmt: skip
    paths = {"scenario": scenario, "field": folder / "waves.nc",
             "currents": folder / "currents.nc", "obstacles": folder / "island.geojson"}  # fmt: skip
    options = OUTPUT_OPTIONS_OF[command]
    fresh = tmp_path_factory.mktemp("fresh")
    chosen = {options[index % len(options)]: role for index, role in clashes}
    argv = [command, scenario] + (["--alpha", "0.2,0.8"] if command == "sweep" else [])
    for option in options:
        target = _spelled(paths[chosen[option]], folder, spelling) if option in chosen else fresh / option[2:]
        argv += [option, target]
    before = {role: path.read_bytes() for role, path in paths.items()}
    code, err, _ = run_cli(argv, capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert "overwrite an input" in err or "is an input" in err, err
    assert {role: path.read_bytes() for role, path in paths.items()} == before
    assert not any(fresh.iterdir())
