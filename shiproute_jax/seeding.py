"""Initial routes for the annealing batch (docs/algorithm.md, seeding).

Without obstacles the straight line is the one initial route in a uniform
sea; where the sea varies, sideways *bows* of the straight line join it when
they are cheaper (the optimum may lie far to one side, in a basin tempering
from the straight line does not reach). With obstacles the batch is seeded
from

- a few diverse *corridors* of a time-dependent lattice search over open water
  with the route cost itself (``geography.corridors``): the global search
  that finds which way round the islands is cheapest, and
- the paper's island-bypass *families*, the shortest route of each choice of
  sides (``geography.families``), as the paper prescribes.

A problem whose start and end lie in separate sea areas is refused with a
message that says so; any other problem gets at least one initial route.
"""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InfeasibleProblemError
from .geography.corridors import build_lattice, connect, path_to
from .geography.exact import obstacle_index
from .geography.waypoint_rule import merge_short_legs
from .kernel.lattice_search import edge_geometry, lattice_search
from .kernel.route import densify

CORRIDOR_PENALTY = 0.1
SEARCH_SAMPLES_PER_EDGE = 4


class Seed:
    """A named initial polyline and where it came from ("corridor", "family", "direct", "given")."""

    def __init__(self, name: str, polyline, origin: str):
        self.name, self.polyline, self.origin = name, np.asarray(polyline, dtype=np.float64), origin


def initial_routes(problem, timings: dict | None = None) -> list[Seed]:
    """The initial routes of ``problem`` (each at least two points, start and end exact)."""
    if problem.families:
        return [Seed(name, line, "given") for name, line in problem.families]
    if not problem.obstacles:
        direct = Seed("direct", np.array([problem.start, problem.end]), "direct")
        return [direct] + bow_seeds(problem, direct)
    timings = {} if timings is None else timings
    t0 = time.perf_counter()
    seeds = corridor_seeds(problem, problem.optimiser.corridors)
    timings["corridors"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    seeds += family_seeds(problem, problem.optimiser.bypass_families)
    timings["families"] = time.perf_counter() - t0
    # A bypass may go round land outside the field's box; such a route can
    # never be feasible, and is no evidence that a sea path exists.
    seeds = [seed for seed in seeds if _inside_field(problem, seed.polyline)]
    if not seeds:
        raise InfeasibleProblemError(_no_route_message(problem))
    return _within_capacity(problem, seeds)


def study_initial_routes(problem, pairs, progress: bool = False) -> list[list[Seed]]:
    """Per ``(alpha, departure offset)`` pair of a study, its initial routes: as many for every pair.

    Each pair is seeded as ``solve`` seeds that problem alone: with obstacles,
    the corridors of a lattice search at its own alpha and departure (the
    lattice is built once for all), then the bypass families, which do not
    depend on either and are shared. The best corridors of one end of an axis
    are not those of the other, nor of the middle, where the weather may open
    another channel (seen on the demo's 8 x 16 study: up to 6 % above a solve
    of the problem alone while the study searched only the axes' corners). A
    pair that finds fewer corridors than the most repeats its own (or, with
    none, the families), so that the batch has one shape. Without obstacles,
    or with given families, every pair gets the problem's own routes.
    ``departure offset`` is on the field's time axis, like
    ``problem.departure_offset_hours``.
    """
    if problem.families or not problem.obstacles:
        shared = initial_routes(problem)
        return [list(shared) for _ in pairs]
    search = CorridorSearch(problem)
    families = family_seeds(problem, problem.optimiser.bypass_families)
    families = [seed for seed in families if _inside_field(problem, seed.polyline)]
    own, shared = [], []
    for alpha, departure, *arrival in items_bar(pairs, progress, "corridors", "problem"):
        arrival = arrival[0] if arrival else problem.arrival_hours
        corridors = search.corridors(problem.optimiser.corridors, alpha, float(departure), arrival)
        corridors = [seed for seed in corridors if _inside_field(problem, seed.polyline)]
        fitting = _within_capacity(problem, corridors + families)  # as alone: an error only if none fits
        own.append([seed for seed in fitting if seed.origin == "corridor"])
        shared = [seed for seed in fitting if seed.origin == "family"]  # the same for every pair
    families = shared
    width = max(len(corridors) for corridors in own)
    if width == 0 and not families:
        raise InfeasibleProblemError(_no_route_message(problem))
    return [_cycled(corridors or families, width) + families for corridors in own]


def _cycled(seeds: list[Seed], width: int) -> list[Seed]:
    """``seeds`` repeated in turn to ``width`` of them (the repeats anneal on other random streams)."""
    return [seeds[i % len(seeds)] for i in range(width)] if seeds else []


def items_bar(items: list, progress: bool, desc: str, unit: str):
    """``items``, under a progress bar on stderr when ``progress`` and there are several (a study's stages)."""
    if not progress or len(items) < 2:
        return items
    import sys

    from tqdm.auto import tqdm

    return tqdm(items, desc=desc, unit=unit, file=sys.stderr, leave=False)


def _within_capacity(problem, seeds: list[Seed]) -> list[Seed]:
    """The seeds that fit ``waypoints.capacity``; none fitting (a detour round a wall) is one clear error."""
    from .problem_checks import routes_within_capacity

    return [seeds[i] for i in routes_within_capacity(problem, [seed.polyline for seed in seeds])]


def corridor_seeds(problem, count: int) -> list[Seed]:
    """Up to ``count`` diverse corridors of the lattice search at the problem's objective and departure, cheapest first."""
    if count <= 0:
        return []
    return CorridorSearch(problem).corridors(count, None, problem.departure_offset_hours, problem.arrival_hours)


class CorridorSearch:
    """The open-water lattice of ``problem`` and its time-dependent search, built once for many weightings."""

    def __init__(self, problem):
        self.problem = problem
        max_leg = 2.0 * problem.spacing
        lattice = build_lattice(
            problem,
            problem.land,
            max_leg,
            cell_nm=problem.optimiser.lattice_nm or None,
            min_leg_nm=0.5 * problem.spacing,
        )
        source = connect(lattice, problem.start, problem, max_leg)
        self.target = connect(lattice, problem.end, problem, max_leg)
        self.lattice = lattice
        usable = source >= 0 and self.target >= 0 and source != self.target
        self.search = _lattice_searcher(problem, lattice, source, self.target) if usable else None
        self.width = max(3.0 * lattice.cell_nm, 0.03 * problem.straight_length_nm)

    def corridors(self, count: int, alpha, departure: float, arrival=None) -> list[Seed]:
        """Up to ``count`` diverse corridors at cost weight ``alpha`` and ``departure`` (offset on the field's time axis).

        ``alpha`` None weighs the problem's own objective; ``arrival`` (hours
        after departure, or None) sets the speed the search sails at when the
        speeds are free. Each further corridor comes from the same search with
        a mild penalty on the nodes near those found so far.
        """
        problem, lattice = self.problem, self.lattice
        if count <= 0 or self.search is None:
            return []
        penalty = np.zeros(lattice.points.shape[0], np.float32)
        speed = search_speed(problem, arrival)
        weights, seeds, paths = search_weights(problem, alpha, speed, arrival), [], []
        for _ in range(count):
            parent = None
            while weights and parent is None:
                parent = self.search(weights[0], float(departure), penalty, speed)
                if parent is None:
                    del weights[0]  # the end is unreachable in the forecast's time: weigh time more
            if parent is None:
                break
            nodes = path_to(parent, self.target)
            near = _near_nodes(lattice.points, lattice.points[nodes], self.width, problem)
            if paths and any(np.mean(near[p]) > 0.8 for p in paths):
                penalty[near] += CORRIDOR_PENALTY  # the same corridor again: push harder
                continue
            paths.append(nodes)
            penalty[near] += CORRIDOR_PENALTY
            polyline = np.vstack([problem.start, lattice.points[nodes], problem.end])
            polyline = merge_short_legs(
                polyline, problem.spacing, problem.geometry_object, obstacle_index(problem.obstacles)
            )
            seeds.append(Seed(f"corridor {len(seeds) + 1}", polyline, "corridor"))
        return seeds


SEARCH_LIMIT_NM = 100.0


def _lattice_searcher(problem, lattice, source: int, target: int):
    """``search(weights, departure, penalty, speed)``: the parents of a lattice search, None if the end is unreachable."""
    # Edges are priced with fewer pieces than the route (they are short, and a
    # corridor is refined exactly later): half the search's cost.
    model = dataclasses.replace(
        problem.cost_model(), samples_per_leg=min(problem.samples_per_leg, SEARCH_SAMPLES_PER_EDGE)
    )
    params = jax.tree_util.tree_map(jnp.asarray, problem.cost_params())
    field = problem.kernel_arrays(jnp.float32)
    neighbours = jnp.asarray(lattice.neighbours)
    edges = edge_geometry(jnp.asarray(lattice.points, jnp.float32), neighbours, model)
    # Every edge is at least a lattice step long and (beam comfort) costs at least its hours.
    lengths = np.asarray(edges.length)[lattice.neighbours >= 0]
    shortest = float(lengths.min()) if lengths.size else 0.0

    def search(weights, departure: float, penalty, speed: float):
        time_weight, comfort_weight, energy_weight = weights
        min_edge = time_weight * shortest / speed if problem.comfort_model == "beam" else 0.0
        # A nm above a weather limit (relative excess) costs a hundred nm of the search's own price.
        calm = calm_power_kw(problem, speed) if problem.power is not None else 0.0
        limit_weight = SEARCH_LIMIT_NM * max(time_weight + energy_weight * calm / 1000.0, 1e-6) / speed
        dtype = params.time_weight.dtype
        time_weight = jnp.asarray(time_weight, dtype)
        # The paper's weights as the kernel rounds them: 1 - alpha in float32.
        comfort_weight = jnp.asarray(1.0, dtype) - time_weight if comfort_weight is None else comfort_weight
        weighted = params._replace(
            time_weight=time_weight,
            comfort_weight=jnp.asarray(comfort_weight, dtype),
            departure_offset=jnp.asarray(departure, dtype),
            speed=jnp.asarray(speed, dtype),
        )
        if weighted.voyage is not None:
            voyage = weighted.voyage._replace(
                energy_weight=jnp.asarray(energy_weight, dtype), limit_weight=jnp.asarray(limit_weight, dtype)
            )
            weighted = weighted._replace(voyage=voyage)
        labels = lattice_search(
            edges, neighbours, source, target, jnp.asarray(penalty), np.float32(0.999 * min_edge), weighted, field, model
        )  # fmt: skip
        return np.asarray(labels.parent) if np.isfinite(float(labels.cost[target])) else None

    return search


def search_speed(problem, arrival) -> float:
    """The speed the lattice search sails at: the scenario's, or with free speeds and an arrival time the one
    constant speed that meets it on the straight line (within the speed range)."""
    if not problem.free_speed or arrival is None:
        return float(problem.speed)
    low, high = problem.speed_range
    return float(np.clip(problem.straight_length_nm / arrival, low, high))


def search_weights(problem, alpha, speed: float, arrival) -> list[tuple]:
    """The ``(time, comfort, energy)`` weights the lattice search tries in turn (a comfort of None: ``1 - time``).

    The paper's objective (or a study's alpha): :func:`search_alphas`. Any
    other: the problem's own weights, then time alone. With an arrival time
    and an energy weight, time is priced at what arriving by the deadline
    costs: the search sails at one speed, but a longer route must then be
    sailed faster, and energy grows as the cube of speed, so every extra hour
    at the search's speed costs about twice the energy an hour takes (the
    speeds themselves are chosen later, by the annealing and the finish).
    """
    if problem.objective is None or alpha is not None:
        return [(a, None, 0.0) for a in search_alphas(problem.alpha if alpha is None else alpha)]
    time_weight, comfort_weight, energy_weight = problem.objective_weights()
    if arrival is not None and problem.power is not None and energy_weight > 0:
        time_weight += 2.0 * energy_weight * calm_power_kw(problem, speed) / 1000.0
    return [(time_weight, comfort_weight, energy_weight), (1.0, 0.0, 0.0)]


def calm_power_kw(problem, speed_knots: float) -> float:
    """The ship's power in calm sea and air at ``speed_knots`` (its power model's first term)."""
    from .kernel.power import MS_PER_KNOT

    return float(problem.power.K_h * (speed_knots * MS_PER_KNOT) ** 3)


SEARCH_ALPHA_STEPS = 2  # weights halfway to time alone before time alone


def search_alphas(alpha: float) -> list[float]:
    """The cost weights the lattice search tries in turn: the problem's, twice halfway to 1, then 1 (time alone).

    The search keeps one label (the cheapest) per node, as time-dependent
    label-setting searches do. Where comfort weighs much more than time, the
    cheapest way to a node can be a slow detour from which every way on leaves
    the forecast's time range, so the end is never reached (seen on the demo
    with its 72 h forecast at alpha 0.2: no corridor). Weighing time more keeps
    the labels early; at alpha 1 the cheapest label is the earliest arrival,
    which one label per node finds exactly where leaving later never arrives
    earlier, so a corridor is found whenever any way fits the forecast. The
    annealer then optimises the corridors at the problem's own alpha.
    """
    alphas = [float(alpha)]
    for _ in range(SEARCH_ALPHA_STEPS):
        if alphas[-1] < 1.0:
            alphas.append(0.5 * (1.0 + alphas[-1]))
    return alphas + ([1.0] if alphas[-1] < 1.0 else [])


BOW_DEPTHS = (0.25, 0.5, 0.75)  # peak sideways offset, in straight-line lengths
BOW_VERTICES = 17
BOWS_KEPT = 1


def bow_seeds(problem, direct: Seed) -> list[Seed]:
    """Up to ``BOWS_KEPT`` sideways bows of the straight line that cost less than it; none in a uniform sea.

    Each bow is the straight line offset sideways by ``depth * L sin(pi s)``
    (``s`` in [0, 1] along it, ``L`` its length), to either side, for each
    of ``BOW_DEPTHS``. In a uniform sea none is tried: there the straight
    line anneals to the closed-form optima (docs/model.md). The bows inside the field are priced exactly; the cheapest
    that beats the straight line is kept. On the four-vortex Zermelo case
    the straight line alone anneals to 9.09 h; with the bow north, 8.93 h
    (best known 8.95).
    """
    if not _sea_varies(problem.kernel_field()):
        return []
    from .evaluation import evaluate_exact

    ends = problem.route_on_turn(np.array([problem.start, problem.end]))
    bows = [
        Seed(f"bow {side * depth:+g}", _bow(problem, ends, side * depth), "bow")
        for depth in BOW_DEPTHS
        for side in (1.0, -1.0)
    ]
    from .problem_checks import seed_spacing

    bows = [bow for bow in bows if _inside_field(problem, bow.polyline)]
    bows = [bow for bow in bows if seed_spacing(problem, bow.polyline) is not None]
    if not bows:
        return []
    line = densified(problem, [direct] + bows)
    costs = [evaluate_exact(problem, route) for route in line]
    best = [i for i in np.argsort([cost.S for cost in costs[1:]]) if costs[i + 1].feasible]
    return [bows[i] for i in best[:BOWS_KEPT] if costs[i + 1].S < costs[0].S or not costs[0].feasible]


def _sea_varies(field) -> bool:
    """Whether any channel of the field (or of its currents) takes more than one value."""
    values = np.asarray(field.values)
    flat = values.reshape(-1, values.shape[-1])
    if np.any(flat.max(axis=0) > flat.min(axis=0)):
        return True
    return field.current is not None and _sea_varies(field.current)


def _bow(problem, ends: np.ndarray, depth: float) -> np.ndarray:
    """The straight line from ``ends[0]`` to ``ends[1]`` bowed ``depth`` lengths to its left (right if negative)."""
    scale = np.ones(2)
    if problem.geometry == "sphere":  # a local frame in nm, good enough for a seed
        scale = np.array([60.0 * np.cos(np.radians(float(np.mean(ends[:, 1])))), 60.0])
    a, b = ends[0] * scale, ends[1] * scale
    along = b - a
    left = np.array([-along[1], along[0]])
    s = np.linspace(0.0, 1.0, BOW_VERTICES)[:, None]
    points = a + s * along + depth * np.sin(np.pi * s) * left
    points = points / scale
    points[0], points[-1] = ends[0], ends[1]
    return points


def _near_nodes(points, path_points, width_nm: float, problem) -> np.ndarray:
    """``(N,)`` True for lattice nodes within ``width_nm`` of the path's nodes."""
    from scipy.spatial import cKDTree

    scale = np.array([1.0, 1.0])
    if problem.geometry == "sphere":
        scale = np.array([60.0 * np.cos(np.radians(float(np.mean(path_points[:, 1])))), 60.0])
    tree = cKDTree(path_points * scale)
    distance, _ = tree.query(points * scale, distance_upper_bound=width_nm)
    return np.isfinite(distance)


def family_seeds(problem, count: int) -> list[Seed]:
    """The shortest route of each of the best ``count`` island-bypass families (none if planning fails)."""
    if count <= 0:
        return []
    from .geography.families import bypass_families
    from .geography.obstacles import covering_obstacles

    index = obstacle_index(problem.obstacles)
    try:
        planning = problem.replace(obstacles=covering_obstacles(problem))
        families = bypass_families(planning, max_families=count)
    except Exception:  # noqa: BLE001 - the families are extra seeds; the corridors stand without them
        return []
    return [Seed(name, line, "family") for name, line in families if not index.blocked_legs(line)]


def densified(problem, seeds: list[Seed]) -> list[np.ndarray]:
    """Each seed's polyline with legs at most the waypoint spacing (the kernel's initial routes).

    A seed too long for ``waypoints.capacity`` at the spacing is split more
    coarsely (``problem_checks.seed_spacing``); seeds that fit at no spacing were
    dropped before (``_within_capacity``).
    """
    return [densify_polyline(problem, seed.polyline) for seed in seeds]


def densify_polyline(problem, polyline) -> np.ndarray:
    """One initial polyline split at its :func:`~shiproute_jax.problem_checks.seed_spacing` (the problem's if it cannot fit)."""
    from .problem_checks import seed_spacing

    spacing = seed_spacing(problem, polyline) or problem.spacing
    return densify(polyline, spacing, problem.geometry_object)


def _inside_field(problem, polyline) -> bool:
    """Every vertex (hence, the box being convex, every leg) inside the field's extent."""
    from .io.field_loading import within_axis

    points = np.asarray(polyline, dtype=np.float64)
    return within_axis(problem.field.x, points[:, 0]) and within_axis(problem.field.y, points[:, 1])


def _no_route_message(problem) -> str:
    from .geography.connectivity import same_sea_area

    where = f"{problem.source}: "
    start, end = tuple(float(v) for v in problem.start), tuple(float(v) for v in problem.end)
    if not same_sea_area(problem):
        return (
            f"{where}no sea path from start {start} to end {end}: they lie in separate bodies of water "
            f"(a lake, an enclosed basin, or water cut off inside the field's extent)"
        )
    return f"{where}no obstacle-free initial route from start {start} to end {end} was found"
