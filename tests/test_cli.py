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
    route.write_text(json.dumps({"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[0, 0], [50, 10], [100, 0]]}}))
    code, printed, _ = run(["evaluate", scenario, route], capsys)
    assert code == 0
    cost = json.loads(printed)
    expected_length = 2 * np.hypot(50, 10)
    assert cost["length_nm"] == pytest.approx(expected_length, rel=1e-12)
    assert cost["T"] == pytest.approx(expected_length / 10.0, rel=1e-12)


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
    ds = xr.Dataset({"wave_u": (("y", "x"), np.zeros((2, 4))), "wave_v": (("y", "x"), np.ones((2, 4)))},
                    coords={"x": x, "y": [-10.0, 10.0]})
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
        capture_output=True, text=True, env=env, cwd=ROOT,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
