"""Checks of a problem before any array is made: memory, waypoint counts, ends and departure, ill-posedness."""

from __future__ import annotations

import warnings

import numpy as np

from .errors import IllPosedWarning, InfeasibleProblemError
from .geography.visibility import visibility_shortest_path
from .memory import available_memory_bytes
from .problem import Problem

# Measured on CPU (one chain, Q = 4, padded to 2.5 times the route): about 2.6 kB per waypoint per chain.
BYTES_PER_WAYPOINT_CHAIN = 2600


def check_memory(problem: Problem, available: int | None = None) -> None:
    """Refuse, before any array is made, a problem whose chains would not fit in memory.

    The estimate counts every chain (temperatures x replicas x initial
    routes) holding the straight route's waypoints; detours need more, so it
    is a lower bound of what the solve will take.
    """
    needed, _ = waypoints_of(problem, np.stack([problem.start, problem.end]))
    opt = problem.optimiser
    seeds = 1 + (opt.corridors + opt.bypass_families if problem.obstacles else 0)
    chains = opt.temperatures * opt.replicas * seeds
    estimate = float(BYTES_PER_WAYPOINT_CHAIN) * needed * chains
    available = available_memory_bytes() if available is None else available
    if available is None or estimate <= available:
        return
    raise InfeasibleProblemError(
        f"{problem.source}: the route needs {needed:,} waypoints at waypoints.spacing = {problem.spacing:g} nm, and the "
        f"optimiser's {chains} chains would take about {estimate / 1e9:.3g} GB of memory, more than the "
        f"{available / 1e9:.3g} GB available (raise waypoints.spacing, or lower optimiser.temperatures or replicas)"
    )


def waypoints_of(problem: Problem, polyline, spacing: float | None = None) -> tuple[int, float]:
    """Waypoints ``polyline`` needs once split at ``spacing`` (default: the problem's), and its length in nm.

    The split is the one ``kernel.route.densify`` makes.
    """
    line = np.asarray(polyline, dtype=np.float64)
    legs = np.asarray(problem.geometry_object.distance_np(line[:-1], line[1:]), dtype=np.float64)
    pieces = np.maximum(1.0, np.ceil(legs / (spacing or problem.spacing) - 1e-9))
    return int(min(np.sum(pieces), 2.0**62)) + 1, float(np.sum(legs))


# An initial route too long for the capacity at the spacing is split more
# coarsely, up to this many spacings per leg: still below the kernel's split
# limit of 2 L_d, so the annealer takes it as it is. (Seen: at alpha 0.3 on
# the demo, every lattice corridor runs 900 nm through the islands and needs
# 129 waypoints at 10 nm, one more than the capacity of 128; dropping them left
# only the bypass families, and a route 18 % dearer: S 40.47 against 33.14.)
COARSEST_SEED_SPACING = 1.875
SEED_SPACING_STEPS = 8


def seed_spacing(problem: Problem, polyline) -> float | None:
    """The waypoint spacing an initial route is split at: the problem's, coarser if it must, None if it cannot fit.

    The first of ``spacing * (1 + k / 8)``, k = 0 .. 7, at which the route fits
    ``waypoints.capacity``.
    """
    for k in range(SEED_SPACING_STEPS):
        spacing = problem.spacing * (1.0 + k * (COARSEST_SEED_SPACING - 1.0) / (SEED_SPACING_STEPS - 1))
        if waypoints_of(problem, polyline, spacing)[0] <= problem.capacity:
            return spacing
    return None


def routes_within_capacity(problem: Problem, polylines) -> list[int]:
    """Indices of the initial ``polylines`` that fit ``waypoints.capacity`` (:func:`seed_spacing`), before any array is made.

    When none fits (a detour round an obstacle far longer than the straight
    line, such as a wall across the whole sea), the error says how long the
    shortest one is, how many waypoints it needs, and what to change.
    """
    fitting = [i for i, line in enumerate(polylines) if seed_spacing(problem, line) is not None]
    if fitting or not polylines:
        return fitting
    counted = [waypoints_of(problem, line) for line in polylines]
    needed, length = min(counted)
    ratio = length / max(problem.straight_length_nm, 1e-300)
    raise InfeasibleProblemError(
        f"{problem.source}: the shortest way found round the obstacles is {length:,.6g} nm, {ratio:,.3g} times the "
        f"straight line; at waypoints.spacing = {problem.spacing:g} nm it needs {needed:,} waypoints, more than "
        f"waypoints.capacity = {problem.capacity} (raise waypoints.capacity or waypoints.spacing, or check the "
        "obstacles: one may wall the voyage off)"
    )


# The shortest sea route is found on a visibility graph whose coast is
# simplified (conservatively, where it has too many vertices) and whose legs
# are straight in the coordinates: on the demo it came out 1.3 % above the
# exact graph's length, and the finest 1.5 % under it. An arrival is refused
# only when it misses by more than this share, so that no voyage the solver
# could make is refused; nearer misses are reported late by the solve.
SHORTEST_ROUTE_SLACK = 0.03


def shortest_sea_nm(problem: Problem) -> float:
    """The length of the shortest obstacle-free route from start to end, nm (the straight line in open water)."""
    if not problem.obstacles:
        return problem.straight_length_nm
    try:
        _, length = visibility_shortest_path(problem.start, problem.end, problem.obstacles, problem.geometry)
    except Exception:  # noqa: BLE001 - no path, or a graph too large: seeding says so; the straight line still bounds
        return problem.straight_length_nm
    return max(float(length), problem.straight_length_nm)


def fastest_ground_knots(problem: Problem) -> float:
    """The most ground speed the ship can make: its top water speed plus the strongest current anywhere."""
    top = problem.speed_range[1] if problem.free_speed else problem.speed
    if problem.current is None:
        return float(top)
    values = np.asarray(problem.current.values, dtype=np.float64)
    return float(top) + float(np.nanmax(np.hypot(values[..., 0], values[..., 1]), initial=0.0))


def check_arrival(problem: Problem, arrival_hours=None) -> None:
    """Refuse, before solving, an arrival no route can make: the shortest sea route at the top speed is too slow.

    ``arrival_hours`` (default: the problem's) is the latest arrival, or a list
    of them (a study's axis; the earliest is checked). The bound is generous:
    the shortest route round the obstacles (with their clearance, less
    ``SHORTEST_ROUTE_SLACK``), at the top of ``speed_range`` (or ``speed``),
    with the strongest current of the field pushing all the way and no speed
    loss; a voyage refused here has no feasible route at all.
    """
    hours = problem.arrival_hours if arrival_hours is None else arrival_hours
    if hours is None:
        return
    hours = float(np.min(np.asarray(hours, dtype=np.float64)))
    top = fastest_ground_knots(problem)
    length, what = problem.straight_length_nm, "straight line from start to end"
    if hours * top >= length:  # cheap: often clear without the graph
        if not problem.obstacles:
            return
        length, what = shortest_sea_nm(problem), "shortest sea route round the obstacles"
        if hours * top >= length * (1.0 - SHORTEST_ROUTE_SLACK):
            return
    needed = length / hours
    water = "" if problem.current is None else " over the ground (the top water speed plus the strongest current)"
    key = "ship.speed_range's v_max" if problem.free_speed else "speed"
    raise InfeasibleProblemError(
        f"{problem.source}: arrival {hours:g} h after departure cannot be met: the {what} is {length:,.1f} nm, "
        f"which needs {needed:.2f} kn, and the ship makes at most {top:.2f} kn{water} "
        f"(raise {key} or give a later arrival)"
    )


def linear_ill_posed(problem: Problem) -> bool:
    """True when, for the linear model, some leg can have negative cost (docs/model.md, Comfort models)."""
    if problem.comfort_model != "linear" or problem.alpha >= 1.0:
        return False
    values = problem.kernel_field().values
    z = values[..., 0:2] @ problem.Zw
    if values.shape[-1] == 4:
        z = z + values[..., 2:4] @ problem.Zv
    z_max = float(np.max(np.hypot(z[..., 0], z[..., 1])))
    return (1.0 - problem.alpha) * z_max > problem.alpha / problem.speed


def warn_if_ill_posed(problem: Problem) -> list[str]:
    if not linear_ill_posed(problem):
        return []
    message = (
        "linear comfort model: (1-alpha)|z| exceeds alpha/u somewhere, so a leg can cost less than nothing; "
        "in a field with curl the cost may be unbounded below (loops). The result is the best route found, not a proven optimum."
    )
    warnings.warn(message, IllPosedWarning, stacklevel=2)
    return [message]


def check_endpoints(problem: Problem) -> None:
    """Refuse to solve when start or end lies outside the field, or departure outside its times."""
    field = problem.field
    for name, point in (("start", problem.start), ("end", problem.end)):
        x, y = float(point[0]), float(point[1])
        if not (field.x[0] <= x <= field.x[-1] and field.y[0] <= y <= field.y[-1]):
            raise InfeasibleProblemError(
                f"{problem.source}: {name} ({x:g}, {y:g}) lies outside the field's extent "
                f"x in [{field.x[0]:g}, {field.x[-1]:g}], y in [{field.y[0]:g}, {field.y[-1]:g}]"
            )
    hours = problem.departure_offset_hours
    if not field.steady and not (field.hours[0] <= hours <= field.hours[-1]):
        raise InfeasibleProblemError(
            f"{problem.source}: departure lies outside the field's time range "
            f"({hours:g} h on an axis of [{field.hours[0]:g}, {field.hours[-1]:g}] h)"
        )
