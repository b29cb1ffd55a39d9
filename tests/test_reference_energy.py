"""Hand-computed checks of the independent energy reference
(benchmarks/baselines/reference_energy.py): SWOPP3 power in calm water, wind
and waves, energy, fuel and CO2, per-leg speeds, arrival and weather limits,
and the vectorised pricing against its scalar-loop twin. NumPy only."""

import math

import numpy as np
import pytest

from benchmarks.baselines import kwon_reference
from benchmarks.baselines.reference_cost import (
    CurrentGrid,
    ReferenceProblem,
    haversine_nm,
    plane_wave_problem,
    route_cost,
    uniform_problem,
)
from benchmarks.baselines.reference_energy import (
    FUEL_FACTORS,
    KNOT_MS,
    PowerModel,
    Voyage,
    power_kw,
    price_voyage_legs,
    voyage_cost,
    voyage_cost_loop,
    voyage_costs_batch,
)

K_H, K_A, A_W, K_W = 969.0 / 226.0, 0.153125, 11.1395, 125.0 / 432.0
SWOPP3 = PowerModel()
ENERGY = Voyage(power=SWOPP3, weights=(0.0, 0.0, 1.0))
SHIP = {"length_m": 120.0, "cb": 0.72, "displacement_m3": 15000.0}


def _east(**changes):
    """A steady uniform plane problem from (0, 0) to (100, 0) at 10 kn."""
    return uniform_problem(**{"start": [0, 0], "end": [100, 0], "speed": 10.0, "alpha": 0.5, **changes})


def _kwon(u, wind, wave, heading):
    return kwon_reference.speed_change_kn(u, wind, wave, heading, SHIP["length_m"], SHIP["cb"], SHIP["displacement_m3"])


def test_coefficients_and_fuel_factors():
    assert (SWOPP3.K_h, SWOPP3.K_a, SWOPP3.A_w, SWOPP3.K_w) == (K_H, K_A, A_W, K_W)
    assert FUEL_FACTORS == {"HFO": 3.114, "LFO": 3.151, "MDO": 3.206, "LNG": 2.750, "methanol": 1.375}
    assert KNOT_MS == 0.514444


@pytest.mark.parametrize("geometry", ["plane", "sphere"])
def test_calm_straight_route_energy(geometry):
    start, end = ([0, 0], [100, 0]) if geometry == "plane" else ([23.0, 37.0], [25.0, 38.0])
    pb = uniform_problem(geometry=geometry, start=start, end=end, speed=10.0, alpha=0.5)
    L = 100.0 if geometry == "plane" else float(haversine_nm(np.array(start, float), np.array(end, float)))
    route = np.array([start, end], float)
    for v in (8.0, 12.0, 16.0):
        res = voyage_cost(pb, ENERGY, route, [v])
        assert res["T"] == pytest.approx(L / v, rel=1e-12)
        assert res["energy_MWh"] == pytest.approx(K_H * (v * 0.514444) ** 3 * (L / v) / 1000.0, rel=1e-12)
        assert res["S"] == pytest.approx(res["energy_MWh"], rel=1e-15)
        np.testing.assert_allclose(res["piece_power_kW"], K_H * (v * 0.514444) ** 3, rtol=1e-13)
        assert res["feasible"] and res["reasons"] == []


def test_per_leg_speeds_in_calm_water():
    pb = _east()
    route = np.array([[0, 0], [30, 0], [60, 40], [100, 0]], float)
    speeds = np.array([8.0, 13.0, 15.5])
    res = voyage_cost(pb, ENERGY, route, speeds)
    d = np.array([30.0, 50.0, math.hypot(40, 40)])
    np.testing.assert_allclose(res["leg_hours"], d / speeds, rtol=1e-13)
    np.testing.assert_allclose(res["eta_hours"], np.concatenate([[0], np.cumsum(d / speeds)]), rtol=1e-13)
    leg_e = K_H * (speeds * KNOT_MS) ** 3 * d / speeds / 1000
    np.testing.assert_allclose(res["leg_energy_MWh"], leg_e, rtol=1e-12)
    np.testing.assert_allclose(res["leg_mean_power_kW"], K_H * (speeds * KNOT_MS) ** 3, rtol=1e-12)
    assert res["energy_MWh"] == pytest.approx(leg_e.sum(), rel=1e-12)
    np.testing.assert_array_equal(res["leg_speed_kn"], speeds)


@pytest.mark.parametrize("W", [0.0, 5.0, 12.0])
def test_head_cross_and_tail_wind(W):
    v = 12.0 * KNOT_MS
    route = np.array([[0, 0], [100, 0]], float)
    head = voyage_cost(_east(wind=(-W, 0.0)), ENERGY, route, [12.0])
    np.testing.assert_allclose(head["piece_power_kW"], K_H * v**3 + K_A * v * ((v + W) ** 2 - v**2), rtol=1e-13)
    cross = voyage_cost(_east(wind=(0.0, W)), ENERGY, route, [12.0])
    np.testing.assert_allclose(
        cross["piece_power_kW"], K_H * v**3 + K_A * v * (v * math.hypot(v, W) - v**2), rtol=1e-13
    )
    tail = voyage_cost(_east(wind=(W, 0.0)), ENERGY, route, [12.0])
    np.testing.assert_allclose(tail["piece_power_kW"], K_H * v**3 + K_A * v * ((v - W) * abs(v - W) - v**2), rtol=1e-13)
    np.testing.assert_allclose(head["piece_wind_ms"], W, rtol=1e-15)
    assert head["energy_MWh"] == pytest.approx(head["piece_power_kW"][0] * 100 / 12 / 1000, rel=1e-12)


def test_power_is_never_negative():
    # a strong tail wind at low speed makes the closed form negative: P = max(0, ...)
    v, W = 4.0, 30.0
    raw = K_H * v**3 + K_A * v * (-((W - v) ** 2) - v**2)
    assert raw < 0
    assert power_kw(SWOPP3, v, [[1.0, 0.0]], [[W, 0.0]], [[0.0, 0.0]])[0] == 0.0


@pytest.mark.parametrize(
    ("wave", "theta"),
    [((-3.0, 0.0), 0.0), ((3.0, 0.0), math.pi), ((0.0, 3.0), math.pi / 2), ((-1.5, 1.5 * math.sqrt(3)), math.pi / 3)],
)
def test_wave_term(wave, theta):
    v = 10.0 * KNOT_MS
    res = voyage_cost(_east(wave=wave), ENERGY, np.array([[0, 0], [100, 0]], float), [10.0])
    H = math.hypot(*wave)
    expected = K_H * v**3 + A_W * H * H * v**1.5 * math.exp(-K_W * theta**3)
    np.testing.assert_allclose(res["piece_power_kW"], expected, rtol=1e-12)
    np.testing.assert_allclose(res["piece_hs_m"], H, rtol=1e-15)


def test_head_seas_cost_more_than_following_seas():
    route = np.array([[0, 0], [100, 0]], float)
    head = voyage_cost(_east(wave=(-2.0, 0.0)), ENERGY, route)["energy_MWh"]
    follow = voyage_cost(_east(wave=(2.0, 0.0)), ENERGY, route)["energy_MWh"]
    calm = voyage_cost(_east(), ENERGY, route)["energy_MWh"]
    assert head > follow > calm


@pytest.mark.parametrize("fuel", sorted(FUEL_FACTORS))
def test_fuel_and_co2(fuel):
    voyage = Voyage(power=SWOPP3, weights=(0.0, 0.0, 1.0), sfoc=175.0, fuel=fuel)
    res = voyage_cost(_east(wave=(1.0, 1.0), wind=(-3.0, 2.0)), voyage, np.array([[0, 0], [100, 0]], float), [11.0])
    assert res["fuel_t"] == pytest.approx(175.0 * res["energy_MWh"] / 1000.0, rel=1e-15)
    assert res["co2_t"] == pytest.approx(FUEL_FACTORS[fuel] * res["fuel_t"], rel=1e-15)
    default = voyage_cost(_east(), ENERGY, np.array([[0, 0], [100, 0]], float))
    assert default["fuel_t"] == pytest.approx(190.0 * default["energy_MWh"] / 1000, rel=1e-15)
    assert default["co2_t"] == pytest.approx(3.114 * default["fuel_t"], rel=1e-15)


def test_weights_combine_time_comfort_and_energy():
    pb = _east(model="beam", wave=(0.0, 1.5), wind=(2.0, 1.0), alpha=0.3)
    route = np.array([[0, 0], [40, 20], [100, 0]], float)
    mixed = voyage_cost(pb, Voyage(power=SWOPP3, weights=(2.0, 0.5, 0.25)), route, [9.0, 14.0])
    assert mixed["S"] == pytest.approx(2.0 * mixed["T"] + 0.5 * mixed["C"] + 0.25 * mixed["energy_MWh"], rel=1e-14)
    paper = voyage_cost(pb, Voyage(), route, [9.0, 14.0])
    assert paper["energy_MWh"] is None and paper["S"] == pytest.approx(0.3 * paper["T"] + 0.7 * paper["C"], rel=1e-14)
    with pytest.raises(ValueError, match="power model"):
        Voyage(weights=(0.0, 0.0, 1.0))


def test_arrival_reason_gives_both_times():
    route = np.array([[0, 0], [100, 0]], float)
    late = voyage_cost(_east(), Voyage(power=SWOPP3, arrival_hours=9.5), route, [10.0])
    assert not late["feasible"]
    assert any("10.000 h" in r and "9.500 h" in r for r in late["reasons"]), late["reasons"]
    assert voyage_cost(_east(), Voyage(power=SWOPP3, arrival_hours=10.0), route, [10.0])["feasible"]
    assert voyage_cost(_east(), Voyage(power=SWOPP3, arrival_hours=9.5), route, [10.6])["feasible"]


def test_weather_limits_name_piece_value_and_limit():
    route = np.array([[0, 0], [50, 0], [100, 0]], float)
    pb = _east(wave=(0.0, 4.0), wind=(15.0, 0.0))
    # (the bilinear sample of a uniform 15 may round a hair above 15: a limit at the value plus 1e-12)
    at = voyage_cost(pb, Voyage(power=SWOPP3, max_wave_height=4.0 + 1e-12, max_wind=15.0 + 1e-12), route)
    assert at["feasible"], at["reasons"]
    above = voyage_cost(pb, Voyage(power=SWOPP3, max_wave_height=3.5, max_wind=12.0), route)
    assert not above["feasible"]
    assert len(above["reasons"]) == 2 * 8
    assert "leg 0 (piece 1 of 4)" in above["reasons"][0]
    assert any("Hs 4.000 m" in r and "max_wave_height = 3.5 m" in r for r in above["reasons"])
    assert any("wind 15.000 m/s" in r and "max_wind = 12 m/s" in r for r in above["reasons"])


def test_time_beyond_the_last_step_and_speed_range():
    x, y, hours = np.array([-10.0, 110.0]), np.array([-10.0, 10.0]), np.array([0.0, 5.0])
    pb = plane_wave_problem([100, 0], x, y, hours, np.zeros((2, 2, 2, 4)), speed=10.0)
    res = voyage_cost(pb, ENERGY, np.array([[0, 0], [100, 0]], float), [10.0])
    assert not res["feasible"]
    assert any("piece 4 of 4" in r and "last step is 5.00 h" in r for r in res["reasons"]), res["reasons"]
    ranged = Voyage(power=SWOPP3, speed_range=(8.0, 12.0))
    slow = voyage_cost(_east(), ranged, np.array([[0, 0], [50, 0], [100, 0]], float), [7.5, 12.0])
    assert not slow["feasible"] and "outside the speed range" in slow["reasons"][0]


def _random_route(rng, geometry, n):
    if geometry == "plane":
        xs = np.linspace(0, 100, n)
        pts = np.column_stack([xs, rng.normal(0, 8, n)])
        pts[0], pts[-1] = [0, 0], [100, 0]
    else:
        f = np.linspace(0, 1, n)
        pts = np.column_stack([23.0 + 2.0 * f, 37.0 + 1.0 * f + rng.normal(0, 0.1, n)])
        pts[0], pts[-1] = [23.0, 37.0], [25.0, 38.0]
    return pts


def _rich_problem(geometry, speed_loss=True, current=True):
    """Time-varying waves and wind, a time-varying current grid, Kwon speed loss."""
    if geometry == "plane":
        x, y = np.linspace(-20, 120, 9), np.linspace(-50, 50, 7)
        start, end = [0, 0], [100, 0]
    else:
        x, y = np.linspace(22.0, 26.0, 9), np.linspace(35.5, 39.5, 7)
        start, end = [23.0, 37.0], [25.0, 38.0]
    hours = np.array([0.0, 4.0, 9.0, 30.0])
    T, Y, X = np.meshgrid(hours, np.arange(y.size), np.arange(x.size), indexing="ij")
    values = np.stack(
        [
            2.0 * np.sin(0.7 * X + 0.2 * T) - 0.5,
            1.5 * np.cos(0.5 * Y - 0.1 * T) + 0.3,
            8.0 * np.cos(0.3 * X * Y + 0.05 * T),
            6.0 * np.sin(0.4 * Y + 0.3 * X - 0.1 * T) - 2.0,
        ],
        axis=-1,
    )
    cur = CurrentGrid(x, y, hours, np.stack([1.2 * np.sin(0.3 * X + 0.1 * T), 0.8 * np.cos(0.4 * Y - 0.2 * T)], -1))
    return ReferenceProblem(
        geometry=geometry,
        start=start,
        end=end,
        speed=11.0,
        alpha=0.4,
        model="beam",
        Zw=np.array([[0.3, 0.05], [0.0, 0.25]]),
        Zv=np.array([[0.02, 0.0], [0.01, 0.03]]),
        x=x,
        y=y,
        hours=hours,
        values=values,
        departure_offset_hours=0.5,
        current=cur if current else None,
        speed_loss=_kwon if speed_loss else None,
    )


@pytest.mark.parametrize("geometry", ["plane", "sphere"])
def test_loop_and_vectorised_pricing_agree(geometry):
    pb = _rich_problem(geometry)
    voyage = Voyage(power=SWOPP3, weights=(0.7, 0.2, 0.05), sfoc=180.0, fuel="MDO")
    rng = np.random.default_rng(7)
    for _ in range(3):
        route = _random_route(rng, geometry, int(rng.integers(3, 7)))
        speeds = rng.uniform(8.0, 16.0, route.shape[0] - 1)
        vec, loop = voyage_cost(pb, voyage, route, speeds), voyage_cost_loop(pb, voyage, route, speeds)
        assert vec["feasible"] == loop["feasible"]
        for key in ("S", "T", "C", "energy_MWh", "fuel_t", "co2_t", "length_nm"):
            assert loop[key] == pytest.approx(vec[key], rel=1e-12), key
        for key in ("eta_hours", "leg_hours", "leg_energy_MWh"):
            np.testing.assert_allclose(loop[key], vec[key], rtol=1e-12, err_msg=key)
        batch = voyage_costs_batch(pb, voyage, np.stack([route, route]), np.stack([speeds, speeds]))
        assert batch["S"][1] == pytest.approx(vec["S"], rel=1e-14)
        assert batch["E"][0] == pytest.approx(vec["energy_MWh"], rel=1e-14)


@pytest.mark.parametrize("geometry", ["plane", "sphere"])
@pytest.mark.parametrize(("speed_loss", "current"), [(False, False), (True, False), (True, True)])
def test_equal_leg_speeds_reproduce_the_paper_cost(geometry, speed_loss, current):
    pb = _rich_problem(geometry, speed_loss=speed_loss, current=current)
    rng = np.random.default_rng(3)
    for _ in range(2):
        route = _random_route(rng, geometry, 5)
        ref = route_cost(pb, route)
        ours = voyage_cost(pb, Voyage(power=SWOPP3), route)
        same = voyage_cost(pb, Voyage(), route, np.full(4, pb.speed))
        for res in (ours, same):
            assert res["T"] == pytest.approx(ref["T"], rel=1e-12)
            assert res["C"] == pytest.approx(ref["C"], rel=1e-12)
            assert res["S"] == pytest.approx(ref["S"], rel=1e-12)
            np.testing.assert_allclose(res["eta_hours"], ref["eta_hours"], rtol=1e-12)
            assert res["feasible"] == ref["feasible"]


def test_legs_priced_one_by_one_add_up():
    pb = _rich_problem("plane")
    route = _random_route(np.random.default_rng(1), "plane", 5)
    speeds = np.array([9.0, 12.0, 15.0, 10.0])
    res = voyage_cost(pb, ENERGY, route, speeds)
    legs = price_voyage_legs(pb, ENERGY, route[:-1], route[1:], speeds, res["eta_hours"][:-1])
    np.testing.assert_allclose(legs["energy"], res["leg_energy_MWh"], rtol=1e-12)
    np.testing.assert_allclose(legs["arrival"], res["eta_hours"][1:], rtol=1e-12)
    assert legs["cost"].sum() == pytest.approx(res["S"], rel=1e-12)
