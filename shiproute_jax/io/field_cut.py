"""Cutting a forecast file to a voyage (docs/data.md, Cut it to the voyage): a box in degrees and a time window.

:func:`cut_forecast` keeps the cells of a longitude/latitude box grown by a
margin, and beyond that the one cell past each edge where the file has it;
and the steps of a time window, with the step at or before its start and the
one at or after its end. So bilinear sampling in space and linear sampling in
time anywhere inside the box and the window read the same values from the
cut file as from the whole one. Everything else is kept as the file has it:
the variables (all, unless ``variables`` says otherwise), their attributes,
the CF metadata, the coordinates' order (ERA5's descending latitudes stay
descending), the file's longitude convention, any member, ``expver`` or
depth dimension, and each variable's encoding (packing, compression). Every
problem is a one-line :class:`~shiproute_jax.errors.ShiprouteError` naming
the file, the flag (``--box``, ``--hours``, ...) and the value.
"""

from __future__ import annotations

import datetime
import math
import pathlib
import typing
from typing import NamedTuple

import numpy as np

if typing.TYPE_CHECKING:
    import xarray as xr

from ..errors import ShiprouteError
from .field_extent import within_axis, wrap_longitude
from .field_reading import (
    CURRENT_NAMES,
    SPATIAL_NAMES,
    WAVE_HS_DIRECTION,
    WAVE_VECTOR,
    WIND_NAMES,
    axis_hours,
    open_dataset,
    reading_error,
    spatial_axes,
    time_coordinate,
)
from .longitudes import is_periodic, widen_periodic
from .outputs import check_output_paths, write_whole
from .validate import to_datetime64

DEFAULT_MARGIN_DEG = 0.25
VARIABLE_MODES = ("all", "used")
# The variable pairs the field and currents readers know (docs/model.md, Fields).
READER_PAIRS = (WAVE_VECTOR, WAVE_HS_DIRECTION, *WIND_NAMES, *(names for names, _ in CURRENT_NAMES))
# Encoding kept from the file (packing, compression, time units); chunk sizes fitted to the whole file are not.
_ENCODING_KEYS = ("dtype", "zlib", "complevel", "shuffle", "fletcher32", "_FillValue", "scale_factor", "add_offset")
_ENCODING_KEYS += ("units", "calendar", "compression")
_HOURS_TOLERANCE = 1e-6  # hours: a step this close to the window's edge is on it


class Cut(NamedTuple):
    """What :func:`cut_forecast` kept: the ranges, the sizes (before and after) and the files' bytes."""

    source: pathlib.Path
    out: pathlib.Path
    kept: list[str]  # "longitude 21.7 to 28.5", ..., one per axis cut
    sizes: dict  # dimension -> (kept, in the file)
    variables: tuple[int, int]  # (kept, in the file)
    bytes_before: int
    bytes_after: int

    def summary(self) -> str:
        """One line: what was kept, the sizes and the bytes before and after."""
        sizes = "".join(f"{dim} {kept} of {total}, " for dim, (kept, total) in self.sizes.items())
        ranges = "; ".join(self.kept) or "the whole extent and every time"
        return (
            f"cut {str(self.source)!r} to {str(self.out)!r}: kept {ranges} "
            f"({sizes}{self.variables[0]} of {self.variables[1]} variables); "
            f"{_megabytes(self.bytes_before)} -> {_megabytes(self.bytes_after)}"
        )


def _megabytes(count: int) -> str:
    return f"{count / 1e6:.3g} MB" if count >= 1e5 else f"{count / 1e3:.3g} kB"


def cut_forecast(
    source, out, box=None, hours=None, start=None, margin: float = DEFAULT_MARGIN_DEG, variables="all"
) -> Cut:
    """Cut the NetCDF forecast ``source`` to a box and a time window; write ``out`` whole. Returns what was kept.

    ``box``: ``(west, south, east, north)`` degrees, inside the file's extent
    (either longitude convention); ``margin``: degrees added on each side,
    where the file has them. ``hours``: ``(first, last)`` hours after
    ``start`` (an ISO date-time) or, without it, after the file's first time;
    the window must lie inside the file's times. ``variables``: ``"all"``,
    ``"used"`` (those the field and currents readers read) or a list of
    names. ``out`` may not be ``source``; it is written to a temporary file
    and renamed into place.
    """
    source, origin = pathlib.Path(source), str(source)
    _check_request(box, hours, start, margin, variables)
    check_output_paths([("--out", out)], [("the input file", source)])
    dataset = open_dataset(source, origin, what="forecast", load=False)
    with dataset:
        names = _kept_variables(dataset, variables, origin)
        kept, selection, longitudes = [], {}, None
        if box is not None:
            spatial, longitudes, kept = _box_selection(dataset, box, margin, origin)
            selection.update(spatial)
        if hours is not None:
            dim, window, shown = _time_selection(dataset, hours, start, origin)
            selection[dim] = window
            kept.append(shown)
        cut = dataset[names].isel(selection)
        if longitudes is not None:
            cut = cut.assign_coords({longitudes.name: longitudes})
        _prepare_for_writing(cut, dataset, box, hours, start, margin)
        written = write_whole(out, lambda temporary: cut.to_netcdf(temporary), "NetCDF")
        sizes = {dim: (cut.sizes[dim], dataset.sizes[dim]) for dim in selection}
    return Cut(
        source, pathlib.Path(out), kept, sizes, (len(names), len(dataset.data_vars)), source.stat().st_size,
        written.stat().st_size,
    )  # fmt: skip


# --------------------------------------------------------------------------
# The request


def _check_request(box, hours, start, margin, variables) -> None:
    """The numbers of a cut, checked before the file is opened."""
    if start is not None and hours is None:
        raise ShiprouteError(f"--start {start}: needs --hours (the window is hours after --start)")
    if box is None and hours is None and variables == "all":
        raise ShiprouteError("nothing to cut: give --box, --hours or --variables")
    if not (isinstance(margin, (int, float)) and math.isfinite(margin) and margin >= 0):
        raise ShiprouteError(f"--margin {margin!r}: must be a number of degrees >= 0")
    if box is not None:
        west, south, east, north = box
        shown = f"--box {','.join(f'{v:g}' for v in box)}"
        if not all(math.isfinite(v) for v in box):
            raise ShiprouteError(f"{shown}: every edge must be a finite number of degrees")
        if not (-90.0 <= south < north <= 90.0):
            raise ShiprouteError(f"{shown}: needs -90 <= south < north <= 90 (S = {south:g}, N = {north:g})")
        if not (-180.0 <= west < east <= 360.0 and east - west <= 360.0):
            raise ShiprouteError(
                f"{shown}: needs west < east, both in [-180, 360] and at most 360 apart (W = {west:g}, E = {east:g})"
            )
    if hours is not None:
        first, last = hours
        if not (math.isfinite(first) and math.isfinite(last) and first <= last):
            raise ShiprouteError(
                f"--hours {first:g},{last:g}: needs two finite numbers of hours, the first <= the last"
            )


def _kept_variables(dataset: xr.Dataset, variables, origin: str) -> list[str]:
    """The data variables to keep: all, those the readers use, or the names given (each one checked)."""
    present = list(dataset.data_vars)
    used = [name for pair in READER_PAIRS if all(n in dataset.data_vars for n in pair) for name in pair]
    if not used:
        known = ", ".join("/".join(pair) for pair in READER_PAIRS)
        found = ", ".join(map(repr, present)) or "none"
        raise reading_error(origin, f"none of the variables shiproute reads ({known}); found variables: {found}")
    if variables == "all":
        return present
    if variables == "used":
        return used
    names = list(variables)
    for name in names:
        if name not in dataset.data_vars:
            raise reading_error(origin, f"--variables: no variable {name!r} (its variables: {', '.join(present)})")
    for pair in READER_PAIRS:
        inside = [n in names for n in pair]
        if any(inside) and not all(inside):
            have, lack = (pair[0], pair[1]) if inside[0] else (pair[1], pair[0])
            raise ShiprouteError(f"--variables: {have!r} is kept without {lack!r}; the reader needs both")
    return names


# --------------------------------------------------------------------------
# The box


def _bracket(values: np.ndarray, low: float, high: float) -> tuple[int, int]:
    """First and last indices (ascending ``values``) from the last at or below ``low`` to the first at or above ``high``."""
    first = max(int(np.searchsorted(values, low, side="right")) - 1, 0)
    last = min(int(np.searchsorted(values, high, side="left")), values.size - 1)
    return first, last


def _file_indices(axis, first: int, last: int) -> slice:
    """The ascending index range ``first..last`` of ``axis`` as a slice in the file's own order."""
    if axis.flipped:
        size = axis.values.size
        return slice(size - 1 - last, size - first)
    return slice(first, last + 1)


def _extent(x_axis, y_axis) -> str:
    return (
        f"{x_axis.name} {x_axis.values[0]:g} to {x_axis.values[-1]:g}, "
        f"{y_axis.name} {y_axis.values[0]:g} to {y_axis.values[-1]:g}"
    )


def _box_selection(dataset: xr.Dataset, box, margin: float, origin: str):
    """``(selection, longitudes, kept)``: the spatial indices, new longitude values (None: the file's) and the ranges."""
    if not any(x in dataset.variables and y in dataset.variables for x, y in SPATIAL_NAMES["sphere"]):
        found = ", ".join(map(repr, dataset.coords)) or "none"
        raise reading_error(
            origin, f"--box needs longitude/latitude (or lon/lat) coordinates in degrees; found coordinates: {found}"
        )
    x_axis, y_axis = spatial_axes(dataset, "sphere", origin)
    west, south, east, north = box
    shown = f"--box {','.join(f'{v:g}' for v in box)}"
    if not within_axis(y_axis.values, [south, north]):
        raise reading_error(
            origin, f"{shown}: latitudes {south:g} to {north:g} are outside the file's extent {_extent(x_axis, y_axis)}"
        )
    x_selection, longitudes = _longitude_selection(x_axis, west, east, margin)
    if x_selection is None:
        raise reading_error(
            origin, f"{shown}: longitudes {west:g} to {east:g} are outside the file's extent {_extent(x_axis, y_axis)}"
        )
    first, last = _bracket(y_axis.values, south - margin, north + margin)
    selection = {x_axis.dim: x_selection, y_axis.dim: _file_indices(y_axis, first, last)}
    lons = np.asarray(dataset[x_axis.name].values[x_selection] if longitudes is None else longitudes.values)
    kept = [
        f"{x_axis.name} {lons.min():g} to {lons.max():g}",
        f"{y_axis.name} {y_axis.values[first]:g} to {y_axis.values[last]:g}",
    ]
    return selection, longitudes, kept


def _longitude_selection(x_axis, west: float, east: float, margin: float):
    """``(indices, longitudes)`` of the box's columns; None when the box leaves the file's longitudes.

    ``longitudes`` is None when the file's own values are kept, else the
    coordinate to assign: a global file cut across its seam gets one
    continuous, ascending run of longitudes in the box's convention.
    """
    import xarray as xr

    values = x_axis.values
    if is_periodic(values):
        low, high = west - margin, east + margin
        if low >= values[0] and high <= values[-1]:
            first, last = _bracket(values, low, high)
            return _file_indices(x_axis, first, last), None
        widened, columns = widen_periodic(values, low, high)
        first, last = _bracket(widened, low, high)
        widened, columns = widened[first : last + 1], columns[first : last + 1]
        indices = values.size - 1 - columns if x_axis.flipped else columns
        return indices, xr.DataArray(widened, dims=x_axis.dim, name=x_axis.name, attrs={"units": "degrees_east"})
    low = wrap_longitude(west, values)
    high = low + (east - west)
    if not within_axis(values, [low, high]):
        return None, None
    first, last = _bracket(values, low - margin, high + margin)
    return _file_indices(x_axis, first, last), None


# --------------------------------------------------------------------------
# The time window


def _stamp(reference, hours: float) -> str:
    if reference is None:
        return f"{hours:g} h"
    return str(reference + np.timedelta64(int(round(hours * 3600.0)), "s"))


def _time_selection(dataset: xr.Dataset, hours, start, origin: str) -> tuple[str, slice, str]:
    """``(dimension, steps, kept)``: the window's steps, with the one at or before its start and at or after its end."""
    coordinate = time_coordinate(dataset)
    shown = f"--hours {hours[0]:g},{hours[1]:g}"
    if coordinate is None:
        raise reading_error(origin, f"{shown}: the file has no time axis ('time' or 'valid_time'); leave --hours out")
    axis, reference = axis_hours(coordinate, origin)
    if axis.size > 1 and np.any(np.diff(axis) <= 0):
        raise reading_error(origin, f"time {coordinate.name!r} must be strictly ascending")
    if start is None:
        offset = float(axis[0])
    elif reference is None:
        raise reading_error(origin, f"--start {start}: the file's times are hours, not date-times; leave --start out")
    else:
        moment = to_datetime64(start, "--start", key="the start")
        offset = float((moment - reference) / np.timedelta64(1, "s")) / 3600.0
    low, high = offset + hours[0], offset + hours[1]
    if not within_axis(axis, [low, high]):
        after = f"after {start}" if start is not None else "after its first time"
        raise reading_error(
            origin,
            f"{shown} ({after}: {_stamp(reference, low)} to {_stamp(reference, high)}) lies outside the file's "
            f"times {_stamp(reference, axis[0])} to {_stamp(reference, axis[-1])}",
        )
    first, last = _bracket(axis, low + _HOURS_TOLERANCE, high - _HOURS_TOLERANCE)
    kept = f"time {_stamp(reference, axis[first])} to {_stamp(reference, axis[last])}"
    return coordinate.dims[0], slice(first, last + 1), kept


# --------------------------------------------------------------------------
# Writing


def _prepare_for_writing(cut: xr.Dataset, dataset: xr.Dataset, box, hours, start, margin: float) -> None:
    """Keep each variable's packing and compression (not its chunk sizes) and say in ``history`` what was cut."""
    for name, variable in cut.variables.items():
        original = dataset.variables[name].encoding if name in dataset.variables else {}
        variable.encoding = {key: value for key, value in original.items() if key in _ENCODING_KEYS}
    parts = []
    if box is not None:
        parts.append(f"--box {','.join(f'{v:g}' for v in box)} --margin {margin:g}")
    if hours is not None:
        parts.append(f"--hours {hours[0]:g},{hours[1]:g}" + ("" if start is None else f" --start {start}"))
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    line = f"{now}: shiproute data cut {' '.join(parts)}".rstrip()
    earlier = dataset.attrs.get("history")
    cut.attrs["history"] = line if not earlier else f"{line}\n{earlier}"
