"""`shiproute sweep` studies: alpha x departure x member axes, the study.nc Dataset, and refusals (SPEC 7)."""

import json

import numpy as np
import pytest
from test_cli import run  # noqa: E402 - the same runner as the CLI tests

SCENARIO = """
geometry = "plane"
start = [0.0, 0.0]
end = [100.0, 0.0]
speed = 10.0
alpha = 0.9
departure = "2026-01-15T00:00:00"

[comfort]
model = "beam"

[field]
file = "field.nc"

[waypoints]
spacing = 10.0

[optimiser]
seed = 1
rounds = 4
refine_rounds = 1
steps_per_round = 10
polish_steps = 10
"""


def write_growing_sea(folder, text=SCENARIO):
    """``folder/scenario.toml`` (``text``) and its beam sea that grows over two days (2026-01-15T00 to 17T00, 6-hourly)."""
    import xarray as xr

    hours = np.arange(0.0, 49.0, 6.0)
    x, y = np.linspace(-10, 110, 13), np.linspace(-60, 60, 13)
    growing = np.broadcast_to((0.2 + hours / 24.0)[:, None, None], (hours.size, y.size, x.size))
    times = np.datetime64("2026-01-15T00:00:00") + (hours * 3600).astype("timedelta64[s]")
    xr.Dataset(
        {"wave_u": (("time", "y", "x"), np.zeros_like(growing)), "wave_v": (("time", "y", "x"), growing.copy())},
        coords={"time": times.astype("datetime64[ns]"), "x": x, "y": y},
    ).to_netcdf(folder / "field.nc")
    path = folder / "scenario.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    return write_growing_sea(tmp_path_factory.mktemp("study"))


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_alpha_by_departure_study_writes_a_dataset(scenario, tmp_path, capsys):
    import xarray as xr

    from shiproute_jax.evaluation import evaluate_exact
    from shiproute_jax.loading import load_problem

    out = tmp_path / "study.nc"
    args = ["sweep", scenario, "--alpha", "0.7,0.9", "--departure-every", "6h", "--count", "2", "--out", out, "-q"]
    code, _, err = run(args, capsys)
    assert code == 0, err
    with xr.open_dataset(out) as ds:
        ds = ds.load()
    assert dict(ds.sizes) == {"alpha": 2, "departure": 2, "waypoint": ds.sizes["waypoint"]}
    assert list(ds.alpha.values) == [0.7, 0.9]
    assert list(ds.departure_hours.values) == [0.0, 6.0]
    assert str(ds.departure.values[1]).startswith("2026-01-15T06:00")
    for name in ("S", "T", "C", "length_nm", "feasible", "converged_round", "proposals", "route_x", "route_y"):
        assert name in ds, name
    assert ds.feasible.all() and (ds.proposals > 0).all()
    assert {"scenario", "seed", "wall_seconds", "shiproute_jax_version", "jax_version"} <= set(ds.attrs)
    assert ds.attrs["seed"] == 1 and ds.attrs["wall_seconds"] > 0
    # Each cell holds the exact cost of its own route, at its alpha and departure.
    problem = load_problem(scenario)
    cell = ds.isel(alpha=0, departure=1)
    n = int(cell.waypoints)
    route = np.stack([cell.route_x.values[:n], cell.route_y.values[:n]], axis=1)
    assert np.isnan(cell.route_x.values[n:]).all()
    exact = evaluate_exact(problem, route, alpha=0.7, departure_offset=problem.departure_offset_hours + 6.0)
    assert float(cell.S) == pytest.approx(exact.S, rel=1e-9)
    # The sea grows with time: leaving later costs more at every alpha.
    assert (ds.S.isel(departure=1) > ds.S.isel(departure=0)).all()


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_departures_list_and_json_output(scenario, tmp_path, capsys):
    out = tmp_path / "study.json"
    args = ["sweep", scenario, "--departures", "2026-01-15T00:00,2026-01-15T12:00", "--out", out, "-q"]
    code, _, err = run(args, capsys)
    assert code == 0, err
    results = json.loads(out.read_text())["results"]
    offsets = [r["departure_offset_hours"] - results[0]["departure_offset_hours"] for r in results]
    assert offsets == [0.0, 12.0] and all(r["alpha"] == 0.9 for r in results)
    assert all("converged_round" in r and r["proposals"] > 0 for r in results)


REFUSED = [
    (["--alpha", ""], "empty"),
    (["--alpha", " , "], "empty"),
    (["--alpha", "0.5,0.7,0.5"], "0.5 is given twice"),
    (["--departures", "2026-01-15T06:00,2026-01-15T06:00:00"], "given twice"),
    (["--departure-every", "3h", "--count", "0"], "empty"),
    (["--departure-every", "3h"], "--count"),
    (["--departures", "2026-01-16T00:00,2026-01-18T00:00"], "2026-01-18T00:00 lies outside the forecast"),
    (["--departures", "-6"], "outside the forecast"),
    (["--members", ""], "empty"),
    (["--alpha", "0.5", "--max-memory", "1MB"], "memory estimate"),
    ([], "at least one axis"),
]


@pytest.mark.parametrize("options,named", REFUSED)
def test_bad_studies_are_refused_in_one_line(scenario, tmp_path, capsys, options, named):
    out = tmp_path / "study.nc"
    code, _, err = run(["sweep", scenario, *options, "--out", out, "-q"], capsys)
    assert code == 2, err
    assert err.count("\n") == 1 and named in err and "Traceback" not in err
    assert not out.exists()


def test_memory_refusal_names_the_estimate_and_the_limit(scenario, tmp_path, capsys):
    code, _, err = run(["sweep", scenario, "--alpha", "0.5", "--max-memory", "1MB", "--out", tmp_path / "s.nc"], capsys)
    assert code == 2
    assert "MiB" in err and "limit of 976.6 KiB" in err
