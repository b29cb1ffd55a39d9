"""The result JSON explains itself: a unit for every number, and ISO date-times beside the hours."""

import datetime
import json
import numbers
import types

import numpy as np
import pytest

from shiproute_jax.cli import main
from shiproute_jax.cli.outputs import result_times, result_units

SCENARIO = """
geometry = "plane"
start = [0.0, 0.0]
end = [60.0, 0.0]
speed = 10.0
alpha = 0.8
{departure}

[comfort]
model = "beam"

[field]
wave = [0.0, 1.0]

[waypoints]
spacing = 6.0

[optimiser]
seed = 1
rounds = 2
steps_per_round = 5
temperatures = 4
refine_rounds = 1
corridors = 1
bypass_families = 0
"""


def _numeric_keys(payload: dict) -> set:
    """Top-level keys holding a number or a (nested) list of numbers."""

    def numeric(value) -> bool:
        if isinstance(value, list):
            return bool(value) and all(numeric(v) for v in value)
        return isinstance(value, numbers.Real) and not isinstance(value, bool)

    return {key for key, value in payload.items() if numeric(value)}


def _parse_utc(text: str) -> datetime.datetime:
    moment = datetime.datetime.fromisoformat(text.replace("Z", "+00:00"))
    assert moment.utcoffset() == datetime.timedelta(0)
    return moment


def _check_times(payload: dict) -> None:
    departure = _parse_utc(payload["departure_time"])
    assert len(payload["eta"]) == len(payload["eta_hours"]) == len(payload["route"])
    for text, hours in zip(payload["eta"], payload["eta_hours"], strict=True):
        elapsed = (_parse_utc(text) - departure).total_seconds()
        assert abs(elapsed - hours * 3600.0) <= 0.5 + 1e-9, (text, hours)
    assert payload["arrival_time"] == payload["eta"][-1]
    assert abs((_parse_utc(payload["arrival_time"]) - departure).total_seconds() - payload["cost"]["T"] * 3600) <= 0.5


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("result_json")
    path = folder / "scenario.toml"
    path.write_text(SCENARIO.format(departure='departure = "2026-03-01T06:00:00"'))
    out = folder / "result.json"
    assert main(["solve", str(path), "--out", str(out), "-q"]) == 0
    return json.loads(out.read_text())


def test_a_solve_names_the_unit_of_every_number(solved):
    units = solved["units"]
    assert _numeric_keys(solved) <= set(units), _numeric_keys(solved) - set(units)
    assert {"route", "eta_hours", "wall_seconds", "seed", "alpha", "initial_routes", "evaluations"} <= set(units)
    assert set(units["cost"]) == set(solved["cost"])
    assert units["cost"]["T"] == "hours" and units["cost"]["length_nm"] == "nautical miles"
    assert "nautical miles" in units["route"] and "|z|^2 nm" in units["cost"]["C"]
    texts = [text for key, text in units.items() if key != "cost"] + list(units["cost"].values())
    assert all(isinstance(text, str) and text for text in texts)
    for key in ("route", "eta_hours", "cost", "feasible", "seed", "wall_seconds"):  # the keys that were there stay
        assert key in solved


def test_a_solve_with_a_departure_date_gives_iso_times_that_agree_with_the_hours(solved):
    _check_times(solved)
    assert solved["departure_time"] == "2026-03-01T06:00:00Z"
    assert {"departure_time", "arrival_time", "eta"} <= set(solved["units"])


def _problem(**changes):
    base = {"geometry": "sphere", "comfort_model": "linear", "departure": np.datetime64("2026-01-15T06:00:00")}
    return types.SimpleNamespace(**{**base, **changes})


def test_times_round_to_the_second_and_need_a_departure_date():
    eta_hours = [0.0, 1.0 / 7.0, 2.5, 30.000138]
    payload = {"route": [[0.0, 0.0]] * 4, "eta_hours": eta_hours, "cost": {"S": 1.0, "T": 30.000138, "C": 2.0}}
    payload.update(result_times(_problem(), eta_hours))
    _check_times(payload)
    assert payload["eta"][1] == "2026-01-15T06:08:34Z"
    assert result_times(_problem(departure=None), eta_hours) == {}


def test_units_follow_the_geometry_the_comfort_model_and_the_voyage():
    payload = {
        "route": [[0.0, 0.0]],
        "eta_hours": [0.0],
        "cost": {"S": 1.0, "T": 2.0, "C": 3.0, "length_nm": 4.0, "energy_MWh": 5.0, "fuel_t": 1.0, "co2_t": 3.0},
        "speeds_kn": [10.0],
        "arrival_hours": 30.0,
        "objective": {"time": 1.0, "comfort": 0.0, "energy": 1.0},
        "alpha": None,
    }
    units = result_units(_problem(), payload)
    assert units["route"] == "(lon, lat) in degrees" and "|z| nm" in units["cost"]["C"]
    assert (
        units["speeds_kn"].startswith("knots through the water") and units["arrival_hours"] == "hours after departure"
    )
    assert units["cost"]["energy_MWh"] == "MWh" and units["cost"]["fuel_t"] == units["cost"]["co2_t"] == "tonnes"
    assert "w_E E" in units["cost"]["S"] and "objective" in units
    assert _numeric_keys(payload) <= set(units)


def test_the_baseline_is_the_straight_line_at_the_scenario_speed_priced_in_closed_form(solved):
    # Open water, 60 nm at 10 kn across a 1 m beam sea: T = 6 h, C = |w|^2 L = 60, S = 0.8 T + 0.2 C.
    baseline = solved["baseline"]
    assert baseline["name"] == "shortest sea route at the scenario's speed" and baseline["speed_kn"] == 10.0
    assert baseline["cost"]["length_nm"] == pytest.approx(60.0, rel=1e-12)
    assert baseline["cost"]["T"] == pytest.approx(6.0, rel=1e-12)
    assert baseline["cost"]["C"] == pytest.approx(60.0, rel=1e-9)
    assert baseline["cost"]["S"] == pytest.approx(0.8 * 6.0 + 0.2 * 60.0, rel=1e-9)
    assert baseline["feasible"] is True and baseline["route"][0] == [0.0, 0.0] and baseline["route"][-1] == [60.0, 0.0]
    assert max(np.diff(np.asarray(baseline["route"])[:, 0])) <= 2 * 6.0 + 1e-9  # the waypoint rule, as a solve keeps it
    assert baseline["S_vs_baseline"] == pytest.approx(solved["cost"]["S"] / baseline["cost"]["S"] - 1.0, rel=1e-12)
    assert baseline["S_vs_baseline"] <= 1e-9  # the optimiser never does worse than the route it started from
    assert "baseline" in solved["units"]


def test_the_baseline_goes_round_an_island_by_the_shortest_way(tmp_path):
    from shiproute_jax.baseline import baseline_payload
    from shiproute_jax.loading import load_problem

    island = {"type": "Polygon", "coordinates": [[[20, -10], [40, -10], [40, 10], [20, 10], [20, -10]]]}
    (tmp_path / "island.geojson").write_text(json.dumps({"type": "Feature", "properties": {}, "geometry": island}))
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(departure="") + '\n[obstacles]\nfile = "island.geojson"\n')
    payload = baseline_payload(load_problem(path), result_S=1.0)
    # Over a corner of the island, along its side and down: 2 hypot(20, 10) + 20 nm.
    assert payload["cost"]["length_nm"] == pytest.approx(2 * np.hypot(20.0, 10.0) + 20.0, rel=1e-9)
    assert payload["feasible"] is True
    assert payload["S_vs_baseline"] == pytest.approx(1.0 / payload["cost"]["S"] - 1.0, rel=1e-12)


def test_a_voyage_due_at_a_time_is_compared_with_the_constant_speed_that_arrives_on_time(tmp_path):
    from shiproute_jax.baseline import ON_TIME_NAME, baseline_payload
    from shiproute_jax.loading import load_problem

    voyage = SCENARIO.format(departure="arrival = 10.0").replace("alpha = 0.8\n", "") + (
        '\n[ship]\npower = "swopp3"\nspeed_range = [8.0, 16.0]\n\n[objective]\nenergy = 1.0\n'
    )
    path = tmp_path / "voyage.toml"
    path.write_text(voyage)
    payload = baseline_payload(load_problem(path), result_S=1.0)
    # 60 nm due in 10 h, no speed loss or currents: 6 kn, below the range, so the slowest speed, 8 kn, early.
    assert payload["name"] == ON_TIME_NAME and payload["speed_kn"] == pytest.approx(8.0, rel=1e-8)
    path.write_text(voyage.replace("arrival = 10.0", "arrival = 5.0"))
    payload = baseline_payload(load_problem(path), result_S=1.0)
    assert payload["speed_kn"] == pytest.approx(12.0, rel=1e-8)  # 60 nm in 5 h
    assert payload["cost"]["T"] == pytest.approx(5.0, rel=1e-8) and payload["cost"]["T"] <= 5.0
    assert payload["feasible"] is True and payload["cost"]["energy_MWh"] > 0
