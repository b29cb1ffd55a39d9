"""Host-side loading of forecast fields (docs/model.md, Fields) into :class:`Field`.

Reads an xarray Dataset or a NetCDF file in the conventions of docs/model.md, Fields
(plane ``x``/``y`` or sphere ``longitude``/``latitude``; waves as
``wave_u``/``wave_v`` or Copernicus ``VHM0``/``VMDR``; wind as
``wind_u``/``wind_v`` or ERA5 ``u10``/``v10``; currents, docs/model.md, Currents,
as ``current_u``/``current_v`` in knots or Copernicus ``uo``/``vo`` in m/s;
an optional ``time`` or ``valid_time``) and returns float64 NumPy arrays on
ascending axes, with the NaN cells filled from the nearest valid cell.
Non-physical magnitudes (waves above 30 m, wind above 100 m/s, currents above
15 kn) are refused, naming the variable. Every problem with the user's file
is a one-line :class:`~shiproute_jax.errors.ShiprouteError`.

Longitudes on the sphere may be in either convention (-180..180 or 0..360)
in the scenario and in the files; :func:`wrap_longitude` is the one rule that
maps a longitude into a field's own convention, used by every check here.
"""

from __future__ import annotations

import math
import pathlib
import re
import typing
from typing import NamedTuple

import numpy as np

if typing.TYPE_CHECKING:  # xarray (about 0.3 s to import) loads only when a file or Dataset is read
    import xarray as xr

from ..errors import InfeasibleProblemError, ShiprouteError
from ..kernel.field import Field, uniform_field
from .longitudes import is_periodic
from .scenario import (
    MAX_CURRENT_KNOTS,
    MAX_WAVE_HEIGHT_M,
    MAX_WIND_MS,
    FieldSpec,
    to_datetime64,
)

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


class LoadedField(NamedTuple):
    """A field ready for sampling, and how its time axis relates to departure.

    Attributes:
      field: float64 arrays on ascending axes; values ``(nt, ny, nx, C)``,
        C = 2 (waves, m) or 4 (waves then wind, m/s); no NaN.
      reference_time: the field's first time (``datetime64[s]``) when its
        times were datetimes, else None.
      departure_offset_hours: hours from the field's time origin to departure.
        ``field.hours`` is on the field's own axis, so a sample taken
        ``h`` hours after departure is at ``departure_offset_hours + h``.
      member_values: ``(n_member, nt, ny, nx, C)`` for an ensemble (a
        ``member``/``number`` dimension of size > 1), else None; then
        ``field.values`` is member 0.
      current: the currents (docs/model.md, Currents) as a Field of their own (own
        grid, ascending axes, values ``(nt, ny, nx, 2)`` (east, north) in
        knots, the direction the water moves to), or None without currents.
        Its ``hours`` are on the same time origin as ``field.hours``, so a
        sample ``h`` hours after departure is at ``departure_offset_hours + h``
        in both.
    """

    field: Field
    reference_time: np.datetime64 | None
    departure_offset_hours: float
    member_values: np.ndarray | None
    current: Field | None = None

    # A class attribute, not a tuple field: the sphere subclass overrides it
    # so that check_inside can wrap longitudes without being told.
    geometry = "plane"


class _SphereLoadedField(LoadedField):
    __slots__ = ()
    geometry = "sphere"


def _fail(origin: str, message: str) -> ShiprouteError:
    return ShiprouteError(" ".join(f"{origin}: {message}".splitlines()))


def _one_line(error: BaseException) -> str:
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
    text = re.sub(r"\s*\(?https?://\S+", "", _one_line(error).split(". ")[0]).strip()
    if len(text) > limit:
        text = text[:limit].rsplit(" ", 1)[0] + "..."
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _open(path: pathlib.Path, origin: str, what: str = "field") -> xr.Dataset:
    """The dataset at ``path``, loaded into memory and closed."""
    if not path.is_file():
        raise _fail(origin, f"{what} file not found: {str(path)!r}")
    if not looks_like_netcdf(path):
        raise _fail(origin, f"cannot open {what} file {str(path)!r}: not a NetCDF file xarray can open")
    import xarray as xr

    try:
        with xr.open_dataset(path) as dataset:
            return dataset.load()
    # xarray's backends fail in many ways (OSError, ValueError, KeyError...)
    # on a damaged file; each is the user's file, not our bug.
    except Exception as exc:  # noqa: BLE001
        raise _fail(origin, f"cannot read {what} file {str(path)!r} as NetCDF ({_short_reason(exc)})") from None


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
    raise _fail(origin, f"coordinate {name!r} is neither strictly ascending nor strictly descending")


def _spatial_axis(dataset: xr.Dataset, name: str, origin: str) -> _Axis:
    coordinate = dataset[name]
    if coordinate.ndim != 1:
        raise _fail(origin, f"coordinate {name!r} must be 1-D, got dims {coordinate.dims}")
    if coordinate.size < 2:
        raise _fail(origin, f"coordinate {name!r} needs at least 2 points, got {coordinate.size}")
    if not np.issubdtype(coordinate.dtype, np.number):
        raise _fail(origin, f"coordinate {name!r} must be numeric, got dtype {coordinate.dtype}")
    values = np.asarray(coordinate.values, dtype=np.float64)
    if not np.all(np.isfinite(values)):
        raise _fail(origin, f"coordinate {name!r} has non-finite values")
    values, flipped = _monotonic(values, name, origin)
    return _Axis(coordinate.dims[0], name, values, flipped)


def _spatial_axes(dataset: xr.Dataset, geometry: str, origin: str) -> tuple[_Axis, _Axis]:
    for x_name, y_name in SPATIAL_NAMES[geometry]:
        if x_name in dataset.variables and y_name in dataset.variables:
            return _spatial_axis(dataset, x_name, origin), _spatial_axis(dataset, y_name, origin)
    expected = " or ".join(f"{x!r}/{y!r}" for x, y in SPATIAL_NAMES[geometry])
    found = ", ".join(map(repr, dataset.coords)) or "none"
    hint = ""
    other = "sphere" if geometry == "plane" else "plane"
    if any(x in dataset.variables and y in dataset.variables for x, y in SPATIAL_NAMES[other]):
        hint = f' (it looks like a {other} field: set geometry = "{other}")'
    raise _fail(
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
        raise _fail(origin, f"cannot read times {name!r}: {_one_line(exc)}") from None
    return start + np.round(steps * 1e9).astype("timedelta64[ns]")


def _float_hours(coordinate: xr.DataArray, origin: str) -> np.ndarray:
    values = coordinate.values
    if np.issubdtype(values.dtype, np.timedelta64):
        return values / np.timedelta64(1, "h")
    if not np.issubdtype(values.dtype, np.number):
        raise _fail(origin, f"time {coordinate.name!r} must be datetimes or hours, got dtype {values.dtype}")
    return np.asarray(values, dtype=np.float64)


def _time_axis(coordinate: xr.DataArray | None, departure, origin: str):
    """``(hours, reference_time, departure_offset_hours)`` of the field."""
    if coordinate is None:
        return np.array([0.0]), None, 0.0
    name = coordinate.name
    stamps = _datetimes(coordinate, origin)
    if stamps is None:
        hours, reference, offset = _float_hours(coordinate, origin), None, 0.0
    else:
        if np.any(np.isnat(stamps)):
            raise _fail(origin, f"time {name!r} has missing (NaT) values")
        hours = (stamps - stamps[0]) / np.timedelta64(1, "h")
        reference = stamps[0].astype("datetime64[s]")
        offset = _departure_offset(stamps, departure, origin, name)
    if not np.all(np.isfinite(hours)):
        raise _fail(origin, f"time {name!r} has non-finite values")
    if np.any(np.diff(hours) <= 0):
        raise _fail(origin, f"time {name!r} must be strictly ascending")
    return np.asarray(hours, dtype=np.float64), reference, offset


def _departure_offset(stamps: np.ndarray, departure, origin: str, name: str) -> float:
    # A single time step is a steady field: departure does not matter.
    if departure is None:
        if stamps.size > 1:
            raise _fail(origin, f"field has datetime times ({name!r}): set departure in the scenario")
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


def _timed_layout(dataset: xr.Dataset, x_axis, y_axis, names, departure, origin: str, members: bool):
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


def _arranged(dataset: xr.Dataset, name: str, layout: _Layout, origin: str) -> np.ndarray:
    """Variable ``name`` as float64 ``(member, time, y, x)``, ascending axes."""
    array = dataset[name]
    order = [d for d in (layout.member_dim, layout.time_dim, layout.y.dim, layout.x.dim) if d is not None]
    for needed in (layout.y.dim, layout.x.dim):
        if needed not in array.dims:
            raise _fail(origin, f"variable {name!r} has no dimension {needed!r} (its dims: {', '.join(array.dims)})")
    for dim in array.dims:
        if dim in order:
            continue
        if array.sizes[dim] == 1:
            array = array.isel({dim: 0}, drop=True)
        elif dim in MERGED_DIMS:
            array = _merge_dim(array, dim)
        else:
            raise _fail(
                origin,
                f"variable {name!r} has an extra dimension {dim!r} of size {array.sizes[dim]}"
                f" (expected only {', '.join(order)})",
            )
    missing = {d: layout.sizes[d] for d in order if d not in array.dims}
    if missing:
        array = array.expand_dims(missing)
    if not np.issubdtype(array.dtype, np.number):
        raise _fail(origin, f"variable {name!r} must be numeric, got dtype {array.dtype}")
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


def _pair_present(dataset: xr.Dataset, pair, origin: str) -> bool:
    present = [n in dataset.data_vars for n in pair]
    if any(present) and not all(present):
        have, lack = (pair[0], pair[1]) if present[0] else (pair[1], pair[0])
        raise _fail(origin, f"variable {have!r} is given without {lack!r}")
    return all(present)


def _channel_names(dataset: xr.Dataset, origin: str) -> tuple[tuple[str, str], tuple[str, str] | None]:
    """The wave pair (vector or Hs/direction) and the wind pair (or None)."""
    if _pair_present(dataset, WAVE_VECTOR, origin):
        waves = WAVE_VECTOR
    elif _pair_present(dataset, WAVE_HS_DIRECTION, origin):
        waves = WAVE_HS_DIRECTION
    else:
        found = ", ".join(map(repr, dataset.data_vars)) or "none"
        raise _fail(
            origin,
            f"no wave variables: expected 'wave_u' and 'wave_v', or 'VHM0' and 'VMDR'; found variables: {found}",
        )
    wind = next((pair for pair in WIND_NAMES if _pair_present(dataset, pair, origin)), None)
    return waves, wind


def _wave_components(dataset, waves, layout, origin) -> list[np.ndarray]:
    """Wave (east, north) components, m, on the grid (before any sampling)."""
    first, second = (_arranged(dataset, name, layout, origin) for name in waves)
    if waves == WAVE_VECTOR:
        _check_limit(np.hypot(first, second), MAX_WAVE_HEIGHT_M, "wave height |(wave_u, wave_v)|", "m", layout, origin)
        return [first, second]
    _check_limit(first, MAX_WAVE_HEIGHT_M, "wave height 'VHM0'", "m", layout, origin)
    with np.errstate(invalid="ignore"):
        negative = np.isfinite(first) & (first < 0)
    if negative.any():
        raise _fail(origin, f"wave height 'VHM0' = {first[negative].min():.4g} m is negative (not physical)")
    # VMDR is where the waves come FROM, clockwise from north: they go the other way.
    radians = np.deg2rad(second)
    return [-first * np.sin(radians), -first * np.cos(radians)]


def _check_limit(size: np.ndarray, limit: float, what: str, units: str, layout: _Layout, origin: str) -> None:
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
    raise _fail(
        origin,
        f"{what} = {size.flat[int(np.argmax(worst))]:.4g} {units} at {where} is above {limit:g} {units} "
        "(not physical: check the variable and its units)",
    )


# --------------------------------------------------------------------------
# Filling NaN cells


def _fill_nan(values: np.ndarray, labels: list[str], origin: str) -> np.ndarray:
    """Replace non-finite cells of every (member, time, channel) slab by the nearest valid one.

    ``values`` is ``(member, time, y, x, channel)``; nearness is in grid cells.
    """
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
                    raise _fail(origin, f"{labels[c]} is all NaN at {where}: no valid cell to fill from")
                key = np.packbits(invalid).tobytes() + bytes(str(invalid.shape), "ascii")
                if key not in nearest_by_mask:
                    from scipy import ndimage

                    nearest_by_mask[key] = tuple(
                        ndimage.distance_transform_edt(invalid, return_distances=False, return_indices=True)
                    )
                filled[m, t, :, :, c] = slab[nearest_by_mask[key]]
    return filled


# --------------------------------------------------------------------------
# Public API


def _check_geometry(geometry: str) -> None:
    if geometry not in SPATIAL_NAMES:
        raise ShiprouteError(f"geometry must be 'plane' or 'sphere', got {geometry!r}")


def load_field(source, geometry: str, departure=None, origin: str = "") -> LoadedField:
    """Load a field from a NetCDF path or an ``xarray.Dataset`` (docs/model.md, Fields).

    ``geometry`` is "plane" or "sphere"; ``departure`` (datetime64, ISO string
    or datetime) is needed when the field has more than one datetime time
    step. ``origin`` names the file in messages (default: the path).
    """
    _check_geometry(geometry)
    import xarray as xr

    if isinstance(source, xr.Dataset):
        dataset, origin = source, origin or "<dataset>"
    elif isinstance(source, (str, pathlib.Path)):
        origin = origin or str(source)
        dataset = _open(pathlib.Path(source), origin)
    else:
        raise ShiprouteError(
            f"{origin or 'field'}: expected a NetCDF path or an xarray.Dataset, got {type(source).__name__}"
        )
    return _from_dataset(dataset, geometry, departure, origin)


def _from_dataset(dataset: xr.Dataset, geometry: str, departure, origin: str) -> LoadedField:
    x_axis, y_axis = _spatial_axes(dataset, geometry, origin)
    waves, wind = _channel_names(dataset, origin)
    names = list(waves) + (list(wind) if wind else [])
    layout, hours, reference, offset = _timed_layout(dataset, x_axis, y_axis, names, departure, origin, members=True)
    channels = _wave_components(dataset, waves, layout, origin)
    if wind:
        channels += [_arranged(dataset, name, layout, origin) for name in wind]
        _check_limit(
            np.hypot(channels[2], channels[3]),
            MAX_WIND_MS,
            f"wind speed |({wind[0]}, {wind[1]})|",
            "m/s",
            layout,
            origin,
        )
    labels = ["wave east", "wave north", "wind east", "wind north"]
    values = _fill_nan(np.stack(channels, axis=-1), labels, origin)
    field = Field(
        x=x_axis.values,
        y=y_axis.values,
        hours=hours,
        values=np.ascontiguousarray(values[0]),
    )
    members = values if values.shape[0] > 1 else None
    loaded_type = _SphereLoadedField if geometry == "sphere" else LoadedField
    current = (
        _currents_from_dataset(dataset, geometry, departure, origin, offset)
        if _current_names(dataset, origin)
        else None
    )
    return loaded_type(field, reference, offset, members, current)


# --------------------------------------------------------------------------
# Currents (docs/model.md, Currents)


def _current_names(dataset: xr.Dataset, origin: str) -> tuple[tuple[str, str], float] | None:
    """The current pair present in ``dataset`` and its factor to knots, or None."""
    for pair, to_knots in CURRENT_NAMES:
        if _pair_present(dataset, pair, origin):
            return pair, to_knots
    return None


def _currents_from_dataset(dataset: xr.Dataset, geometry: str, departure, origin: str, wave_offset: float) -> Field:
    """The currents of ``dataset`` on their own grid, in knots, timed on the waves' origin.

    ``wave_offset`` is the wave field's ``departure_offset_hours``: the
    currents' hours are shifted so that it applies to them too.
    """
    found = _current_names(dataset, origin)
    if found is None:
        names = " or ".join(f"{u!r}/{v!r}" for (u, v), _ in CURRENT_NAMES)
        listed = ", ".join(map(repr, dataset.data_vars)) or "none"
        raise _fail(origin, f"no current variables: expected {names}; found variables: {listed}")
    names, to_knots = found
    x_axis, y_axis = _spatial_axes(dataset, geometry, origin)
    layout, hours, _, offset = _timed_layout(dataset, x_axis, y_axis, names, departure, origin, members=False)
    east, north = (_arranged(dataset, name, layout, origin) * to_knots for name in names)
    unit_note = "" if to_knots == 1.0 else f" (from m/s at {KNOTS_PER_MS} kn per m/s)"
    _check_limit(
        np.hypot(east, north),
        MAX_CURRENT_KNOTS,
        f"current speed |({names[0]}, {names[1]})|{unit_note}",
        "kn",
        layout,
        origin,
    )
    values = _fill_nan(np.stack([east, north], axis=-1), ["current east", "current north"], origin)
    # Own origin -> the waves' origin: a time h after departure is offset + h on one, wave_offset + h on the other.
    return Field(
        x=x_axis.values, y=y_axis.values, hours=hours - offset + wave_offset, values=np.ascontiguousarray(values[0])
    )


def load_currents(source, geometry: str, departure=None, wave_offset: float = 0.0, origin: str = "") -> Field:
    """Currents from a NetCDF path or an ``xarray.Dataset`` (docs/model.md, Currents) as a knots Field.

    Variables ``current_u``/``current_v`` (knots) or ``uo``/``vo`` (m/s), the
    direction the water moves to, on their own grid and time axis; a depth
    dimension of size 1 is dropped; NaN (land) cells are filled from the
    nearest valid cell. ``wave_offset`` is the wave field's
    ``departure_offset_hours``: the returned hours share its origin.
    """
    _check_geometry(geometry)
    import xarray as xr

    if isinstance(source, xr.Dataset):
        dataset, origin = source, origin or "<dataset>"
    elif isinstance(source, (str, pathlib.Path)):
        origin = origin or str(source)
        dataset = _open(pathlib.Path(source), origin, what="currents")
    else:
        raise ShiprouteError(
            f"{origin or 'currents'}: expected a NetCDF path or an xarray.Dataset, got {type(source).__name__}"
        )
    return _currents_from_dataset(dataset, geometry, departure, origin, float(wave_offset))


def field_from_spec(spec: FieldSpec, geometry: str, departure, start, end, source: str) -> LoadedField:
    """The field a scenario asks for, with start and end checked to lie inside it.

    Inline uniform fields cover everywhere. For a file, the start must be
    inside the field in space and (at departure) in time, the end in space;
    ``source`` (the scenario) names the problem in messages.
    """
    _check_geometry(geometry)
    loaded_type = _SphereLoadedField if geometry == "sphere" else LoadedField
    if spec.file is None:
        loaded = loaded_type(uniform_field(spec.wave, spec.wind), None, 0.0, None)
    else:
        loaded = load_field(spec.file, geometry, departure, origin=str(spec.file))
        check_inside(loaded, start, 0.0, "start", source)
        check_inside(loaded, end, None, "end", source)
    return loaded._replace(current=_spec_currents(spec, loaded, geometry, departure, start, end, source))


def currents_from_spec(scenario) -> Field | None:
    """The currents a scenario asks for (docs/model.md, Currents), as a knots Field, or None.

    From ``[field] current`` (uniform), the ``[currents]`` file, or the
    field file itself when it holds current variables; the same Field as
    ``field_from_spec(...).current``, whose hours share the wave field's
    time origin. A file's currents must cover the start, the end and the
    straight line's bounding box, and the departure time.
    """
    return field_from_spec(
        scenario.field, scenario.geometry, scenario.departure, scenario.start, scenario.end, scenario.source
    ).current


def _spec_currents(spec: FieldSpec, waves: LoadedField, geometry, departure, start, end, source) -> Field | None:
    current_file = getattr(spec, "current_file", None)
    inline = getattr(spec, "current", None)
    if inline is not None:
        return uniform_field(inline)
    if current_file is None:
        current, origin = waves.current, str(spec.file)
        if current is None:
            return None
    else:
        if waves.current is not None:
            raise _fail(
                source,
                f"currents are given twice: field.file {str(spec.file)!r} holds current variables "
                f"and [currents] file = {str(current_file)!r}; keep one",
            )
        origin = str(current_file)
        current = load_currents(current_file, geometry, departure, waves.departure_offset_hours, origin=origin)
    _check_covers_route(current, waves.departure_offset_hours, geometry, start, end, origin, source)
    return current


def straight_line_points(start, end, geometry: str, count: int = 33) -> np.ndarray:
    """``(count, 2)`` points along the straight line (plane) or great circle (sphere), ends included."""
    fractions = np.linspace(0.0, 1.0, count)[:, None]
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    if geometry != "sphere":
        return start + fractions * (end - start)
    lon, lat = np.radians([start[0], end[0]]), np.radians([start[1], end[1]])
    unit = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)
    angle = math.acos(float(np.clip(unit[0] @ unit[1], -1.0, 1.0)))
    if angle < 1e-12:
        return np.repeat(start[None], count, axis=0)
    weights = np.sin(np.hstack([(1.0 - fractions), fractions]) * angle) / math.sin(angle)
    points = weights @ unit
    lons = np.degrees(np.arctan2(points[:, 1], points[:, 0]))
    lats = np.degrees(np.arcsin(np.clip(points[:, 2] / np.linalg.norm(points, axis=1), -1.0, 1.0)))
    return np.stack([lons, lats], axis=-1)


def _check_covers_route(current: Field, wave_offset: float, geometry, start, end, origin: str, source: str) -> None:
    """Refuse currents whose grid misses the straight route's bounding box, or departure."""
    sphere = geometry == "sphere"
    points = straight_line_points(start, end, geometry)
    xs = wrap_longitude(points[:, 0], current) if sphere else points[:, 0]
    low, high = np.array([xs.min(), points[:, 1].min()]), np.array([xs.max(), points[:, 1].max()])
    global_x = sphere and is_periodic(current.x)
    if not all(
        within_axis(axis, value) or (axis is current.x and global_x)
        for axis, value in ((current.x, low[0]), (current.x, high[0]), (current.y, low[1]), (current.y, high[1]))
    ):
        x_name, y_name = ("longitude", "latitude") if sphere else ("x", "y")
        raise InfeasibleProblemError(
            f"{source}: currents file {origin!r} covers {_describe_extent(current, sphere)}, but the straight route "
            f"from start to end spans {x_name} in [{low[0]:g}, {high[0]:g}], {y_name} in [{low[1]:g}, {high[1]:g}]"
        )
    if not current.steady and not within_axis(current.hours, wave_offset):
        first, last = float(current.hours[0] - wave_offset), float(current.hours[-1] - wave_offset)
        raise InfeasibleProblemError(
            f"{source}: currents file {origin!r} covers {first:g} .. {last:g} h after departure, which misses departure"
        )


def wrap_longitude(lon, field):
    """``lon`` (degrees) moved by a multiple of 360 into the field's longitudes.

    ``field`` is a :class:`Field` (its ``x`` are longitudes) or the longitude
    axis itself. Longitudes already inside ``[x[0], x[-1]]`` are returned
    unchanged; others are mapped into ``[x[0], x[0] + 360)``, so -10 becomes
    350 on a 0..360 field and 350 becomes -10 on a -180..180 field. Works on
    scalars and arrays. This is the project's one longitude rule: every
    comparison of a position with a sphere field's extent goes through it.
    """
    axis = field.x if isinstance(field, Field) else np.asarray(field, dtype=np.float64)
    low, high = float(axis[0]), float(axis[-1])
    lon = np.asarray(lon, dtype=np.float64)
    wrapped = np.where((lon >= low) & (lon <= high), lon, low + np.mod(lon - low, 360.0))
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def _describe_extent(field: Field, sphere: bool) -> str:
    x_name, y_name = ("longitude", "latitude") if sphere else ("x", "y")
    return f"{x_name} in [{field.x[0]:g}, {field.x[-1]:g}], {y_name} in [{field.y[0]:g}, {field.y[-1]:g}]"


def within_axis(axis: np.ndarray, value) -> bool:
    """Whether ``value`` (a number or an array: every one of them) lies within the ascending ``axis``.

    The same tolerance as field.sample's inside flag, so both agree.
    """
    tolerance = 1e-6 * (axis[-1] - axis[0])
    value = np.asarray(value)
    return bool(np.all((axis[0] - tolerance <= value) & (value <= axis[-1] + tolerance)))


def check_inside(
    loaded: LoadedField, point, hours_since_departure, what: str, origin: str, geometry: str | None = None
) -> None:
    """Raise InfeasibleProblemError (a ShiprouteError) if ``point`` is outside the field.

    ``point`` is in scenario coordinates; ``what`` names it ("start", "end").
    On the sphere (``geometry`` or, by default, how ``loaded`` was loaded) a
    longitude is compared after :func:`wrap_longitude`. When
    ``hours_since_departure`` is not None and the field is unsteady, the time
    ``departure_offset_hours + hours_since_departure`` must lie in its time
    range too.
    """
    sphere = (geometry or loaded.geometry) == "sphere"
    field = loaded.field
    x, y = float(point[0]), float(point[1])
    x_field = wrap_longitude(x, field) if sphere else x
    # A global field covers every longitude, the cell across its seam included.
    x_inside = (sphere and is_periodic(field.x)) or within_axis(field.x, x_field)
    if not (x_inside and within_axis(field.y, y)):
        raise InfeasibleProblemError(
            f"{origin}: {what} ({x!r}, {y!r}) lies outside the field's extent {_describe_extent(field, sphere)}"
        )
    if hours_since_departure is None or field.steady:
        return
    hours = loaded.departure_offset_hours + float(hours_since_departure)
    if not within_axis(field.hours, hours):
        raise InfeasibleProblemError(f"{origin}: {what} {_describe_time(loaded, hours)}")


def _describe_time(loaded: LoadedField, hours: float) -> str:
    first, last = float(loaded.field.hours[0]), float(loaded.field.hours[-1])
    if loaded.reference_time is None:
        return f"at {hours:g} h after departure lies outside the field's times [{first:g}, {last:g}] h"
    at = loaded.reference_time + np.timedelta64(int(round(hours * 3600)), "s")
    end = loaded.reference_time + np.timedelta64(int(round(last * 3600)), "s")
    return f"time {at} lies outside the field's times {loaded.reference_time} .. {end}"
