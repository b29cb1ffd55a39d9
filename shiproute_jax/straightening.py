"""Loop removal: the last step of a solve, on the host (docs/algorithm.md, "Loops").

The ship of the cost model sails at a fixed speed through water. In a
forecast that changes with time it can only wait for the weather by sailing
further, and the cheapest way to sail further is a short back-and-forth: a
"Z" whose middle leg points backwards. The optimiser finds such loops because
they do lower ``S`` a little (on the shipped Aegean forecast each saved 0.1 to
0.2 % by arriving after a band of beam seas had passed). No officer would
steer them: a real ship would slow down instead, which the constant-speed
model cannot express.

So the reported route is straightened: every leg that runs against the local
course (its direction has a negative component along the chord from a few
waypoints before to a few after) is a loop candidate; the cheapest clear way
of removing it (dropping one to four of the waypoints around it) is kept, the
result is re-ruled and polished against the exact coast, and it replaces the
route when it costs at most ``loop_tolerance`` (relative) more. The price is
reported in the diagnostics. Backtracking that goes round land (into a gulf
and out again) cannot be removed without crossing the land, so it stays.
"""

from __future__ import annotations

import numpy as np

COURSE_REACH = 3  # waypoints either side of a leg that define the local course
REMOVALS = ((0,), (1,), (0, 1), (-1, 0, 1), (0, 1, 2), (-1, 0, 1, 2))  # waypoints dropped, relative to the leg's start


def backtracking_mask(routes, geometry: str = "plane") -> np.ndarray:
    """``(..., n - 1)``: which legs of ``routes[..., n, 2]`` run against the local course.

    A leg's local course is the chord from ``COURSE_REACH`` waypoints before
    its start to as many after its end; the leg runs against it when its
    direction has a negative component along that chord. The first and the
    last legs (leaving and reaching port) never count.
    """
    points = np.asarray(routes, dtype=np.float64)
    if geometry == "sphere":  # a local frame: longitudes scaled by the cosine of latitude
        points = np.stack([points[..., 0] * np.cos(np.radians(points[..., 1])), points[..., 1]], -1)
    n = points.shape[-2]
    legs = np.arange(n - 1)
    course = (
        points[..., np.minimum(legs + 1 + COURSE_REACH, n - 1), :] - points[..., np.maximum(legs - COURSE_REACH, 0), :]
    )
    along = np.sum((points[..., 1:, :] - points[..., :-1, :]) * course, axis=-1)
    return (along < 0.0) & (legs > 0) & (legs < n - 2)


def backtracking_legs(route, geometry: str = "plane") -> list[int]:
    """Indices ``j`` of the legs ``route[j] -> route[j+1]`` that run against the local course."""
    return [int(j) for j in np.flatnonzero(backtracking_mask(route, geometry))]


def _without(route: np.ndarray, drop) -> np.ndarray:
    return np.delete(route, sorted(drop), axis=0)


def _cheapest_removal(route, leg: int, evaluate):
    """The cheapest clear route among those that drop waypoints around ``leg`` (None if none is clear)."""
    n = route.shape[0]
    best = None
    for offsets in REMOVALS:
        drop = {leg + o for o in offsets}
        if min(drop) < 1 or max(drop) > n - 2:
            continue
        cost = evaluate(_without(route, drop))
        if cost.feasible and (best is None or cost.S < best.S):
            best = cost
    return best


def remove_loops(problem, best, evaluate, polish, tolerance: float):
    """``(route cost, report)``: ``best`` (a ``RouteCost``) without its loops, when that costs little.

    ``evaluate(route)`` gives a route's exact ``RouteCost`` under the waypoint
    rule; ``polish(route)`` polishes a route against the exact coast, letting
    no leg come to run backwards, and gives its ``RouteCost``. Loops are
    dropped one at a time, the cheapest removal first, until none can be
    dropped clear of land; the result is polished once and replaces ``best``
    when its ``S`` stays within ``tolerance`` (relative) of ``best.S``. The
    report says how many loops there were, how many were taken out, where those
    left are and what ``S`` is with and without them (``None``: no clear
    loop-free route was found). The loop-free route is computed even when
    ``tolerance`` is 0, so that its price can be reported.
    """
    geometry = problem.geometry
    found = len(backtracking_legs(best.route, geometry))
    report = {
        "loops_found": found,
        "loops_removed": 0,
        "S_with_loops": best.S,
        "S_without_loops": None,
        "tolerance": tolerance,
    }
    report["at"] = _places(best.route, geometry)
    if not best.feasible or not found:
        return best, report
    current = best
    for _ in range(found):
        options = [
            cost
            for leg in backtracking_legs(current.route, geometry)
            if (cost := _cheapest_removal(current.route, leg, evaluate)) is not None
        ]
        if not options:
            break
        current = min(options, key=lambda cost: cost.S)
    if current is best:
        return best, report
    polished = polish(current.route)
    left = len(backtracking_legs(polished.route, geometry))
    if not polished.feasible or left >= found:
        return best, report
    report["S_without_loops"] = polished.S
    if polished.S <= best.S + tolerance * abs(best.S):
        report.update(loops_removed=found - left, at=_places(polished.route, geometry))
        return polished, report
    return best, report


def _places(route, geometry: str) -> list:
    """Where the loops of ``route`` are: the start of each leg that doubles back, rounded."""
    return [[round(float(v), 4) for v in route[j]] for j in backtracking_legs(route, geometry)]


def loop_note(report: dict) -> str:
    """One line on the loops a reported route kept, for the command line."""
    left = report["loops_found"] - report["loops_removed"]
    where = ", ".join(f"({x:g}, {y:g})" for x, y in report["at"][:4]) + (" ..." if len(report["at"]) > 4 else "")
    line = f"the route doubles back {left} time{'s' * (left != 1)} (at {where}), a constant-speed ship's way of waiting"
    without = report.get("S_without_loops")
    if without is None:
        return line + " for the weather; no route clear of land was found without these loops"
    rise = 100.0 * (without - report["S_with_loops"]) / max(abs(report["S_with_loops"]), 1e-12)
    return (
        line + f" for the weather; without these loops S would be {without:.4f} ({rise:+.2f} %), "
        f"more than optimiser.loop_tolerance = {report['tolerance']:g} allows"
    )
