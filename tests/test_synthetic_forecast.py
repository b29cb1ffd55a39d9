"""The synthetic Aegean forecast: wave physics, wind regimes, the shipped file."""

from __future__ import annotations

import importlib.resources

import numpy as np
import pytest
import shapely
import xarray as xr

from scripts import synthetic_forecast as sf
from scripts.synthetic_forecast import (
    DEFAULT_DEPARTURE,
    G,
    aegean_forecast,
    aegean_wind,
    jonswap_hs,
    land_mask,
    load_builtin_forecast,
    waves_from_wind,
    write_forecast,
)
from shiproute_jax.io.coastline import KM_PER_DEG, load_builtin


def angle_diff(a, b):
    """Smallest absolute difference of two directions, degrees."""
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


def uniform_wind(from_deg, speed, lon, lat):
    rad = np.radians(from_deg)
    shape = (len(lat), len(lon))
    return np.full(shape, -speed * np.sin(rad)), np.full(shape, -speed * np.cos(rad))


@pytest.fixture(scope="module")
def shipped():
    return load_builtin_forecast()


# ---------------------------------------------------------------- physics
def test_jonswap_closed_form_and_cap():
    u, f_km = 10.0, 30.0  # well below the fully developed fetch (~230 km at 10 m/s)
    expected = 1.6e-3 * u**2 / G * np.sqrt(G * f_km * 1e3 / u**2)
    assert jonswap_hs(u, f_km) == pytest.approx(expected, rel=1e-12)
    assert jonswap_hs(u, 4 * f_km) == pytest.approx(2 * expected, rel=1e-12)  # Hs ~ sqrt(F)
    # Fully developed: Hs = 0.243 U^2/g ~ 0.025 U^2, whatever the fetch.
    for speed in (5.0, 10.0, 20.0):
        cap = jonswap_hs(speed, 1e7)
        assert cap == pytest.approx(0.243 * speed**2 / G, rel=1e-12)
        assert cap == pytest.approx(0.025 * speed**2, rel=0.02)
    assert jonswap_hs(0.0, 100.0) == 0.0
    assert np.all(jonswap_hs(np.array([3.0, 8.0]), np.array([[10.0], [0.0]]))[1] == 0.0)


def test_straight_fetch_matches_closed_form():
    # Land west of lon 0.5 (a long straight coast), a 12 m/s westerly.
    coast = shapely.box(-1.0, -3.0, 0.5, 3.0)
    lon = np.round(np.arange(0.5, 2.0 + 1e-9, 0.1), 1)
    lat = np.array([-0.25, 0.0, 0.25])
    u10, v10 = uniform_wind(270.0, 12.0, lon, lat)
    hs, mdr, land = waves_from_wind([coast], lon, lat, u10, v10)
    assert land[:, 0].all() and not land[:, 1:].any()
    assert np.all(np.isnan(hs[:, 0])) and np.all(np.isfinite(hs[:, 1:]))
    assert np.allclose(mdr[:, 1:], 270.0)
    f_km = (lon[3:] - 0.5) * KM_PER_DEG  # from 33 km, where a 1 km step is < 3 %
    expected = 1.6e-3 * 12.0 * np.sqrt(f_km * 1e3 / G)
    assert np.allclose(hs[1, 3:], expected, rtol=0.02)

    # The same with a single ray, and with the fetch capped at 50 km.
    hs1, _, _ = waves_from_wind([coast], lon, lat, u10, v10, fan_deg=0.0)
    assert np.allclose(hs1[1, 3:], expected, rtol=0.02)
    hs50, _, _ = waves_from_wind([coast], lon, lat, u10, v10, fan_deg=0.0, max_fetch_km=50.0)
    far = f_km > 55.0
    assert np.allclose(hs50[1, 3:][far], jonswap_hs(12.0, 50.0), rtol=1e-9)


def test_island_shelters_its_lee():
    # A 0.2 x 0.2 deg island in open sea, wind from the north.
    island = shapely.box(0.9, 0.9, 1.1, 1.1)
    lon = np.round(np.arange(0.0, 2.0 + 1e-9, 0.1), 1)
    lat = lon.copy()
    u10, v10 = uniform_wind(0.0, 12.0, lon, lat)
    hs, _, land = waves_from_wind([island], lon, lat, u10, v10)
    j = int(np.argmin(abs(lon - 1.0)))
    windward = hs[int(np.argmin(abs(lat - 1.3))), j]
    lee = hs[int(np.argmin(abs(lat - 0.7))), j]
    aside = hs[int(np.argmin(abs(lat - 0.7))), int(np.argmin(abs(lon - 1.6)))]
    assert land[int(np.argmin(abs(lat - 1.0))), j]
    assert lee < 0.5 * windward
    assert aside == pytest.approx(windward, rel=0.05)  # out of the shadow
    # The open-sea cap: 500 km of fetch (the ray leaves the grid).
    assert windward == pytest.approx(jonswap_hs(12.0, 500.0), rel=1e-6)


def test_land_mask_counts_points_on_and_in_polygons():
    square = shapely.box(0.0, 0.0, 1.0, 1.0)
    mask = land_mask([square], np.array([-0.5, 0.0, 0.5, 1.5]), np.array([0.5, 2.0]))
    assert mask.tolist() == [[False, True, True, False], [False, False, False, False]]
    assert not land_mask([], [0.0, 1.0], [0.0]).any()


# ---------------------------------------------------------------- wind
def test_three_regimes_in_the_wind_at_departure():
    lon = np.array([22.9, 25.0, 25.8])
    lat = np.array([35.3, 37.5, 40.5])
    u, v = aegean_wind(lon, lat, [0.0], seed=0)
    from_deg = np.degrees(np.arctan2(-u[0], -v[0])) % 360.0
    assert angle_diff(from_deg[2], 0.0).max() < 12.0  # north Aegean: N
    assert angle_diff(from_deg[1], 45.0).max() < 12.0  # Cyclades: NE
    assert angle_diff(from_deg[0, 1:], 225.0).max() < 12.0  # north of Crete: SW


def test_wind_speed_range_evolution_and_seed():
    lon = sf.AEGEAN_LON[::5]
    lat = sf.AEGEAN_LAT[::5]
    hours = sf.AEGEAN_HOURS
    u, v = aegean_wind(lon, lat, hours, seed=0)
    speed = np.hypot(u, v)
    assert u.shape == (len(hours), len(lat), len(lon))
    assert speed.min() >= 8.0 - 1e-9 and speed.max() <= 18.0 + 1e-9
    assert speed.max() - speed.min() > 6.0  # really varies
    assert np.abs(np.diff(u, axis=0)).max() > 0.5  # evolves in time
    u2, v2 = aegean_wind(lon, lat, hours, seed=0)
    assert np.array_equal(u, u2) and np.array_equal(v, v2)
    u3, _ = aegean_wind(lon, lat, hours, seed=1)
    assert not np.allclose(u, u3)
    assert np.abs(u - u3).max() < 3.0  # the seed only perturbs
    # The SW/NE front moves north: the SW regime covers more later.
    from_deg = np.degrees(np.arctan2(-u, -v)) % 360.0
    sw = angle_diff(from_deg, 225.0) < 30.0
    assert sw[-1].sum() > sw[0].sum()


def test_aegean_forecast_small_grid_and_write_round_trip(tmp_path):
    island = shapely.box(25.0, 37.0, 25.2, 37.2)
    lon = np.round(np.arange(24.8, 25.41, 0.1), 1)
    lat = np.round(np.arange(36.8, 37.41, 0.1), 1)
    ds = aegean_forecast([island], lon, lat, [0.0, 3.0, 6.0], seed=0)
    assert set(ds.data_vars) == {"VHM0", "VMDR", "u10", "v10"}
    assert ds["VHM0"].dims == ("time", "latitude", "longitude")
    assert ds["time"].values[0] == np.datetime64(DEFAULT_DEPARTURE)
    assert np.all(np.diff(ds["time"].values) == np.timedelta64(3, "h"))
    assert ds.attrs["source"] == "synthetic, shiproute_jax"
    assert ds.attrs["Conventions"] == "CF-1.8"
    land = land_mask([island], lon, lat)
    assert land.any()
    assert np.array_equal(np.isnan(ds["VHM0"].values), np.broadcast_to(land, ds["VHM0"].shape))
    assert np.array_equal(np.isnan(ds["VMDR"].values), np.isnan(ds["VHM0"].values))
    assert np.isfinite(ds["u10"].values).all() and np.isfinite(ds["v10"].values).all()
    # Mean wave direction is the wind's "from" direction.
    wind_from = np.degrees(np.arctan2(-ds["u10"], -ds["v10"])) % 360.0
    assert angle_diff(ds["VMDR"].values[:, ~land], wind_from.values[:, ~land]).max() < 1e-3

    path = tmp_path / "forecast.nc"
    write_forecast(ds, path)
    with xr.open_dataset(path) as back:
        assert back["VHM0"].dtype == np.float32
        assert back["VHM0"].encoding.get("zlib") is True
        np.testing.assert_array_equal(back["time"].values, ds["time"].values)
        for name in ds.data_vars:
            np.testing.assert_allclose(back[name].values, ds[name].values, rtol=1e-6, equal_nan=True)


# ---------------------------------------------------------------- shipped file
def test_shipped_forecast_layout(shipped):
    ds = shipped
    assert set(ds.data_vars) >= {"VHM0", "VMDR", "u10", "v10"}
    assert ds.sizes == {"time": 41, "latitude": 65, "longitude": 66}  # 0 to 120 h: voyages departing up to 2 days later
    np.testing.assert_allclose(ds["longitude"], sf.AEGEAN_LON)
    np.testing.assert_allclose(ds["latitude"], sf.AEGEAN_LAT)
    t = ds["time"].values
    assert np.issubdtype(t.dtype, np.datetime64)
    assert t[0] == np.datetime64(DEFAULT_DEPARTURE)
    assert np.all(np.diff(t) == np.timedelta64(3, "h"))
    assert ds["VHM0"].attrs["units"] == "m"
    size = (importlib.resources.files("shiproute_jax") / "data" / "aegean_forecast.nc").stat().st_size
    assert size < 2_000_000


def test_shipped_forecast_nan_over_land_only(shipped):
    hs = shipped["VHM0"].values
    nan = np.isnan(hs)
    assert np.array_equal(nan, np.broadcast_to(nan[0], nan.shape))  # same cells every step
    land = land_mask(load_builtin(), shipped["longitude"].values, shipped["latitude"].values)
    assert np.array_equal(nan[0], land)
    assert np.array_equal(np.isnan(shipped["VMDR"].values), nan)
    assert np.isfinite(shipped["u10"].values).all() and np.isfinite(shipped["v10"].values).all()
    sea = hs[~nan]
    assert sea.min() > 0.0 and sea.max() < 8.0
    speed = np.hypot(shipped["u10"].values, shipped["v10"].values)
    assert speed.min() >= 8.0 - 1e-4 and speed.max() <= 18.0 + 1e-4


@pytest.mark.parametrize(
    "lon, lat, expected",
    [
        (22.8, 40.4, 0.0),  # Thermaikos Gulf, off Thessaloniki: from N
        (23.2, 40.1, 0.0),
        (25.8, 37.5, 45.0),  # Cyclades: from NE
        (24.5, 37.0, 45.0),
        (25.8, 35.3, 225.0),  # Mirabello Bay, off Agios Nikolaos: from SW
        (25.0, 35.5, 225.0),  # off Heraklion
    ],
)
def test_shipped_forecast_regimes_at_departure(shipped, lon, lat, expected):
    point = shipped.isel(time=0).sel(longitude=lon, latitude=lat)
    assert np.isfinite(float(point["VMDR"]))
    assert angle_diff(float(point["VMDR"]), expected) < 15.0
