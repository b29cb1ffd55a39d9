"""``shiproute evaluate``: the exact cost of a route as given, read from a result JSON or GeoJSON."""

from __future__ import annotations

import json
import math
import pathlib

from ..errors import ShiprouteError
from .solve import load_problem_from, say

# A route given to `evaluate` must begin and finish this close to the scenario's ends (nm).
ROUTE_END_TOLERANCE_NM = 0.01
# Route longitudes beyond one and a half turns are junk, not a route that crosses the antimeridian.
_MAX_ROUTE_LONGITUDE = 540.0


def _short(value) -> str:
    text = " ".join(repr(value).splitlines())
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _route_points(coordinates, path) -> list[tuple[float, float]]:
    """``[x, y]`` (or ``[x, y, z]``) pairs of real numbers, at least two, all finite."""
    if not isinstance(coordinates, list) or len(coordinates) < 2:
        count = len(coordinates) if isinstance(coordinates, list) else type(coordinates).__name__
        raise ShiprouteError(f"{path}: a route needs at least two [x, y] points, got {count}")
    points = []
    for index, point in enumerate(coordinates):
        if not isinstance(point, list) or len(point) < 2 or not all(_is_number(v) for v in point[:2]):
            raise ShiprouteError(f"{path}: route point {index} = {_short(point)} is not a pair of numbers [x, y]")
        x, y = (float(v) if abs(v) < 1e308 else math.inf for v in point[:2])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ShiprouteError(f"{path}: route point {index} = {_short(point)} has non-finite coordinates")
        points.append((x, y))
    return points


def _check_route_on_sphere(points, path) -> None:
    for index, (lon, lat) in enumerate(points):
        if not -90.0 <= lat <= 90.0:
            raise ShiprouteError(f"{path}: route point {index} latitude = {lat:g} is outside [-90, 90]")
        if not -_MAX_ROUTE_LONGITUDE <= lon <= _MAX_ROUTE_LONGITUDE:
            raise ShiprouteError(
                f"{path}: route point {index} longitude = {lon:g} is outside "
                f"[{-_MAX_ROUTE_LONGITUDE:g}, {_MAX_ROUTE_LONGITUDE:g}]"
            )


def check_route_ends(route, problem, path) -> None:
    """Refuse a route that does not begin at the problem's start and finish at its end (0.01 nm).

    ``problem.start``/``problem.end`` are the snapped points when snapping
    moved them. Distances are great-circle on the sphere (longitudes may
    differ by 360), Euclidean on the plane.
    """
    from ..io.validate import straight_line_nm

    snapped = {entry.get("point") for entry in getattr(problem, "snapped", ()) if isinstance(entry, dict)}
    for name, index, verb in (("start", 0, "begin"), ("end", -1, "finish")):
        given, expected = route[index], problem.start if name == "start" else problem.end
        off = straight_line_nm(tuple(map(float, given)), tuple(map(float, expected)), problem.geometry)
        if off > ROUTE_END_TOLERANCE_NM:
            which = "first" if name == "start" else "last"
            where = f"the scenario's {name}" + (" (snapped to open water)" if name in snapped else "")
            raise ShiprouteError(
                f"{path}: the route's {which} point ({float(given[0]):g}, {float(given[1]):g}) is {off:.3f} nm from "
                f"{where} ({float(expected[0]):g}, {float(expected[1]):g}); a route must {verb} there "
                f"(within {ROUTE_END_TOLERANCE_NM:g} nm)"
            )


def _read_route(path: pathlib.Path, geometry: str = "plane"):
    """The route in a JSON file (a ``route`` key, or GeoJSON) as an ``(n, 2)`` float array, and its legs' speeds.

    The speeds (knots through the water, one per leg) are the file's
    ``speeds_kn`` (beside ``route``, or in the route Feature's properties),
    or None when it has none.
    """
    import numpy as np

    try:
        payload = json.loads(path.read_bytes().decode("utf-8").removeprefix("\ufeff"))
    except FileNotFoundError:
        raise ShiprouteError(f"{path}: no such route file") from None
    except IsADirectoryError:
        raise ShiprouteError(f"{path}: is a folder, not a route file") from None
    except OSError as error:
        raise ShiprouteError(f"{path}: cannot read route file ({error.strerror or type(error).__name__})") from None
    except UnicodeDecodeError as error:
        raise ShiprouteError(f"{path}: route file is not UTF-8 text ({error.reason} at byte {error.start})") from None
    except json.JSONDecodeError as error:
        raise ShiprouteError(f"{path}: not valid JSON ({error.msg} at line {error.lineno})") from None
    except RecursionError:
        raise ShiprouteError(f"{path}: not valid JSON (nested too deeply)") from None
    coordinates, speeds = _route_coordinates(payload)
    if coordinates is None:
        raise ShiprouteError(f"{path}: no route found (expected a 'route' key or a GeoJSON LineString)")
    points = _route_points(coordinates, path)
    if geometry == "sphere":
        _check_route_on_sphere(points, path)
    return np.asarray(points, dtype=np.float64), _leg_speeds(speeds, len(points), path)


def _route_coordinates(payload, speeds=None):
    """``(coordinates, speeds_kn)`` of the first route in ``payload`` (either None where there is none)."""
    if not isinstance(payload, dict):
        return None, None
    if "route" in payload:
        return payload["route"], payload.get("speeds_kn")
    kind = payload.get("type")
    if kind == "LineString":
        return payload.get("coordinates"), speeds
    if kind == "Feature":
        geometry = payload.get("geometry")
        properties = payload.get("properties")
        speeds = properties.get("speeds_kn") if isinstance(properties, dict) else None
        return _route_coordinates(geometry if isinstance(geometry, dict) else {}, speeds)
    if kind == "FeatureCollection":
        for feature in payload.get("features") or []:
            found = _route_coordinates(feature if isinstance(feature, dict) else {})
            if found[0] is not None:
                return found
    return None, None


def _leg_speeds(speeds, points: int, path):
    """A route file's ``speeds_kn`` checked: one speed per leg, each a ship's speed in [0.1, 100] kn (None stays None).

    The bounds are the scenario's ``speed``'s: beyond them a leg's hours or
    power leave float64 (at 1e300 kn the energy is NaN).
    """
    import numpy as np

    from ..io.validate import MAX_SPEED_KNOTS, MIN_SPEED_KNOTS

    if speeds is None:
        return None
    if not isinstance(speeds, list) or len(speeds) != points - 1:
        count = len(speeds) if isinstance(speeds, list) else type(speeds).__name__
        raise ShiprouteError(f"{path}: speeds_kn must list one speed per leg ({points - 1}), got {count}")
    for index, value in enumerate(speeds):
        if not _is_number(value) or not (math.isfinite(float(value)) and value > 0):
            raise ShiprouteError(f"{path}: speeds_kn[{index}] = {_short(value)} is not a positive number of knots")
        if not MIN_SPEED_KNOTS <= value <= MAX_SPEED_KNOTS:
            raise ShiprouteError(
                f"{path}: speeds_kn[{index}] = {_short(value)} kn is outside [{MIN_SPEED_KNOTS:g}, "
                f"{MAX_SPEED_KNOTS:g}] kn (a ship's speed through the water)"
            )
    return np.asarray(speeds, dtype=np.float64)


def cmd_evaluate(args) -> int:
    _read_route(args.route)  # a broken route file is named before the scenario is loaded
    problem = load_problem_from(args)
    route, speeds = _read_route(args.route, problem.geometry)
    route = problem.route_on_turn(route)
    check_route_ends(route, problem, args.route)
    from ..io.export import json_text

    print(json_text(evaluation_payload(problem, route, speeds), "evaluate", indent=None), end="")
    note = waypoint_rule_note(problem, route)
    if note:
        say(args, f"note: {note}")
    return 0


def waypoint_rule_note(problem, route) -> str | None:
    """What of the waypoint rule (docs/model.md) ``route`` breaks, in words; None when it keeps it.

    ``evaluate`` prices a route exactly as given, so a hand-made route may
    have legs the rule would split (over ``2 L_d``) or merge (under
    ``L_d / 2``); its cost is still the route's own, but a solve would not
    report such a route.
    """
    from ..geography.exact import obstacle_index
    from ..geography.waypoint_rule import rule_violations

    index = obstacle_index(problem.obstacles) if problem.obstacles else None
    broken = rule_violations(route, problem.spacing, problem.geometry_object, index)
    parts = []
    if broken["long"]:
        parts.append(f"{_legs(broken['long'])} longer than 2 L_d = {2 * problem.spacing:g} nm")
    if broken["short"]:
        parts.append(f"{_legs(broken['short'])} shorter than L_d / 2 = {problem.spacing / 2:g} nm")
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


def evaluation_payload(problem, route, speeds=None) -> dict:
    """``evaluate``'s JSON: the cost parts and ``feasible``, with ``reasons`` when it is not.

    ``speeds``: the legs' speeds (knots; default the scenario's ``speed``),
    echoed as ``speeds_kn`` when the scenario frees them.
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
    return payload
