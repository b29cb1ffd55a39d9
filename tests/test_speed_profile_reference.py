"""The independent per-leg speed optimiser (benchmarks/baselines/speed_profile.py)
on cases whose answer is known: calm water (the constant speed that meets the
arrival is optimal, with its closed-form energy) and head seas that die down
at a known hour (slow in the seaway, fast after)."""

import numpy as np
import pytest

from benchmarks.baselines.reference_cost import plane_wave_problem, straight_route, uniform_problem
from benchmarks.baselines.reference_energy import KNOT_MS, PowerModel, Voyage
from benchmarks.baselines.speed_profile import SpeedObjective, constant_speed_for_arrival, optimise_speeds

K_H = 969.0 / 226.0
ENERGY = Voyage(power=PowerModel(), weights=(0.0, 0.0, 1.0), arrival_hours=25.0, speed_range=(8.0, 16.0))


def test_calm_water_constant_speed_is_optimal():
    pb = uniform_problem(start=[0, 0], end=[300, 0], speed=12.0, alpha=0.5, extent=(-10, 310, -10, 10))
    route = straight_route(pb, 29)  # 30 legs of 10 nm
    out = optimise_speeds(pb, ENERGY, route, n_random=1)
    assert out["feasible"]
    np.testing.assert_allclose(out["speeds_kn"], 12.0, rtol=1e-6)
    assert out["T"] == pytest.approx(25.0, rel=1e-8) and out["T"] <= 25.0
    v = 300.0 / 25.0 * KNOT_MS  # m/s
    assert out["E"] == pytest.approx(K_H * v**3 * 25.0 / 1000.0, rel=1e-7)
    assert out["constant"]["speed_kn"] == pytest.approx(12.0, rel=1e-8)
    assert out["gain"] == pytest.approx(0.0, abs=1e-7)
    # the price of an hour: dE/dT at constant speed = -2 K_h v^3 / 1000 MWh per hour
    assert out["multiplier"] == pytest.approx(2 * K_H * v**3 / 1000.0, rel=1e-4)


def _dying_head_seas(hs=4.0, calm_from=8.0):
    """300 nm east in head seas of Hs 4 m (from dead ahead, uniform in space)
    until ``calm_from`` h, calm half an hour later."""
    x, y = np.array([-10.0, 310.0]), np.array([-10.0, 10.0])
    hours = np.array([0.0, calm_from, calm_from + 0.5, 40.0])
    values = np.zeros((4, 2, 2, 2))
    values[:2, ..., 0] = -hs  # the waves go west: they come from ahead of a ship going east
    return plane_wave_problem([300, 0], x, y, hours, values)


def test_head_seas_that_die_down_slow_the_ship_first():
    pb = _dying_head_seas()
    route = straight_route(pb, 29)
    out = optimise_speeds(pb, ENERGY, route, n_random=1)
    assert out["feasible"] and out["T"] <= 25.0
    speeds, eta = out["speeds_kn"], out["cost"]["eta_hours"]
    in_seas = eta[1:] <= 8.0
    assert in_seas.sum() >= 3
    # slow (at the floor) in the seaway, faster after, and every later leg above every early one
    assert np.all(speeds[in_seas] < 8.5)
    assert speeds[~in_seas][1:].min() > speeds[in_seas].max() + 4.0
    constant = out["constant"]
    assert constant["speed_kn"] == pytest.approx(12.0, rel=1e-6)
    assert 0.10 < out["gain"] < 0.18, out["gain"]
    assert out["E"] == pytest.approx((1.0 - out["gain"]) * constant["E"], rel=1e-12)


def test_root_find_and_an_arrival_out_of_reach():
    pb = uniform_problem(start=[0, 0], end=[100, 0], speed=12.0, alpha=0.5, extent=(-10, 110, -10, 10))
    route = straight_route(pb, 4)
    obj = SpeedObjective(pb, ENERGY, route)
    root = constant_speed_for_arrival(obj, 8.0, 16.0, 8.0)
    assert root["speed_kn"] == pytest.approx(12.5, rel=1e-7)  # a hair inside the arrival
    assert obj.evaluate(np.full((1, 5), root["speed_kn"]))["T"][0] <= 8.0
    assert constant_speed_for_arrival(obj, 8.0, 16.0, 20.0) == {"speed_kn": 8.0, "binding": False}
    out_of_reach = constant_speed_for_arrival(obj, 8.0, 16.0, 5.0)
    assert out_of_reach["speed_kn"] is None and out_of_reach["needed_kn"] == pytest.approx(20.0, rel=1e-9)
    late = optimise_speeds(
        pb, Voyage(power=PowerModel(), weights=(0, 0, 1), arrival_hours=5.0), route, 8.0, 16.0, n_random=0
    )
    assert not late["feasible"] and any("later than the arrival" in r for r in late["cost"]["reasons"])


def test_time_weight_raises_the_speed_above_the_arrival_speed():
    # with w_T large enough the best constant speed is faster than the one that just arrives in time
    pb = uniform_problem(start=[0, 0], end=[100, 0], speed=12.0, alpha=0.5, extent=(-10, 110, -10, 10))
    route = straight_route(pb, 4)
    voyage = Voyage(power=PowerModel(), weights=(3.0, 0.0, 1.0), arrival_hours=12.0, speed_range=(8.0, 16.0))
    out = optimise_speeds(pb, voyage, route, n_random=0)
    # S(v) = w_T L / v + K_h (v k)^3 L / v / 1000: minimum where 2 K_h k^3 v^3 / 1000 = w_T
    v_star = (3.0 * 1000.0 / (2.0 * K_H * KNOT_MS**3)) ** (1.0 / 3.0)
    assert 8.34 < v_star < 16.0
    np.testing.assert_allclose(out["speeds_kn"], v_star, rtol=1e-5)
    assert out["constant"]["speed_kn"] == pytest.approx(v_star, rel=1e-6)


def test_a_rising_sea_with_a_wave_limit_makes_the_ship_hurry():
    # Hs from dead ahead rises from 0 to 4 m over 12 h; the limit 3 m is reached at 9 h, so every piece
    # must start by then: the ship hurries although the arrival (12.5 h) would allow 8 kn
    x, y = np.array([-10.0, 110.0]), np.array([-10.0, 10.0])
    hours = np.array([0.0, 12.0, 40.0])
    values = np.zeros((3, 2, 2, 2))
    values[1:, ..., 0] = -4.0
    pb = plane_wave_problem([100, 0], x, y, hours, values)
    route = straight_route(pb, 9)
    free = optimise_speeds(pb, Voyage(power=PowerModel(), weights=(0, 0, 1), arrival_hours=12.5), route, 8.0, 16.0)
    assert free["feasible"] and free["cost"]["piece_hs_m"].max() > 3.0
    limited = Voyage(power=PowerModel(), weights=(0, 0, 1), arrival_hours=12.5, max_wave_height=3.0)
    out = optimise_speeds(pb, limited, route, 8.0, 16.0)
    assert out["feasible"], out["cost"]["reasons"]
    hs = out["cost"]["piece_hs_m"]
    assert hs.max() <= 3.0 and hs.max() == pytest.approx(3.0, abs=1e-4)  # the limit binds at the last piece
    assert out["cost"]["piece_hours"][-1] == pytest.approx(9.0, abs=1e-3)
    assert out["T"] < 12.0 and out["E"] > free["E"]
