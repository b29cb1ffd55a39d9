"""A physically based synthetic wind-and-wave forecast for the paper's field test.

Kosmas & Vlachos route a ship from Thessaloniki to Agios Nikolaos (Crete)
through seas coming from the north in the northern Aegean, from the
north-east in the central Aegean (Cyclades) and from the south-west near
Crete. No real forecast can be shipped or downloaded, so
:func:`aegean_forecast` builds one:

* Wind (:func:`aegean_wind`): those three regimes as smooth bands in
  latitude, with a tilted front between the NE and SW regimes that moves
  north over the forecast, speeds 8..18 m/s that pulse in time, and a small
  smooth random perturbation drawn from ``seed``.
* Waves (:func:`waves_from_wind`): fetch-limited JONSWAP growth
  ``g Hs / U^2 = 1.6e-3 (g F / U^2)^(1/2)``, capped at the fully developed
  (Pierson-Moskowitz) sea ``g Hs / U^2 = 0.243`` (Hs ~ 0.025 U^2), with the
  fetch ``F`` ray-cast upwind to the nearest coast on a fine land mask, so
  islands shelter their lee. The mean wave direction is the wind's "from"
  direction. Duration limits, swell and the wind's variation along the fetch
  are ignored (a forecast for testing a router, not for navigation).

The output follows the conventions of SPEC section 3: ``VHM0`` (m) and
``VMDR`` (degrees clockwise from north, the direction waves come FROM) as in
Copernicus Marine, ``u10``/``v10`` (m/s, the direction the air moves TO) as
in ERA5, ``time`` as datetime64 from :data:`DEFAULT_DEPARTURE`; wave
variables are NaN on land, wind is defined everywhere.
"""

from __future__ import annotations

import importlib.resources
import math
import os
from collections.abc import Iterable

import numpy as np
import shapely
import xarray as xr
from shapely.geometry import Polygon

from shiproute_jax.errors import ShiprouteError
from shiproute_jax.io.coastline import KM_PER_DEG

#: Reference time of the shipped forecast (ISO 8601, UTC); also the natural
#: ``departure`` of a scenario using it. ``np.datetime64(DEFAULT_DEPARTURE)``.
DEFAULT_DEPARTURE = "2026-01-15T00:00:00"

#: Standard gravity, m/s^2.
G = 9.80665
#: JONSWAP fetch-limited growth: g Hs / U^2 = JONSWAP_A * (g F / U^2)^0.5.
JONSWAP_A = 1.6e-3
#: Fully developed sea (Pierson-Moskowitz): g Hs / U^2 = PM_LIMIT, Hs ~ 0.0248 U^2.
PM_LIMIT = 0.243

#: The shipped forecast's grid and steps (see scripts/make_aegean_forecast.py).
AEGEAN_LON = np.round(np.arange(22.0, 28.5 + 1e-9, 0.1), 1)
AEGEAN_LAT = np.round(np.arange(34.8, 41.2 + 1e-9, 0.1), 1)
AEGEAN_HOURS = np.arange(0.0, 120.0 + 1e-9, 3.0)

_BUILTIN_FILE = "aegean_forecast.nc"


# --------------------------------------------------------------------------
# wave physics
# --------------------------------------------------------------------------
def jonswap_hs(wind_speed, fetch_km):
    """Significant wave height (m) of a fetch-limited sea.

    ``wind_speed`` U10 in m/s, ``fetch_km`` in km (broadcast together).
    ``Hs = 1.6e-3 * U^2/g * sqrt(g F / U^2) = 1.6e-3 * U * sqrt(F / g)``
    (JONSWAP, Hasselmann et al. 1973), never above the fully developed
    ``Hs = 0.243 U^2 / g`` (~0.0248 U^2). Zero wind gives zero.
    """
    u = np.abs(np.asarray(wind_speed, dtype=np.float64))
    f_m = np.maximum(np.asarray(fetch_km, dtype=np.float64), 0.0) * 1000.0
    growing = JONSWAP_A * u * np.sqrt(f_m / G)
    return np.minimum(growing, PM_LIMIT * u**2 / G)


def land_mask(polygons: Iterable[Polygon], lon, lat) -> np.ndarray:
    """Boolean ``(len(lat), len(lon))``: True where the grid point lies in or on a polygon.

    ``lon``, ``lat`` are 1-D axes in degrees (any order).
    """
    polygons = list(polygons)
    lon = np.asarray(lon, dtype=np.float64)
    lat = np.asarray(lat, dtype=np.float64)
    X, Y = np.meshgrid(lon, lat)
    mask = np.zeros(X.shape, dtype=bool)
    if not polygons:
        return mask
    points = shapely.points(X.ravel(), Y.ravel())
    # STRtree: each point is only tested against the polygons whose boxes hold it.
    # query() pairs (point index, polygon index).
    hit, _ = shapely.STRtree(polygons).query(points, predicate="intersects")
    mask.ravel()[np.unique(hit)] = True
    return mask


def ray_fetch_km(
    land: np.ndarray,
    mask_lon: np.ndarray,
    mask_lat: np.ndarray,
    lon,
    lat,
    bearing_deg,
    max_km: float = 500.0,
    step_km: float = 1.0,
) -> np.ndarray:
    """Straight-line fetch (km) from each point towards ``bearing_deg``.

    Walks from ``(lon, lat)`` (degrees; arrays broadcast with
    ``bearing_deg``, clockwise from north, the direction the wind comes
    from) in steps of ``step_km`` measured in the local metric
    (``dlat = s cos b``, ``dlon = s sin b / cos lat``), until the nearest
    cell of ``land`` (a ``(len(mask_lat), len(mask_lon))`` boolean grid on
    uniform ascending axes) is land; the fetch is the distance to the middle
    of the last step. A ray leaving the mask, or longer than ``max_km``,
    counts as open sea and gets ``max_km``. Never below ``step_km / 2``.
    """
    lon, lat, bearing = np.broadcast_arrays(
        np.asarray(lon, dtype=np.float64),
        np.asarray(lat, dtype=np.float64),
        np.asarray(bearing_deg, dtype=np.float64),
    )
    shape = lon.shape
    x = lon.ravel().copy()
    y = lat.ravel().copy()
    b = np.radians(bearing.ravel())
    dy = step_km * np.cos(b) / KM_PER_DEG
    sx = step_km * np.sin(b) / KM_PER_DEG
    out = np.full(x.size, float(max_km))
    idx = np.arange(x.size)
    x0, y0 = float(mask_lon[0]), float(mask_lat[0])
    rx = (float(mask_lon[-1]) - x0) / max(len(mask_lon) - 1, 1)
    ry = (float(mask_lat[-1]) - y0) / max(len(mask_lat) - 1, 1)
    ny, nx = land.shape
    nsteps = int(math.ceil(max_km / step_km))
    for k in range(1, nsteps + 1):
        if idx.size == 0:
            break
        y = y + dy
        x = x + sx / np.cos(np.radians(y))
        j = np.rint((x - x0) / rx).astype(np.int64)
        i = np.rint((y - y0) / ry).astype(np.int64)
        inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        hit = np.zeros(idx.size, dtype=bool)
        hit[inside] = land[i[inside], j[inside]]
        out[idx[hit]] = min((k - 0.5) * step_km, max_km)
        keep = inside & ~hit  # leaving the mask: open sea, keeps max_km
        idx, x, y, dy, sx = idx[keep], x[keep], y[keep], dy[keep], sx[keep]
    return out.reshape(shape)


def effective_fetch_table(
    land: np.ndarray,
    mask_lon: np.ndarray,
    mask_lat: np.ndarray,
    lon_pts: np.ndarray,
    lat_pts: np.ndarray,
    dir_step_deg: float = 5.0,
    fan_deg: float = 15.0,
    max_km: float = 500.0,
    step_km: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Effective fetch (km) for every ``dir_step_deg`` of wind direction.

    Returns ``(directions, table)``: ``directions`` 0, step, .. < 360
    (degrees, wind FROM), ``table[d, p]`` the Saville (1962) effective
    fetch ``sum F_i cos^2 a_i / sum cos a_i`` over radials ``a_i`` within
    ``+-fan_deg`` of direction ``d`` (multiples of the step), for the points
    ``(lon_pts[p], lat_pts[p])``. The fan spreads a small island's shadow as
    real seas do; for a straight coast it gives the perpendicular distance
    exactly. ``fan_deg = 0`` is the single upwind ray.
    """
    directions = np.arange(0.0, 360.0 - 1e-9, dir_step_deg)
    lon_pts = np.asarray(lon_pts, dtype=np.float64)
    lat_pts = np.asarray(lat_pts, dtype=np.float64)
    raw = ray_fetch_km(
        land,
        mask_lon,
        mask_lat,
        lon_pts[None, :],
        lat_pts[None, :],
        directions[:, None],
        max_km=max_km,
        step_km=step_km,
    )
    nfan = int(round(fan_deg / dir_step_deg))
    offsets = np.arange(-nfan, nfan + 1)
    cos_a = np.cos(np.radians(offsets * dir_step_deg))
    table = np.zeros_like(raw)
    for off, c in zip(offsets, cos_a):
        table += np.roll(raw, -off, axis=0) * c**2
    return directions, table / cos_a.sum()


def waves_from_wind(
    polygons: Iterable[Polygon],
    lon,
    lat,
    u10,
    v10,
    *,
    max_fetch_km: float = 500.0,
    fan_deg: float = 15.0,
    mask_res_deg: float = 0.01,
    step_km: float = 1.0,
    dir_step_deg: float = 5.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fetch-limited waves for a gridded wind.

    ``lon``, ``lat``: 1-D axes (degrees); ``u10``, ``v10``: m/s, the
    direction the air moves TO, shape ``(..., len(lat), len(lon))``.
    Returns ``(VHM0, VMDR, land)``: Hs in m (:func:`jonswap_hs` with the
    local wind speed and the effective fetch for the local wind direction,
    linear between table directions), mean direction in degrees clockwise
    from north that the waves come FROM (= the wind's), both NaN where the
    grid point is land; ``land`` the ``(len(lat), len(lon))`` mask.

    The fetch is ray-cast on a land mask of resolution ``mask_res_deg``
    covering the grid and the polygons within ``max_fetch_km`` of it; a ray
    leaving that mask is taken to run over open sea (so give polygons that
    cover the basin's coasts).
    """
    polygons = list(polygons)
    lon = np.asarray(lon, dtype=np.float64)
    lat = np.asarray(lat, dtype=np.float64)
    u10 = np.asarray(u10, dtype=np.float64)
    v10 = np.asarray(v10, dtype=np.float64)
    if u10.shape != v10.shape or u10.shape[-2:] != (lat.size, lon.size):
        raise ShiprouteError(f"wind shape {u10.shape}/{v10.shape} does not end in (lat, lon) = {(lat.size, lon.size)}")
    land = land_mask(polygons, lon, lat)
    # The fine mask covers the grid and whatever land lies within one maximum
    # fetch of it: coasts beyond the grid still end rays.
    west, south, east, north = lon.min(), lat.min(), lon.max(), lat.max()
    if polygons:
        reach_lat = max_fetch_km / KM_PER_DEG
        reach_lon = reach_lat / max(math.cos(math.radians(max(abs(south), abs(north)))), 0.05)
        b_w, b_s, b_e, b_n = shapely.union_all(polygons).bounds
        west, east = max(min(west, b_w), west - reach_lon), min(max(east, b_e), east + reach_lon)
        south, north = max(min(south, b_s), south - reach_lat), min(max(north, b_n), north + reach_lat)
    mask_lon = west + mask_res_deg * np.arange(int(math.ceil((east - west) / mask_res_deg - 1e-9)) + 1)
    mask_lat = south + mask_res_deg * np.arange(int(math.ceil((north - south) / mask_res_deg - 1e-9)) + 1)
    fine = land_mask(polygons, mask_lon, mask_lat)

    sea = ~land
    LON, LAT = np.meshgrid(lon, lat)
    directions, table = effective_fetch_table(
        fine,
        mask_lon,
        mask_lat,
        LON[sea],
        LAT[sea],
        dir_step_deg=dir_step_deg,
        fan_deg=fan_deg,
        max_km=max_fetch_km,
        step_km=step_km,
    )

    speed = np.hypot(u10, v10)
    # Wind FROM direction, clockwise from north: the air moves TO (u, v).
    from_deg = np.mod(np.degrees(np.arctan2(-u10, -v10)), 360.0)
    lead = u10.shape[:-2]
    theta = from_deg.reshape(-1, lat.size, lon.size)[:, sea]  # (n, npts)
    pos = theta / dir_step_deg
    i0 = np.floor(pos).astype(np.int64) % len(directions)
    i1 = (i0 + 1) % len(directions)
    w = pos - np.floor(pos)
    cols = np.arange(theta.shape[1])[None, :]
    fetch = (1.0 - w) * table[i0, cols] + w * table[i1, cols]

    hs = np.full((theta.shape[0], lat.size, lon.size), np.nan)
    mdr = np.full_like(hs, np.nan)
    hs[:, sea] = jonswap_hs(speed.reshape(-1, lat.size, lon.size)[:, sea], fetch)
    mdr[:, sea] = theta
    return hs.reshape(lead + land.shape), mdr.reshape(lead + land.shape), land


# --------------------------------------------------------------------------
# the Aegean wind regimes
# --------------------------------------------------------------------------
def _smooth_noise(rng: np.random.Generator, x_km, y_km, t_h, n_modes: int = 6) -> np.ndarray:
    """A smooth random field in [-1, 1]: a few plane waves, 200-600 km long,
    drifting at up to ~15 km/h."""
    out = 0.0
    amps = rng.uniform(0.5, 1.0, n_modes)
    for a in amps:
        wavelength = rng.uniform(200.0, 600.0)
        ang = rng.uniform(0.0, 2 * np.pi)
        k = 2 * np.pi / wavelength
        omega = k * rng.uniform(-15.0, 15.0)
        phase = rng.uniform(0.0, 2 * np.pi)
        out = out + a * np.cos(k * (np.cos(ang) * x_km + np.sin(ang) * y_km) - omega * t_h + phase)
    return out / amps.sum()


def aegean_wind(lon, lat, hours, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The synthetic 10 m wind, ``(u10, v10)`` in m/s (air moving TO), shape
    ``(len(hours), len(lat), len(lon))``.

    Three regimes by latitude (degrees N), blended with tanh steps:
    from the north (0 deg) north of ~39.4 N (the front oscillates by
    +-0.3 deg with a 48 h period); from the north-east (45 deg) over the
    central Aegean; from the south-west (225 deg) south of a front at
    ``35.95 + 0.8 t/72 + 0.15 (lon - 25)`` (tilted SW-NE, moving north ~1 km/h),
    across which the wind turns through the south-east, as ahead of a
    depression, and slackens by up to 25 %. Speeds: 15, 14 and 12 m/s in the
    three regimes, pulsing +-18 % over 60 h, plus a smooth random
    perturbation of at most 1 m/s and 6 deg (from ``seed``); always within
    8..18 m/s. ``hours`` are hours from :data:`DEFAULT_DEPARTURE`.
    """
    lon = np.asarray(lon, dtype=np.float64)
    lat = np.asarray(lat, dtype=np.float64)
    t = np.asarray(hours, dtype=np.float64)[:, None, None]
    LON, LAT = np.meshgrid(lon, lat)
    LON, LAT = LON[None], LAT[None]

    phi_north = 39.4 + 0.3 * np.sin(2 * np.pi * t / 48.0)
    phi_front = 35.95 + 0.8 * t / 72.0 + 0.15 * (LON - 25.0)
    w_north = 0.5 * (1.0 + np.tanh((LAT - phi_north) / 0.4))
    w_mid = 0.5 * (1.0 + np.tanh((LAT - phi_front) / 0.25))
    # 225 (SW) -> 135 (SE) -> 45 (NE) -> 0 (N) going north; turning through
    # the south-east keeps the wind alive across the front instead of letting
    # two opposite vectors cancel.
    from_deg = 225.0 - 180.0 * w_mid - 45.0 * w_north

    speed = 12.0 + 2.0 * w_mid + 1.0 * w_north
    speed = speed * (1.0 - 0.25 * np.exp(-(((LAT - phi_front) / 0.35) ** 2)))
    speed = speed * (1.0 + 0.18 * np.sin(2 * np.pi * (t - 12.0) / 60.0))

    rng = np.random.default_rng(seed)
    x_km = (LON - 25.0) * KM_PER_DEG * np.cos(np.radians(38.0))
    y_km = (LAT - 38.0) * KM_PER_DEG
    speed = speed + 1.0 * _smooth_noise(rng, x_km, y_km, t)
    from_deg = from_deg + 6.0 * _smooth_noise(rng, x_km, y_km, t)
    speed = np.clip(speed, 8.0, 18.0)

    rad = np.radians(from_deg)
    return -speed * np.sin(rad), -speed * np.cos(rad)


# --------------------------------------------------------------------------
# the dataset
# --------------------------------------------------------------------------
def aegean_forecast(
    polygons: Iterable[Polygon],
    lon,
    lat,
    hours,
    seed: int = 0,
    departure: str = DEFAULT_DEPARTURE,
    **wave_options,
) -> xr.Dataset:
    """The synthetic Aegean forecast as a CF-style xarray Dataset.

    ``polygons``: land (lon/lat degrees, e.g. ``coastline.load_builtin()``);
    ``lon``, ``lat``: 1-D grid axes in degrees (kept in the given order);
    ``hours``: steps in hours from ``departure`` (ISO string). Variables
    ``VHM0`` (m), ``VMDR`` (deg, from), ``u10``, ``v10`` (m/s, to), each
    ``(time, latitude, longitude)`` float32; ``time`` is datetime64. Waves are
    NaN on land grid points, wind everywhere. ``wave_options`` go to
    :func:`waves_from_wind`. Deterministic for a given ``seed``.
    """
    polygons = list(polygons)
    lon = np.asarray(lon, dtype=np.float64)
    lat = np.asarray(lat, dtype=np.float64)
    hours = np.asarray(hours, dtype=np.float64)
    if lon.ndim != 1 or lat.ndim != 1 or hours.ndim != 1 or min(lon.size, lat.size, hours.size) < 1:
        raise ShiprouteError("aegean_forecast needs 1-D, non-empty lon, lat and hours")
    u10, v10 = aegean_wind(lon, lat, hours, seed=seed)
    hs, mdr, land = waves_from_wind(polygons, lon, lat, u10, v10, **wave_options)

    t0 = np.datetime64(departure, "s")
    time = t0 + np.rint(hours * 3600.0).astype("timedelta64[s]")
    dims = ("time", "latitude", "longitude")
    ds = xr.Dataset(
        {
            "VHM0": (
                dims,
                hs.astype(np.float32),
                {
                    "standard_name": "sea_surface_wave_significant_height",
                    "long_name": "Spectral significant wave height (Hm0)",
                    "units": "m",
                    "comment": "fetch-limited JONSWAP growth capped at the Pierson-Moskowitz sea; NaN on land",
                },
            ),
            "VMDR": (
                dims,
                mdr.astype(np.float32),
                {
                    "standard_name": "sea_surface_wave_from_direction",
                    "long_name": "Mean wave direction from (Mdir)",
                    "units": "degree",
                    "comment": "clockwise from north, direction the waves come from; NaN on land",
                },
            ),
            "u10": (
                dims,
                u10.astype(np.float32),
                {
                    "standard_name": "eastward_wind",
                    "long_name": "10 metre U wind component",
                    "units": "m s-1",
                },
            ),
            "v10": (
                dims,
                v10.astype(np.float32),
                {
                    "standard_name": "northward_wind",
                    "long_name": "10 metre V wind component",
                    "units": "m s-1",
                },
            ),
        },
        coords={
            "time": ("time", time.astype("datetime64[ns]"), {"standard_name": "time", "axis": "T"}),
            "latitude": ("latitude", lat, {"standard_name": "latitude", "units": "degrees_north", "axis": "Y"}),
            "longitude": ("longitude", lon, {"standard_name": "longitude", "units": "degrees_east", "axis": "X"}),
        },
        attrs={
            "title": "Synthetic Aegean wind and wave forecast (Kosmas & Vlachos field test)",
            "source": "synthetic, shiproute_jax",
            "Conventions": "CF-1.8",
            "institution": "shiproute_jax",
            "history": (
                f"scripts.synthetic_forecast.aegean_forecast(seed={seed}, "
                f"departure={departure}); waves from fetch-limited JONSWAP growth over "
                f"{len(polygons)} land polygons"
            ),
            "departure": departure,
            "seed": int(seed),
            "license": "MIT (same as shiproute_jax)",
            "comment": (
                "Not a real forecast. Wind regimes N (north Aegean), NE (central Aegean), "
                "SW (near Crete) after Kosmas & Vlachos; not for navigation."
            ),
        },
    )
    return ds


def write_forecast(ds: xr.Dataset, path: str | os.PathLike) -> None:
    """Write ``ds`` to NetCDF-4 at ``path``: netCDF4 engine, zlib level 4 with
    shuffle, data variables as float32 with NaN fill, time as hours since
    its first step."""
    encoding = {}
    for name, var in ds.data_vars.items():
        if np.issubdtype(var.dtype, np.floating):
            encoding[name] = {
                "dtype": "float32",
                "zlib": True,
                "complevel": 4,
                "shuffle": True,
                "_FillValue": np.float32(np.nan),
            }
    for name in ds.coords:
        encoding[name] = {"_FillValue": None}
    if "time" in ds.coords and np.issubdtype(ds["time"].dtype, np.datetime64):
        t0 = str(np.datetime_as_string(ds["time"].values[0], unit="s")).replace("T", " ")
        encoding["time"] = {"units": f"hours since {t0}", "dtype": "float64", "_FillValue": None}
    ds.to_netcdf(path, engine="netcdf4", format="NETCDF4", encoding=encoding)


def load_builtin_forecast() -> xr.Dataset:
    """The shipped synthetic Aegean forecast (``data/aegean_forecast.nc``),
    loaded into memory: grid 0.1 deg over lon 22.0..28.5, lat 34.8..41.2
    (ascending), 0..120 h every 3 h from :data:`DEFAULT_DEPARTURE`."""
    resource = importlib.resources.files("shiproute_jax") / "data" / _BUILTIN_FILE
    with importlib.resources.as_file(resource) as path:
        if not os.path.isfile(path):
            raise ShiprouteError(f"{path}: shipped forecast missing (run scripts/make_aegean_forecast.py)")
        with xr.open_dataset(path) as ds:
            return ds.load()
