"""``shiproute evaluate``: the exact cost of a route as given, read from a result JSON, GeoJSON, GPX or CSV.

The route file's format comes from its suffix (:mod:`shiproute_jax.io.route_files`).
``--legs`` adds a per-leg table (standard error, and ``legs`` in the JSON)
and the waypoint rule's verdict (``waypoint_rule``); ``--snap-ends`` moves
the route's first and last points onto the scenario's start and end
(snapped to open water) when they lie within :data:`SNAP_ENDS_MAX_NM`.
"""

from __future__ import annotations

import numpy as np

from ..errors import ShiprouteError
from ..io.route_files import read_route_file
from .solve import load_problem_from, say

# A route given to `evaluate` must begin and finish this close to the scenario's ends (nm).
ROUTE_END_TOLERANCE_NM = 0.01
# --snap-ends moves a route's end onto the scenario's end when it lies at most this far from it (nm).
SNAP_ENDS_MAX_NM = 5.0


def _end_offsets(route, problem) -> list[tuple[str, int, float]]:
    """``(name, index, nm)``: how far the route's first and last points lie from the problem's start and end."""
    from ..io.validate import straight_line_nm

    offsets = []
    for name, index in (("start", 0), ("end", -1)):
        expected = problem.start if name == "start" else problem.end
        given = tuple(map(float, route[index]))
        offsets.append((name, index, straight_line_nm(given, tuple(map(float, expected)), problem.geometry)))
    return offsets


def check_route_ends(route, problem, path) -> None:
    """Refuse a route that does not begin at the problem's start and finish at its end (0.01 nm).

    ``problem.start``/``problem.end`` are the snapped points when snapping
    moved them. Distances are great-circle on the sphere (longitudes may
    differ by 360), Euclidean on the plane.
    """
    snapped = {entry.get("point") for entry in getattr(problem, "snapped", ()) if isinstance(entry, dict)}
    for name, index, off in _end_offsets(route, problem):
        if off > ROUTE_END_TOLERANCE_NM:
            given, expected = route[index], problem.start if name == "start" else problem.end
            which, verb = ("first", "begin") if name == "start" else ("last", "finish")
            where = f"the scenario's {name}" + (" (snapped to open water)" if name in snapped else "")
            raise ShiprouteError(
                f"{path}: the route's {which} point ({float(given[0]):g}, {float(given[1]):g}) is {off:.3f} nm from "
                f"{where} ({float(expected[0]):g}, {float(expected[1]):g}); a route must {verb} there "
                f"(within {ROUTE_END_TOLERANCE_NM:g} nm; --snap-ends moves ends within {SNAP_ENDS_MAX_NM:g} nm)"
            )


def snap_route_ends(args, path, route, problem) -> np.ndarray:
    """``route`` with its first and last points moved onto the problem's start and end (``--snap-ends``).

    An end further than :data:`SNAP_ENDS_MAX_NM` from the scenario's is
    refused, naming it; each end moved is said on standard error.
    """
    route = np.array(route, dtype=np.float64)
    offsets = [(name, index, off) for name, index, off in _end_offsets(route, problem) if off > ROUTE_END_TOLERANCE_NM]
    for name, index, off in offsets:
        if off > SNAP_ENDS_MAX_NM:
            raise ShiprouteError(
                f"{path}: --snap-ends: the route's {'first' if index == 0 else 'last'} point is {off:.3f} nm "
                f"from the scenario's {name}, more than {SNAP_ENDS_MAX_NM:g} nm: not the same voyage's {name}"
            )
    for name, index, off in offsets:
        target = np.asarray(problem.start if name == "start" else problem.end, dtype=np.float64)
        say(args, f"note: --snap-ends moved the route's {name} {off:.3f} nm to ({target[0]:g}, {target[1]:g})")
        route[index] = target
    return route


def priced_route(args, problem, path):
    """The route file ``path`` in the problem's coordinates and its legs' speeds, ends checked (or snapped)."""
    route, speeds = read_route_file(path, problem.geometry)
    route = problem.route_on_turn(route)
    if getattr(args, "snap_ends", False):
        route = snap_route_ends(args, path, route, problem)
    check_route_ends(route, problem, path)
    return route, speeds


def cmd_evaluate(args) -> int:
    read_route_file(args.route, None)  # a broken route file is named before the scenario is loaded
    if args.snap_ends:
        args.snap = True
    problem = load_problem_from(args)
    route, speeds = priced_route(args, problem, args.route)
    from ..io.export import json_text

    payload = evaluation_payload(problem, route, speeds, legs=args.legs)
    print(json_text(payload, "evaluate", indent=None), end="")
    if args.legs:
        from .leg_table import leg_table_text

        say(args, leg_table_text(payload["legs"]))
    note = waypoint_rule_note(problem, route)
    if note:
        say(args, f"note: {note}")
    return 0


def waypoint_rule_verdict(problem, route) -> dict:
    """The waypoint rule (docs/model.md) checked on ``route``: ``kept``, and the legs it would split or merge."""
    from ..geography.exact import obstacle_index
    from ..geography.waypoint_rule import rule_violations

    index = obstacle_index(problem.obstacles) if problem.obstacles else None
    broken = rule_violations(route, problem.spacing, problem.geometry_object, index)
    return {
        "kept": not (broken["long"] or broken["short"]),
        "spacing_nm": float(problem.spacing),
        "long_legs": broken["long"],
        "short_legs": broken["short"],
    }


def waypoint_rule_note(problem, route) -> str | None:
    """What of the waypoint rule (docs/model.md) ``route`` breaks, in words; None when it keeps it.

    ``evaluate`` prices a route exactly as given, so a hand-made route may
    have legs the rule would split (over ``2 L_d``) or merge (under
    ``L_d / 2``); its cost is still the route's own, but a solve would not
    report such a route.
    """
    verdict = waypoint_rule_verdict(problem, route)
    parts = []
    if verdict["long_legs"]:
        parts.append(f"{_legs(verdict['long_legs'])} longer than 2 L_d = {2 * problem.spacing:g} nm")
    if verdict["short_legs"]:
        parts.append(f"{_legs(verdict['short_legs'])} shorter than L_d / 2 = {problem.spacing / 2:g} nm")
    if not parts:
        return None
    return (
        "the route breaks the waypoint rule: "
        + "; ".join(parts)
        + " (priced as given; solve would split or merge them)"
    )


def _legs(indices: list) -> str:
    """``leg 3 is`` or ``legs 0, 2 are`` (at most eight named)."""
    if len(indices) == 1:
        return f"leg {indices[0]} is"
    shown = ", ".join(str(k) for k in indices[:8])
    return f"legs {shown}" + (f" and {len(indices) - 8} more" if len(indices) > 8 else "") + " are"


def evaluation_payload(problem, route, speeds=None, legs: bool = False) -> dict:
    """``evaluate``'s JSON: the cost parts and ``feasible``, with ``reasons`` when it is not.

    ``speeds``: the legs' speeds (knots; default the scenario's ``speed``),
    echoed as ``speeds_kn`` when the scenario frees them. ``legs`` adds the
    per-leg table (``legs``) and the waypoint rule's verdict (``waypoint_rule``).
    """
    from ..evaluation import evaluate_exact  # jax: imported once there is work to do

    cost = evaluate_exact(problem, route, speeds=speeds)
    payload = {**cost.cost_dict(), "feasible": cost.feasible}
    if problem.free_speed:
        payload["speeds_kn"] = [float(v) for v in cost.speeds]
    if cost.member_S is not None:
        payload.update(ensemble=problem.ensemble, member_S=[float(v) for v in cost.member_S])
    if not cost.feasible:
        payload["reasons"] = list(cost.reasons)
    if legs:
        from .leg_table import leg_rows

        verdict = waypoint_rule_verdict(problem, route)
        payload.update(legs=leg_rows(problem, problem.reported_route(route), cost, verdict), waypoint_rule=verdict)
    return payload
