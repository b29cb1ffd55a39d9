"""Cold solves of voyages whose energy optimum is known: the default solver, through the command line.

Each test writes a scenario and its field to files, runs ``shiproute solve`` in a fresh process
(compilation included, as a user meets it) and checks the result against an optimum that does
not come from this package:

- calm water, a fixed arrival: by Jensen's inequality the best voyage sails the straight line
  at the one speed ``L / T``, so ``E = K_h v^3 T`` (closed form);
- a uniform head wind ``W``: ``P(v) = K_h v^3 + K_a v ((v + W)^2 - v^2)`` is convex too, the
  same argument gives ``E = P(L / T) T``;
- head seas that die out after eight hours: the best speeds are slow in the seas and fast after;
  the optimum is the independent speed-profile optimiser of ``benchmarks/baselines`` (SLSQP on
  the float64 reference evaluator) on the straight line;
- a storm cell above the wave limit on the straight line: the solver must keep the limit, by
  detouring round a standing cell or, with free speeds, by timing its passage past a moving one.
  The reference evaluator, fed the raw arrays, confirms the limit, the arrival and the energy.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from benchmarks.baselines.reference_cost import ReferenceProblem, straight_route
from benchmarks.baselines.reference_energy import PowerModel, Voyage, voyage_cost
from benchmarks.baselines.speed_profile import optimise_speeds

pytestmark = pytest.mark.slow

KNOT = 0.514444  # m/s
K_H, K_A = 969.0 / 226.0, 0.153125  # SWOPP3's coefficients
LENGTH_NM = 300.0


def _solve(tmp_path, field: xr.Dataset, arrival: float, speed_range, limits=None) -> dict:
    """Write the scenario and its field, solve it in a fresh process, return the result JSON."""
    field.to_netcdf(tmp_path / "field.nc")
    lines = [
        'geometry = "plane"',
        "start = [0.0, 0.0]",
        f"end = [{LENGTH_NM}, 0.0]",
        "speed = 12.0",
        f"arrival = {arrival}",
        "[field]",
        'file = "field.nc"',
        "[waypoints]",
        "spacing = 10.0",
        "[ship]",
        'power = "swopp3"',
        f"speed_range = [{speed_range[0]}, {speed_range[1]}]",
        "[objective]",
        "energy = 1.0",
    ]
    if limits:
        lines += ["[limits]"] + [f"{key} = {value}" for key, value in limits.items()]
    scenario = tmp_path / "voyage.toml"
    scenario.write_text("\n".join(lines) + "\n")
    out = tmp_path / "result.json"
    command = [sys.executable, "-m", "shiproute_jax.cli", "solve", str(scenario), "--out", str(out), "-q"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(out.read_text())


def _field(hours, x, y, wave=None, wind=None) -> xr.Dataset:
    """A field on (time, y, x); ``wave`` and ``wind`` are (east, north) arrays of that shape or None."""
    shape = (len(hours), len(y), len(x))
    zeros = np.zeros(shape)
    wave = (zeros, zeros) if wave is None else wave
    variables = {"wave_u": (("time", "y", "x"), wave[0]), "wave_v": (("time", "y", "x"), wave[1])}
    if wind is not None:
        variables["wind_u"] = (("time", "y", "x"), wind[0])
        variables["wind_v"] = (("time", "y", "x"), wind[1])
    return xr.Dataset(variables, coords={"time": np.asarray(hours, float), "y": y, "x": x})


def _reference(field: xr.Dataset) -> ReferenceProblem:
    names = ["wave_u", "wave_v"] + (["wind_u", "wind_v"] if "wind_u" in field else [])
    values = np.stack([field[name].values for name in names], axis=-1)
    return ReferenceProblem(
        geometry="plane",
        start=[0.0, 0.0],
        end=[LENGTH_NM, 0.0],
        speed=12.0,
        alpha=0.5,
        model="beam",
        Zw=np.eye(2),
        Zv=np.zeros((2, 2)),
        x=field.x.values,
        y=field.y.values,
        hours=field.time.values,
        values=values,
    )


def _checked_against_the_reference(result, field, voyage) -> dict:
    """The reference evaluator's cost of the solved route and speeds; it must agree with the result."""
    priced = voyage_cost(_reference(field), voyage, np.array(result["route"]), np.array(result["speeds_kn"]))
    assert priced["feasible"], priced["reasons"]
    assert result["feasible"]
    assert priced["energy_MWh"] == pytest.approx(result["cost"]["energy_MWh"], rel=1e-6)
    assert priced["T"] == pytest.approx(result["cost"]["T"], rel=1e-6)
    return priced


@pytest.mark.parametrize("head_wind", [0.0, 10.0], ids=["calm", "head-wind-10-m-s"])
def test_a_uniform_sea_is_crossed_straight_at_the_one_speed_that_arrives_on_time(tmp_path, head_wind):
    arrival = 25.0
    x, y = np.array([-10.0, LENGTH_NM + 10.0]), np.array([-20.0, 20.0])
    wind = (np.full((1, 2, 2), -head_wind), np.zeros((1, 2, 2)))
    field = _field([0.0], x, y, wind=wind)
    result = _solve(tmp_path, field, arrival, (8.0, 16.0))
    v = LENGTH_NM / arrival * KNOT
    power_kw = K_H * v**3 + K_A * v * ((v + head_wind) ** 2 - v**2)
    closed_form = power_kw * arrival / 1000.0
    assert result["cost"]["energy_MWh"] == pytest.approx(closed_form, rel=3e-3)
    assert result["cost"]["energy_MWh"] >= closed_form * (1 - 1e-9)  # nothing beats the optimum
    assert result["cost"]["T"] <= arrival + 1e-9
    assert result["cost"]["length_nm"] == pytest.approx(LENGTH_NM, rel=2e-3)
    assert np.allclose(result["speeds_kn"], LENGTH_NM / arrival, rtol=0.03)
    voyage = Voyage(power=PowerModel(), weights=(0.0, 0.0, 1.0), arrival_hours=arrival, speed_range=(8.0, 16.0))
    _checked_against_the_reference(result, field, voyage)


def test_head_seas_that_die_out_are_met_slowly_and_the_calm_after_them_fast(tmp_path):
    arrival, hours = 25.0, [0.0, 8.0, 8.5, 40.0]
    x, y = np.array([-10.0, LENGTH_NM + 10.0]), np.array([-10.0, 10.0])
    wave_east = np.zeros((4, 2, 2))
    wave_east[:2] = -4.0  # 4 m seas from dead ahead until 8 h, calm from 8.5 h
    field = _field(hours, x, y, wave=(wave_east, np.zeros_like(wave_east)))
    result = _solve(tmp_path, field, arrival, (8.0, 16.0))
    voyage = Voyage(power=PowerModel(), weights=(0.0, 0.0, 1.0), arrival_hours=arrival, speed_range=(8.0, 16.0))
    priced = _checked_against_the_reference(result, field, voyage)
    problem = _reference(field)
    best = optimise_speeds(problem, voyage, straight_route(problem, 29), n_random=1)
    assert result["cost"]["energy_MWh"] <= best["E"] * 1.005
    assert result["cost"]["energy_MWh"] <= 0.95 * best["constant"]["E"]  # slowing in the seas pays
    hours_at_legs = priced["eta_hours"][:-1]
    speeds = np.array(result["speeds_kn"])
    assert speeds[hours_at_legs < 6.0].mean() < speeds[hours_at_legs > 9.0].mean() - 2.0


def _storm(hours, x, y, centre, radius_nm):
    X, Y = np.meshgrid(x, y)
    hs = np.stack(
        [1.0 + 9.0 * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * radius_nm**2)) for cx, cy in map(centre, hours)]
    )
    return hs


@pytest.mark.parametrize(
    "name, centre, radius_nm, arrival",
    [
        ("standing-cell-detour", lambda t: (150.0, 0.0), 30.0, 30.0),
        ("passing-cell-wait", lambda t: (100.0, -120.0 + 10.0 * t), 25.0, 36.0),
    ],
    ids=["standing-cell-detour", "passing-cell-wait"],
)
def test_a_storm_above_the_wave_limit_is_avoided_and_the_arrival_kept(tmp_path, name, centre, radius_nm, arrival):
    hours = np.arange(0.0, 49.0, 2.0)
    x, y = np.linspace(-20.0, 320.0, 69), np.linspace(-120.0, 120.0, 49)
    hs = _storm(hours, x, y, centre, radius_nm)  # 10 m at the centre, 1 m around; the limit is 6 m
    field = _field(hours, x, y, wave=(-hs, np.zeros_like(hs)))  # from ahead of an eastbound ship
    problem = _reference(field)
    voyage = Voyage(
        power=PowerModel(), weights=(0.0, 0.0, 1.0), arrival_hours=arrival, speed_range=(6.0, 16.0), max_wave_height=6.0
    )
    straight = straight_route(problem, 29)  # 30 legs of 10 nm
    naive = voyage_cost(problem, voyage, straight, np.full(len(straight) - 1, LENGTH_NM / arrival))
    assert not naive["feasible"]  # the straight line at the constant speed meets the storm
    result = _solve(tmp_path, field, arrival, (6.0, 16.0), limits={"max_wave_height": 6.0})
    priced = _checked_against_the_reference(result, field, voyage)
    assert np.max(priced["piece_hs_m"]) <= 6.0
    assert priced["T"] <= arrival + 1e-9
    if name == "standing-cell-detour":
        assert np.max(np.abs(np.array(result["route"])[:, 1])) > 30.0  # round the cell, not through it
    else:
        # The cell crosses the line at 100 nm 12 h out, when the constant-speed ship is there. On the
        # straight line the best the speeds can do (SLSQP with the limit as a constraint) is to race
        # ahead of it; the voyage must do at least as well, timing its passage with its speeds.
        timed_straight = optimise_speeds(problem, voyage, straight, n_random=1)
        assert timed_straight["feasible"]
        assert result["cost"]["energy_MWh"] <= timed_straight["E"] * (1 + 1e-6)
        assert max(result["speeds_kn"]) - min(result["speeds_kn"]) > 2.0
