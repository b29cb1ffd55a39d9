"""Fixed-capacity padded routes and the paper's adaptive waypoint rule.

A route is ``points[(capacity, 2)]`` plus ``count`` real waypoints; slots at
and beyond ``count`` repeat the end point, so padded segments have zero length
and cost nothing without a branch (docs/model.md, Route: start and end never move).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np


def pad_route(points: np.ndarray, capacity: int) -> tuple[np.ndarray, int]:
    """Pad ``points[(n, 2)]`` to ``capacity`` by repeating the last point."""
    points = np.asarray(points, dtype=np.float64)
    count = points.shape[0]
    if count > capacity:
        raise ValueError(f"route of {count} waypoints exceeds capacity {capacity}")
    padded = np.empty((capacity, 2))
    padded[:count] = points
    padded[count:] = points[-1]
    return padded, count


def padded_size(count: int) -> int:
    """Padded length for a route of ``count`` points: powers of two from 128, so few shapes compile."""
    return max(128, 1 << int(math.ceil(math.log2(max(count, 2)))))


def densify(polyline, spacing: float, geometry, max_points: int | None = None) -> np.ndarray:
    """Insert waypoints along each leg of ``polyline`` so legs are at most ``spacing`` nm.

    Points are placed linearly in the coordinates (straight segments, as the
    obstacle test of docs/model.md, Obstacles, reads them).
    """
    polyline = np.asarray(polyline, dtype=np.float64)
    pieces = []
    for a, b in zip(polyline[:-1], polyline[1:]):
        length = float(geometry.distance_np(a, b))
        n = max(1, int(np.ceil(length / spacing - 1e-9)))
        fractions = np.arange(n)[:, None] / n
        pieces.append(a + fractions * (b - a))
    pieces.append(polyline[-1:])
    points = np.concatenate(pieces)
    if max_points is not None and points.shape[0] > max_points:
        raise ValueError(f"{points.shape[0]} waypoints needed at spacing {spacing} nm; capacity is {max_points}")
    return points


def straight_route(start, end, spacing: float, geometry) -> np.ndarray:
    """The straight initial route from ``start`` to ``end`` at spacing ``L_d``."""
    return densify(np.array([start, end], dtype=np.float64), spacing, geometry)


def _compact(values, keep):
    """Move kept rows of ``values`` (points, or speeds) to the front, pad with the last kept one."""
    capacity = values.shape[0]
    target = jnp.where(keep, jnp.cumsum(keep) - 1, capacity)
    compacted = jnp.zeros_like(values).at[target].set(values, mode="drop")
    count = jnp.sum(keep)
    last = compacted[count - 1]
    index = jnp.arange(capacity) < count
    return jnp.where(index.reshape(index.shape + (1,) * (values.ndim - 1)), compacted, last), count


def merge_close(points, count, spacing, geometry, speeds=None):
    """Drop interior waypoints closer than ``spacing / 2`` to the previous kept one or to the end.

    ``speeds[(n,)]`` (leg k's in slot k) follow their waypoints: a merged leg
    sails at the speed of the leg that starts at its first (kept) waypoint.
    Returns ``(points, count)``, or ``(points, count, speeds)`` with speeds.
    """
    capacity = points.shape[0]
    index = jnp.arange(capacity, dtype=jnp.int32)
    end = points[count - 1]

    def step(last_kept, i):
        close = geometry.distance(points[last_kept], points[i]) < spacing / 2
        close_to_end = geometry.distance(points[i], end) < spacing / 2
        keep = (i < count - 1) & ~close & ~close_to_end
        return jnp.where(keep, i, last_kept), keep

    _, keep_interior = jax.lax.scan(step, jnp.int32(0), index[1:])
    keep = jnp.concatenate([jnp.array([True]), keep_interior]) | (index == count - 1)
    merged, new_count = _compact(points, keep)
    if speeds is None:
        return merged, new_count
    return merged, new_count, _compact(speeds, keep)[0]


def split_long(points, count, spacing, geometry, speeds=None):
    """Split every segment longer than ``2 spacing`` into ``ceil(d / spacing)`` equal pieces.

    If the result would not fit the capacity, the route is returned unchanged.
    ``speeds[(n,)]``: the pieces of a split leg keep its speed. Returns
    ``(points, count)``, or ``(points, count, speeds)`` with speeds.
    """
    capacity = points.shape[0]
    lengths, _ = geometry.segments(points)
    real = jnp.arange(capacity - 1) < count - 1
    pieces = jnp.where(real & (lengths > 2 * spacing), jnp.ceil(lengths / spacing), 1.0).astype(jnp.int32)
    pieces = jnp.where(real, pieces, 0)
    new_count = 1 + jnp.sum(pieces)
    ends = jnp.cumsum(pieces)
    slots = jnp.arange(capacity)
    segment = jnp.clip(jnp.searchsorted(ends, slots, side="right"), 0, capacity - 2)
    fraction = (slots - (ends[segment] - pieces[segment])) / jnp.maximum(pieces[segment], 1)
    split = points[segment] + fraction[:, None] * (points[segment + 1] - points[segment])
    end_point = points[count - 1]
    split = jnp.where((slots < new_count - 1)[:, None], split, end_point)
    fits = new_count <= capacity
    if speeds is None:
        return jnp.where(fits, split, points), jnp.where(fits, new_count, count)
    last_speed = speeds[jnp.maximum(count - 2, 0)]
    split_speeds = jnp.where(slots < new_count - 1, speeds[segment], last_speed)
    return jnp.where(fits, split, points), jnp.where(fits, new_count, count), jnp.where(fits, split_speeds, speeds)


def adapt_waypoints(points, count, spacing, geometry, speeds=None):
    """The paper's rule: merge below ``L_d / 2``, then split above ``2 L_d`` (``speeds`` follow, when given)."""
    if speeds is None:
        points, count = merge_close(points, count, spacing, geometry)
        return split_long(points, count, spacing, geometry)
    points, count, speeds = merge_close(points, count, spacing, geometry, speeds)
    return split_long(points, count, spacing, geometry, speeds)
