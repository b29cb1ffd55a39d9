"""Power, energy, fuel and CO2, each leg's speed, the arrival time and the weather limits (docs/model.md, Power).

Conformance: ``evaluate`` (the command and ``evaluate_exact``) against the
independent float64 evaluator ``benchmarks/baselines/reference_energy.py``
(written from the contract, its own power formula, fed the raw arrays the
files hold), to 1e-9 relative, with per-leg speeds, waves and wind,
time-varying fields, plane and sphere, with and without currents and Kwon's
speed loss. Then the outputs, the reasons, and both sides of every limit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_physics import build_case, write_scenario

from benchmarks.baselines.reference_energy import PowerModel, Voyage, voyage_cost
from shiproute_jax.cli import main
from shiproute_jax.evaluation import evaluate_exact
from shiproute_jax.loading import load_problem

POWER = {"K_h": 4.5, "K_a": 0.16, "A_w": 10.0, "K_w": 0.3}  # not SWOPP3's: the table's coefficients are read
CONFORMANCE = ("plane-both-unsteady", "sphere-both-unsteady", "plane-currents-steady", "plane-kwon-unsteady")


def voyage_case(name, folder, *, weights=(0.2, 0.3, 0.5), power=True, arrival=None, limits=None, fuel="MDO"):
    """A physics case of ``test_physics`` with a power model, weights and the voyage's keys added to its scenario."""
    scenario, reference, route = build_case(name, folder)
    text = scenario.read_text().replace("alpha = 0.6\n", "")
    extra = {"objective": dict(zip(("time", "comfort", "energy"), weights))}
    ship = {"power": {"model": "swopp3", **POWER}, "sfoc": 175.0, "fuel": fuel, "speed_range": [6.0, 18.0]}
    if not power:
        ship = {"speed_range": [6.0, 18.0]}
        extra["objective"]["energy"] = 0.0
    if "[ship]" in text:
        head, tail = text.split("[ship]\n", 1)
        text = head + "[ship]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in ship.items() if k != "power") + tail
        text += "[ship.power]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in ship["power"].items())
    else:
        text += write_scenario(folder / "x.toml", {}, ship={k: v for k, v in ship.items() if k != "power"}).read_text()
        text += "[ship.power]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in ship.get("power", {}).items())
    if not power:
        text = text.replace("[ship.power]\n", "")
    if arrival is not None:
        text = f"arrival = {arrival!r}\n" + text
    for table, values in (("objective", extra["objective"]), ("limits", limits or {})):
        if values:
            text += f"[{table}]\n" + "".join(f"{k} = {v!r}\n" for k, v in values.items())
    scenario.write_text(text)
    voyage = Voyage(
        power=PowerModel(**POWER) if power else None,
        weights=tuple(extra["objective"][k] for k in ("time", "comfort", "energy")),
        sfoc=175.0,
        fuel=fuel,
        arrival_hours=arrival,
        max_wave_height=(limits or {}).get("max_wave_height"),
        max_wind=(limits or {}).get("max_wind"),
    )
    return scenario, reference, voyage, route


def leg_speeds(route, seed=3):
    return np.random.default_rng(seed).uniform(11.0, 16.0, len(route) - 1)


@pytest.mark.parametrize("name", CONFORMANCE)
def test_energy_fuel_co2_and_time_match_the_independent_evaluator(name, tmp_path):
    scenario, reference, voyage, route = voyage_case(name, tmp_path)
    speeds = leg_speeds(route)
    cost = evaluate_exact(load_problem(scenario), route, speeds=speeds)
    expected = voyage_cost(reference, voyage, route, speeds)
    assert expected["feasible"] and cost.feasible, (expected["reasons"], cost.reasons)
    for ours, theirs in (("energy_MWh", "energy_MWh"), ("fuel_t", "fuel_t"), ("co2_t", "co2_t"), ("T", "T")):
        assert getattr(cost, ours) == pytest.approx(expected[theirs], rel=1e-9), ours
    for key in ("S", "C", "length_nm"):
        assert getattr(cost, key) == pytest.approx(expected[key], rel=1e-9), key
    np.testing.assert_allclose(cost.eta_hours, expected["eta_hours"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cost.leg_energy_MWh, expected["leg_energy_MWh"], rtol=1e-9, atol=1e-12)
    # the speeds really are the legs' own: constant speed would give another energy
    constant = voyage_cost(reference, voyage, route, np.full(len(route) - 1, float(np.mean(speeds))))
    assert abs(constant["energy_MWh"] - cost.energy_MWh) > 1e-3 * cost.energy_MWh


def test_equal_speeds_are_the_constant_speed_route(tmp_path):
    """A route whose speeds all equal the scenario's speed is priced exactly as the route without speeds."""
    scenario, _, _, route = voyage_case("plane-both-unsteady", tmp_path)
    problem = load_problem(scenario)
    with_speeds = evaluate_exact(problem, route, speeds=np.full(len(route) - 1, problem.speed))
    without = evaluate_exact(problem, route)
    for key in ("S", "T", "C", "energy_MWh"):
        assert getattr(with_speeds, key) == getattr(without, key), key


def test_the_evaluate_command_reads_speeds_and_prints_energy(tmp_path, capsys):
    scenario, reference, voyage, route = voyage_case("sphere-both-unsteady", tmp_path)
    speeds = leg_speeds(route)
    path = tmp_path / "route.json"
    path.write_text(json.dumps({"route": np.asarray(route).tolist(), "speeds_kn": speeds.tolist()}))
    assert main(["evaluate", str(scenario), str(path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    expected = voyage_cost(reference, voyage, route, speeds)
    for key in ("energy_MWh", "fuel_t", "co2_t", "T", "S"):
        assert printed[key] == pytest.approx(expected[key], rel=1e-9), key
    assert printed["speeds_kn"] == pytest.approx(speeds.tolist(), rel=1e-12)


def test_a_late_route_is_infeasible_with_both_times(tmp_path):
    scenario, reference, voyage, route = voyage_case("plane-both-unsteady", tmp_path, arrival=9.0)
    slow = np.full(len(route) - 1, 8.0)
    cost = evaluate_exact(load_problem(scenario), route, speeds=slow)
    expected = voyage_cost(reference, voyage, route, slow)
    assert not cost.feasible and not expected["feasible"]
    assert not cost.on_time and cost.inside_field and cost.clear_of_land
    (reason,) = cost.reasons
    assert f"{cost.T:.2f} h after departure" in reason and "9.00 h after departure" in reason


def test_a_route_above_a_weather_limit_names_the_piece_the_value_and_the_limit(tmp_path):
    scenario, reference, voyage, route = voyage_case("plane-both-unsteady", tmp_path, limits={"max_wave_height": 3.0})
    speeds = leg_speeds(route)
    cost = evaluate_exact(load_problem(scenario), route, speeds=speeds)
    expected = voyage_cost(reference, voyage, route, speeds)
    assert not cost.within_limits and not cost.feasible and not expected["feasible"]
    assert all("limits.max_wave_height = 3 m" in reason for reason in cost.reasons)
    assert any("significant wave height" in r and "piece" in r for r in cost.reasons)
    # The same route under a limit above every sample it meets is feasible.
    highest = float(np.max(cost.pieces["wave_height_m"]))
    (tmp_path / "b").mkdir()
    scenario2, _, _, _ = voyage_case(
        "plane-both-unsteady", tmp_path / "b", limits={"max_wave_height": round(highest + 0.01, 2)}
    )
    assert evaluate_exact(load_problem(scenario2), route, speeds=speeds).feasible


def test_a_speed_outside_the_range_is_infeasible(tmp_path):
    scenario, _, _, route = voyage_case("plane-both-unsteady", tmp_path)
    speeds = leg_speeds(route)
    speeds[2] = 18.5
    cost = evaluate_exact(load_problem(scenario), route, speeds=speeds)
    assert not cost.speeds_in_range and not cost.feasible
    assert cost.reasons == ["leg 2: its speed 18.5 kn is outside ship.speed_range [6, 18] kn"]
