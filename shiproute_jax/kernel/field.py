"""Gridded forecast fields as arrays, and their sampling inside JAX kernels.

A :class:`Field` holds ascending axes and a stacked value array whose channels
are ``[wave_east, wave_north]`` or ``[wave_east, wave_north, wind_east,
wind_north]`` (docs/model.md, Fields). Sampling is bilinear in space and linear in
time; a sample outside the grid's extent is clamped to the edge and flagged,
so that the optimiser can mark the route infeasible without a branch.
Host-side loading (xarray, NetCDF, conventions) lives in ``field_loading``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class Field(NamedTuple):
    """A forecast on a regular or irregular grid.

    Attributes:
      x: ``(nx,)`` strictly ascending; nm (plane) or degrees longitude (sphere).
      y: ``(ny,)`` strictly ascending; nm (plane) or degrees latitude (sphere).
      hours: ``(nt,)`` strictly ascending, hours from the field's reference
        time (see ``field_loading.LoadedField``). ``nt == 1`` means steady.
      values: ``(nt, ny, nx, C)`` with ``C`` = 2 (waves only, m) or 4 (waves
        then wind, m/s); vectors as (east, north) components, no NaN. An
        ensemble forecast stacks its members in front: ``(M, nt, ny, nx, C)``;
        sampling then returns every member at once (``(M, C)`` per sample).
    """

    x: np.ndarray
    y: np.ndarray
    hours: np.ndarray
    values: np.ndarray
    current: Field | None = None  # ocean currents on their own grid: values (nt, ny, nx, 2) in knots

    def astype(self, dtype) -> Field:
        """The field (and its currents) as device arrays of ``dtype``."""
        import jax.numpy as jnp

        arrays = (jnp.asarray(np.asarray(a), dtype) for a in self[:4])
        return Field(*arrays, current=None if self.current is None else self.current.astype(dtype))

    @property
    def has_wind(self) -> bool:
        return self.values.shape[-1] == 4

    @property
    def steady(self) -> bool:
        return self.values.shape[-4] == 1

    @property
    def members(self) -> int:
        """Ensemble members stacked in ``values`` (1 for a deterministic field)."""
        return self.values.shape[0] if np.ndim(self.values) == 5 else 1


class FieldLayout(NamedTuple):
    """Static facts about a field's grid that choose the sampling code path."""

    uniform_x: bool
    uniform_y: bool
    uniform_t: bool
    steady: bool
    has_wind: bool
    members: int = 1  # > 1: values carry a leading ensemble-member axis
    current: FieldLayout | None = None  # the layout of the current field, None without currents


def _is_uniform(axis: np.ndarray) -> bool:
    axis = np.asarray(axis, dtype=np.float64)
    if axis.size < 3:
        return True
    steps = np.diff(axis)
    return bool(np.allclose(steps, steps[0], rtol=1e-5, atol=0.0))


def field_layout(field: Field) -> FieldLayout:
    """Inspect a field on the host and return its static layout."""
    return FieldLayout(
        uniform_x=_is_uniform(field.x),
        uniform_y=_is_uniform(field.y),
        uniform_t=_is_uniform(field.hours),
        steady=field.steady,
        has_wind=field.has_wind,
        members=field.members,
        current=None if field.current is None else field_layout(field.current),
    )


def uniform_field(wave, wind=None, extent=None) -> Field:
    """A steady, spatially uniform field covering ``extent`` (default: everywhere).

    ``extent`` is ``(xmin, xmax, ymin, ymax)``; the default is the whole plane
    for practical purposes, or the whole sphere when given as degrees.
    """
    wave = np.asarray(wave, dtype=np.float64).reshape(2)
    channels = [wave] if wind is None else [wave, np.asarray(wind, dtype=np.float64).reshape(2)]
    vec = np.concatenate(channels)
    if extent is None:
        extent = (-1.0e7, 1.0e7, -1.0e7, 1.0e7)
    xmin, xmax, ymin, ymax = extent
    values = np.broadcast_to(vec, (1, 2, 2, vec.size)).copy()
    return Field(
        x=np.array([xmin, xmax], dtype=np.float64),
        y=np.array([ymin, ymax], dtype=np.float64),
        hours=np.array([0.0]),
        values=values,
    )


def _bracket(axis, position, uniform: bool):
    """Cell index, fraction in the cell (clamped to [0, 1]) and an inside flag."""
    n = axis.shape[0]
    if uniform:
        step = axis[1] - axis[0]
        index = jnp.floor((position - axis[0]) / step)
        index = jnp.clip(index, 0, n - 2).astype(jnp.int32)
    else:
        index = jnp.clip(jnp.searchsorted(axis, position, side="right") - 1, 0, n - 2)
    lower = axis[index]
    fraction = jnp.clip((position - lower) / (axis[index + 1] - lower), 0.0, 1.0)
    tolerance = 1e-6 * (axis[-1] - axis[0])
    inside = (position >= axis[0] - tolerance) & (position <= axis[-1] + tolerance)
    return index, fraction, inside


def _corners(values, it, ix, iy, times: int):
    """The ``times`` x 2 x 2 grid values around a sample (time slices from ``it``): one gather.

    One block per sample rather than a gather per corner and time slice:
    under ``vmap`` each indexing becomes a gather whose cost on a CPU is
    mostly per index, so eight small gathers cost about eight times one
    larger one. Indices are in range (``_bracket`` clips them), so the block
    holds exactly the corner values. An ensemble's ``(M, nt, ny, nx, C)``
    gives every member at once.
    """
    channels = values.shape[-1]
    it = jnp.asarray(it, ix.dtype)
    zero = jnp.zeros_like(ix)  # start indices of one integer type (int64 under x64)
    if values.ndim == 5:
        start = (zero, it, iy, ix, zero)
        size = (values.shape[0], times, 2, 2, channels)
        block = jax.lax.dynamic_slice(values, start, size)
        return jnp.moveaxis(block, 0, 3)  # (times, 2, 2, M, C)
    return jax.lax.dynamic_slice(values, (it, iy, ix, zero), (times, 2, 2, channels))


def _bilinear(block, fx, fy):
    """Bilinear interpolation within one time slice's ``(2, 2, ...)`` corner block (rows y, columns x)."""
    v00, v01, v10, v11 = block[0, 0], block[0, 1], block[1, 0], block[1, 1]
    bottom = v00 + fx * (v01 - v00)
    top = v10 + fx * (v11 - v10)
    return bottom + fy * (top - bottom)


def sample(field: Field, layout: FieldLayout, position, hours):
    """Sample the field at one position and time.

    Args:
      field: the field (arrays may be NumPy or JAX).
      layout: its static layout (``field_layout``).
      position: ``(2,)`` coordinates in the field's axes.
      hours: time in hours on the field's own time axis.

    Returns:
      ``(values, rate, inside)``: the ``(C,)`` sampled channels (``(M, C)``
      for an ensemble), their time derivative of the same shape, per hour (zero for a steady field), and whether the
      sample lies inside the field's extent in space and time.
    """
    ix, fx, inside_x = _bracket(field.x, position[0], layout.uniform_x)
    iy, fy, inside_y = _bracket(field.y, position[1], layout.uniform_y)
    inside = inside_x & inside_y
    if layout.steady:
        values = _bilinear(_corners(field.values, 0, ix, iy, 1)[0], fx, fy)
        return values, jnp.zeros_like(values), inside
    it, ft, inside_t = _bracket(field.hours, hours, layout.uniform_t)
    block = _corners(field.values, it, ix, iy, 2)
    before = _bilinear(block[0], fx, fy)
    after = _bilinear(block[1], fx, fy)
    rate = (after - before) / (field.hours[it + 1] - field.hours[it])
    return before + ft * (after - before), rate, inside & inside_t


def extent(field: Field):
    """``(xmin, xmax, ymin, ymax)`` of the field's grid."""
    return (float(field.x[0]), float(field.x[-1]), float(field.y[0]), float(field.y[-1]))
