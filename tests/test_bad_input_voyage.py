"""Bad voyage input (power, speeds, arrival, objective, limits): refused in one line, and both sides of each limit.

The contract of ``tests/test_bad_input.py``: the command line, run in
process, exits with status 2 and one line on standard error, no traceback,
no RuntimeWarning and no result file, and the message names the key or the
value at fault. Each limit is also run at its last valid value, end to end,
where the first invalid one is refused.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from test_bad_input import DROP, assert_refused_in_one_line, plane, run_cli, to_toml

from shiproute_jax.cli import main

KNOWN_FUELS = ["'HFO'", "'LFO'", "'MDO'", "'LNG'", "'methanol'"]


def voyage(**changes) -> dict:
    """A 100 nm plane voyage with the SWOPP3 power model, speeds 8-12 kn, energy as the objective."""
    base = {
        "alpha": DROP,
        "ship.power": "swopp3",
        "ship.speed_range": [8.0, 12.0],
        "objective.energy": 1.0,
        "optimiser.rounds": 2,
    }
    return plane(**{**base, **changes})


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad_voyage")
    x, y = np.linspace(-10.0, 110.0, 7), np.linspace(-40.0, 40.0, 5)
    hours = np.array(["2026-01-01T00", "2026-01-01T12", "2026-01-02T00"], dtype="datetime64[ns]")
    shape = (hours.size, y.size, x.size)
    xr.Dataset(
        {"wave_u": (("time", "y", "x"), np.zeros(shape)), "wave_v": (("time", "y", "x"), np.ones(shape))},
        coords={"time": hours, "y": y, "x": x},
    ).to_netcdf(root / "day.nc")
    return root


TIMED = {"field": {"file": "day.nc"}, "departure": "2026-01-01T00:00:00"}

CASES = {
    "speed-range-unordered": (voyage(**{"ship.speed_range": [12.0, 8.0]}), ["ship.speed_range", "not ordered"]),
    "speed-range-without-speed": (
        voyage(**{"ship.speed_range": [11.0, 12.0]}),
        ["ship.speed_range", "does not contain speed = 10 kn"],
    ),
    "speed-range-below-speed": (voyage(**{"ship.speed_range": [8.0, 9.99]}), ["ship.speed_range", "speed = 10"]),
    "v-min-zero": (voyage(**{"ship.speed_range": [0.0, 12.0]}), ["ship.speed_range", "v_min = 0 kn must be positive"]),
    "v-min-negative": (voyage(**{"ship.speed_range": [-1.0, 12.0]}), ["ship.speed_range", "v_min = -1"]),
    "arrival-before-departure": (
        voyage(**TIMED, arrival="2025-12-31T23:00:00"),
        ["arrival", "2025-12-31T23:00:00", "not after departure"],
    ),
    "arrival-at-departure": (voyage(**TIMED, arrival="2026-01-01T00:00:00"), ["arrival", "not after departure"]),
    "arrival-zero-hours": (voyage(arrival=0.0), ["arrival", "0"]),
    "arrival-negative-hours": (voyage(arrival=-3.0), ["arrival", "-3"]),
    "arrival-beyond-the-forecast": (
        voyage(**TIMED, arrival="2026-01-02T00:00:01"),
        ["arrival", "beyond the forecast", "24 h"],
    ),
    "fuel-unknown": (voyage(**{"ship.fuel": "diesel"}), ["ship.fuel", "'diesel'", *KNOWN_FUELS]),
    "objective-with-alpha": (voyage(alpha=0.5), ["alpha", "objective"]),
    "objective-all-zero": (
        voyage(**{"objective.energy": 0.0, "objective.time": 0.0}),
        ["objective", "all zero"],
    ),
    "energy-without-power": (voyage(**{"ship.power": DROP}), ["objective.energy", "needs a power model", "[ship]"]),
    "wave-limit-negative": (voyage(**{"limits.max_wave_height": -1.0}), ["limits.max_wave_height", "-1"]),
    "wave-limit-zero": (voyage(**{"limits.max_wave_height": 0.0}), ["limits.max_wave_height", "positive"]),
    "wind-limit-negative": (voyage(**{"limits.max_wind": -5.0}), ["limits.max_wind", "-5"]),
    "arrival-unreachable": (voyage(arrival=8.0), ["arrival 8 h", "12.50 kn", "at most 12.00 kn", "v_max"]),
    "arrival-unreachable-constant-speed": (
        plane(arrival=9.0, **{"ship.power": "swopp3"}),
        ["arrival 9 h", "11.11 kn", "at most 10.00 kn", "raise speed"],
    ),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_voyage_input_is_refused_in_one_line(name, folder, tmp_path, capsys):
    scenario, named = CASES[name]
    path = folder / f"case-{name}.toml"
    path.write_text(to_toml(scenario))
    out = tmp_path / "result.json"
    assert_refused_in_one_line(["solve", path, "--out", out, "-q"], capsys, named, out)


def _solve(scenario: dict, folder, tmp_path, capsys) -> tuple[int, dict]:
    path = tmp_path / "scenario.toml"
    path.write_text(to_toml(scenario).replace('"day.nc"', json.dumps(str(folder / "day.nc"))))
    out = tmp_path / "result.json"
    code, err, _ = run_cli(["solve", path, "--out", out, "-q"], capsys)
    assert code in (0, 1), err
    return code, json.loads(out.read_text())


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_the_earliest_reachable_arrival_runs_and_arrives_on_time(folder, tmp_path, capsys):
    """100 nm at a top speed of 12 kn: due at 100/12 h is the last valid arrival; a hair earlier is refused."""
    earliest = 100.0 / 12.0
    code, result = _solve(voyage(arrival=earliest), folder, tmp_path, capsys)
    assert code == 0 and result["feasible"]
    assert result["cost"]["T"] <= earliest + 1e-9
    assert min(result["speeds_kn"]) > 12.0 - 1e-6  # only the top speed makes it
    code, err, _ = run_cli(["solve", _write(voyage(arrival=earliest * 0.999), tmp_path), "--out", tmp_path / "x.json",
                            "-q"], capsys)  # fmt: skip
    assert code == 2 and "cannot be met" in err, err


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_a_speed_range_of_one_speed_is_the_constant_speed_voyage(folder, tmp_path, capsys):
    """v_min = speed = v_max is valid (one speed); a range that starts a hair above speed is refused."""
    code, result = _solve(voyage(**{"ship.speed_range": [10.0, 10.0]}), folder, tmp_path, capsys)
    assert code == 0 and np.allclose(result["speeds_kn"], 10.0)
    assert result["cost"]["T"] == pytest.approx(10.0, rel=1e-9)
    code, err, _ = run_cli(["solve", _write(voyage(**{"ship.speed_range": [10.001, 12.0]}), tmp_path), "--out",
                            tmp_path / "x.json", "-q"], capsys)  # fmt: skip
    assert code == 2 and "does not contain speed" in err, err


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_the_last_arrival_of_the_forecast_runs(folder, tmp_path, capsys):
    """An arrival at the forecast's last step is valid, one second later is refused (above)."""
    code, result = _solve(voyage(**TIMED, arrival="2026-01-02T00:00:00"), folder, tmp_path, capsys)
    assert code == 0 and result["feasible"] and result["arrival_hours"] == 24.0


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_a_small_positive_wave_limit_is_accepted_and_reported_infeasible_when_broken(folder, tmp_path, capsys):
    """A limit of 0.5 m in 1 m seas is valid input; no route can keep it, so the result is infeasible, exit 1."""
    code, result = _solve(voyage(**{"limits.max_wave_height": 0.5}), folder, tmp_path, capsys)
    assert code == 1 and not result["feasible"]
    assert any("0.5 m" in reason for reason in result["reasons"]), result["reasons"]


def _write(scenario: dict, tmp_path):
    path = tmp_path / "other.toml"
    path.write_text(to_toml(scenario))
    return path


def test_a_route_later_than_any_date_is_infeasible_and_says_by_how_many_hours(tmp_path, capsys):
    """1e30 nm at 10 kn arrives 1e29 h after departure, a moment no date-time holds: the reason gives it in hours."""
    scenario = plane(departure="2026-01-01T00:00:00", arrival=20.0, end=[1e30, 0.0], **{"waypoints.spacing": 1e29})
    route = tmp_path / "route.json"
    route.write_text(json.dumps({"route": [[0.0, 0.0], [1e30, 0.0]]}))
    assert main(["evaluate", str(_write(scenario, tmp_path)), str(route)]) == 0
    printed = json.loads(capsys.readouterr().out)
    late = [reason for reason in printed["reasons"] if "after the arrival time" in reason]
    assert not printed["feasible"] and len(late) == 1, printed["reasons"]
    arrives, due = late[0].split(", after the arrival time ")
    assert arrives.endswith("h after departure") and "(" not in arrives, late
    assert due.startswith("at 20.00 h after departure (2026-01-01T20:00)"), late


@pytest.mark.slow  # a two-problem study: tens of seconds on two cores
def test_infeasible_entries_of_a_sweep_carry_their_reasons(folder, tmp_path, capsys):
    """No route keeps a 0.5 m limit in 1 m seas: each entry says so, as solve does, and feasible ones say nothing."""
    path = _write(voyage(**{"limits.max_wave_height": 0.5}), tmp_path)
    out = tmp_path / "sweep.json"
    code, err, _ = run_cli(["sweep", path, "--arrival", "12,14", "--out", out, "-q"], capsys)
    assert code == 0, err
    results = json.loads(out.read_text())["results"]
    assert len(results) == 2
    for entry in results:
        assert not entry["feasible"]
        assert entry["reasons"] and all("0.5 m" in reason for reason in entry["reasons"]), entry["reasons"]
