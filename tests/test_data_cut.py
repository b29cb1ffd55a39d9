"""``shiproute data cut``: a forecast cut to a box and a window reads the same inside them as the whole file.

Files are the shipped forecast and small synthetic ones written here (ERA5-style: descending latitudes,
``valid_time``, a global 0..360 grid; Copernicus-style: a depth of size 1, packed waves, currents).
"""

import json

import numpy as np
import pytest
import xarray as xr

from shiproute_jax.cli import main
from shiproute_jax.io.field_extent import wrap_longitude
from shiproute_jax.io.field_loading import load_field
from shiproute_jax.io.longitudes import widen_periodic
from shiproute_jax.io.shipped import forecast_path
from shiproute_jax.kernel.field import field_layout, sample

SHIPPED = forecast_path("aegean")
RNG = np.random.default_rng(7)


def _run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _cut(capsys, source, out, *flags):
    code, _, err = _run(["data", "cut", str(source), "--out", str(out), *flags], capsys)
    assert code == 0, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("shiproute: cut ")
    return err


def _era5(path):
    """ERA5-like: global 1-degree longitudes 0..359, latitudes 50..30 descending, hourly valid_time."""
    lon = np.arange(0.0, 360.0, 1.0)
    lat = np.arange(50.0, 29.75, -0.5)
    times = np.datetime64("2026-01-15T00:00") + np.arange(12) * np.timedelta64(3, "h")
    shape = (times.size, lat.size, lon.size)
    data = {
        name: (("valid_time", "latitude", "longitude"), RNG.normal(0, 5, shape).astype("float32"))
        for name in ("u10", "v10")
    }
    data |= {
        name: (("valid_time", "latitude", "longitude"), RNG.normal(0, 1, shape).astype("float32"))
        for name in ("wave_u", "wave_v")
    }
    coords = {
        "valid_time": times,
        "latitude": lat,
        "longitude": lon,
        "number": 0,
        "expver": ("valid_time", ["0001"] * times.size),
    }
    dataset = xr.Dataset(data, coords=coords, attrs={"Conventions": "CF-1.7", "institution": "synthetic"})
    dataset["u10"].attrs = {"units": "m s**-1", "long_name": "10 metre U wind component"}
    dataset.to_netcdf(path)
    return path  # fmt: skip


def _copernicus(path):
    """Copernicus-like: -6..36 E, 30..46 N ascending, depth of size 1, packed VHM0, currents uo/vo."""
    lon = np.arange(-6.0, 36.01, 0.5)
    lat = np.arange(30.0, 46.01, 0.5)
    times = np.datetime64("2026-02-01T00:00") + np.arange(10) * np.timedelta64(1, "h")
    grid = (times.size, lat.size, lon.size)
    dataset = xr.Dataset(
        {
            "VHM0": (("time", "latitude", "longitude"), RNG.uniform(0.2, 4.0, grid)),
            "VMDR": (("time", "latitude", "longitude"), RNG.uniform(0, 360, grid)),
            "uo": (("time", "depth", "latitude", "longitude"), RNG.normal(0, 0.3, (times.size, 1, *grid[1:]))),
            "vo": (("time", "depth", "latitude", "longitude"), RNG.normal(0, 0.3, (times.size, 1, *grid[1:]))),
            "thetao": (("time", "depth", "latitude", "longitude"), RNG.normal(15, 1, (times.size, 1, *grid[1:]))),
        },
        coords={
            "time": times,
            "depth": ("depth", [1.0182], {"units": "m", "positive": "down"}),
            "latitude": lat,
            "longitude": lon,
        },
        attrs={"Conventions": "CF-1.0", "title": "synthetic Copernicus-like"},
    )
    dataset["VHM0"].attrs = {"standard_name": "sea_surface_wave_significant_height", "units": "m"}
    encoding = {"VHM0": {"dtype": "int16", "scale_factor": 0.001, "_FillValue": -32767, "zlib": True}}
    dataset.to_netcdf(path, encoding=encoding)
    return path  # fmt: skip


def _hours_file(path):
    """The reader's own plain-hours times (no dates)."""
    dataset = xr.Dataset(
        {name: (("time", "latitude", "longitude"), RNG.normal(0, 1, (5, 4, 4))) for name in ("wave_u", "wave_v")},
        coords={
            "time": [0.0, 6.0, 12.0, 18.0, 24.0],
            "latitude": [0.0, 1.0, 2.0, 3.0],
            "longitude": [0.0, 1.0, 2.0, 3.0],
        },
    )
    dataset.to_netcdf(path)
    return path  # fmt: skip


def _samples(loaded, points, hours, field=None):
    field = loaded.field if field is None else field
    layout = field_layout(field)
    values = []
    for (lon, lat), at in zip(points, hours):
        position = np.array([wrap_longitude(lon, field), lat])
        sampled, _, inside = sample(field, layout, position, loaded.departure_offset_hours + at)
        assert bool(inside)
        values.append(np.asarray(sampled))
    return np.array(values)


def _interior(box, window, count=12):
    west, south, east, north = box
    points = np.column_stack([RNG.uniform(west, east, count), RNG.uniform(south, north, count)])
    return points, RNG.uniform(window[0], window[1], count)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cut")
    return {
        "era5": _era5(folder / "era5.nc"),
        "copernicus": _copernicus(folder / "copernicus.nc"),
        "hours": _hours_file(folder / "hours.nc"),
    }


def test_the_shipped_forecast_cut_reads_the_same_values_inside_its_box_and_window(tmp_path, capsys):
    out = tmp_path / "cut.nc"
    box, window = (23.5, 37.0, 25.0, 38.5), (30.0, 40.0)
    err = _cut(capsys, SHIPPED, out, "--box", "23.5,37,25,38.5", "--hours", "30,40", "--margin", "0")
    kept = "longitude 23.5 to 25; latitude 37 to 38.5; time 2026-01-16T06:00:00 to 2026-01-16T18:00:00"
    assert f"{kept} (longitude 16 of 66, latitude 16 of 65, time 5 of 41, 4 of 4 variables)" in err
    points, hours = _interior(box, window)
    full, part = load_field(SHIPPED, "sphere", "2026-01-15"), load_field(out, "sphere", "2026-01-15")
    np.testing.assert_allclose(_samples(part, points, hours), _samples(full, points, hours), rtol=1e-9, atol=1e-12)


@pytest.mark.slow  # two compiled evaluations, one per grid size
def test_the_shipped_forecast_cut_prices_a_route_as_the_whole_file(tmp_path, capsys):
    out = tmp_path / "cut.nc"
    err = _cut(capsys, SHIPPED, out, "--box", "23.5,37,25,38.5", "--hours", "6,18", "--start", "2026-01-15T00:00")
    assert "time 2026-01-15T06:00:00 to 2026-01-15T18:00:00" in err and "MB ->" in err
    assert out.stat().st_size < SHIPPED.stat().st_size / 5
    route = tmp_path / "route.json"
    route.write_text(json.dumps({"route": [[24.0, 38.0], [24.3, 37.7], [24.6, 37.4]]}))
    costs = []
    for field in (SHIPPED, out):
        scenario = tmp_path / f"{field.stem}.toml"
        scenario.write_text(
            'geometry = "sphere"\nstart = [24.0, 38.0]\nend = [24.6, 37.4]\nspeed = 12.0\n'
            f'departure = "2026-01-15T07:00:00"\n[field]\nfile = {json.dumps(str(field))}\n'
        )
        code, printed, err = _run(["evaluate", str(scenario), str(route)], capsys)
        assert code == 0, err
        costs.append(json.loads(printed))
    assert costs[0]["feasible"] and costs[1]["feasible"]
    for key in ("S", "T", "C", "length_nm"):
        assert costs[1][key] == pytest.approx(costs[0][key], rel=1e-9, abs=0)


def test_an_era5_style_cut_across_the_seam_reads_the_same_values(files, tmp_path, capsys):
    out = tmp_path / "era5_cut.nc"
    box, window = (-8.0, 35.0, 6.0, 44.0), (4.0, 20.0)
    _cut(capsys, files["era5"], out, "--box=-8,35,6,44", "--hours", "1,17", "--start", "2026-01-15T03:00")
    with xr.open_dataset(out) as cut, xr.open_dataset(files["era5"]) as whole:
        assert cut.latitude.values[0] > cut.latitude.values[-1]  # still north to south
        assert cut.longitude.values[0] == -9.0 and cut.longitude.values[-1] == 7.0  # one run across 0
        assert str(cut.valid_time.values[0])[:16] == "2026-01-15T03:00" and cut.sizes["valid_time"] == 7
        assert cut["u10"].attrs == whole["u10"].attrs and "expver" in cut.coords and "number" in cut.coords
        assert cut.attrs["institution"] == "synthetic" and "shiproute data cut" in cut.attrs["history"]
    points, hours = _interior(box, window)
    full, part = load_field(files["era5"], "sphere", "2026-01-15T00:00"), load_field(out, "sphere", "2026-01-15T00:00")
    # The whole file's grid stops at 359 E: repeat its columns a turn away, as the solver does, to sample across 0.
    axis, columns = widen_periodic(full.field.x, -180.0, 360.0)
    seamless = full.field._replace(x=axis, values=full.field.values[:, :, columns, :])
    expected = _samples(full, points, hours, seamless)
    np.testing.assert_allclose(_samples(part, points, hours), expected, rtol=1e-9, atol=1e-12)


def test_a_copernicus_style_cut_keeps_depth_packing_and_currents(files, tmp_path, capsys):
    out = tmp_path / "cmems_cut.nc"
    box, window = (20.0, 34.0, 28.0, 41.0), (2.0, 5.0)
    _cut(capsys, files["copernicus"], out, "--box", "20,34,28,41", "--margin", "0", "--hours", "2,5")
    with xr.open_dataset(out, mask_and_scale=False) as raw:
        assert raw["VHM0"].dtype == np.int16 and raw["VHM0"].attrs["scale_factor"] == pytest.approx(0.001)
    with xr.open_dataset(out) as cut:
        assert cut.sizes["depth"] == 1 and cut["uo"].dims == ("time", "depth", "latitude", "longitude")
        assert cut.longitude.values[[0, -1]].tolist() == [20.0, 28.0] and cut.sizes["time"] == 4
        assert "thetao" in cut and cut["VHM0"].attrs["standard_name"] == "sea_surface_wave_significant_height"
    points, hours = _interior(box, window)
    full, part = load_field(files["copernicus"], "sphere", "2026-02-01"), load_field(out, "sphere", "2026-02-01")
    np.testing.assert_allclose(_samples(part, points, hours), _samples(full, points, hours), rtol=1e-9, atol=1e-12)
    currents = (_samples(x, points, hours, x.current) for x in (part, full))
    np.testing.assert_allclose(*currents, rtol=1e-9, atol=1e-12)


def test_variables_used_keeps_only_what_the_reader_reads(files, tmp_path, capsys):
    out = tmp_path / "used.nc"
    _cut(capsys, files["copernicus"], out, "--variables", "used")
    with xr.open_dataset(out) as cut:
        assert set(cut.data_vars) == {"VHM0", "VMDR", "uo", "vo"} and cut.sizes["longitude"] == 85
    _cut(capsys, files["copernicus"], out, "--variables", "uo,vo", "--hours", "0,0")
    with xr.open_dataset(out) as cut:
        assert set(cut.data_vars) == {"uo", "vo"} and cut.sizes["time"] == 1


# (flags, whether they run): each limit from its last valid value to its first invalid one.
LIMITS = {
    "west-at-edge": (["--box=-6,35,10,40"], True),
    "west-past-edge": (["--box=-6.01,35,10,40"], "longitudes -6.01 to 10 are outside the file's extent longitude -6 to 36"),
    "east-at-edge": (["--box", "20,35,36,40"], True),
    "east-past-edge": (["--box", "20,35,36.01,40"], "outside the file's extent longitude -6 to 36, latitude 30 to 46"),
    "south-at-edge": (["--box", "20,30,25,40"], True),
    "south-past-edge": (["--box", "20,29.99,25,40"], "latitudes 29.99 to 40 are outside the file's extent"),
    "north-at-edge": (["--box", "20,35,25,46"], True),
    "north-past-edge": (["--box", "20,35,25,46.01"], "latitudes 35 to 46.01 are outside"),
    "west-below-east": (["--box", "24.99,35,25,40"], True),
    "west-at-east": (["--box", "25,35,25,40"], "needs west < east"),
    "south-below-north": (["--box", "20,39.99,25,40"], True),
    "south-at-north": (["--box", "20,40,25,40"], "needs -90 <= south < north <= 90"),
    "box-three-numbers": (["--box", "20,35,25"], "--box '20,35,25': expected 4 numbers W,S,E,N"),
    "margin-zero": (["--box", "20,35,25,40", "--margin", "0"], True),
    "margin-negative": (["--box", "20,35,25,40", "--margin", "-0.01"], "--margin -0.01: must be a number of degrees >= 0"),
    "last-hour": (["--hours", "0,9"], True),
    "past-last-hour": (["--hours", "0,9.01"], "lies outside the file's times 2026-02-01T00:00:00 to 2026-02-01T09:00:00"),
    "first-hour": (["--hours", "0,3"], True),
    "before-first-hour": (["--hours=-0.01,3"], "2026-01-31T23:59:24 to 2026-02-01T03:00:00) lies outside"),
    "start-at-first": (["--hours", "0,1", "--start", "2026-02-01T00:00"], True),
    "start-before-first": (["--hours", "0,1", "--start", "2026-01-31T23:59"], "lies outside the file's times"),
    "hours-reversed": (["--hours", "3,2"], "the first <= the last"),
    "start-without-hours": (["--start", "2026-02-01"], "--start 2026-02-01: needs --hours"),
    "bad-start": (["--hours", "0,1", "--start", "soon"], "--start: the start must be an ISO-8601 date-time"),
    "nothing": ([], "nothing to cut"),
    "unknown-variable": (["--variables", "VHM0,VMDR,swh"], "--variables: no variable 'swh'"),
    "half-a-pair": (["--variables", "VHM0"], "'VHM0' is kept without 'VMDR'"),
}  # fmt: skip


@pytest.mark.parametrize("case", LIMITS, ids=list(LIMITS))
def test_each_limit_runs_at_its_last_valid_value_and_refuses_the_first_invalid_one(case, files, tmp_path, capsys):
    flags, expected = LIMITS[case]
    out = tmp_path / "out.nc"
    code, _, err = _run(["data", "cut", str(files["copernicus"]), "--out", str(out), *flags], capsys)
    if expected is True:
        assert code == 0 and out.is_file(), err
        load_field(out, "sphere", "2026-02-01")  # the reader takes what was cut
        return
    assert code == 2 and not out.exists()
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert expected in err, err


def test_bad_files_are_refused_in_one_line(files, tmp_path, capsys):
    text = tmp_path / "notes.nc"
    text.write_text("not a forecast")
    out = tmp_path / "out.nc"
    cases = [
        ([str(tmp_path / "missing.nc")], "forecast file not found"),
        ([str(text)], "not a NetCDF file"),
        ([str(files["copernicus"]), "--out", str(files["copernicus"])], "would overwrite an input"),
        (
            [str(files["hours"]), "--hours", "0,6", "--start", "2026-01-01"],
            "the file's times are hours, not date-times",
        ),
        ([str(files["hours"]), "--hours", "0,30"], "lies outside the file's times 0 h to 24 h"),
    ]
    for arguments, expected in cases:
        argv = ["data", "cut", *arguments, *([] if "--out" in arguments else ["--out", str(out)])]
        code, _, err = _run(argv + ([] if "--hours" in arguments else ["--box", "1,1,2,2"]), capsys)
        assert code == 2 and expected in err and len(err.strip().splitlines()) == 1, err
    _cut(capsys, files["hours"], out, "--hours", "6,12")
    assert xr.open_dataset(out).time.values.tolist() == [6.0, 12.0]
