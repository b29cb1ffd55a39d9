"""Currents (docs/model.md, Currents): read in knots on their own grid, timed on the waves' origin, checked to cover the route."""

from __future__ import annotations

import math
import pathlib
import typing

import numpy as np

if typing.TYPE_CHECKING:
    import xarray as xr

from ..errors import InfeasibleProblemError, ShiprouteError
from ..kernel.field import Field, uniform_field
from .field_extent import describe_extent, within_axis, wrap_longitude
from .field_reading import (
    CURRENT_NAMES,
    KNOTS_PER_MS,
    arranged,
    check_geometry,
    check_limit,
    fill_nan,
    open_dataset,
    pair_present,
    reading_error,
    spatial_axes,
    timed_layout,
)
from .longitudes import is_periodic
from .validate import MAX_CURRENT_KNOTS


def current_names(dataset: xr.Dataset, origin: str) -> tuple[tuple[str, str], float] | None:
    """The current pair present in ``dataset`` and its factor to knots, or None."""
    for pair, to_knots in CURRENT_NAMES:
        if pair_present(dataset, pair, origin):
            return pair, to_knots
    return None


def currents_from_dataset(dataset: xr.Dataset, geometry: str, departure, origin: str, wave_offset: float) -> Field:
    """The currents of ``dataset`` on their own grid, in knots, timed on the waves' origin.

    ``wave_offset`` is the wave field's ``departure_offset_hours``: the
    currents' hours are shifted so that it applies to them too.
    """
    found = current_names(dataset, origin)
    if found is None:
        names = " or ".join(f"{u!r}/{v!r}" for (u, v), _ in CURRENT_NAMES)
        listed = ", ".join(map(repr, dataset.data_vars)) or "none"
        raise reading_error(origin, f"no current variables: expected {names}; found variables: {listed}")
    names, to_knots = found
    x_axis, y_axis = spatial_axes(dataset, geometry, origin)
    layout, hours, _, offset = timed_layout(dataset, x_axis, y_axis, names, departure, origin, members=False)
    east, north = (arranged(dataset, name, layout, origin) * to_knots for name in names)
    unit_note = "" if to_knots == 1.0 else f" (from m/s at {KNOTS_PER_MS} kn per m/s)"
    check_limit(
        np.hypot(east, north),
        MAX_CURRENT_KNOTS,
        f"current speed |({names[0]}, {names[1]})|{unit_note}",
        "kn",
        layout,
        origin,
    )
    values = fill_nan(np.stack([east, north], axis=-1), ["current east", "current north"], origin)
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
    check_geometry(geometry)
    import xarray as xr

    if isinstance(source, xr.Dataset):
        dataset, origin = source, origin or "<dataset>"
    elif isinstance(source, (str, pathlib.Path)):
        origin = origin or str(source)
        dataset = open_dataset(pathlib.Path(source), origin, what="currents")
    else:
        raise ShiprouteError(
            f"{origin or 'currents'}: expected a NetCDF path or an xarray.Dataset, got {type(source).__name__}"
        )
    return currents_from_dataset(dataset, geometry, departure, origin, float(wave_offset))


def spec_currents(spec, waves, geometry, departure, start, end, source) -> Field | None:
    """The currents of a scenario's ``[field]`` (a ``FieldSpec``) beside its loaded waves (a ``LoadedField``), or None."""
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
            raise reading_error(
                source,
                f"currents are given twice: field.file {str(spec.file)!r} holds current variables "
                f"and [currents] file = {str(current_file)!r}; keep one",
            )
        origin = str(current_file)
        current = load_currents(current_file, geometry, departure, waves.departure_offset_hours, origin=origin)
    check_covers_route(current, waves.departure_offset_hours, geometry, start, end, origin, source)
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


def check_covers_route(current: Field, wave_offset: float, geometry, start, end, origin: str, source: str) -> None:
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
            f"{source}: currents file {origin!r} covers {describe_extent(current, sphere)}, but the straight route "
            f"from start to end spans {x_name} in [{low[0]:g}, {high[0]:g}], {y_name} in [{low[1]:g}, {high[1]:g}]"
        )
    if not current.steady and not within_axis(current.hours, wave_offset):
        first, last = float(current.hours[0] - wave_offset), float(current.hours[-1] - wave_offset)
        raise InfeasibleProblemError(
            f"{source}: currents file {origin!r} covers {first:g} .. {last:g} h after departure, which misses departure"
        )
