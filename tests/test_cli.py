"""The command line: outputs of SPEC section 7 and one-line errors for bad input."""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shiproute_jax.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]

SCENARIO = """
geometry = "plane"
start = [0.0, 0.0]
end = [100.0, 0.0]
speed = 10.0
alpha = 0.88

[comfort]
model = "beam"

[field]
wave = [0.0, 1.2]

[waypoints]
spacing = 5.0

[optimiser]
seed = 3
rounds = 6
"""


@pytest.fixture()
def scenario(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text(SCENARIO)
    return path


def run(args, capsys):
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_solve_writes_the_spec_json_and_evaluate_reproduces_its_cost(scenario, tmp_path, capsys):
    out = tmp_path / "result.json"
    code, _, err = run(["solve", scenario, "--out", out, "-q", "--seed", "5"], capsys)
    assert code == 0, err
    result = json.loads(out.read_text())
    for key in ("route", "eta_hours", "cost", "feasible", "initial_routes", "evaluations", "wall_seconds", "seed"):
        assert key in result
    assert result["seed"] == 5 and result["feasible"] is True
    assert result["route"][0] == [0.0, 0.0] and result["route"][-1] == [100.0, 0.0]
    assert len(result["eta_hours"]) == len(result["route"]) and result["eta_hours"][0] == 0.0
    assert set(result["cost"]) >= {"S", "T", "C", "length_nm"}
    code, printed, err = run(["evaluate", scenario, out], capsys)
    assert code == 0, err
    evaluated = json.loads(printed)
    for key in ("S", "T", "C", "length_nm"):
        assert evaluated[key] == pytest.approx(result["cost"][key], rel=1e-9)
    assert evaluated["feasible"] is True


def test_same_seed_same_route(scenario, tmp_path, capsys):
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    assert run(["solve", scenario, "--out", first, "-q"], capsys)[0] == 0
    assert run(["solve", scenario, "--out", second, "-q"], capsys)[0] == 0
    assert json.loads(first.read_text())["route"] == json.loads(second.read_text())["route"]


def test_evaluate_reads_a_geojson_linestring(scenario, tmp_path, capsys):
    route = tmp_path / "route.geojson"
    route.write_text(
        json.dumps({"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0, 0], [50, 10], [100, 0]]}})
    )
    code, printed, _ = run(["evaluate", scenario, route], capsys)
    assert code == 0
    cost = json.loads(printed)
    expected_length = 2 * np.hypot(50, 10)
    assert cost["length_nm"] == pytest.approx(expected_length, rel=1e-12)
    assert cost["T"] == pytest.approx(expected_length / 10.0, rel=1e-12)


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_sweep_writes_every_alpha(scenario, tmp_path, capsys):
    out = tmp_path / "sweep.json"
    code, _, err = run(["sweep", scenario, "--alpha", "0.8,0.88", "--out", out, "-q"], capsys)
    assert code == 0, err
    payload = json.loads(out.read_text())
    assert [r["alpha"] for r in payload["results"]] == [0.8, 0.88]
    assert all({"route", "cost"} <= set(r) for r in payload["results"]) and payload["wall_seconds"] > 0


BAD = [
    ("alpha = 0.88", "alpha = 1.5", "alpha"),
    ("speed = 10.0", "speed = -3", "speed"),
    ("speed = 10.0", "sped = 10.0", "sped"),
    ("wave = [0.0, 1.2]", 'file = "missing.nc"', "missing.nc"),
    ("start = [0.0, 0.0]", "start = [0.0]", "start"),
]


@pytest.mark.parametrize("old,new,named", BAD)
def test_bad_scenarios_give_one_line_errors(tmp_path, capsys, old, new, named):
    path = tmp_path / "bad.toml"
    path.write_text(SCENARIO.replace(old, new))
    code, _, err = run(["solve", path, "--out", tmp_path / "r.json"], capsys)
    assert code == 2
    assert err.count("\n") == 1 and named in err and "Traceback" not in err


def test_field_file_problems_are_one_line_errors(tmp_path, capsys):
    import xarray as xr

    x = np.array([0.0, 50.0, 20.0, 100.0])  # not monotonic
    ds = xr.Dataset(
        {"wave_u": (("y", "x"), np.zeros((2, 4))), "wave_v": (("y", "x"), np.ones((2, 4)))},
        coords={"x": x, "y": [-10.0, 10.0]},
    )
    ds.to_netcdf(tmp_path / "field.nc")
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.replace("wave = [0.0, 1.2]", 'file = "field.nc"'))
    code, _, err = run(["solve", path, "--out", tmp_path / "r.json"], capsys)
    assert code == 2 and err.count("\n") == 1 and "x" in err
    ds = ds.assign_coords(x=np.array([0.0, 20.0, 50.0, 60.0]))  # end (100, 0) outside
    ds.to_netcdf(tmp_path / "field2.nc")
    path.write_text(SCENARIO.replace("wave = [0.0, 1.2]", 'file = "field2.nc"'))
    code, _, err = run(["solve", path, "--out", tmp_path / "r.json"], capsys)
    assert code == 2 and err.count("\n") == 1 and "end" in err and "outside" in err


def test_missing_scenario_and_bad_route_file(tmp_path, capsys, scenario):
    code, _, err = run(["solve", tmp_path / "nope.toml", "--out", tmp_path / "r.json"], capsys)
    assert code == 2 and "nope.toml" in err and err.count("\n") == 1
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = run(["evaluate", scenario, bad], capsys)
    assert code == 2 and "bad.json" in err and err.count("\n") == 1
    bad.write_text(json.dumps({"route": [[0, 0]]}))
    code, _, err = run(["evaluate", scenario, bad], capsys)
    assert code == 2 and "two" in err


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.text(max_size=200))
def test_garbage_scenarios_never_give_a_traceback(tmp_path, capsys, text):
    path = tmp_path / "fuzz.toml"
    path.write_text(text)
    code, _, err = run(["evaluate", path, path], capsys)
    assert code in (0, 2)
    assert "Traceback" not in err and "internal error" not in err


def test_console_script_reports_errors_without_traceback(tmp_path):
    env = dict(os.environ, SHIPROUTE_CACHE="off")
    proc = subprocess.run(
        [sys.executable, "-m", "shiproute_jax.cli", "solve", str(tmp_path / "none.toml"), "--out", "x.json"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1


# --------------------------------------------------------------------------
# Outputs: checked before solving, written whole, safe under failures and Ctrl-C (SPEC section 7)


def test_every_output_is_written_and_no_temporary_is_left(scenario, tmp_path, capsys):
    folder = tmp_path / "new" / "folder"  # missing parents are created
    names = {"--out": "r.json", "--geojson": "r.geojson", "--gpx": "r.gpx", "--csv": "r.csv"}
    args = ["solve", scenario, "-q"] + [item for flag, name in names.items() for item in (flag, folder / name)]
    code, _, err = run(args, capsys)
    assert code == 0, err
    assert sorted(p.name for p in folder.iterdir()) == sorted(names.values())
    assert json.loads((folder / "r.geojson").read_text())["type"] == "FeatureCollection"


def test_a_failing_export_leaves_every_earlier_file_untouched(scenario, tmp_path, capsys, monkeypatch):
    import shiproute_jax.plotting as plotting

    def broken_plot(problem, result, path, **_):
        pathlib.Path(path).write_bytes(b"half a PNG")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plotting, "result_plot", broken_plot)
    out, geojson, plot = tmp_path / "r.json", tmp_path / "r.geojson", tmp_path / "r.png"
    out.write_text("previous result\n")
    plot.write_bytes(b"previous plot")
    code, _, err = run(["solve", scenario, "--out", out, "--geojson", geojson, "--plot", plot, "-q"], capsys)
    assert code == 2 and "r.png" in err and "No space left" in err and err.count("\n") == 1, err
    assert out.read_text() == "previous result\n" and plot.read_bytes() == b"previous plot"
    assert not geojson.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "r.png", "scenario.toml"]


def test_solve_exits_1_when_the_result_written_is_infeasible(scenario, tmp_path, capsys, monkeypatch):
    import dataclasses

    import shiproute_jax.solver as solver

    real_solve = solver.solve
    monkeypatch.setattr(solver, "solve", lambda *a, **k: dataclasses.replace(real_solve(*a, **k), feasible=False))
    out = tmp_path / "r.json"
    code, _, err = run(["solve", scenario, "--out", out, "-q"], capsys)
    assert code == 1, err
    assert json.loads(out.read_text())["feasible"] is False


def test_outputs_are_checked_before_the_scenario_is_solved(scenario, tmp_path, capsys, monkeypatch):
    import shiproute_jax.solver as solver

    def must_not_run(*args, **kwargs):
        raise AssertionError("solved although an output was unusable")

    monkeypatch.setattr(solver, "solve", must_not_run)
    (tmp_path / "file").write_text("x")
    for extra in (["--plot", tmp_path / "r.json"], ["--csv", tmp_path / "file" / "r.csv"], ["--gpx", tmp_path]):
        code, _, err = run(["solve", scenario, "--out", tmp_path / "r.json", "-q", *extra], capsys)
        assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err


def test_an_unwritable_cache_is_skipped_silently(monkeypatch, tmp_path):
    import jax

    from shiproute_jax import cli

    calls = []
    monkeypatch.setattr(jax.config, "update", lambda *args: calls.append(args))
    (tmp_path / "file").write_text("x")
    for place in ("/sys/kernel", "/proc", str(tmp_path / "file" / "cache")):
        monkeypatch.setenv("SHIPROUTE_CACHE", place)
        cli.enable_compilation_cache()
    assert calls == []
    monkeypatch.setenv("SHIPROUTE_CACHE", str(tmp_path / "cache"))
    cli.enable_compilation_cache()
    assert ("jax_compilation_cache_dir", str(tmp_path / "cache")) in calls


LONG_SCENARIO = SCENARIO.replace("rounds = 6", "rounds = 400")


@pytest.mark.parametrize("delay", [0.3, 1.5, 4.0])
def test_ctrl_c_at_any_moment_exits_130_and_keeps_the_previous_result(tmp_path, delay):
    import signal
    import time

    path = tmp_path / "long.toml"
    path.write_text(LONG_SCENARIO)
    out = tmp_path / "r.json"
    out.write_text("previous result\n")
    env = dict(os.environ, SHIPROUTE_CACHE="off")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "shiproute_jax.cli",
            "solve",
            str(path),
            "--out",
            str(out),
            "--geojson",
            str(tmp_path / "r.geojson"),
            "-q",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err == "shiproute: interrupted\n", err
    assert out.read_text() == "previous result\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml", "r.json"]


# --------------------------------------------------------------------------
# evaluate: the route must join the scenario's ends (or the snapped ones)


def test_evaluate_accepts_the_snapped_ends_and_longitudes_a_turn_apart(tmp_path, capsys):
    island = {
        "type": "Feature",
        "properties": {},
        "geometry": {"type": "Polygon", "coordinates": [[[-5, -5], [5, -5], [5, 5], [-5, 5], [-5, -5]]]},
    }
    (tmp_path / "island.geojson").write_text(json.dumps(island))
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO + '\n[obstacles]\nfile = "island.geojson"\nsnap = true\n')
    from shiproute_jax.loading import load_problem

    snapped = load_problem(path).start.tolist()
    route = tmp_path / "route.json"
    route.write_text(json.dumps({"route": [snapped, [50.0, 8.0], [100.0, 0.0]]}))
    code, printed, err = run(["evaluate", path, route], capsys)
    assert code == 0, err
    assert json.loads(printed)["length_nm"] > 100.0
    route.write_text(json.dumps({"route": [[0.0, 0.0], [50.0, 8.0], [100.0, 0.0]]}))
    code, _, err = run(["evaluate", path, route], capsys)
    assert code == 2 and "first point (0, 0)" in err and "snapped to open water" in err, err
    sphere = tmp_path / "sphere.toml"
    sphere.write_text(
        SCENARIO.replace('geometry = "plane"', 'geometry = "sphere"')
        .replace("end = [100.0, 0.0]", "end = [1.0, 1.0]")
        .replace("spacing = 5.0", "spacing = 10.0")
    )
    route.write_text(json.dumps({"route": [[360.0, 0.0], [360.5, 0.5], [-359.0, 1.0]]}))
    code, printed, err = run(["evaluate", sphere, route], capsys)
    assert code == 0, err


def test_evaluate_says_when_a_route_breaks_the_waypoint_rule_and_is_silent_when_it_keeps_it(scenario, tmp_path, capsys):
    # spacing 5 nm: a 100 nm single leg is over 2 L_d = 10 nm; 21 waypoints 5 nm apart keep the rule.
    coarse, fine = tmp_path / "coarse.json", tmp_path / "fine.json"
    coarse.write_text(json.dumps({"route": [[0.0, 0.0], [40.0, 3.0], [41.0, 3.0], [100.0, 0.0]]}))
    fine.write_text(json.dumps({"route": [[5.0 * k, 0.0] for k in range(21)]}))
    code, out, err = run(["evaluate", scenario, coarse], capsys)
    assert code == 0 and json.loads(out)["feasible"] is True
    (note,) = err.strip().splitlines()
    assert "waypoint rule" in note and "legs 0, 2 are longer than 2 L_d = 10 nm" in note, note
    assert "leg 1 is shorter than L_d / 2 = 2.5 nm" in note, note
    code, out, err = run(["evaluate", scenario, fine], capsys)
    assert code == 0 and err == "", err
