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

import pathlib
import typing
from typing import NamedTuple

import numpy as np

if typing.TYPE_CHECKING:  # xarray (about 0.3 s to import) loads only when a file or Dataset is read
    import xarray as xr

from ..errors import ShiprouteError
from ..kernel.field import Field, uniform_field
from .currents import current_names, currents_from_dataset, load_currents, spec_currents, straight_line_points
from .field_extent import check_inside, within_axis, wrap_longitude
from .field_reading import (
    arranged,
    channel_names,
    check_geometry,
    check_limit,
    fill_nan,
    open_dataset,
    spatial_axes,
    timed_layout,
    wave_components,
)
from .scenario_types import FieldSpec
from .validate import MAX_WIND_MS

__all__ = [
    "LoadedField",
    "load_field",
    "load_currents",
    "field_from_spec",
    "currents_from_spec",
    "check_inside",
    "within_axis",
    "wrap_longitude",
    "straight_line_points",
]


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


class SphereLoadedField(LoadedField):
    __slots__ = ()
    geometry = "sphere"


def load_field(source, geometry: str, departure=None, origin: str = "") -> LoadedField:
    """Load a field from a NetCDF path or an ``xarray.Dataset`` (docs/model.md, Fields).

    ``geometry`` is "plane" or "sphere"; ``departure`` (datetime64, ISO string
    or datetime) is needed when the field has more than one datetime time
    step. ``origin`` names the file in messages (default: the path).
    """
    check_geometry(geometry)
    import xarray as xr

    if isinstance(source, xr.Dataset):
        dataset, origin = source, origin or "<dataset>"
    elif isinstance(source, (str, pathlib.Path)):
        origin = origin or str(source)
        dataset = open_dataset(pathlib.Path(source), origin)
    else:
        raise ShiprouteError(
            f"{origin or 'field'}: expected a NetCDF path or an xarray.Dataset, got {type(source).__name__}"
        )
    return _from_dataset(dataset, geometry, departure, origin)


def _from_dataset(dataset: xr.Dataset, geometry: str, departure, origin: str) -> LoadedField:
    x_axis, y_axis = spatial_axes(dataset, geometry, origin)
    waves, wind = channel_names(dataset, origin)
    names = list(waves) + (list(wind) if wind else [])
    layout, hours, reference, offset = timed_layout(dataset, x_axis, y_axis, names, departure, origin, members=True)
    channels = wave_components(dataset, waves, layout, origin)
    if wind:
        channels += [arranged(dataset, name, layout, origin) for name in wind]
        check_limit(
            np.hypot(channels[2], channels[3]),
            MAX_WIND_MS,
            f"wind speed |({wind[0]}, {wind[1]})|",
            "m/s",
            layout,
            origin,
        )
    labels = ["wave east", "wave north", "wind east", "wind north"]
    values = fill_nan(np.stack(channels, axis=-1), labels, origin)
    field = Field(
        x=x_axis.values,
        y=y_axis.values,
        hours=hours,
        values=np.ascontiguousarray(values[0]),
    )
    members = values if values.shape[0] > 1 else None
    loaded_type = SphereLoadedField if geometry == "sphere" else LoadedField
    current = (
        currents_from_dataset(dataset, geometry, departure, origin, offset) if current_names(dataset, origin) else None
    )
    return loaded_type(field, reference, offset, members, current)


def field_from_spec(spec: FieldSpec, geometry: str, departure, start, end, source: str) -> LoadedField:
    """The field a scenario asks for, with start and end checked to lie inside it.

    Inline uniform fields cover everywhere. For a file, the start must be
    inside the field in space and (at departure) in time, the end in space;
    ``source`` (the scenario) names the problem in messages.
    """
    check_geometry(geometry)
    loaded_type = SphereLoadedField if geometry == "sphere" else LoadedField
    if spec.file is None:
        loaded = loaded_type(uniform_field(spec.wave, spec.wind), None, 0.0, None)
    else:
        loaded = load_field(spec.file, geometry, departure, origin=str(spec.file))
        check_inside(loaded, start, 0.0, "start", source)
        check_inside(loaded, end, None, "end", source)
    return loaded._replace(current=spec_currents(spec, loaded, geometry, departure, start, end, source))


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
