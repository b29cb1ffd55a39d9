"""The baseline a result is compared with: the shortest sea route at the scenario's speed, priced the same way.

The route is the exact shortest path from start to end clear of the
(grown) obstacles (``geography.visibility``; the straight line in open
water), with the waypoint rule applied (legs split above ``2 L_d``), sailed
at the scenario's ``speed`` on every leg and priced by
:func:`~shiproute_jax.evaluation.evaluate_exact`: the same cost, the same
feasibility checks (an arrival time, weather limits). It is what a planner
would sail without optimising; ``solve`` writes it as the result JSON's
``baseline`` (docs/cli.md).
"""

from __future__ import annotations

import numpy as np

from .errors import ShiprouteError
from .evaluation import evaluate_exact
from .geography.exact import obstacle_index
from .geography.visibility import visibility_shortest_path
from .geography.waypoint_rule import apply_waypoint_rule
from .problem import Problem
from .results import RouteCost

BASELINE_NAME = "shortest sea route at the scenario's speed"


def shortest_sea_route(problem: Problem) -> np.ndarray:
    """The shortest route from start to end clear of the obstacles, keeping the waypoint rule, ``(n, 2)``."""
    route, _ = visibility_shortest_path(problem.start, problem.end, problem.obstacles or [], problem.geometry)
    index = obstacle_index(problem.obstacles) if problem.obstacles else None
    return apply_waypoint_rule(route, problem.spacing, problem.geometry_object, index)


def baseline_cost(problem: Problem) -> RouteCost:
    """:func:`shortest_sea_route` at the scenario's ``speed`` on every leg, priced exactly."""
    route = shortest_sea_route(problem)
    return evaluate_exact(problem, route, speeds=np.full(route.shape[0] - 1, problem.speed))


def baseline_payload(problem: Problem, result_S: float) -> dict:
    """The result JSON's ``baseline``: name, speed, route, cost parts, ``feasible`` (``reasons``), and the result's gain.

    ``S_vs_baseline`` is ``result_S / baseline S - 1`` (negative: the
    optimised route is cheaper). A problem with no open-water path between
    its ends gives ``{"name": ..., "unavailable": reason}``.
    """
    try:
        cost = baseline_cost(problem)
    except ShiprouteError as error:
        return {"name": BASELINE_NAME, "unavailable": str(error)}
    payload = {
        "name": BASELINE_NAME,
        "speed_kn": float(problem.speed),
        "route": problem.reported_route(cost.route).tolist(),
        "cost": cost.cost_dict(),
        "feasible": cost.feasible,
    }
    if not cost.feasible:
        payload["reasons"] = list(cost.reasons)
    if cost.S > 0 and np.isfinite(cost.S):
        payload["S_vs_baseline"] = float(result_S) / cost.S - 1.0
    return payload
