"""The paper's waypoint rule on reported routes (docs/model.md, route).

No leg is longer than ``2 L_d``; none is shorter than ``L_d / 2`` unless
merging it would cross an obstacle; a route shorter than ``L_d`` is one leg.
Inside the kernel the rule runs on padded arrays (``kernel.route``); here it
runs on the host with the exact obstacle test, so a merge never creates a leg
that meets land.
"""

from __future__ import annotations

import math

import numpy as np

from ..kernel.route import densify
from .exact import ObstacleIndex


def _distance(geometry, a, b) -> float:
    return float(geometry.distance_np(np.asarray(a), np.asarray(b)))


def merge_short_legs(
    route, spacing: float, geometry, index: ObstacleIndex | None, max_leg: float | None = None
) -> np.ndarray:
    """``route`` with interior waypoints dropped until no leg is below ``spacing / 2``.

    A short leg loses one of its interior end points, the later one if the
    leg that replaces it is clear of obstacles (and at most ``max_leg``,
    default unbounded), else the earlier one; when neither merge is clear the
    short leg stays (the rule's exception).
    """
    route = np.asarray(route, dtype=np.float64)
    max_leg = math.inf if max_leg is None else max_leg
    total = sum(_distance(geometry, a, b) for a, b in zip(route[:-1], route[1:]))
    if route.shape[0] > 2 and total < spacing and _clear(index, route[0], route[-1]):
        return route[[0, -1]]

    def joinable(a, b):
        return _distance(geometry, a, b) <= max_leg and _clear(index, a, b)

    kept = [route[0]]
    for i in range(1, route.shape[0]):
        point = route[i]
        while len(kept) >= 1 and _distance(geometry, kept[-1], point) < spacing / 2:
            if i + 1 < route.shape[0] and joinable(kept[-1], route[i + 1]):
                point = None  # drop this waypoint: the short leg merges with the next
                break
            if len(kept) >= 2 and joinable(kept[-2], point):
                kept.pop()  # drop the waypoint before: the short leg merges with the previous one
                continue
            break
        if point is not None:
            kept.append(point)
    return np.array(kept)


def apply_waypoint_rule(route, spacing: float, geometry, index: ObstacleIndex | None) -> np.ndarray:
    """``route`` made to keep the waypoint rule: legs over ``2 spacing`` split, legs under ``spacing / 2`` merged.

    A long leg is cut into equal parts along its straight line in the
    coordinates (the line the obstacle test reads), so splitting never makes
    a clear leg meet land; merging keeps only joins that are clear.
    """
    longest = 2.0 * spacing * (1.0 - 1e-9)
    split = densify(np.asarray(route, dtype=np.float64), longest, geometry)
    # A merged leg may exceed 2 spacing: cut it evenly again (its parts are
    # at least ``spacing`` long, so no new short leg appears).
    return densify(merge_short_legs(split, spacing, geometry, index), longest, geometry)


def _clear(index: ObstacleIndex | None, a, b) -> bool:
    return index is None or not bool(index.legs_blocked(np.asarray([a]), np.asarray([b]))[0])


def rule_violations(route, spacing: float, geometry, index: ObstacleIndex | None) -> dict:
    """Legs over ``2 spacing``, and legs under ``spacing / 2`` that could have been merged (for tests and reports)."""
    route = np.asarray(route, dtype=np.float64)
    lengths = np.array([_distance(geometry, a, b) for a, b in zip(route[:-1], route[1:])])
    long = [int(k) for k in np.flatnonzero(lengths > 2 * spacing * (1 + 1e-9))]
    short = []
    for k in np.flatnonzero(lengths < spacing / 2):
        if route.shape[0] == 2:
            continue
        # Mergeable if dropping either end of the leg (an interior waypoint) gives a clear leg.
        options = []
        if k > 0:
            options.append((route[k - 1], route[k + 1]))
        if k + 2 < route.shape[0]:
            options.append((route[k], route[k + 2]))
        if any(_clear(index, a, b) for a, b in options):
            short.append(int(k))
    return {"long": long, "short": short}


def carried_speeds(old_route, old_speeds, new_route) -> np.ndarray:
    """The legs' speeds of ``new_route`` (the waypoint rule applied to ``old_route``) carried over from ``old_speeds``.

    The rule only inserts waypoints on legs and drops waypoints, so each new
    leg starts on an old leg: it keeps that leg's speed (a split leg's pieces
    all keep its speed; a leg that replaces merged ones keeps the speed of
    the first). ``(m - 1,)`` for a new route of ``m`` waypoints.
    """
    old_route, new_route = np.asarray(old_route, np.float64), np.asarray(new_route, np.float64)
    old_speeds = np.asarray(old_speeds, np.float64)
    starts = new_route[:-1]
    a, b = old_route[:-1], old_route[1:]
    along = b - a
    span = np.maximum(np.sum(along * along, axis=1), 1e-300)
    fraction = np.clip(np.einsum("mkc,kc->mk", starts[:, None, :] - a[None], along) / span, 0.0, 1.0)
    gap = np.linalg.norm(starts[:, None, :] - (a[None] + fraction[..., None] * along[None]), axis=-1)
    # A waypoint shared by two legs belongs to the one it starts.
    gap = np.where(fraction >= 1.0 - 1e-12, gap + 1e-9, gap)
    return old_speeds[np.argmin(gap, axis=1)]
