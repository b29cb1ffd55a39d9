"""The independent energy reference (benchmarks/reference_energy) on small plane
problems whose answer is known: calm water without obstacles (the straight
route at the constant speed that meets the arrival), a storm the weather limit
forbids (the route goes round it), and the scenario reader and command line."""

import json
import math

import numpy as np
import pytest

from benchmarks.baselines.reference_cost import plane_wave_problem, uniform_problem
from benchmarks.baselines.reference_energy import KNOT_MS, PowerModel, Voyage, voyage_cost
from benchmarks.reference.optimise import ReferenceInputs
from benchmarks.reference_energy.optimise import energy_reference
from benchmarks.reference_energy.scenario import EnergyInputs, load_energy_scenario, read_energy_keys

K_H = 969.0 / 226.0
EXTENT = (-10.0, 70.0, -20.0, 20.0)


def _inputs(problem, arrival, **voyage):
    voy = Voyage(power=PowerModel(), weights=(0.0, 0.0, 1.0), arrival_hours=arrival, speed_range=(8.0, 16.0), **voyage)
    return EnergyInputs(ReferenceInputs(problem, [], 10.0, EXTENT), voy, 8.0, 16.0, arrival)


@pytest.mark.parametrize("arrival", [6.0, 5.5])
def test_calm_water_straight_route_at_the_arrival_speed(arrival):
    pb = uniform_problem(start=[0, 0], end=[60, 0], speed=12.0, alpha=0.5, extent=EXTENT)
    res = energy_reference(_inputs(pb, arrival), use_cache=False)
    assert res["feasible"] and res["waypoint_rule"]["ok"]
    np.testing.assert_allclose(res["route"][:, 1], 0.0, atol=1e-9)
    assert res["cost"]["length_nm"] == pytest.approx(60.0, rel=1e-12)
    v = 60.0 / arrival
    np.testing.assert_allclose(res["speeds_kn"], v, rtol=1e-6)
    assert res["cost"]["T"] <= arrival
    assert res["cost"]["energy_MWh"] == pytest.approx(K_H * (v * KNOT_MS) ** 3 * arrival / 1000.0, rel=1e-6)
    # the search alone is within the price of its speed levels; the polish closes the gap
    assert res["search"]["S"] >= res["cost"]["S"] * (1 - 1e-9)


def test_a_storm_above_the_wave_limit_is_sailed_round():
    x, y = np.arange(-10.0, 70.5, 2.0), np.arange(-20.0, 20.5, 2.0)
    gx, gy = np.meshgrid(x, y)
    storm = (np.abs(gx - 30.0) <= 8.0) & (np.abs(gy) <= 6.0)
    values = np.zeros((1, y.size, x.size, 2))
    values[0, ..., 1] = np.where(storm, 5.0, 0.5)  # Hs 5 m in the storm, 0.5 m elsewhere, going north
    pb = plane_wave_problem([60, 0], x, y, np.array([0.0]), values)
    res = energy_reference(_inputs(pb, 7.0, max_wave_height=4.0), use_cache=False)
    assert res["feasible"], res["reasons"]
    assert np.abs(res["route"][:, 1]).max() > 6.0
    check = voyage_cost(
        pb, Voyage(power=PowerModel(), weights=(0, 0, 1), max_wave_height=4.0), res["route"], res["speeds_kn"]
    )
    assert check["feasible"] and check["piece_hs_m"].max() <= 4.0
    assert res["cost"]["T"] <= 7.0 and res["waypoint_rule"]["ok"]
    straight = voyage_cost(
        pb,
        Voyage(power=PowerModel(), weights=(0, 0, 1), max_wave_height=4.0),
        np.array([[0, 0], [30, 0], [60, 0]], float),
        [60 / 7] * 2,
    )
    assert not straight["feasible"] and any("max_wave_height = 4 m" in r for r in straight["reasons"])


SCENARIO = """geometry = "plane"
start = [0.0, 0.0]
end = [60.0, 0.0]
speed = 12.0
departure = "2026-01-01T00:00:00"
arrival = "2026-01-01T05:30:00"

[field]
wave = [0.0, 0.0]
wind = [0.0, 0.0]

[waypoints]
spacing = 10.0

[ship]
speed_range = [8.0, 16.0]
sfoc = 180.0
fuel = "LNG"
{power}

[objective]
energy = 1.0

[limits]
max_wave_height = 6.0
max_wind = 20.0
"""


def test_scenario_reader_both_power_forms_and_the_command(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(SCENARIO.format(power='\n[ship.power]\nmodel = "swopp3"\nK_h = 5.0\n'))
    einputs = load_energy_scenario(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.toml"]  # the stripped copy is gone
    voy = einputs.voyage
    assert voy.power == PowerModel(K_h=5.0) and voy.weights == (0.0, 0.0, 1.0)
    assert (voy.sfoc, voy.fuel, voy.max_wave_height, voy.max_wind) == (180.0, "LNG", 6.0, 20.0)
    assert einputs.arrival_hours == pytest.approx(5.5) and (einputs.v_min, einputs.v_max) == (8.0, 16.0)
    assert einputs.problem.geometry == "plane" and einputs.inputs.spacing == 10.0

    import tomllib

    raw = tomllib.loads(SCENARIO.format(power='power = "swopp3"'))
    assert read_energy_keys(raw)["power"] == PowerModel()
    with pytest.raises(ValueError, match="alpha must be absent"):
        read_energy_keys({**raw, "alpha": 0.5})
    with pytest.raises(ValueError, match="unknown key limits.max_swell"):
        read_energy_keys({**raw, "limits": {"max_swell": 3.0}})

    from benchmarks.reference_energy.__main__ import main

    path.write_text(SCENARIO.format(power='power = "swopp3"'))
    out = tmp_path / "route.json"
    assert main([str(path), "--out", str(out), "--no-cache", "--quiet"]) == 0
    payload = json.loads(out.read_text())
    assert set(payload) >= {"route", "speeds_kn", "eta_hours", "cost", "feasible", "reasons", "wall_seconds"}
    assert set(payload["cost"]) == {"S", "T", "C", "energy_MWh", "fuel_t", "co2_t", "length_nm"}
    assert len(payload["speeds_kn"]) == len(payload["route"]) - 1 == len(payload["eta_hours"]) - 1
    v = 60.0 / 5.5
    assert payload["cost"]["energy_MWh"] == pytest.approx(K_H * (v * KNOT_MS) ** 3 * 5.5 / 1000.0, rel=1e-6)
    assert payload["cost"]["co2_t"] == pytest.approx(2.750 * 180.0 * payload["cost"]["energy_MWh"] / 1000, rel=1e-12)
    assert math.isclose(payload["eta_hours"][-1], payload["cost"]["T"]) and payload["cost"]["T"] <= 5.5
