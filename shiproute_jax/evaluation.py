"""Exact evaluation: the float64 cost of a route as given, validated against the obstacles with shapely.

:func:`evaluate_exact` prices a route exactly as it is (no resampling, no
optimising) with the kernel's cost in float64 and the sequential arrival
times; :func:`infeasibility_reasons` says in words why a route is not
feasible; :func:`best_exact` chooses among candidates (feasible first, then
the lower ``S``). Every reported cost comes from here.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .geography.exact import obstacle_index
from .geography.obstacles import land_raster
from .io.validate import moment_after
from .kernel.cost import evaluate_route
from .kernel.land import empty_land
from .kernel.route import pad_route, padded_size
from .problem import Problem
from .results import RouteCost


def problem_land(problem: Problem):
    """The kernel's land raster of the problem's obstacles (an empty one in open water)."""
    return land_raster(problem) if problem.obstacles else empty_land()


_evaluate64 = jax.jit(evaluate_route, static_argnames=("model", "guess_sweeps"))


def evaluate_exact(
    problem: Problem, route, alpha=None, departure_offset=None, member_weights=None, speeds=None, arrival_hours=None
) -> RouteCost:
    """Exact cost of ``route[(n, 2)]`` as given, in float64, with shapely validation.

    ``speeds[(n - 1,)]``: each leg's speed through the water in knots
    (default: the problem's speed for all). For an ensemble objective, ``S``
    and ``C`` are the combined cost (mean or worst over the members, as the
    problem says) and ``member_S`` each member's. An infeasible route carries
    ``reasons``: sentences saying why.
    """
    route = problem.route_on_turn(np.asarray(route, dtype=np.float64))
    n = route.shape[0]
    speeds = np.full(n - 1, problem.speed) if speeds is None else np.asarray(speeds, np.float64).reshape(n - 1)
    # Padding to a few sizes lets routes of any length share one compile.
    size = padded_size(n)
    padded, _ = pad_route(route, size)
    slots = np.concatenate([speeds, np.full(size - n + 1, speeds[-1] if n > 1 else problem.speed)])
    # Speeds other than the scenario's are priced as given, free or not.
    model = problem.cost_model(exact=True, free_speed=problem.free_speed or bool(np.any(speeds != problem.speed)))
    with jax.enable_x64(True):
        params = problem.cost_params(alpha, departure_offset, np.float64, member_weights, arrival_hours)
        params = jax.tree_util.tree_map(jnp.asarray, params)
        field = problem.kernel_arrays(jnp.float64)
        ev = _evaluate64(jnp.asarray(padded), jnp.int64(n), params, field, model, speeds=jnp.asarray(slots))
        ev = jax.tree_util.tree_map(np.asarray, ev)
    blocked = obstacle_index(problem.obstacles).blocked_legs(route) if problem.obstacles else []
    voyage = _voyage_facts(problem, ev, n, speeds, params, model)
    return RouteCost(
        route=route,
        eta_hours=ev.arrival_hours[:n],
        leg_length_nm=ev.lengths[: n - 1],
        leg_cost=ev.leg_cost[: n - 1],
        S=float(ev.S),
        T=float(ev.T),
        C=float(ev.C),
        length_nm=float(ev.length),
        inside_field=bool(ev.inside),
        clear_of_land=not blocked,
        member_S=np.asarray(ev.member_S, np.float64) if problem.members > 1 else None,
        blocked_legs=blocked,
        headway=bool(ev.headway),
        reasons=infeasibility_reasons(problem, route, ev, blocked) + voyage.pop("reasons"),
        speeds=speeds,
        leg_hours=ev.leg_hours[: n - 1],
        **voyage,
    )


ARRIVAL_TOLERANCE_HOURS = 1e-9  # float64 rounding of a timetable of many legs, not lateness


def _voyage_facts(problem: Problem, ev, n: int, speeds, params, model) -> dict:
    """Energy, fuel and CO2, and whether the route is on time, within the limits and the speed range (with reasons)."""
    facts, reasons = {}, []
    if model.power:
        energy = float(ev.E)
        fuel = problem.ship.sfoc * energy / 1000.0
        facts.update(
            energy_MWh=energy, fuel_t=fuel, co2_t=problem.ship.fuel_factor * fuel, leg_energy_MWh=ev.leg_energy[: n - 1]
        )
    if model.weather_terms:
        facts["pieces"] = {
            "start_hours": ev.piece_start_hours[: n - 1],
            "power_kW": ev.piece_power[: n - 1],
            "water_kn": ev.piece_water[: n - 1],
            "wave_height_m": ev.piece_wave_height[: n - 1],
            "wind_ms": ev.piece_wind[: n - 1],
            "points": ev.piece_points[: n - 1],
        }
    if model.deadline:
        arrival = float(params.voyage.arrival_hours)
        facts["on_time"] = float(ev.T) <= arrival + ARRIVAL_TOLERANCE_HOURS
        if not facts["on_time"]:
            reasons.append(
                f"the route arrives {_moment(problem, float(ev.T))}, after the arrival time "
                f"{_moment(problem, arrival)} ({float(ev.T) - arrival:.2f} h late)"
            )
    if model.limits:
        limit_reasons = _limit_reasons(problem, ev, n, params)
        facts["within_limits"] = not limit_reasons
        reasons += limit_reasons
    if problem.free_speed:
        low, high = problem.speed_range
        outside = np.flatnonzero((speeds < low * (1 - 1e-12)) | (speeds > high * (1 + 1e-12)))
        facts["speeds_in_range"] = not outside.size
        reasons += [
            f"leg {k}: its speed {speeds[k]:.4g} kn is outside ship.speed_range [{low:g}, {high:g}] kn" for k in outside
        ]
    facts["reasons"] = reasons
    return facts


def _moment(problem: Problem, hours: float) -> str:
    """``hours`` after departure, with the date-time when the problem has a departure date."""
    moment = moment_after(problem.departure, hours)
    if moment is None:
        return f"at {hours:.2f} h after departure"
    return f"at {hours:.2f} h after departure ({str(moment.astype('datetime64[m]'))})"


def _limit_reasons(problem: Problem, ev, n: int, params) -> list[str]:
    """One sentence per leg with a piece sampled above a weather limit: the piece, the value and the limit."""
    names = ("x", "y") if problem.geometry == "plane" else ("lon", "lat")
    checks = (
        ("significant wave height", ev.piece_wave_height, float(params.voyage.max_wave_height), "m", "max_wave_height"),
        ("wind speed", ev.piece_wind, float(params.voyage.max_wind), "m/s", "max_wind"),
    )
    reasons = []
    for k in range(n - 1):
        for what, values, limit, units, key in checks:
            above = np.flatnonzero(values[k] > limit)
            if above.size:
                j = int(above[np.argmax(values[k][above])])
                point = ev.piece_points[k, j]
                reasons.append(
                    f"leg {k} (piece {j + 1} of {problem.samples_per_leg}, at {names[0]} {point[0]:.4f}, "
                    f"{names[1]} {point[1]:.4f}, {float(ev.piece_start_hours[k, j]):.2f} h after departure): "
                    f"{what} {float(values[k, j]):.2f} {units} is above limits.{key} = {limit:g} {units}"
                )
    return reasons


def infeasibility_reasons(problem: Problem, route, ev, blocked) -> list[str]:
    """Why a route is infeasible, in words a user can act on (empty when it is feasible)."""
    reasons = []
    n = route.shape[0]
    names = ("x", "y") if problem.geometry == "plane" else ("lon", "lat")
    for k in range(n - 1):
        bad = np.flatnonzero(~ev.piece_inside[k])
        if bad.size:
            j = int(bad[0])
            point, when = ev.piece_points[k, j], float(ev.piece_start_hours[k, j])
            reasons.append(_outside_reason(problem, k, point, when, float(ev.arrival_hours[k + 1]), names))
        slow = np.flatnonzero(~ev.piece_headway[k])
        if slow.size:
            j = int(slow[0])
            point = ev.piece_points[k, j]
            reasons.append(
                f"leg {k} (piece {j + 1} of {problem.samples_per_leg}, at {names[0]} {point[0]:.4f}, {names[1]} "
                f"{point[1]:.4f}): the ship cannot make headway against the current there"
            )
    reasons += [f"leg {k} (waypoint {k} to {k + 1}) meets an obstacle" for k in blocked]
    return reasons


def _outside_reason(problem: Problem, k: int, point, when: float, next_arrival: float, names) -> str:
    """Why leg ``k``'s sample at ``point``, ``when`` hours after departure, has no forecast: which grid ran out (the
    field's waves and wind, or the currents), in space or in time, with that grid's own extent or last step and file."""
    grids = [("the field's extent", "the forecast's last step", problem.field, problem.field_origin)]
    if problem.current is not None:
        grids.append(("the currents' extent", "the currents' last step", problem.current, problem.current_origin))
    sample = f"{names[0]} {point[0]:.4f}, {names[1]} {point[1]:.4f}"
    for extent, last_step, grid, origin in grids:
        x, y = np.asarray(grid.x), np.asarray(grid.y)
        if not (x[0] <= point[0] <= x[-1] and y[0] <= point[1] <= y[-1]):
            return (
                f"leg {k} (waypoint {k} to {k + 1}): the sample at {sample} lies outside {extent} "
                f"({origin + ': ' if origin else ''}{names[0]} {x[0]:g} to {x[-1]:g}, {names[1]} {y[0]:g} to {y[-1]:g})"
            )
        hours = np.asarray(grid.hours, dtype=np.float64) - problem.departure_offset_hours
        if hours.size > 1 and not hours[0] <= when <= hours[-1]:
            return (
                f"leg {k}: the ship reaches it at {when:.2f} h after departure, after {last_step} at "
                f"{hours[-1]:.2f} h{' (' + origin + ')' if origin else ''} (waypoint {k + 1} would be reached at "
                f"{next_arrival:.2f} h)"
            )
    return f"leg {k} (waypoint {k} to {k + 1}): the sample at {sample} has no forecast"


def preference(cost: RouteCost) -> tuple:
    """Sort key of exact costs: feasible routes first, then the lower ``S``."""
    return (not cost.feasible, cost.S)


def best_exact(problem: Problem, routes, speeds=None, **options) -> RouteCost:
    """The best of candidate ``routes`` by exact cost, feasible ones first (``speeds``: one array per route)."""
    speeds = [None] * len(routes) if speeds is None else speeds
    return min((evaluate_exact(problem, r, speeds=s, **options) for r, s in zip(routes, speeds)), key=preference)


def ensemble_summary(problem: Problem, cost: RouteCost) -> dict | None:
    """What an ensemble objective combined, for the result's JSON."""
    if problem.members == 1 or cost.member_S is None:
        return None
    return {
        "mode": problem.ensemble,
        "members": problem.members,
        "weights": [float(w) for w in problem.weights()],
        "member_S": [float(v) for v in cost.member_S],
    }


def evaluate(problem: Problem, route, speeds=None) -> dict:
    """The ``evaluate`` command: cost parts plus ``feasible`` of a route as given (and its legs' speeds)."""
    cost = evaluate_exact(problem, route, speeds=speeds)
    extra = (
        {} if cost.member_S is None else {"ensemble": problem.ensemble, "member_S": [float(v) for v in cost.member_S]}
    )
    return {**cost.cost_dict(), "feasible": cost.feasible, **extra}
