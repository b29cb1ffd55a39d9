"""The finish: choosing and polishing the best routes against the exact coast (docs/algorithm.md).

Every seed offers its annealed best and its initial route; both are put
under the waypoint rule (:func:`ruled`) and priced exactly; the best few are
polished against the exact coastline (``exact_polish.tighten``); loops by
which a constant-speed ship waits for the weather are taken out when that is
cheap (:func:`straightened`); :func:`assess_convergence` says when the
annealing had not settled.
"""

from __future__ import annotations

import numpy as np

from .batch import starting_speeds
from .evaluation import best_exact, evaluate_exact, preference
from .exact_polish import tighten
from .geography.exact import obstacle_index
from .geography.waypoint_rule import apply_waypoint_rule, carried_speeds
from .problem import Problem
from .results import Diagnostics, RouteCost
from .speed_polish import polish_speeds
from .straightening import remove_loops

FINISH_CANDIDATES = 3  # routes (best first, from distinct seeds) polished against the exact coast
FINISH_WITHIN = 1.03  # ... if within 3 % of the best


def finish(problem: Problem, routes, speeds=None, **options) -> RouteCost:
    """The best of candidate routes (and their legs' speeds) after the waypoint rule, by exact cost (feasible first)."""
    speeds = [None] * len(routes) if speeds is None else speeds
    ruled_routes = [ruled_voyage(problem, route, legs) for route, legs in zip(routes, speeds)]
    return best_exact(problem, [r for r, _ in ruled_routes], [s for _, s in ruled_routes], **options)


def ruled(problem: Problem, route) -> np.ndarray:
    """``route`` under the waypoint rule that every reported route keeps (long legs split, short ones merged)."""
    index = obstacle_index(problem.obstacles) if problem.obstacles else None
    return apply_waypoint_rule(route, problem.spacing, problem.geometry_object, index)


def ruled_voyage(problem: Problem, route, speeds=None) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`ruled`, with the legs' ``speeds`` carried over to the ruled route's legs (None stays None)."""
    new_route = ruled(problem, route)
    return new_route, None if speeds is None else carried_speeds(route, speeds, new_route)


def polished(problem: Problem, cost: RouteCost, keep_loops: bool = True, **options) -> RouteCost:
    """``cost``'s route polished against the exact coast, and its legs' speeds settled when they are free.

    With free speeds the two alternate: the speeds for the waypoints
    (``speed_polish``, which also says what an hour of the arrival time is
    worth), then the waypoints for those speeds with time at that price.
    """
    route, speeds, price = cost.route, cost.speeds, 0.0
    for _ in range(SPEED_ROUNDS if problem.free_speed else 1):
        if problem.free_speed:
            speeds, price = polish_speeds(problem, route, speeds, **options)
        moved = tighten(problem, route, speeds=speeds, time_price=price, keep_loops=keep_loops, **options)
        route, speeds = ruled_voyage(problem, moved, speeds if problem.free_speed else None)
    if problem.free_speed:
        speeds, _ = polish_speeds(problem, route, speeds, **options)
    return evaluate_exact(problem, route, speeds=speeds, **options)


SPEED_ROUNDS = 2  # speeds, then waypoints, twice: the second pass moves the route by little


def tighten_best(problem: Problem, candidates: list, count: int = FINISH_CANDIDATES, **options) -> list:
    """``candidates`` with the ``count`` best feasible ones polished (:func:`polished`).

    Only candidates within ``FINISH_WITHIN`` of the best can overtake it once
    polished; a polished route replaces its candidate when it is cheaper. With
    free speeds a candidate late or above a limit is polished too: its speeds
    may make it feasible.
    """
    candidates = list(candidates)
    usable = [i for i in range(len(candidates)) if candidates[i].feasible or _speeds_may_mend(problem, candidates[i])]
    order = sorted(usable, key=lambda i: preference(candidates[i]))
    if not order:
        return candidates
    best = candidates[order[0]].S
    for i in [i for i in order if candidates[i].S <= FINISH_WITHIN * best or not candidates[i].feasible][:count]:
        tightened = polished(problem, candidates[i], **options)
        if preference(tightened) < preference(candidates[i]):
            candidates[i] = tightened
    return candidates


def _speeds_may_mend(problem: Problem, cost: RouteCost) -> bool:
    """A route that only arrives late or meets weather above a limit, whose speeds are free to change."""
    clear = cost.inside_field and cost.clear_of_land and cost.headway
    return problem.free_speed and clear and not (cost.on_time and cost.within_limits)


def finish_seeds(problem: Problem, seeds, initial, annealed_routes, annealed_speeds=None) -> tuple[list, list]:
    """Per seed, its best exact route after the finish, and a row describing it.

    Each seed offers two candidates: the annealed best and the initial route
    itself. The kernel's land test is conservative, so an initial route
    hugging a coast may beat what the annealer could vouch for; and polished
    against the exact coast, a lattice corridor can settle in a better basin
    than the one the annealing drifted to. The best few of both are polished.
    ``annealed_speeds`` (per seed, per route) are the annealed legs' speeds;
    an initial route starts at the speed that meets the arrival (``batch.starting_speeds``).
    """
    rows, pool = [], []
    annealed_speeds = annealed_speeds or [None] * len(seeds)
    for seed_route, routes, start, legs in zip(seeds, annealed_routes, initial, annealed_speeds):
        start_speeds = starting_speeds(problem, start, problem.arrival_hours, start.shape[0])[:-1]
        annealed, unannealed = finish(problem, routes, legs), finish(problem, [start], [start_speeds])
        rows.append(
            {
                "name": seed_route.name,
                "origin": seed_route.origin,
                "initial_S": evaluate_exact(problem, start, speeds=start_speeds).S,
                "annealed_S": min((annealed, unannealed), key=preference).S,
            }
        )
        pool += [annealed, unannealed]
    pool = tighten_best(problem, pool, count=problem.optimiser.finish_candidates)
    chosen = [min(pool[2 * i : 2 * i + 2], key=preference) for i in range(len(seeds))]
    for row, cost in zip(rows, chosen):
        row.update(S=cost.S, feasible=cost.feasible)
    return rows, chosen


def straightened(problem: Problem, best: RouteCost) -> tuple[RouteCost, dict]:
    """``best`` without the loops of a constant-speed ship waiting for the weather, when they are cheap (``straightening``)."""

    def polished_route(route):
        speeds = _speeds_for(problem, best, route)
        return polished(problem, evaluate_exact(problem, route, speeds=speeds), keep_loops=False)

    def exact(route):
        route, speeds = ruled_voyage(problem, route, _speeds_for(problem, best, route))
        return evaluate_exact(problem, route, speeds=speeds)

    return remove_loops(problem, best, exact, polished_route, problem.optimiser.loop_tolerance)


def _speeds_for(problem: Problem, best: RouteCost, route) -> np.ndarray | None:
    """The legs' speeds of ``route`` (``best``'s route with waypoints taken out) carried over from ``best``."""
    if not problem.free_speed:
        return None
    return carried_speeds(best.route, best.speeds, route)


STILL_FALLING = 2e-3  # relative fall of the best energy over the last rounds that says "not converged"
FINISH_GAP = 0.02  # relative gain of the exact finish over the annealed best that says the same


def assess_convergence(
    diagnostics: Diagnostics, problem_index: int, final_S: float, rounds: int, window: int = 3
) -> list[str]:
    """Reasons to doubt that the annealing converged on problem ``problem_index`` (empty: no doubt).

    Two signs are read: the main phase ran its whole budget while its best
    was still falling, and the finish (exact coast, local polish) improved
    the annealed best by a wide margin, which means the chains had not
    settled in the bottom of their basin.
    """
    notes = []
    energy = np.asarray(diagnostics.best_energy)[:, problem_index]
    ran = energy.shape[0] - 1
    if ran >= rounds and ran > window and np.isfinite(energy[-1 - window]):
        fall = (energy[-1 - window] - energy[-1]) / max(abs(float(energy[-1])), 1e-12)
        if fall > STILL_FALLING:
            notes.append(
                f"the best cost was still falling by {100 * fall:.2f} % over the last {window} rounds "
                f"when the budget of {rounds} rounds ran out: more rounds may find a better route"
            )
    annealed = np.asarray(diagnostics.best_S)[-1, problem_index] if diagnostics.best_S is not None else np.inf
    if not np.isfinite(annealed):
        notes.append(
            "the annealing found no route it could prove clear of land; the reported route comes from "
            "the initial routes and the exact finish"
        )
    elif final_S < annealed and (annealed - final_S) / max(abs(final_S), 1e-12) > FINISH_GAP:
        notes.append(
            f"the exact finish lowered the annealed best by {100 * (annealed - final_S) / abs(final_S):.1f} %: "
            "the annealing had not settled; more rounds or steps may find a better route"
        )
    return notes
