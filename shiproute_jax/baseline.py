"""The baseline a result is compared with: the shortest sea route at the scenario's speed, priced the same way.

The route is the exact shortest path from start to end clear of the
(grown) obstacles (``geography.visibility``; the straight line in open
water), with the waypoint rule applied (legs split above ``2 L_d``), sailed
at one speed on every leg and priced by
:func:`~shiproute_jax.evaluation.evaluate_exact`: the same cost, the same
feasibility checks (an arrival time, weather limits). The speed is the
scenario's ``speed``; a voyage whose speeds are free and which is due at a
time sails at the one constant speed (within ``speed_range``) that arrives
on time instead, as a planner would. It is what a planner would sail
without optimising; ``solve`` writes it as the result JSON's ``baseline``
(docs/cli.md).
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
ON_TIME_NAME = "shortest sea route at the one constant speed that arrives on time"
# Fixed-point steps u <- u T(u) / arrival of the on-time speed (speed loss and currents make T(u) not L / u).
ON_TIME_STEPS = 4


def shortest_sea_route(problem: Problem) -> np.ndarray:
    """The shortest route from start to end clear of the obstacles, keeping the waypoint rule, ``(n, 2)``."""
    route, _ = visibility_shortest_path(problem.start, problem.end, problem.obstacles or [], problem.geometry)
    index = obstacle_index(problem.obstacles) if problem.obstacles else None
    return apply_waypoint_rule(route, problem.spacing, problem.geometry_object, index)


def baseline_cost(problem: Problem) -> RouteCost:
    """:func:`shortest_sea_route` at :func:`baseline_speed` on every leg, priced exactly."""
    route = shortest_sea_route(problem)
    return evaluate_exact(problem, route, speeds=np.full(route.shape[0] - 1, baseline_speed(problem, route)))


def baseline_speed(problem: Problem, route) -> float:
    """The scenario's ``speed``; with free speeds and an arrival time, the constant speed that arrives on time.

    Without speed loss or currents that speed is the route's length over the
    hours allowed; with them a few fixed-point steps ``u <- u T(u) / hours``
    find it. It stays inside ``speed_range`` (so a voyage too tight for the
    top speed gets a late baseline, said by its ``reasons``).
    """
    if not (problem.free_speed and problem.arrival_hours is not None):
        return float(problem.speed)
    low, high = problem.speed_range
    hours = float(problem.arrival_hours)
    speed = float(np.clip(evaluate_exact(problem, route).length_nm / hours, low, high))
    for _ in range(ON_TIME_STEPS if (problem.speed_loss_model() is not None or problem.current is not None) else 0):
        taken = evaluate_exact(problem, route, speeds=np.full(route.shape[0] - 1, speed)).T
        speed = float(np.clip(speed * taken / hours, low, high))
    return float(min(high, speed * (1.0 + 1e-9)))  # a hair fast rather than a hair late


def baseline_payload(problem: Problem, result_S: float) -> dict:
    """The result JSON's ``baseline``: name, speed, route, cost parts, ``feasible`` (``reasons``), and the result's gain.

    ``S_vs_baseline`` is ``result_S / baseline S - 1`` (negative: the
    optimised route is cheaper). A problem with no open-water path between
    its ends gives ``{"name": ..., "unavailable": reason}``.
    """
    try:
        cost = baseline_cost(problem)
    except ShiprouteError as error:
        return {
            "name": ON_TIME_NAME if problem.free_speed and problem.arrival_hours is not None else BASELINE_NAME,
            "unavailable": str(error),
        }
    on_time = problem.free_speed and problem.arrival_hours is not None
    payload = {
        "name": ON_TIME_NAME if on_time else BASELINE_NAME,
        "speed_kn": float(cost.speeds[0]),
        "route": problem.reported_route(cost.route).tolist(),
        "cost": cost.cost_dict(),
        "feasible": cost.feasible,
    }
    if not cost.feasible:
        payload["reasons"] = list(cost.reasons)
    if cost.S > 0 and np.isfinite(cost.S):
        payload["S_vs_baseline"] = float(result_S) / cost.S - 1.0
    return payload
