"""Laying out a batch: every (initial route x alpha x departure x member weighting) problem as arrays.

:func:`build_batch` enumerates the problems of one compiled batch and pads
their routes; :func:`runtime_for` gathers what stays fixed while the batch
anneals (the static cost model, the device field and land raster, the
device layout); :func:`start_state` builds every chain slot's tempering
state, with the land penalty set per problem from its own cost scale;
:func:`stream_keys` gives each group a PRNG stream that depends on the
problem, not on the layout of the batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .evaluation import problem_land
from .kernel.acceptance import LAND_WEIGHT, LATE_WEIGHT, LIMIT_WEIGHT
from .kernel.cost import CostModel, CostParams
from .kernel.field import Field
from .kernel.moves import Context
from .kernel.route import pad_route
from .kernel.sharding import GroupSharding, usable_devices
from .kernel.tempering import build_chains, init_state
from .problem import Problem


def working_capacity(problem: Problem, counts) -> int:
    """A padded size that leaves room to split, never above the scenario's capacity.

    In open water the optimum may be far longer than the straight initial
    route (beam seas make it tack); with obstacles the seeds are corridors
    and families of about the optimum's length.
    """
    need = max(counts)
    factor = 1.5 if problem.obstacles else 2.5
    room = int(math.ceil(max(factor * need, need + 16) / 16.0) * 16)
    return max(min(problem.capacity, room), need)


# --------------------------------------------------------------------------
# The batch: stages of run_batch


@dataclass
class Batch:
    """The problems of one compiled batch (host arrays): initial route x alpha x departure x member weighting x arrival.

    Problems are ordered route-major:
    ``p = ((route * len(alphas) + a) * len(departures) + d) * len(weightings) + w``
    (an arrival axis, given through ``combos``, varies fastest).
    ``initial[r][c]`` is route ``r``'s polyline for combination ``c``.
    """

    combos: list  # per problem: (route index, alpha, departure offset, weighting index, arrival hours or None)
    params: CostParams  # leading (P,)
    points: np.ndarray  # (P, n, 2)
    counts: np.ndarray  # (P,)
    ids: np.ndarray  # (P,) stream ids
    initial: list  # per route, its unpadded polyline for each (alpha, departure, weighting) combination
    speeds: np.ndarray | None = None  # (P, n) each leg's starting speed through the water (slot k: leg k)

    @property
    def size(self) -> int:
        return len(self.combos)


def build_batch(
    problem: Problem, initial, alphas, departures=None, member_weights=None, problem_ids=None, combos=None
) -> Batch:
    """Enumerate the problems and lay out their routes, starting speeds and cost parameters.

    ``combos`` (optional) lists ``(alpha, departure, weighting index)``
    triples (or with an arrival, hours after departure, as a fourth) to use
    instead of the product of the axes; an alpha of None keeps the problem's
    objective. Each entry of ``initial`` is one polyline for every
    combination, or a list of one per combination (a study seeding each
    problem as it would be alone).
    """
    departures = [problem.departure_offset_hours] if departures is None else list(departures)
    weightings = [problem.weights()] if member_weights is None else [np.asarray(w, np.float64) for w in member_weights]
    if combos is None:
        combos = [(a, d, w) for a in alphas for d in departures for w in range(len(weightings))]
    per_combo = [list(route) if isinstance(route, list) else [route] * len(combos) for route in initial]
    if any(len(routes) != len(combos) for routes in per_combo):
        raise ValueError(f"build_batch: every per-combination route list needs {len(combos)} polylines")
    combos = [(r, *_combination(problem, combo)) for r in range(len(initial)) for combo in combos]
    P = len(combos)
    polylines = [p for routes in per_combo for p in routes]  # route-major, as the problems
    capacity = working_capacity(problem, [p.shape[0] for p in polylines])
    padded = [pad_route(p, capacity) for p in polylines]
    speeds = np.stack([starting_speeds(problem, p, combo[4], capacity) for p, combo in zip(polylines, combos)])
    return Batch(
        combos=combos,
        params=_batch_params(problem, combos, weightings),
        points=np.stack([route for route, _ in padded]),
        counts=np.array([count for _, count in padded], dtype=np.int32),
        ids=np.arange(P) if problem_ids is None else np.asarray(problem_ids),
        initial=per_combo,
        speeds=speeds.astype(np.float32),
    )


def _combination(problem: Problem, combo) -> tuple:
    """``(alpha, departure, weighting, arrival)`` of a combination (the problem's arrival when it gives none)."""
    alpha, departure, weighting = combo[:3]
    arrival = combo[3] if len(combo) > 3 else problem.arrival_hours
    return None if alpha is None else float(alpha), float(departure), weighting, arrival


def _batch_params(problem: Problem, combos: list, weightings: list) -> CostParams:
    """The cost parameters of every problem (leading ``(P,)``, float32)."""
    P = len(combos)
    weights = np.array([problem.objective_weights(a) for _, a, *_ in combos], np.float64)
    comfort = weights[:, 1].astype(np.float32)
    paper = np.array([problem.objective is None or a is not None for _, a, *_ in combos])
    # The paper's 1 - alpha rounded as the kernel rounds it.
    comfort = np.where(paper, np.float32(1.0) - weights[:, 0].astype(np.float32), comfort)
    voyage = None
    if problem.plans_voyage:
        arrivals = [problem.arrival_hours if combo[4] is None else combo[4] for combo in combos]
        one = problem.voyage_params(np.float32)
        voyage = jax.tree_util.tree_map(lambda a: np.full((P,), a, np.float32), one)
        voyage = voyage._replace(
            energy_weight=weights[:, 2].astype(np.float32),
            arrival_hours=np.array([np.inf if a is None else a for a in arrivals], np.float32),
        )
    return CostParams(
        time_weight=weights[:, 0].astype(np.float32),
        comfort_weight=comfort.astype(np.float32),
        speed=np.full((P,), problem.speed, np.float32),
        Zw=np.broadcast_to(problem.Zw.astype(np.float32), (P, 2, 2)),
        Zv=np.broadcast_to(problem.Zv.astype(np.float32), (P, 2, 2)),
        departure_offset=np.array([d for _, _, d, _, _ in combos], np.float32),
        member_weights=None
        if problem.members == 1
        else np.stack([weightings[w] for _, _, _, w, _ in combos]).astype(np.float32),
        land_weight=np.zeros((P,), np.float32),
        ship=_batched_ship(problem, P),
        voyage=voyage,
    )


def _batched_ship(problem: Problem, P: int):
    """The ship's particulars repeated for ``P`` problems (None without a speed-loss model)."""
    ship = problem.ship_particulars(np.float32)
    if ship is None:
        return None
    return type(ship)(*(np.full((P,), np.asarray(v), np.float32) for v in ship))


ARRIVAL_MARGIN = 1.02  # a free-speed route starts a little faster than its arrival needs (speed loss slows it)


def starting_speeds(problem: Problem, polyline, arrival_hours, capacity: int) -> np.ndarray:
    """``(capacity,)`` each leg's speed to start from: the scenario's, or, with free speeds and an arrival
    time, the one constant speed that meets it on this route (within the speed range)."""
    speed = problem.speed
    if problem.free_speed and arrival_hours is not None:
        length = float(np.sum(problem.geometry_object.distance_np(polyline[:-1], polyline[1:])))
        low, high = problem.speed_range
        speed = float(np.clip(ARRIVAL_MARGIN * length / arrival_hours, low, high))
    return np.full((capacity,), speed)


@dataclass
class Runtime:
    """What stays fixed while a batch anneals: the model, the device data, the layout."""

    model: CostModel
    has_land: bool
    field: Field
    land: object
    placement: GroupSharding
    replicas: int
    levels: int
    spacing: float
    free_speed: bool = False  # each leg's speed is a choice: the rounds also move speeds

    def context(self, params: CostParams) -> Context:
        return Context(
            params=self.placement.by_group(params),
            field=self.placement.everywhere(self.field),
            land=self.placement.everywhere(self.land),
        )

    def groups(self, per_problem):
        """A per-problem host array repeated for each replica (group axis first)."""
        return np.repeat(per_problem, self.replicas, axis=0)


def runtime_for(problem: Problem, batch: Batch) -> Runtime:
    opt = problem.optimiser
    land = problem_land(problem)
    return Runtime(
        model=problem.cost_model(),
        has_land=bool(problem.obstacles),
        field=problem.kernel_arrays(jnp.float32),
        land=type(land)(*(jnp.asarray(np.asarray(a, np.float32)) for a in land)),
        placement=GroupSharding(usable_devices(opt.devices, batch.size * opt.replicas)),
        replicas=opt.replicas,
        levels=opt.temperatures,
        spacing=float(problem.spacing),
        free_speed=problem.free_speed,
    )


def _group_params(runtime: Runtime, params: CostParams) -> CostParams:
    return jax.tree_util.tree_map(lambda a: jnp.asarray(runtime.groups(np.asarray(a))), params)


def _chains_from(runtime: Runtime, context: Context, points, counts, speeds=None):
    """Chains of every slot (each group's levels start from its problem's route and speeds)."""
    G, K = points.shape[0] * runtime.replicas, runtime.levels
    capacity = points.shape[-2]
    slot_points = np.broadcast_to(runtime.groups(points)[:, None], (G, K, capacity, 2)).astype(np.float32)
    slot_counts = np.broadcast_to(runtime.groups(counts)[:, None], (G, K)).astype(np.int32)
    slot_points, slot_counts = runtime.placement.by_group((jnp.asarray(slot_points), jnp.asarray(slot_counts)))
    if speeds is not None:
        slot_speeds = np.broadcast_to(runtime.groups(speeds)[:, None], (G, K, capacity)).astype(np.float32)
        speeds = runtime.placement.by_group(jnp.asarray(slot_speeds))
    spacing = np.float32(runtime.spacing)
    return build_chains(slot_points, slot_counts, spacing, context, runtime.model, runtime.has_land, speeds)


class Penalties(NamedTuple):
    """The kernel's penalty weights of every problem (``(P,)``), set from each problem's own cost scale."""

    land: np.ndarray  # per nm of missing provable clearance from land
    late: np.ndarray  # per hour of arrival after the deadline
    limit: np.ndarray  # per nm sailed times the relative excess over a weather limit


def with_penalties(params: CostParams, penalties: Penalties | None) -> CostParams:
    """``params`` carrying ``penalties`` (unchanged for None)."""
    if penalties is None:
        return params
    voyage = params.voyage
    if voyage is not None:
        voyage = voyage._replace(late_weight=penalties.late, limit_weight=penalties.limit)
    return params._replace(land_weight=penalties.land, voyage=voyage)


def start_state(
    problem: Problem, batch: Batch, runtime: Runtime, keys, points=None, counts=None, penalties=None, speeds=None
):
    """The tempering state of every slot; the penalty weights set per problem from its own cost scale.

    Returns ``(state, context, scale, penalties)`` with ``scale[(G,)]`` the groups' cost scales.
    """
    points = batch.points if points is None else points
    counts = batch.counts if counts is None else counts
    speeds = batch.speeds if speeds is None else speeds
    context = runtime.context(_group_params(runtime, with_penalties(batch.params, penalties)))
    chains = _chains_from(runtime, context, points, counts, speeds)
    ev = chains.evaluation
    hours = np.asarray(ev.T)[:, 0]
    time_weight = runtime.groups(batch.params.time_weight)
    comfort_weight = runtime.groups(batch.params.comfort_weight)
    scale = time_weight * hours + comfort_weight * np.abs(np.asarray(ev.leg_comfort)[:, 0]).sum(-1)
    if runtime.model.power:
        scale = scale + runtime.groups(batch.params.voyage.energy_weight) * np.asarray(ev.E)[:, 0]
    scale = np.maximum(scale, 1e-6 * np.maximum(hours, 1e-6))
    if penalties is None and (runtime.has_land or runtime.model.voyage):
        penalties = _penalties(problem, scale.reshape(-1, runtime.replicas)[:, 0], hours, ev, runtime)
        return start_state(problem, batch, runtime, keys, points, counts, penalties, speeds)
    return runtime.placement.by_group(init_state(keys, chains)), context, scale, penalties


def _penalties(problem: Problem, scale, hours, ev, runtime: Runtime) -> Penalties:
    """Each problem's penalty weights from its own cost scale, so that its energy never depends on the batch.

    A nm of missing provable clearance costs ten cost scales per waypoint
    spacing. An hour late costs ten cost scales per hour the initial route
    takes: far above what arriving later could save (an energy that falls as
    the cube of the speed saves about twice its value per relative hour), so
    the kernel's optimum is on time. A nm sailed at a wave height 10 % above
    its limit costs ten cost scales per nm of the route.
    """
    one = lambda a: np.asarray(a).reshape(-1, runtime.replicas)[:, 0]  # noqa: E731 - per problem: its first replica
    length = np.maximum(one(np.asarray(ev.length)[:, 0]), 1e-6)
    return Penalties(
        land=(LAND_WEIGHT * scale / runtime.spacing).astype(np.float32),
        late=(LATE_WEIGHT * scale / np.maximum(one(hours), 1e-6)).astype(np.float32),
        limit=(LIMIT_WEIGHT * scale / length).astype(np.float32),
    )


@jax.jit
def _group_keys(seed, problem_ids, replicas):
    """One key per group from (seed, problem id, replica): independent of the batch's layout."""
    base = jax.random.PRNGKey(seed)
    return jax.vmap(lambda i, r: jax.random.fold_in(jax.random.fold_in(base, i), r))(problem_ids, replicas)


def stream_keys(seed: int, ids, replicas: int, phase: int):
    """PRNG keys of every group for ``phase`` (0 main, 1 refinement: problem ids with the top bit set)."""
    group_ids = np.repeat(np.asarray(ids), replicas).astype(np.uint64)
    if phase:
        group_ids = group_ids | (1 << 31)
    replica_ids = jnp.asarray(np.tile(np.arange(replicas), len(ids)).astype(np.uint32))
    # The seed goes in as a uint32 array: a Python int from 2**31 up does not fit the int32 that jit
    # would make of it; below 2**31 both give the same key.
    return _group_keys(jnp.asarray(np.uint32(seed)), jnp.asarray(group_ids.astype(np.uint32)), replica_ids)
