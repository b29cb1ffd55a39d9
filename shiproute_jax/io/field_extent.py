"""Whether points and times lie inside a field, and the one longitude rule that compares them (docs/model.md, Fields)."""

from __future__ import annotations

import numpy as np

from ..errors import InfeasibleProblemError
from ..kernel.field import Field
from .longitudes import is_periodic
from .validate import describe_departure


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


def describe_extent(field: Field, sphere: bool) -> str:
    x_name, y_name = ("longitude", "latitude") if sphere else ("x", "y")
    return f"{x_name} in [{field.x[0]:g}, {field.x[-1]:g}], {y_name} in [{field.y[0]:g}, {field.y[-1]:g}]"


def within_axis(axis: np.ndarray, value) -> bool:
    """Whether ``value`` (a number or an array: every one of them) lies within the ascending ``axis``.

    The same tolerance as field.sample's inside flag, so both agree.
    """
    tolerance = 1e-6 * (axis[-1] - axis[0])
    value = np.asarray(value)
    return bool(np.all((axis[0] - tolerance <= value) & (value <= axis[-1] + tolerance)))


def check_inside(loaded, point, hours_since_departure, what: str, origin: str, geometry: str | None = None) -> None:
    """Raise InfeasibleProblemError (a ShiprouteError) if ``point`` is outside the field ``loaded`` (a ``LoadedField``).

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
            f"{origin}: {what} ({x!r}, {y!r}) lies outside the field's extent {describe_extent(field, sphere)}"
        )
    if hours_since_departure is None or field.steady:
        return
    hours = loaded.departure_offset_hours + float(hours_since_departure)
    if not within_axis(field.hours, hours):
        raise InfeasibleProblemError(f"{origin}: {what} {describe_time(loaded, hours)}")


def describe_time(loaded, hours: float) -> str:
    first, last = float(loaded.field.hours[0]), float(loaded.field.hours[-1])
    if loaded.reference_time is None:
        return f"at {hours:g} h after departure lies outside the field's times [{first:g}, {last:g}] h"
    at = loaded.reference_time + np.timedelta64(int(round(hours * 3600)), "s")
    end = loaded.reference_time + np.timedelta64(int(round(last * 3600)), "s")
    return f"time {at} lies outside the field's times {loaded.reference_time} .. {end}"


def describe_range(field: Field, offset: float, departure) -> str:
    """The forecast's time range as the user reads it: ``2026-01-15T00:00 to 2026-01-20T00:00``.

    Date-times when there is a ``departure`` date (``offset``: hours from the
    field's first time to it), else hours after departure (``+0 h to +72 h``).
    """
    first, last = float(field.hours[0]) - offset, float(field.hours[-1]) - offset
    return f"{describe_departure(departure, first)} to {describe_departure(departure, last)}"
