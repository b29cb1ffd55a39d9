"""Speed loss and currents (the ship's speed ``u + F`` and the water it sails in).

Three kinds of checks:

* conformance: ``evaluate`` (the command and ``evaluate_exact``) against the
  independent float64 evaluator in ``benchmarks/baselines/reference_cost.py``,
  fed with the raw arrays this file writes (its own unit conversions, its own
  Kwon model from ``kwon_reference.py``), to 1e-9 relative;
* physics: head seas slow the ship more than following seas, which slow it
  more than calm water; a following current saves exactly ``L/u - L/(u+c)``;
  a cross current faster than the ship makes a route infeasible, with a reason;
  the sweep move's frozen-time correction is first order (error ``O(eps^2)``);
* smoke: the kernel, polish/finish, the studies and the exports all run with
  both features, on tiny budgets.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import xarray as xr

from benchmarks.baselines import kwon_reference
from benchmarks.baselines.reference_cost import CurrentGrid, ReferenceProblem, route_cost, wave_vector_from_vhm0
from shiproute_jax.cli import main
from shiproute_jax.evaluation import evaluate_exact
from shiproute_jax.loading import load_problem

KNOTS_PER_MS = 1.943844  # the contract's conversion of Copernicus uo/vo
SHIP = {"length_m": 120.0, "block_coefficient": 0.72, "displacement_m3": 15000.0, "loading": "laden", "hull": "general"}

# --------------------------------------------------------------------------
# Files: a small TOML writer and a forecast with waves, wind and currents


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def write_scenario(path: pathlib.Path, top: dict, **tables) -> pathlib.Path:
    lines = [f"{key} = {_toml_value(value)}" for key, value in top.items()]
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in table.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


class Forecast:
    """Raw arrays of a forecast, written to NetCDF and handed, converted by this file, to the reference."""

    def __init__(self, geometry: str, steady: bool, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.geometry = geometry
        if geometry == "plane":
            self.x, self.y = np.linspace(-20.0, 120.0, 8), np.linspace(-50.0, 50.0, 6)
            self.cx, self.cy = np.linspace(-30.0, 130.0, 9), np.linspace(-60.0, 60.0, 7)
        else:
            self.x, self.y = np.linspace(19.0, 27.0, 9), np.linspace(33.0, 41.0, 8)
            self.cx, self.cy = np.linspace(18.5, 27.5, 10), np.linspace(32.5, 41.5, 7)
        self.hours = np.array([0.0]) if steady else np.array([0.0, 4.0, 9.0, 15.0, 40.0])
        nt = self.hours.size
        shape, current_shape = (nt, self.y.size, self.x.size), (nt, self.cy.size, self.cx.size)
        self.vhm0 = rng.uniform(1.0, 5.0, shape)
        self.vmdr = rng.uniform(0.0, 360.0, shape)
        self.u10 = rng.uniform(-12.0, 12.0, shape)
        self.v10 = rng.uniform(-12.0, 12.0, shape)
        self.uo = rng.uniform(-0.8, 0.8, current_shape)  # m/s
        self.vo = rng.uniform(-0.8, 0.8, current_shape)

    def _coords(self, x, y):
        names = ("x", "y") if self.geometry == "plane" else ("longitude", "latitude")
        coords = {names[0]: x, names[1]: y}
        dims = (names[1], names[0])
        if self.hours.size > 1:
            coords["time"] = self.hours
            return coords, ("time",) + dims
        return coords, dims

    def _squeeze(self, a):
        return a if self.hours.size > 1 else a[0]

    def waves_dataset(self, wind: bool = True) -> xr.Dataset:
        coords, dims = self._coords(self.x, self.y)
        data = {"VHM0": (dims, self._squeeze(self.vhm0)), "VMDR": (dims, self._squeeze(self.vmdr))}
        if wind:
            data.update(u10=(dims, self._squeeze(self.u10)), v10=(dims, self._squeeze(self.v10)))
        return xr.Dataset(data, coords=coords)

    def currents_dataset(self) -> xr.Dataset:
        coords, dims = self._coords(self.cx, self.cy)
        return xr.Dataset({"uo": (dims, self._squeeze(self.uo)), "vo": (dims, self._squeeze(self.vo))}, coords=coords)

    def reference(self, start, end, speed, alpha, model, wind=True, currents=True, kwon=False, samples_per_leg=4):
        waves = wave_vector_from_vhm0(self.vhm0, self.vmdr)
        values = np.concatenate([waves, np.stack([self.u10, self.v10], -1)], -1) if wind else waves
        current = None
        if currents:
            current = CurrentGrid(self.cx, self.cy, self.hours, KNOTS_PER_MS * np.stack([self.uo, self.vo], -1))
        loss = None
        if kwon:

            def loss(u, wind_ms, wave_m, heading):
                return kwon_reference.speed_change_kn(
                    u,
                    wind_ms,
                    wave_m,
                    heading,
                    SHIP["length_m"],
                    SHIP["block_coefficient"],
                    SHIP["displacement_m3"],
                    SHIP["loading"],
                    SHIP["hull"],
                    has_wind=wind,
                )

        return ReferenceProblem(
            geometry=self.geometry,
            start=start,
            end=end,
            speed=speed,
            alpha=alpha,
            model=model,
            Zw=np.array([[1.0, 0.1], [0.0, 0.9]]),
            Zv=np.array([[0.02, 0.0], [0.01, 0.03]]),
            x=self.x,
            y=self.y,
            hours=self.hours,
            values=values,
            samples_per_leg=samples_per_leg,
            current=current,
            speed_loss=loss,
        )


def wiggly_route(start, end, n: int, amplitude: float, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    f = np.linspace(0.0, 1.0, n)
    start, end = np.asarray(start, float), np.asarray(end, float)
    normal = np.array([-(end - start)[1], (end - start)[0]]) / np.linalg.norm(end - start)
    offsets = np.r_[0.0, rng.uniform(-amplitude, amplitude, n - 2), 0.0]
    return start + f[:, None] * (end - start) + offsets[:, None] * normal


# Each case: geometry, steady, wind in the file, currents (None, "same" file, "own" file), Kwon, comfort model.
CASES = {
    "plane-currents-steady": ("plane", True, True, "own", False, "beam"),
    "plane-kwon-unsteady": ("plane", False, True, None, True, "linear"),
    "plane-both-unsteady": ("plane", False, True, "own", True, "beam"),
    "plane-both-no-wind": ("plane", False, False, "same", True, "beam"),
    "sphere-currents-unsteady": ("sphere", False, True, "same", False, "linear"),
    "sphere-both-unsteady": ("sphere", False, True, "own", True, "beam"),
}


def build_case(name: str, folder: pathlib.Path):
    geometry, steady, wind, currents, kwon, model = CASES[name]
    forecast = Forecast(geometry, steady, seed=len(name))
    start, end = ((0.0, 0.0), (100.0, 10.0)) if geometry == "plane" else ((20.5, 34.5), (24.0, 38.0))
    waves = forecast.waves_dataset(wind)
    if currents == "same":
        waves = waves.merge(forecast.currents_dataset().interp({k: waves[k] for k in waves.coords if k != "time"}))
        # the reference must see what the file holds: the currents interpolated to the waves' grid
        forecast.uo, forecast.vo = (
            waves["uo"].values.reshape((forecast.hours.size,) + waves["uo"].shape[-2:]),
            waves["vo"].values.reshape((forecast.hours.size,) + waves["vo"].shape[-2:]),
        )
        forecast.cx, forecast.cy = forecast.x, forecast.y
    waves.to_netcdf(folder / "field.nc")
    tables = {
        "field": {"file": "field.nc"},
        "waypoints": {"samples_per_leg": 4},
        "comfort": {"model": model, "Zw": [[1.0, 0.1], [0.0, 0.9]], "Zv": [[0.02, 0.0], [0.01, 0.03]]},
    }
    if currents == "own":
        forecast.currents_dataset().to_netcdf(folder / "currents.nc")
        tables["currents"] = {"file": "currents.nc"}
    if kwon:
        tables["ship"] = {"speed_loss": "kwon", **SHIP}
    top = {"geometry": geometry, "start": list(start), "end": list(end), "speed": 12.0, "alpha": 0.6}
    scenario = write_scenario(folder / "scenario.toml", top, **tables)
    reference = forecast.reference(start, end, 12.0, 0.6, model, wind=wind, currents=currents is not None, kwon=kwon)
    amplitude = 15.0 if geometry == "plane" else 0.6
    return scenario, reference, wiggly_route(start, end, 12, amplitude)


QUICK_CASES = ("plane-both-unsteady",)


@pytest.mark.parametrize(
    "name", [n if n in QUICK_CASES else pytest.param(n, marks=pytest.mark.slow) for n in sorted(CASES)]
)
def test_evaluate_exact_matches_the_independent_reference(name, tmp_path):
    scenario, reference, route = build_case(name, tmp_path)
    cost = evaluate_exact(load_problem(scenario), route)
    expected = route_cost(reference, route)
    assert expected["feasible"] and cost.feasible
    for key in ("S", "T", "C", "length_nm"):
        assert getattr(cost, key) == pytest.approx(expected[key], rel=1e-9), key
    np.testing.assert_allclose(cost.eta_hours, expected["eta_hours"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cost.leg_cost, expected["leg_cost"], rtol=1e-9, atol=1e-12)
    # the features are really on: time differs from the constant-speed time
    assert abs(cost.T - cost.length_nm / 12.0) > 1e-3 * cost.T


def evaluate_cli(scenario: pathlib.Path, route, capsys) -> dict:
    path = scenario.parent / "route.json"
    path.write_text(json.dumps({"route": np.asarray(route).tolist()}))
    code = main(["evaluate", str(scenario), str(path)])
    out = capsys.readouterr().out
    assert code == 0
    return json.loads(out)


@pytest.mark.parametrize("name", ["sphere-both-unsteady", pytest.param("plane-both-no-wind", marks=pytest.mark.slow)])
def test_the_evaluate_command_matches_the_reference(name, tmp_path, capsys):
    scenario, reference, route = build_case(name, tmp_path)
    printed = evaluate_cli(scenario, route, capsys)
    expected = route_cost(reference, route)
    assert printed["feasible"] is True
    for key in ("S", "T", "C", "length_nm"):
        assert printed[key] == pytest.approx(expected[key], rel=1e-9), key


# --------------------------------------------------------------------------
# Physics with the same sea


def inline_scenario(
    folder, *, wave=(0.0, 0.0), current=None, kwon=False, speed=10.0, end=(100.0, 0.0), name="s.toml", optimiser=None
):
    field = {"wave": list(wave)}
    if current is not None:
        field["current"] = list(current)
    tables = {"field": field, "waypoints": {"spacing": 10.0}}
    if kwon:
        tables["ship"] = {"speed_loss": "kwon", **SHIP}
    if optimiser:
        tables["optimiser"] = optimiser
    top = {"geometry": "plane", "start": [0.0, 0.0], "end": list(end), "speed": speed, "alpha": 1.0}
    return write_scenario(folder / name, top, **tables)


STRAIGHT = np.column_stack([np.linspace(0.0, 100.0, 11), np.zeros(11)])


def test_head_seas_slow_the_ship_more_than_following_seas_and_those_more_than_calm(tmp_path):
    # Sailing east; waves of 4 m going west meet the bow, going east they follow.
    hours = {}
    for sea, wave in (("head", (-4.0, 0.0)), ("following", (4.0, 0.0)), ("calm", (0.0, 0.0))):
        problem = load_problem(inline_scenario(tmp_path, wave=wave, kwon=True, name=f"{sea}.toml"))
        hours[sea] = evaluate_exact(problem, STRAIGHT).T
    assert hours["head"] > hours["following"] > hours["calm"]
    assert hours["calm"] == pytest.approx(10.0, rel=1e-12)  # no sea, no loss
    # the same without the speed-loss model: every sea takes the calm time
    assert evaluate_exact(load_problem(inline_scenario(tmp_path, wave=(-4.0, 0.0))), STRAIGHT).T == pytest.approx(
        10.0, rel=1e-12
    )


@pytest.mark.parametrize("c", [0.5, 2.0, 6.0])
def test_a_following_current_saves_exactly_the_difference_of_the_times(c, tmp_path, capsys):
    u, L = 10.0, 100.0
    calm = evaluate_cli(inline_scenario(tmp_path, name="calm.toml"), STRAIGHT, capsys)["T"]
    helped = evaluate_cli(inline_scenario(tmp_path, current=(c, 0.0), name="helped.toml"), STRAIGHT, capsys)["T"]
    assert calm - helped == pytest.approx(L / u - L / (u + c), rel=1e-12)
    against = evaluate_cli(inline_scenario(tmp_path, current=(-c, 0.0), name="against.toml"), STRAIGHT, capsys)["T"]
    assert against == pytest.approx(L / (u - c), rel=1e-12)


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_a_cross_current_faster_than_the_ship_is_infeasible_with_a_reason(tmp_path, capsys):
    scenario = inline_scenario(
        tmp_path,
        current=(0.0, 12.0),
        optimiser={"rounds": 1, "steps_per_round": 2, "polish": False, "refine_rounds": 0},
    )
    printed = evaluate_cli(scenario, STRAIGHT, capsys)
    assert printed["feasible"] is False
    assert printed["reasons"] and all("headway against the current" in r for r in printed["reasons"])
    assert "leg 0" in printed["reasons"][0]
    out = tmp_path / "r.json"
    code = main(["solve", str(scenario), "--out", str(out), "-q"])
    capsys.readouterr()
    result = json.loads(out.read_text())
    assert code == 1 and result["feasible"] is False
    assert any("headway" in r for r in result["reasons"])
    # just below the ship's speed it is feasible again
    assert (
        evaluate_cli(inline_scenario(tmp_path, current=(0.0, 9.9), name="ok.toml"), STRAIGHT, capsys)["feasible"]
        is True
    )


# --------------------------------------------------------------------------
# The sweep move's frozen-time, first-order correction


@pytest.mark.slow
def test_shift_deltas_are_first_order_exact_on_an_unsteady_field_with_currents(tmp_path):
    from shiproute_jax.kernel.land import empty_land
    from shiproute_jax.kernel.moves import Context, make_chain, shift_deltas

    scenario, _, route = build_case("plane-both-unsteady", tmp_path)
    problem = load_problem(scenario)
    model = problem.cost_model()  # the kernel's model: smoothed sectors, fixed-point arrival sweeps
    exact = dataclasses.replace(model, exact_arrivals=True)  # the full recomputation: a scan over legs
    rng = np.random.default_rng(5)
    directions = rng.normal(size=route.shape)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    with jax.enable_x64(True):
        land = type(empty_land())(*(jnp.asarray(np.asarray(a), jnp.float64) for a in empty_land()))
        params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64), problem.cost_params(dtype=np.float64))
        context = Context(params=params, field=problem.kernel_arrays(jnp.float64), land=land)
        points = jnp.asarray(route)
        count = jnp.int32(route.shape[0])
        energy = jax.jit(lambda p: make_chain(p, count, context, exact, False).energy)
        deltas = jax.jit(lambda chain, proposal: shift_deltas(chain, proposal, context, model, False).delta)
        chain = make_chain(points, count, context, model, False)
        base = float(energy(points))
        errors, sizes = [], []
        for eps in (0.5, 0.25, 0.125):
            proposal = points + eps * jnp.asarray(directions)
            delta = np.asarray(deltas(chain, proposal))
            moved = [float(energy(points.at[k].set(proposal[k]))) - base for k in range(1, route.shape[0] - 1)]
            errors.append(float(np.max(np.abs(delta[1:-1] - moved))))
            sizes.append(float(np.max(np.abs(moved))))
    # second order: halving the shift divides the error by about four (a missed first-order term: by two)
    assert errors[1] < errors[0] / 3.0 and errors[2] < errors[1] / 3.0, errors
    assert errors[2] < 0.01 * sizes[2], (errors, sizes)


@pytest.mark.slow
def test_a_route_priced_from_a_nearby_timetable_matches_the_full_recomputation(tmp_path):
    """The kernel prices a move's route once, at the old chain's arrival times, plus a Newton step on the timetable."""
    from shiproute_jax.kernel.cost import evaluate_route
    from shiproute_jax.kernel.moves import predict_arrivals

    scenario, _, route = build_case("plane-both-unsteady", tmp_path)
    problem = load_problem(scenario)
    model = problem.cost_model()
    exact = dataclasses.replace(model, exact_arrivals=True)
    rng = np.random.default_rng(7)
    moved = route.copy()
    moved[1:-1:2] += 0.5 * rng.normal(size=moved[1:-1:2].shape)  # every other waypoint, as a sweep moves them
    with jax.enable_x64(True):
        params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float64), problem.cost_params(dtype=np.float64))
        field = problem.kernel_arrays(jnp.float64)
        count = jnp.int32(route.shape[0])
        old = evaluate_route(jnp.asarray(route), count, params, field, model)
        full = evaluate_route(jnp.asarray(moved), count, params, field, exact)
        # one fixed-point sweep from the old timetable (as whole-route moves do), then the Newton step
        warm = evaluate_route(jnp.asarray(moved), count, params, field, model, old.arrival_hours, 1)
        cold = evaluate_route(jnp.asarray(moved), count, params, field, model)  # two sweeps from constant speed
        # no sweep: the old legs' hours scaled by their new lengths, then the Newton step (as whole-route moves do)
        guess = predict_arrivals(old, jnp.asarray(moved), model)
        predicted = evaluate_route(jnp.asarray(moved), count, params, field, model, guess, 0)
    warm_error, cold_error = abs(float(warm.S) / float(full.S) - 1.0), abs(float(cold.S) / float(full.S) - 1.0)
    predicted_error = abs(float(predicted.S) / float(full.S) - 1.0)
    print("relative error of the cost: warm", warm_error, "predicted", predicted_error, "cold", cold_error)
    assert warm_error < 1e-5 and warm_error <= 2.0 * cold_error, (warm_error, cold_error)
    assert predicted_error < 1e-5 and predicted_error <= 2.0 * cold_error, (predicted_error, cold_error)
    assert np.allclose(warm.arrival_hours, full.arrival_hours, rtol=0, atol=1e-4)
    assert np.allclose(predicted.arrival_hours, full.arrival_hours, rtol=0, atol=1e-4)


# --------------------------------------------------------------------------
# Everything runs with both features (tiny budgets)

TINY = {"rounds": 2, "steps_per_round": 4, "temperatures": 3, "refine_rounds": 1, "polish_steps": 5, "patience": 0}


def both_features_scenario(folder: pathlib.Path, members: int = 0) -> pathlib.Path:
    forecast = Forecast("plane", steady=False, seed=3)
    forecast.vhm0 *= 0.5  # a gentler sea, so that the tiny budget finds a feasible route
    waves = forecast.waves_dataset()
    if members:
        waves = xr.concat([waves * (1.0 + 0.2 * m) for m in range(members)], dim="member").assign_coords(
            member=np.arange(members)
        )
        waves["VMDR"] = waves["VMDR"].clip(0.0, 360.0)
    waves.to_netcdf(folder / "field.nc")
    forecast.currents_dataset().to_netcdf(folder / "currents.nc")
    top = {"geometry": "plane", "start": [0.0, 0.0], "end": [100.0, 10.0], "speed": 12.0, "alpha": 0.6}
    return write_scenario(
        folder / "both.toml",
        top,
        field={"file": "field.nc"},
        currents={"file": "currents.nc"},
        waypoints={"spacing": 20.0, "samples_per_leg": 2},
        ship={"speed_loss": "kwon", **SHIP},
        optimiser=TINY,
    )


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_solve_and_every_export_run_with_currents_and_speed_loss(tmp_path, capsys):
    scenario = both_features_scenario(tmp_path)
    paths = {kind: tmp_path / f"r.{kind}" for kind in ("json", "geojson", "gpx", "csv")}
    code = main(
        [
            "solve",
            str(scenario),
            "--out",
            str(paths["json"]),
            "--geojson",
            str(paths["geojson"]),
            "--gpx",
            str(paths["gpx"]),
            "--csv",
            str(paths["csv"]),
            "-q",
        ]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    result = json.loads(paths["json"].read_text())
    assert code == 0 and result["feasible"] is True
    # the reported cost is the exact one of the reported route
    cost = evaluate_exact(load_problem(scenario), np.asarray(result["route"]))
    assert result["cost"]["S"] == pytest.approx(cost.S, rel=1e-9)
    np.testing.assert_allclose(result["eta_hours"], cost.eta_hours, rtol=1e-9)
    feature = json.loads(paths["geojson"].read_text())["features"][0]
    assert feature["geometry"]["type"] == "LineString" and len(feature["geometry"]["coordinates"]) == len(
        result["route"]
    )
    assert paths["gpx"].read_text().count("<rtept") == len(result["route"])
    assert len(paths["csv"].read_text().strip().splitlines()) == len(result["route"]) + 1


@pytest.mark.slow
def test_studies_run_with_currents_and_speed_loss(tmp_path):
    from shiproute_jax.studies import sweep_alpha, sweep_departure, sweep_members

    problem = load_problem(both_features_scenario(tmp_path))
    for study in (sweep_alpha(problem, [0.3, 0.9], seed=0), sweep_departure(problem, [0.0, 6.0], seed=0)):
        assert len(study.entries) == 2
        for entry in study.entries:
            assert entry.feasible and np.isfinite(entry.cost["S"])
            # each entry's cost is the exact one of its route, at its alpha and departure
            exact = evaluate_exact(
                problem, entry.route, alpha=entry.alpha, departure_offset=entry.departure_offset_hours
            )
            assert entry.cost["S"] == pytest.approx(exact.S, rel=1e-9)
    ensemble = load_problem(both_features_scenario(_sub(tmp_path), members=2))
    members = sweep_members(ensemble, seed=0)
    assert len(members.entries) == 2 and all(entry.feasible for entry in members.entries)


def _sub(path: pathlib.Path) -> pathlib.Path:
    folder = path / "ensemble"
    folder.mkdir()
    return folder
