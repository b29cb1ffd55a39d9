"""Loading fields from xarray / NetCDF (SPEC section 3)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
import xarray as xr

from shiproute_jax.errors import InfeasibleProblemError, ShiprouteError
from shiproute_jax.io.field_loading import (
    LoadedField,
    check_inside,
    currents_from_spec,
    field_from_spec,
    load_currents,
    load_field,
    straight_line_points,
    wrap_longitude,
)
from shiproute_jax.io.scenario_types import FieldSpec
from shiproute_jax.kernel.field import Field


def one_line_error(call, *fragments, error=ShiprouteError):
    with pytest.raises(error) as info:
        call()
    message = str(info.value)
    assert len(message.splitlines()) == 1, message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


def plane_dataset(nt=None, ny=3, nx=4, **variables):
    """A plane Dataset on x = 0, 10, .., y = -10, 0, ..; variables given as arrays."""
    coords = {"x": np.arange(nx) * 10.0, "y": np.arange(ny) * 10.0 - 10.0}
    dims = ("y", "x")
    if nt is not None:
        coords["time"] = np.arange(nt) * 6.0
        dims = ("time", "y", "x")
    return xr.Dataset({name: (dims, value) for name, value in variables.items()}, coords=coords)


def grid(shape, seed=0):
    return np.random.default_rng(seed).uniform(-3, 3, size=shape)


# --------------------------------------------------------------------------
# Wave conventions


def test_wave_vector_loads_as_given():
    u, v = grid((3, 4), 1), grid((3, 4), 2)
    loaded = load_field(plane_dataset(wave_u=u, wave_v=v), "plane")
    assert isinstance(loaded, LoadedField)
    field = loaded.field
    assert field.values.shape == (1, 3, 4, 2) and field.values.dtype == np.float64
    np.testing.assert_array_equal(field.values[0, ..., 0], u)
    np.testing.assert_array_equal(field.values[0, ..., 1], v)
    np.testing.assert_array_equal(field.hours, [0.0])
    assert loaded.reference_time is None and loaded.departure_offset_hours == 0.0
    assert loaded.member_values is None and not field.has_wind


@pytest.mark.parametrize(
    "direction, expected",
    [(0.0, (0.0, -1.0)), (90.0, (-1.0, 0.0)), (180.0, (0.0, 1.0)), (270.0, (1.0, 0.0))],
)
def test_vmdr_is_direction_waves_come_from(direction, expected):
    hs = np.full((3, 4), 2.5)
    loaded = load_field(plane_dataset(VHM0=hs, VMDR=np.full((3, 4), direction)), "plane")
    np.testing.assert_allclose(loaded.field.values[0, 1, 2], 2.5 * np.array(expected), atol=1e-12)


def test_vhm0_vmdr_equivalent_to_wave_vector():
    hs = np.abs(grid((2, 3, 4), 3))
    direction = np.random.default_rng(4).uniform(0, 360, size=(2, 3, 4))
    u = -hs * np.sin(np.deg2rad(direction))
    v = -hs * np.cos(np.deg2rad(direction))
    from_vector = load_field(plane_dataset(nt=2, wave_u=u, wave_v=v), "plane")
    from_hs = load_field(plane_dataset(nt=2, VHM0=hs, VMDR=direction), "plane")
    np.testing.assert_allclose(from_hs.field.values, from_vector.field.values, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(from_hs.field.values, axis=-1), hs, atol=1e-12)


def test_vhm0_converted_before_nan_fill():
    # A NaN direction must be filled as a vector from its neighbour, not as an angle.
    hs = np.ones((3, 4))
    direction = np.full((3, 4), 90.0)
    direction[0, 0] = np.nan
    loaded = load_field(plane_dataset(VHM0=hs, VMDR=direction), "plane")
    np.testing.assert_allclose(loaded.field.values[0, 0, 0], [-1.0, 0.0], atol=1e-12)


def test_wind_channels():
    loaded = load_field(
        plane_dataset(
            wave_u=grid((3, 4)), wave_v=grid((3, 4)), wind_u=np.full((3, 4), 5.0), wind_v=np.full((3, 4), -2.0)
        ),
        "plane",
    )
    assert loaded.field.has_wind and loaded.field.values.shape[-1] == 4
    np.testing.assert_array_equal(loaded.field.values[0, 0, 0, 2:], [5.0, -2.0])


# --------------------------------------------------------------------------
# Axes


def test_descending_latitude_is_flipped():
    lat = np.array([42.0, 41.0, 40.0])
    lon = np.array([20.0, 21.0, 22.0, 23.0])
    hs = lat[:, None] - 30.0 + 0.0 * lon[None, :]  # Hs follows the latitude, to see the flip
    ds = xr.Dataset(
        {"VHM0": (("latitude", "longitude"), hs), "VMDR": (("latitude", "longitude"), np.zeros((3, 4)))},
        coords={"latitude": lat, "longitude": lon},
    )
    field = load_field(ds, "sphere").field
    np.testing.assert_array_equal(field.y, [40.0, 41.0, 42.0])
    np.testing.assert_allclose(-field.values[0, :, 0, 1], [10.0, 11.0, 12.0])


def test_descending_x_is_flipped_and_dims_transposed():
    x = np.array([30.0, 20.0, 10.0, 0.0])
    values = (x[None, :] + 100 * np.arange(3)[:, None]) / 20.0  # metres: |w| stays below the 30 m limit
    # Stored as (x, y), out of the usual order.
    ds = xr.Dataset(
        {"wave_u": (("x", "y"), values.T), "wave_v": (("x", "y"), values.T)}, coords={"x": x, "y": [0.0, 1.0, 2.0]}
    )
    field = load_field(ds, "plane").field
    np.testing.assert_array_equal(field.x, [0.0, 10.0, 20.0, 30.0])
    np.testing.assert_array_equal(field.values[0, 1, :, 0], [5.0, 5.5, 6.0, 6.5])


def test_lon_lat_short_names():
    ds = xr.Dataset(
        {"wave_u": (("lat", "lon"), np.ones((2, 3))), "wave_v": (("lat", "lon"), np.ones((2, 3)))},
        coords={"lat": [0.0, 1.0], "lon": [0.0, 1.0, 2.0]},
    )
    field = load_field(ds, "sphere").field
    assert field.x.tolist() == [0.0, 1.0, 2.0] and field.y.tolist() == [0.0, 1.0]


def test_non_monotonic_coordinate_is_an_error():
    ds = plane_dataset(wave_u=grid((3, 4)), wave_v=grid((3, 4))).assign_coords(x=[0.0, 10.0, 5.0, 20.0])
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "f.nc", "'x'", "strictly")


def test_repeated_coordinate_is_an_error():
    ds = plane_dataset(wave_u=grid((3, 4)), wave_v=grid((3, 4))).assign_coords(y=[0.0, 1.0, 1.0])
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "f.nc", "'y'")


def test_single_point_axis_is_an_error():
    ds = plane_dataset(ny=1, wave_u=grid((1, 4)), wave_v=grid((1, 4)))
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "f.nc", "'y'", "at least 2")


def test_wrong_geometry_names_the_coordinates():
    ds = plane_dataset(wave_u=grid((3, 4)), wave_v=grid((3, 4)))
    one_line_error(lambda: load_field(ds, "sphere", origin="f.nc"), "f.nc", "'longitude'", "'x'", "plane")
    ds = ds.rename(x="longitude", y="latitude")
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "'x'", 'geometry = "sphere"')


# --------------------------------------------------------------------------
# Time


def datetime_dataset(times):
    times = np.array(times, dtype="datetime64[ns]")
    wave = np.arange(len(times), dtype=float)[:, None, None] * np.ones((len(times), 3, 4))
    ds = plane_dataset(nt=len(times), wave_u=wave, wave_v=wave)
    return ds.assign_coords(time=times)


def test_datetime_times_need_departure():
    ds = datetime_dataset(["2026-01-01T00:00", "2026-01-01T06:00"])
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "f.nc", "set departure")


def test_datetime_times_offset_and_hours():
    ds = datetime_dataset(["2026-01-01T00:00", "2026-01-01T06:00", "2026-01-01T18:00"])
    loaded = load_field(ds, "plane", departure=np.datetime64("2026-01-01T03:30"))
    np.testing.assert_allclose(loaded.field.hours, [0.0, 6.0, 18.0])
    assert loaded.reference_time == np.datetime64("2026-01-01T00:00:00")
    assert loaded.reference_time.dtype == np.dtype("datetime64[s]")
    assert loaded.departure_offset_hours == pytest.approx(3.5)
    string_departure = load_field(ds, "plane", departure="2026-01-01T03:30:00Z")
    assert string_departure.departure_offset_hours == pytest.approx(3.5)


def test_single_datetime_step_is_steady_without_departure():
    loaded = load_field(datetime_dataset(["2026-01-01T00:00"]), "plane")
    assert loaded.field.steady and loaded.reference_time == np.datetime64("2026-01-01T00:00:00")


def test_float_hours_are_hours_from_departure():
    ds = plane_dataset(nt=3, wave_u=grid((3, 3, 4)), wave_v=grid((3, 3, 4)))
    loaded = load_field(ds, "plane", departure="2026-01-01")
    np.testing.assert_array_equal(loaded.field.hours, [0.0, 6.0, 12.0])
    assert loaded.reference_time is None and loaded.departure_offset_hours == 0.0
    np.testing.assert_array_equal(loaded.field.values[..., 0], ds.wave_u.values)


def test_descending_time_is_an_error():
    ds = plane_dataset(nt=3, wave_u=grid((3, 3, 4)), wave_v=grid((3, 3, 4))).assign_coords(time=[12.0, 6.0, 0.0])
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "f.nc", "'time'", "ascending")


def test_datetime_times_round_trip_through_netcdf(tmp_path):
    path = tmp_path / "forecast.nc"
    datetime_dataset(["2026-01-01T00:00", "2026-01-01T12:00"]).to_netcdf(path)
    loaded = load_field(path, "plane", departure="2026-01-01T00:00:00")
    np.testing.assert_allclose(loaded.field.hours, [0.0, 12.0])
    np.testing.assert_array_equal(loaded.field.values[1, ..., 0], 1.0)


def test_variable_without_time_is_broadcast():
    ds = plane_dataset(nt=2, wave_u=grid((2, 3, 4)), wave_v=grid((2, 3, 4)))
    ds["wind_u"] = (("y", "x"), np.full((3, 4), 7.0))
    ds["wind_v"] = (("y", "x"), np.zeros((3, 4)))
    values = load_field(ds, "plane").field.values
    assert values.shape == (2, 3, 4, 4)
    np.testing.assert_array_equal(values[..., 2], 7.0)


# --------------------------------------------------------------------------
# NaN cells


def test_nan_filled_from_nearest_cell_per_time_and_channel():
    u = np.arange(2 * 3 * 4, dtype=float).reshape(2, 3, 4) / 10.0
    v = -np.arange(2 * 3 * 4, dtype=float).reshape(2, 3, 4) / 10.0
    u[0, 0, 0] = np.nan  # nearest valid: (0, 1) or (1, 0)
    u[1, 2, 3] = np.nan  # nearest valid: (2, 2) or (1, 3); both at distance 1
    v[0, :, :2] = np.nan  # a land block on the west: filled from column 2
    loaded = load_field(plane_dataset(nt=2, wave_u=u, wave_v=v), "plane")
    values = loaded.field.values
    assert np.all(np.isfinite(values))
    assert values[0, 0, 0, 0] in (u[0, 0, 1], u[0, 1, 0])
    assert values[1, 2, 3, 0] in (u[1, 2, 2], u[1, 1, 3])
    np.testing.assert_array_equal(values[0, :, 0, 1], v[0, :, 2])
    np.testing.assert_array_equal(values[0, :, 1, 1], v[0, :, 2])
    # Other slabs are untouched.
    np.testing.assert_array_equal(values[1, ..., 1], v[1])
    np.testing.assert_array_equal(values[0, 1:, :, 0], u[0, 1:])


def test_all_nan_slab_is_an_error():
    u = grid((2, 3, 4))
    u[1] = np.nan
    ds = plane_dataset(nt=2, wave_u=u, wave_v=grid((2, 3, 4)))
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "f.nc", "all NaN", "time index 1")


# --------------------------------------------------------------------------
# ERA5 and Copernicus files


def era5_dataset(members=None):
    lat = np.array([41.0, 40.5, 40.0])
    lon = np.array([22.0, 22.5, 23.0, 23.5])
    times = np.array(["2026-01-01T00", "2026-01-01T01"], dtype="datetime64[ns]")
    shape = (2, 1, 3, 4)  # valid_time, expver, latitude, longitude
    dims = ("valid_time", "expver", "latitude", "longitude")
    u10 = np.broadcast_to(lat[None, None, :, None] * 0 + np.arange(4.0), shape).copy()
    data = {
        "u10": (dims, u10),
        "v10": (dims, np.full(shape, -1.0)),
        "VHM0": (dims, np.full(shape, 2.0)),
        "VMDR": (dims, np.full(shape, 90.0)),
    }
    coords = {"valid_time": times, "expver": ["0001"], "latitude": lat, "longitude": lon, "number": 0}
    ds = xr.Dataset(data, coords=coords)
    if members:
        ds = xr.concat([ds + m for m in range(members)], dim="number").drop_vars("number", errors="ignore")
        ds = ds.assign_coords(number=np.arange(members))
    return ds


def test_era5_style_file(tmp_path):
    path = tmp_path / "era5.nc"
    era5_dataset().to_netcdf(path)
    loaded = load_field(path, "sphere", departure="2026-01-01T00:30:00")
    field = loaded.field
    assert field.values.shape == (2, 3, 4, 4)
    np.testing.assert_array_equal(field.y, [40.0, 40.5, 41.0])
    np.testing.assert_allclose(field.values[0, 0, :, 2], [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(field.values[0, 0, 0, 3], -1.0)
    np.testing.assert_allclose(field.values[0, 0, 0, :2], [-2.0, 0.0], atol=1e-12)
    assert loaded.departure_offset_hours == pytest.approx(0.5)
    assert loaded.member_values is None


def test_expver_mixture_is_merged():
    ds = era5_dataset()
    mixed = xr.concat([ds, ds + 10.0], dim="expver").assign_coords(expver=["0001", "0005"])
    mixed["u10"][dict(expver=0, valid_time=1)] = np.nan  # final data ends; preliminary takes over
    mixed["u10"][dict(expver=1, valid_time=0)] = np.nan
    values = load_field(mixed, "sphere", departure="2026-01-01").field.values
    np.testing.assert_allclose(values[0, 0, :, 2], [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(values[1, 0, :, 2], [10.0, 11.0, 12.0, 13.0])


@pytest.mark.parametrize("dim", ["number", "member"])
def test_member_dimension(dim):
    ds = era5_dataset(members=3)
    if dim == "member":
        ds = ds.rename(number="member")
    loaded = load_field(ds, "sphere", departure="2026-01-01")
    assert loaded.member_values.shape == (3, 2, 3, 4, 4)
    np.testing.assert_array_equal(loaded.field.values, loaded.member_values[0])
    np.testing.assert_allclose(loaded.member_values[2, ..., 3], 1.0)  # v10 = -1 + 2


def test_size_one_extra_dimension_squeezed_and_others_rejected():
    ds = plane_dataset(wave_u=grid((3, 4)), wave_v=grid((3, 4)))
    squeezed = ds.expand_dims(depth=[0.5])
    assert load_field(squeezed, "plane").field.values.shape == (1, 3, 4, 2)
    deep = ds.expand_dims(depth=[0.5, 1.0, 2.0])
    one_line_error(lambda: load_field(deep, "plane", origin="f.nc"), "f.nc", "'depth'", "size 3")


def test_missing_wave_variables_error_names_expected_and_found():
    ds = plane_dataset(wind_u=grid((3, 4)), wind_v=grid((3, 4)))
    one_line_error(
        lambda: load_field(ds, "plane", origin="f.nc"),
        "f.nc",
        "'wave_u'",
        "'VHM0'",
        "'VMDR'",
        "found variables: 'wind_u', 'wind_v'",
    )


def test_half_a_pair_is_an_error():
    ds = plane_dataset(wave_u=grid((3, 4)), VHM0=grid((3, 4)), VMDR=grid((3, 4)))
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "'wave_u'", "'wave_v'")
    ds = plane_dataset(wave_u=grid((3, 4)), wave_v=grid((3, 4)), u10=grid((3, 4)))
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "'u10'", "'v10'")


def test_missing_file(tmp_path):
    path = tmp_path / "absent.nc"
    one_line_error(lambda: load_field(path, "plane"), str(path), "not found")


def test_unreadable_file(tmp_path):
    path = tmp_path / "garbage.nc"
    path.write_text("this is not\nNetCDF\n")
    one_line_error(lambda: load_field(path, "plane"), str(path), "cannot open")


# --------------------------------------------------------------------------
# Start and end inside the field


def sphere_field(lon):
    lat = np.array([30.0, 35.0, 40.0])
    ds = xr.Dataset(
        {
            "wave_u": (("latitude", "longitude"), np.ones((3, len(lon)))),
            "wave_v": (("latitude", "longitude"), np.ones((3, len(lon)))),
        },
        coords={"latitude": lat, "longitude": np.asarray(lon, dtype=float)},
    )
    return load_field(ds, "sphere")


def test_check_inside_plane_extent_message():
    loaded = LoadedField(
        Field(np.array([0.0, 100.0]), np.array([-50.0, 50.0]), np.array([0.0]), np.zeros((1, 2, 2, 2))), None, 0.0, None
    )
    check_inside(loaded, (100.0, -50.0), 0.0, "start", "scenario.toml")
    message = one_line_error(
        lambda: check_inside(loaded, (120.0, 5.0), 0.0, "start", "scenario.toml"), error=InfeasibleProblemError
    )
    assert message == "scenario.toml: start (120.0, 5.0) lies outside the field's extent x in [0, 100], y in [-50, 50]"
    one_line_error(
        lambda: check_inside(loaded, (50.0, 51.0), None, "end", "scenario.toml"),
        "end (50.0, 51.0)",
        error=InfeasibleProblemError,
    )
    # A plane field never wraps by 360.
    one_line_error(lambda: check_inside(loaded, (-300.0, 0.0), None, "end", "s"), "outside")


def test_check_inside_time_range():
    ds = datetime_dataset(["2026-01-01T00:00", "2026-01-01T06:00"])
    early = load_field(ds, "plane", departure="2025-12-31T23:00:00")
    one_line_error(
        lambda: check_inside(early, (5.0, 0.0), 0.0, "start", "scenario.toml"),
        "scenario.toml: start",
        "2025-12-31T23:00:00",
        "2026-01-01T00:00:00",
        "2026-01-01T06:00:00",
    )
    ok = load_field(ds, "plane", departure="2026-01-01T06:00:00")
    check_inside(ok, (5.0, 0.0), 0.0, "start", "scenario.toml")
    one_line_error(lambda: check_inside(ok, (5.0, 0.0), 1.0, "start", "s"), "outside the field's times")
    check_inside(ok, (5.0, 0.0), None, "end", "s")
    floats = load_field(plane_dataset(nt=2, wave_u=grid((2, 3, 4)), wave_v=grid((2, 3, 4))), "plane")
    one_line_error(lambda: check_inside(floats, (5.0, 0.0), 7.0, "start", "s"), "7 h", "[0, 6] h")


def test_check_inside_sphere_longitude_conventions():
    east = sphere_field([0.0, 90.0, 180.0, 270.0, 359.0])
    check_inside(east, (-10.0, 35.0), 0.0, "start", "s")
    assert wrap_longitude(-10.0, east.field) == 350.0
    np.testing.assert_array_equal(wrap_longitude(np.array([-10.0, 10.0, 359.0]), east.field), [350.0, 10.0, 359.0])
    centred = sphere_field([-180.0, -90.0, 0.0, 90.0, 179.0])
    check_inside(centred, (350.0, 35.0), 0.0, "start", "s")
    assert wrap_longitude(350.0, centred.field) == -10.0
    regional = sphere_field([20.0, 25.0, 30.0])
    check_inside(regional, (385.0 - 360.0, 35.0), 0.0, "start", "s")
    one_line_error(
        lambda: check_inside(regional, (-170.0, 35.0), 0.0, "start", "s"),
        "start (-170.0, 35.0)",
        "longitude in [20, 30], latitude in [30, 40]",
    )
    one_line_error(lambda: check_inside(regional, (25.0, 45.0), None, "end", "s"), "end")


def test_field_from_spec(tmp_path):
    inline = field_from_spec(FieldSpec(None, (0.0, 2.0), (3.0, 4.0)), "plane", None, (0, 0), (1e5, 0), "s.toml")
    assert inline.field.has_wind and inline.field.steady
    np.testing.assert_array_equal(inline.field.values[0, 0, 0], [0.0, 2.0, 3.0, 4.0])
    waves_only = field_from_spec(FieldSpec(None, (1.0, 0.0), None), "sphere", None, (0, 0), (10, 10), "s.toml")
    assert waves_only.field.values.shape[-1] == 2
    path = tmp_path / "f.nc"
    plane_dataset(wave_u=grid((3, 4)), wave_v=grid((3, 4))).to_netcdf(path)
    spec = FieldSpec(path, None, None)
    loaded = field_from_spec(spec, "plane", None, (0.0, -10.0), (30.0, 10.0), "s.toml")
    assert loaded.field.values.shape == (1, 3, 4, 2)
    one_line_error(
        lambda: field_from_spec(spec, "plane", None, (0.0, 0.0), (40.0, 0.0), "s.toml"),
        "s.toml: end (40.0, 0.0) lies outside",
        error=InfeasibleProblemError,
    )


def test_non_standard_calendar_times(tmp_path):
    # A "noleap" file: 2024-02-28 + 24 h is 2024-03-01 in its calendar.
    path = tmp_path / "noleap.nc"
    ds = plane_dataset(nt=3, wave_u=grid((3, 3, 4)), wave_v=grid((3, 3, 4)))
    ds["time"] = ("time", np.array([0.0, 24.0, 48.0]), {"units": "hours since 2024-02-28", "calendar": "noleap"})
    ds.to_netcdf(path)
    loaded = load_field(path, "plane", departure="2024-02-28T12:00:00")
    np.testing.assert_allclose(loaded.field.hours, [0.0, 24.0, 48.0])
    assert loaded.reference_time == np.datetime64("2024-02-28T00:00:00")
    assert loaded.departure_offset_hours == pytest.approx(12.0)


# --------------------------------------------------------------------------
# Longitudes: one rule for every check (SPEC section 7)


def test_field_from_spec_wraps_start_and_end_into_the_fields_longitudes(tmp_path):
    path = tmp_path / "global.nc"
    lon, lat = np.arange(0.0, 360.0, 5.0), np.arange(-60.0, 61.0, 5.0)
    xr.Dataset(
        {
            "wave_u": (("latitude", "longitude"), np.zeros((lat.size, lon.size))),
            "wave_v": (("latitude", "longitude"), np.ones((lat.size, lon.size))),
        },
        coords={"longitude": lon, "latitude": lat},
    ).to_netcdf(path)
    # -10 is 350 on a 0..355 field: both ends inside, whatever the convention of each.
    field_from_spec(FieldSpec(path, None, None), "sphere", None, (-10.0, 0.0), (10.0, 5.0), "s.toml")
    field_from_spec(FieldSpec(path, None, None), "sphere", None, (350.0, 0.0), (-170.0, 5.0), "s.toml")
    assert wrap_longitude(-10.0, lon) == 350.0  # the axis itself is accepted too
    one_line_error(
        lambda: field_from_spec(FieldSpec(path, None, None), "sphere", None, (-10.0, 0.0), (10.0, 65.0), "s.toml"),
        "end (10.0, 65.0) lies outside",
        error=InfeasibleProblemError,
    )


# --------------------------------------------------------------------------
# Non-physical magnitudes and files xarray cannot open


@pytest.mark.parametrize(
    "variables, fragments",
    [
        ({"wave_u": 25.0, "wave_v": 20.0}, ["wave height |(wave_u, wave_v)| = 32.02 m", "above 30 m"]),
        ({"VHM0": 31.0, "VMDR": 0.0}, ["wave height 'VHM0' = 31 m", "above 30 m"]),
        ({"VHM0": -0.5, "VMDR": 0.0}, ["'VHM0' = -0.5 m is negative"]),
        ({"wave_u": 1.0, "wave_v": 1.0, "u10": 101.0, "v10": 0.0}, ["wind speed |(u10, v10)| = 101 m/s", "100 m/s"]),
        (
            {"wave_u": 1.0, "wave_v": 1.0, "current_u": 16.0, "current_v": 0.0},
            ["current speed |(current_u, current_v)| = 16 kn"],
        ),
        ({"wave_u": 1.0, "wave_v": 1.0, "uo": 8.0, "vo": 0.0}, ["|(uo, vo)|", "from m/s", "15.55 kn"]),
    ],
    ids=["hs-vector", "vhm0", "vhm0-negative", "wind", "current-knots", "current-m/s"],
)
def test_non_physical_magnitudes_are_refused_naming_the_variable(variables, fragments):
    ds = plane_dataset(**{name: np.full((3, 4), value) for name, value in variables.items()})
    one_line_error(lambda: load_field(ds, "plane", origin="f.nc"), "f.nc", *fragments)


def test_the_largest_cell_is_named_and_nan_cells_are_not_magnitudes():
    hs = np.full((3, 4), 2.0)
    hs[0, 0] = np.nan
    hs[2, 3] = 40.0
    ds = plane_dataset(VHM0=hs, VMDR=np.zeros((3, 4)))
    one_line_error(lambda: load_field(ds, "plane"), "'VHM0' = 40 m at x = 30, y = 10")
    hs[2, 3] = 29.9  # just below: loads, the NaN cell filled
    assert np.all(np.isfinite(load_field(ds, "plane").field.values))


@pytest.mark.parametrize(
    "content", [b"", b"CDF", b"\x89PNG\r\n\x1a\n" + bytes(100), b"<html>https://example.org/a/b</html>"]
)
def test_files_that_are_not_netcdf_get_one_clean_line(tmp_path, content):
    path = tmp_path / "junk.nc"
    path.write_bytes(content)
    message = one_line_error(lambda: load_field(path, "plane"), str(path), "not a NetCDF file xarray can open")
    assert "http" not in message.replace(str(path), "")


def test_a_damaged_netcdf_file_names_the_backends_reason_briefly(tmp_path):
    path = tmp_path / "damaged.nc"
    plane_dataset(wave_u=grid((3, 4)), wave_v=grid((3, 4))).to_netcdf(path)
    path.write_bytes(path.read_bytes()[:60])
    message = one_line_error(lambda: load_field(path, "plane"), str(path), "as NetCDF")
    assert len(message) < 400


# --------------------------------------------------------------------------
# Currents (SPEC section 4b)


def copernicus_currents(uo, vo, hours=None, depth=True):
    """A Copernicus-like currents file: (time, depth, latitude descending, longitude), m/s."""
    lat = np.array([42.0, 40.0, 38.0, 36.0])
    lon = np.array([20.0, 22.0, 24.0, 26.0, 28.0])
    dims, coords = ["latitude", "longitude"], {"latitude": lat, "longitude": lon}
    shape = [lat.size, lon.size]
    if depth:
        dims, shape, coords["depth"] = ["depth"] + dims, [1] + shape, [0.494]
    if hours is not None:
        dims, shape, coords["time"] = ["time"] + dims, [len(hours)] + shape, hours
    return xr.Dataset(
        {"uo": (dims, np.broadcast_to(uo, shape).copy()), "vo": (dims, np.broadcast_to(vo, shape).copy())},
        coords=coords,
    )


def sphere_waves(times=None):
    lat, lon = np.array([35.0, 40.0, 45.0]), np.array([18.0, 24.0, 30.0])
    dims, shape, coords = ("latitude", "longitude"), (3, 3), {"latitude": lat, "longitude": lon}
    if times is not None:
        dims, shape, coords["time"] = ("time",) + dims, (len(times), 3, 3), times
    return xr.Dataset({"wave_u": (dims, np.zeros(shape)), "wave_v": (dims, np.ones(shape))}, coords=coords)


def test_copernicus_currents_are_knots_on_their_own_ascending_grid(tmp_path):
    uo = np.arange(20, dtype=float).reshape(4, 5) / 20.0  # m/s, latitude rows as stored (descending)
    uo[1, 1] = np.nan  # land
    currents = tmp_path / "currents.nc"
    copernicus_currents(uo, 0.25).to_netcdf(currents)
    waves = tmp_path / "waves.nc"
    sphere_waves().to_netcdf(waves)
    spec = FieldSpec(waves, None, None, current_file=currents)
    loaded = field_from_spec(spec, "sphere", None, (21.0, 37.0), (27.0, 41.0), "s.toml")
    current = loaded.current
    assert isinstance(current, Field) and current.values.shape == (1, 4, 5, 2) and current.values.dtype == np.float64
    np.testing.assert_array_equal(current.y, [36.0, 38.0, 40.0, 42.0])
    np.testing.assert_array_equal(current.x, [20.0, 22.0, 24.0, 26.0, 28.0])
    expected = uo[::-1] * 1.943844
    finite = np.isfinite(expected)
    np.testing.assert_allclose(current.values[0, ..., 0][finite], expected[finite])
    # The land cell (latitude 40, longitude 22) takes the value of one of its four nearest neighbours.
    assert current.values[0, 2, 1, 0] in {expected[1, 1], expected[3, 1], expected[2, 0], expected[2, 2]}
    np.testing.assert_allclose(current.values[0, ..., 1], 0.25 * 1.943844)
    again = currents_from_spec(_Scenario(spec, "sphere", None, (21.0, 37.0), (27.0, 41.0)))
    np.testing.assert_array_equal(again.values, current.values)


class _Scenario(NamedTuple):
    field: FieldSpec
    geometry: str
    departure: object
    start: tuple
    end: tuple
    source: str = "s.toml"


def test_current_hours_share_the_wave_fields_time_origin(tmp_path):
    wave_times = np.array(["2026-01-01T00", "2026-01-01T12", "2026-01-02T00"], dtype="datetime64[ns]")
    current_times = np.array(["2026-01-01T06", "2026-01-01T09", "2026-01-01T12"], dtype="datetime64[ns]")
    waves, currents = tmp_path / "w.nc", tmp_path / "c.nc"
    sphere_waves(wave_times).to_netcdf(waves)
    copernicus_currents(np.zeros((3, 1, 4, 5)), 0.0, hours=current_times).to_netcdf(currents)
    departure = np.datetime64("2026-01-01T07:00:00")
    loaded = field_from_spec(
        FieldSpec(waves, None, None, current_file=currents), "sphere", departure, (21.0, 37.0), (27.0, 41.0), "s.toml"
    )
    assert loaded.departure_offset_hours == pytest.approx(7.0)
    # 06:00, 09:00, 12:00 are 6, 9, 12 h after the waves' first time: the same origin.
    np.testing.assert_allclose(loaded.current.hours, [6.0, 9.0, 12.0])
    # Float hours are hours from departure on both.
    ds = copernicus_currents(np.zeros((2, 1, 4, 5)), 0.0, hours=np.array([0.0, 24.0]))
    shifted = load_currents(ds, "sphere", departure, wave_offset=7.0)
    np.testing.assert_allclose(shifted.hours, [7.0, 31.0])
    # Departure before the currents begin: refused.
    late = tmp_path / "late.nc"
    copernicus_currents(np.zeros((2, 1, 4, 5)), 0.0, hours=current_times[1:]).to_netcdf(late)
    one_line_error(
        lambda: field_from_spec(
            FieldSpec(waves, None, None, current_file=late), "sphere", departure, (21.0, 37.0), (27.0, 41.0), "s.toml"
        ),
        "s.toml",
        "late.nc",
        "misses departure",
        error=InfeasibleProblemError,
    )


def test_currents_in_the_wave_file_and_inline_currents(tmp_path):
    path = tmp_path / "both.nc"
    plane_dataset(
        wave_u=grid((3, 4)), wave_v=grid((3, 4)), current_u=np.full((3, 4), 1.5), current_v=np.full((3, 4), -0.5)
    ).to_netcdf(path)
    loaded = field_from_spec(FieldSpec(path, None, None), "plane", None, (0.0, -10.0), (30.0, 10.0), "s.toml")
    np.testing.assert_allclose(loaded.current.values[0, 0, 0], [1.5, -0.5])
    assert loaded.field.values.shape[-1] == 2  # the currents are not wave channels
    assert load_field(path, "plane").current is not None
    waves_only = field_from_spec(FieldSpec(None, (0.0, 1.0), None), "plane", None, (0, 0), (10, 0), "s.toml")
    assert waves_only.current is None
    inline = field_from_spec(
        FieldSpec(None, (0.0, 1.0), None, current=(0.5, 0.25)), "plane", None, (0, 0), (10, 0), "s.toml"
    )
    np.testing.assert_array_equal(inline.current.values[0, 0, 0], [0.5, 0.25])
    assert inline.current.steady


def test_currents_errors(tmp_path):
    waves = tmp_path / "w.nc"
    sphere_waves().to_netcdf(waves)
    half = tmp_path / "half.nc"
    copernicus_currents(0.1, 0.1).drop_vars("vo").to_netcdf(half)
    one_line_error(
        lambda: field_from_spec(
            FieldSpec(waves, None, None, current_file=half), "sphere", None, (21.0, 37.0), (27.0, 41.0), "s.toml"
        ),
        "half.nc",
        "'uo' is given without 'vo'",
    )
    none = tmp_path / "none.nc"
    sphere_waves().to_netcdf(none)
    one_line_error(lambda: load_currents(none, "sphere"), "none.nc", "no current variables", "'uo'/'vo'")
    deep = copernicus_currents(0.1, 0.1).isel(depth=[0, 0]).assign_coords(depth=[0.5, 10.0])
    one_line_error(lambda: load_currents(deep, "sphere", origin="deep.nc"), "deep.nc", "'depth' of size 2")
    small = tmp_path / "small.nc"
    copernicus_currents(0.1, 0.1).to_netcdf(small)
    # The great circle from (21, 37) to (27, 43) leaves the currents' latitudes (36..42).
    one_line_error(
        lambda: field_from_spec(
            FieldSpec(waves, None, None, current_file=small), "sphere", None, (21.0, 37.0), (27.0, 43.0), "s.toml"
        ),
        "s.toml: currents file",
        "small.nc",
        "covers longitude in [20, 28], latitude in [36, 42]",
        "latitude in [37, 43]",
        error=InfeasibleProblemError,
    )
    both = tmp_path / "both.nc"
    sphere_waves().assign(
        uo=(("latitude", "longitude"), np.zeros((3, 3))), vo=(("latitude", "longitude"), np.zeros((3, 3)))
    ).to_netcdf(both)
    one_line_error(
        lambda: field_from_spec(
            FieldSpec(both, None, None, current_file=small), "sphere", None, (21.0, 37.0), (27.0, 41.0), "s.toml"
        ),
        "given twice",
        "both.nc",
        "small.nc",
    )


def test_currents_wrap_longitudes_like_the_waves(tmp_path):
    ds = copernicus_currents(0.1, 0.0, depth=False)
    ds = ds.assign_coords(longitude=ds.longitude + 320.0)  # 340..348 E, written 0..360
    currents = tmp_path / "c.nc"
    ds.to_netcdf(currents)
    waves = tmp_path / "w.nc"
    w = sphere_waves()
    w.assign_coords(longitude=[-25.0, -15.0, -5.0]).to_netcdf(waves)
    loaded = field_from_spec(
        FieldSpec(waves, None, None, current_file=currents), "sphere", None, (-19.0, 37.0), (-13.0, 41.0), "s.toml"
    )
    np.testing.assert_array_equal(loaded.current.x, [340.0, 342.0, 344.0, 346.0, 348.0])


def test_straight_line_points_follow_the_great_circle():
    points = straight_line_points((0.0, 50.0), (90.0, 50.0), "sphere", count=5)
    assert points[0] == pytest.approx([0.0, 50.0]) and points[-1] == pytest.approx([90.0, 50.0])
    assert points[2, 1] > 55.0  # the great circle bulges towards the pole
    np.testing.assert_allclose(straight_line_points((0, 0), (10, 20), "plane", count=3), [[0, 0], [5, 10], [10, 20]])
