"""Reading a forecast file: NetCDF opening, the axes, the variables by their CF/ERA5/Copernicus names, NaN filling.

The pieces ``field_loading`` and ``currents`` assemble a field from
(docs/model.md, Fields). Every problem with the user's file is a one-line
:class:`~shiproute_jax.errors.ShiprouteError` naming the file and the variable.
"""

from __future__ import annotations

import pathlib
import re
import typing
import warnings
from typing import NamedTuple

import numpy as np

if typing.TYPE_CHECKING:  # xarray (about 0.3 s to import) loads only when a file or Dataset is read
    import xarray as xr

from ..errors import DataWarning, ShiprouteError
from .validate import MAX_WAVE_HEIGHT_M, to_datetime64

SPATIAL_NAMES = {
    "plane": (("x", "y"),),
    "sphere": (("longitude", "latitude"), ("lon", "lat")),
}
TIME_NAMES = ("time", "valid_time")
MEMBER_NAMES = ("member", "number")
WAVE_VECTOR = ("wave_u", "wave_v")
WAVE_HS_DIRECTION = ("VHM0", "VMDR")
WIND_NAMES = (("wind_u", "wind_v"), ("u10", "v10"))
# Currents: (east, north) names and the factor to knots.
KNOTS_PER_MS = 1.943844
CURRENT_NAMES = ((("current_u", "current_v"), 1.0), (("uo", "vo"), KNOTS_PER_MS))
# ERA5 mixes final (1) and preliminary (5) data along `expver`, NaN elsewhere.
MERGED_DIMS = ("expver",)


def reading_error(origin: str, message: str) -> ShiprouteError:
    return ShiprouteError(" ".join(f"{origin}: {message}".splitlines()))


def one_line(error: BaseException) -> str:
    return " ".join(str(error).splitlines()) or type(error).__name__


# --------------------------------------------------------------------------
# Opening


# NetCDF-3 ("CDF" + version) and NetCDF-4 (an HDF5 superblock, which may
# follow a user block of 512, 1024, 2048... bytes).
_NETCDF3_MAGIC = (b"CDF\x01", b"CDF\x02", b"CDF\x05")
_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
_HDF5_OFFSETS = (0, 512, 1024, 2048, 4096)


def looks_like_netcdf(path: pathlib.Path) -> bool:
    """Whether the file starts like NetCDF-3 or NetCDF-4/HDF5 (a cheap test before xarray)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(_HDF5_OFFSETS[-1] + len(_HDF5_MAGIC))
    except OSError:
        return False
    return head[:4] in _NETCDF3_MAGIC or any(head[at : at + 8] == _HDF5_MAGIC for at in _HDF5_OFFSETS)


def _short_reason(error: BaseException, limit: int = 120) -> str:
    """The gist of a backend's error: its first line, without web addresses, cut at a word."""
    text = re.sub(r"\s*\(?https?://\S+", "", one_line(error).split(". ")[0]).strip()
    if len(text) > limit:
        text = text[:limit].rsplit(" ", 1)[0] + "..."
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def open_dataset(path: pathlib.Path, origin: str, what: str = "field", load: bool = True) -> xr.Dataset:
    """The dataset at ``path``, loaded into memory and closed (``load=False``: left open, read lazily)."""
    if not path.is_file():
        raise reading_error(origin, f"{what} file not found: {str(path)!r}")
    if not looks_like_netcdf(path):
        raise reading_error(origin, f"cannot open {what} file {str(path)!r}: not a NetCDF file xarray can open")
    import xarray as xr

    try:
        if not load:
            return xr.open_dataset(path)
        with xr.open_dataset(path) as dataset:
            return dataset.load()
    # xarray's backends fail in many ways (OSError, ValueError, KeyError...)
    # on a damaged file; each is the user's file, not our bug.
    except Exception as exc:  # noqa: BLE001
        raise reading_error(origin, f"cannot read {what} file {str(path)!r} as NetCDF ({_short_reason(exc)})") from None


# --------------------------------------------------------------------------
# Axes


class _Axis(NamedTuple):
    dim: str  # the dimension the coordinate lies along
    name: str  # the coordinate's name, for messages
    values: np.ndarray  # ascending float64
    flipped: bool  # the file's order was descending


def _monotonic(values: np.ndarray, name: str, origin: str) -> tuple[np.ndarray, bool]:
    """Values as ascending, and whether they had to be reversed."""
    steps = np.diff(values)
    if np.all(steps > 0):
        return values, False
    if np.all(steps < 0):
        return values[::-1].copy(), True
    raise reading_error(origin, f"coordinate {name!r} is neither strictly ascending nor strictly descending")


def _spatial_axis(dataset: xr.Dataset, name: str, origin: str) -> _Axis:
    coordinate = dataset[name]
    if coordinate.ndim != 1:
        raise reading_error(origin, f"coordinate {name!r} must be 1-D, got dims {coordinate.dims}")
    if coordinate.size < 2:
        raise reading_error(origin, f"coordinate {name!r} needs at least 2 points, got {coordinate.size}")
    if not np.issubdtype(coordinate.dtype, np.number):
        raise reading_error(origin, f"coordinate {name!r} must be numeric, got dtype {coordinate.dtype}")
    values = np.asarray(coordinate.values, dtype=np.float64)
    if not np.all(np.isfinite(values)):
        raise reading_error(origin, f"coordinate {name!r} has non-finite values")
    values, flipped = _monotonic(values, name, origin)
    return _Axis(coordinate.dims[0], name, values, flipped)


def spatial_axes(dataset: xr.Dataset, geometry: str, origin: str) -> tuple[_Axis, _Axis]:
    for x_name, y_name in SPATIAL_NAMES[geometry]:
        if x_name in dataset.variables and y_name in dataset.variables:
            return _spatial_axis(dataset, x_name, origin), _spatial_axis(dataset, y_name, origin)
    expected = " or ".join(f"{x!r}/{y!r}" for x, y in SPATIAL_NAMES[geometry])
    found = ", ".join(map(repr, dataset.coords)) or "none"
    hint = ""
    other = "sphere" if geometry == "plane" else "plane"
    if any(x in dataset.variables and y in dataset.variables for x, y in SPATIAL_NAMES[other]):
        hint = f' (it looks like a {other} field: set geometry = "{other}")'
    raise reading_error(
        origin, f"no spatial coordinates {expected} for geometry {geometry!r}; found coordinates: {found}{hint}"
    )


def _time_coordinate(dataset: xr.Dataset, dims: set) -> xr.DataArray | None:
    """The 1-D time coordinate the variables run along, if any."""
    for name in TIME_NAMES:
        if name in dataset.variables and dataset[name].ndim == 1 and dataset[name].dims[0] in dims:
            return dataset[name]
    return None


def _datetimes(coordinate: xr.DataArray, origin: str) -> np.ndarray | None:
    """The coordinate as ``datetime64[ns]``, or None when it holds plain numbers."""
    values = coordinate.values
    if np.issubdtype(values.dtype, np.datetime64):
        return values.astype("datetime64[ns]")
    if values.dtype == object and values.size:
        return _cftime_stamps(values, coordinate.name, origin)
    return None


def _cftime_stamps(values: np.ndarray, name: str, origin: str) -> np.ndarray:
    """cftime dates (a non-standard calendar) as datetime64[ns].

    Steps are measured in the file's own calendar, so that a "noleap"
    forecast keeps its spacing; only the first date is read as a standard one.
    """
    try:
        first = values[0]
        steps = np.array([(v - first).total_seconds() for v in values], dtype=np.float64)
        start = np.datetime64(first.isoformat()[:19], "ns")
    except (AttributeError, TypeError, ValueError) as exc:
        raise reading_error(origin, f"cannot read times {name!r}: {one_line(exc)}") from None
    return start + np.round(steps * 1e9).astype("timedelta64[ns]")


def _float_hours(coordinate: xr.DataArray, origin: str) -> np.ndarray:
    values = coordinate.values
    if np.issubdtype(values.dtype, np.timedelta64):
        return values / np.timedelta64(1, "h")
    if not np.issubdtype(values.dtype, np.number):
        raise reading_error(origin, f"time {coordinate.name!r} must be datetimes or hours, got dtype {values.dtype}")
    return np.asarray(values, dtype=np.float64)


def time_coordinate(dataset: xr.Dataset) -> xr.DataArray | None:
    """The dataset's 1-D time coordinate (``time``, or ERA5's ``valid_time``), if any."""
    return _time_coordinate(dataset, set(dataset.dims))


def axis_hours(coordinate: xr.DataArray, origin: str) -> tuple[np.ndarray, np.datetime64 | None]:
    """``(hours, reference_time)``: date-times as hours after the first (``reference_time``), or plain hours and None."""
    stamps = _datetimes(coordinate, origin)
    if stamps is None:
        return _float_hours(coordinate, origin), None
    if np.any(np.isnat(stamps)):
        raise reading_error(origin, f"time {coordinate.name!r} has missing (NaT) values")
    return (stamps - stamps[0]) / np.timedelta64(1, "h"), stamps[0].astype("datetime64[s]")


def _time_axis(coordinate: xr.DataArray | None, departure, origin: str):
    """``(hours, reference_time, departure_offset_hours)`` of the field."""
    if coordinate is None:
        return np.array([0.0]), None, 0.0
    name = coordinate.name
    hours, reference = axis_hours(coordinate, origin)
    offset = 0.0
    if reference is not None:
        offset = _departure_offset(_datetimes(coordinate, origin), departure, origin, name)
    if not np.all(np.isfinite(hours)):
        raise reading_error(origin, f"time {name!r} has non-finite values")
    if np.any(np.diff(hours) <= 0):
        raise reading_error(origin, f"time {name!r} must be strictly ascending")
    return np.asarray(hours, dtype=np.float64), reference, offset


def _departure_offset(stamps: np.ndarray, departure, origin: str, name: str) -> float:
    # A single time step is a steady field: departure does not matter.
    if departure is None:
        if stamps.size > 1:
            raise reading_error(origin, f"field has datetime times ({name!r}): set departure in the scenario")
        return 0.0
    departure = to_datetime64(departure, origin)
    return float((departure.astype("datetime64[ns]") - stamps[0]) / np.timedelta64(1, "h"))


# --------------------------------------------------------------------------
# Variables


class _Layout(NamedTuple):
    x: _Axis
    y: _Axis
    time_dim: str | None
    member_dim: str | None
    sizes: dict


def timed_layout(dataset: xr.Dataset, x_axis, y_axis, names, departure, origin: str, members: bool):
    """How variables ``names`` are laid out, and their time axis: ``(layout, hours, reference, offset)``.

    ``members``: whether a member (or number) dimension is looked for; see
    :func:`_time_axis` for the hours, the reference time and the departure offset.
    """
    time_coordinate = _time_coordinate(dataset, {d for n in names for d in dataset[n].dims})
    hours, reference, offset = _time_axis(time_coordinate, departure, origin)
    layout = _Layout(
        x=x_axis,
        y=y_axis,
        time_dim=None if time_coordinate is None else time_coordinate.dims[0],
        member_dim=_member_dim(dataset, names) if members else None,
        sizes=dict(dataset.sizes),
    )
    return layout, hours, reference, offset


def _member_dim(dataset: xr.Dataset, names) -> str | None:
    dims = {d for n in names for d in dataset[n].dims}
    for name in MEMBER_NAMES:
        if name in dims and dataset.sizes[name] > 1:
            return name
    return None


def _merge_dim(array: xr.DataArray, dim: str) -> xr.DataArray:
    """Collapse ``dim`` by taking, per cell, the first non-NaN entry along it."""
    merged = array.isel({dim: 0}, drop=True)
    for index in range(1, array.sizes[dim]):
        merged = merged.fillna(array.isel({dim: index}, drop=True))
    return merged


def arranged(dataset: xr.Dataset, name: str, layout: _Layout, origin: str) -> np.ndarray:
    """Variable ``name`` as float64 ``(member, time, y, x)``, ascending axes."""
    array = dataset[name]
    order = [d for d in (layout.member_dim, layout.time_dim, layout.y.dim, layout.x.dim) if d is not None]
    for needed in (layout.y.dim, layout.x.dim):
        if needed not in array.dims:
            raise reading_error(
                origin, f"variable {name!r} has no dimension {needed!r} (its dims: {', '.join(array.dims)})"
            )
    for dim in array.dims:
        if dim in order:
            continue
        if array.sizes[dim] == 1:
            array = array.isel({dim: 0}, drop=True)
        elif dim in MERGED_DIMS:
            array = _merge_dim(array, dim)
        else:
            raise reading_error(
                origin,
                f"variable {name!r} has an extra dimension {dim!r} of size {array.sizes[dim]}"
                f" (expected only {', '.join(order)})",
            )
    missing = {d: layout.sizes[d] for d in order if d not in array.dims}
    if missing:
        array = array.expand_dims(missing)
    if not np.issubdtype(array.dtype, np.number):
        raise reading_error(origin, f"variable {name!r} must be numeric, got dtype {array.dtype}")
    values = np.asarray(array.transpose(*order).values, dtype=np.float64)
    if layout.member_dim is None:
        values = values[np.newaxis]
    if layout.time_dim is None:
        values = values[:, np.newaxis]
    if layout.y.flipped:
        values = values[:, :, ::-1, :]
    if layout.x.flipped:
        values = values[:, :, :, ::-1]
    return values


def pair_present(dataset: xr.Dataset, pair, origin: str) -> bool:
    present = [n in dataset.data_vars for n in pair]
    if any(present) and not all(present):
        have, lack = (pair[0], pair[1]) if present[0] else (pair[1], pair[0])
        raise reading_error(origin, f"variable {have!r} is given without {lack!r}")
    return all(present)


def channel_names(dataset: xr.Dataset, origin: str) -> tuple[tuple[str, str], tuple[str, str] | None]:
    """The wave pair (vector or Hs/direction) and the wind pair (or None)."""
    if pair_present(dataset, WAVE_VECTOR, origin):
        waves = WAVE_VECTOR
    elif pair_present(dataset, WAVE_HS_DIRECTION, origin):
        waves = WAVE_HS_DIRECTION
    else:
        found = ", ".join(map(repr, dataset.data_vars)) or "none"
        raise reading_error(
            origin,
            f"no wave variables: expected 'wave_u' and 'wave_v', or 'VHM0' and 'VMDR'; found variables: {found}",
        )
    wind = next((pair for pair in WIND_NAMES if pair_present(dataset, pair, origin)), None)
    return waves, wind


def wave_components(dataset, waves, layout, origin) -> list[np.ndarray]:
    """Wave (east, north) components, m, on the grid (before any sampling)."""
    first, second = (arranged(dataset, name, layout, origin) for name in waves)
    if waves == WAVE_VECTOR:
        check_limit(np.hypot(first, second), MAX_WAVE_HEIGHT_M, "wave height |(wave_u, wave_v)|", "m", layout, origin)
        return [first, second]
    check_limit(first, MAX_WAVE_HEIGHT_M, "wave height 'VHM0'", "m", layout, origin)
    with np.errstate(invalid="ignore"):
        negative = np.isfinite(first) & (first < 0)
    if negative.any():
        raise reading_error(origin, f"wave height 'VHM0' = {first[negative].min():.4g} m is negative (not physical)")
    # VMDR is where the waves come FROM, clockwise from north: they go the other way.
    radians = np.deg2rad(second)
    return [-first * np.sin(radians), -first * np.cos(radians)]


def check_limit(size: np.ndarray, limit: float, what: str, units: str, layout: _Layout, origin: str) -> None:
    """Refuse a field whose magnitude ``size[(member, time, y, x)]`` exceeds a physical ``limit``.

    Non-finite cells are missing data (filled later), not magnitudes.
    """
    with np.errstate(invalid="ignore"):
        over = np.isfinite(size) & (size > limit)
    if not over.any():
        return
    worst = np.where(over, size, -np.inf)
    _, t, j, i = np.unravel_index(int(np.argmax(worst)), worst.shape)
    where = f"{layout.x.name} = {layout.x.values[i]:g}, {layout.y.name} = {layout.y.values[j]:g}"
    if worst.shape[1] > 1:
        where += f", time index {t}"
    raise reading_error(
        origin,
        f"{what} = {size.flat[int(np.argmax(worst))]:.4g} {units} at {where} is above {limit:g} {units} "
        "(not physical: check the variable and its units)",
    )


# --------------------------------------------------------------------------
# Filling NaN cells


def fill_nan(values: np.ndarray, labels: list[str], origin: str) -> np.ndarray:
    """Replace non-finite cells of every (member, time, channel) slab by the nearest valid one.

    NaN is how files mark land; an infinite cell is a fault of the file, repaired alike but said
    (a :class:`~shiproute_jax.errors.DataWarning` naming its count).

    ``values`` is ``(member, time, y, x, channel)``; nearness is in grid cells.
    """
    infinite = int(np.count_nonzero(np.isinf(values)))
    if infinite:
        warnings.warn(
            DataWarning(
                f"{origin}: {infinite} infinite cell{'s' if infinite > 1 else ''} treated as missing and filled "
                "from the nearest valid cell"
            ),
            stacklevel=2,
        )
    filled = values.copy()
    nearest_by_mask: dict[bytes, tuple] = {}
    n_member, n_time, _, _, n_channel = values.shape
    for m in range(n_member):
        for t in range(n_time):
            for c in range(n_channel):
                slab = filled[m, t, :, :, c]
                invalid = ~np.isfinite(slab)
                if not invalid.any():
                    continue
                if invalid.all():
                    where = f"time index {t}" + (f", member {m}" if n_member > 1 else "")
                    raise reading_error(origin, f"{labels[c]} is all NaN at {where}: no valid cell to fill from")
                key = np.packbits(invalid).tobytes() + bytes(str(invalid.shape), "ascii")
                if key not in nearest_by_mask:
                    from scipy import ndimage

                    nearest_by_mask[key] = tuple(
                        ndimage.distance_transform_edt(invalid, return_distances=False, return_indices=True)
                    )
                filled[m, t, :, :, c] = slab[nearest_by_mask[key]]
    return filled


def check_geometry(geometry: str) -> None:
    if geometry not in SPATIAL_NAMES:
        raise ShiprouteError(f"geometry must be 'plane' or 'sphere', got {geometry!r}")
