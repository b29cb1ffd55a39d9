"""Solve and evaluate: the host-side pipeline around the compiled kernels (docs/algorithm.md).

:func:`solve` reads as its stages: check the problem, seed the batch
(``seeding``), anneal every (initial route x cost parameters) problem at once
(:func:`run_batch`: a main phase, then a refinement phase with every leg held
to ``2 L_d``, then an L-BFGS polish), and finish on the host: apply the
waypoint rule with the exact obstacle test, evaluate every candidate exactly
in float64, validate it against the obstacles with shapely, and keep the best.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import jax
import jax.numpy as jnp
import numpy as np

from .errors import InfeasibleProblemError
from .kernel.cost import CostModel, CostParams, evaluate_route
from .kernel.field import Field
from .kernel.land import empty_land
from .kernel.moves import Context
from .kernel.polish import polish_routes
from .kernel.route import pad_route, split_long, straight_route
from .kernel.sharding import GroupSharding, usable_devices
from .kernel.tempering import (
    AdaptSettings,
    Ladder,
    Schedule,
    adapt,
    build_chains,
    converged,
    freeze_ladder,
    global_barrier,
    init_ladder,
    init_state,
    replace_chains,
    stalled,
    tempering_round,
)
from .lanes import Lanes, compile_estimate
from .problem import Problem, warn_if_ill_posed
from .process_limits import release_compiled_code_if_needed

FINISH_CANDIDATES = 3  # routes (best first, from distinct seeds) polished against the exact coast
FINISH_WITHIN = 1.03  # ... if within 3 % of the best
# With per-problem budgets, a problem converges once its best has stalled for
# this many rounds (at most the optimiser's patience): later main-phase gains
# are ~1e-5 relative, which the refinement and polish that follow make anyway.
BUDGET_PATIENCE = 2
LAND_WEIGHT = 10.0  # energy per nm of missing provable clearance, in cost scales per waypoint spacing


@dataclass
class Diagnostics:
    """What the tempering did, round by round (arrays are NumPy).

    best_energy: ``(rounds + 1, P)`` best kernel energy (S plus the land
      penalty) per problem after each round of the main phase.
    best_S: ``(rounds + refine_rounds + 2, P)`` the cost S of the best route
      that is provably clear of land, per problem, after each round of both
      phases, never rising (inf until there is one).
    refine_energy: ``(refine_rounds + 1, P)`` best energy in the refinement
      phase, which restarts from the best routes split to 2 L_d and holds every
      leg to 2 L_d, so its energies are those of reportable routes.
    acceptance, bump_acceptance: ``(rounds + refine_rounds, K)`` per temperature level (level 0 coldest).
    swap_acceptance: ``(rounds + refine_rounds, K-1)`` between neighbouring levels.
    temperatures: ``(rounds + refine_rounds + 1, K)`` the ladder of problem 0, relative to its scale.
    round_trips: total cold-hot-cold round trips over all chains.
    barrier: Lambda, the summed swap rejection of the last round (about
      ``2 Lambda + 1`` levels suit the problem).
    """

    best_energy: np.ndarray
    acceptance: np.ndarray
    bump_acceptance: np.ndarray
    swap_acceptance: np.ndarray
    temperatures: np.ndarray
    round_trips: int
    barrier: float
    proposals: int
    exact_evaluations: int
    compile_seconds: float
    kernel_seconds: float
    refine_energy: np.ndarray | None = None
    best_S: np.ndarray | None = None
    stage_seconds: dict = dataclass_field(default_factory=dict)
    converged: bool | None = None  # judged by ``assess_convergence`` after a solve (None: not judged)
    convergence_notes: list = dataclass_field(default_factory=list)
    loops: dict | None = None  # what ``straightening.remove_loops`` found and did (None: not run)
    lanes: list = dataclass_field(default_factory=list)  # problems each main-phase round ran (compaction)

    def summary(self) -> dict:
        return {
            "converged": self.converged,
            "convergence_notes": list(self.convergence_notes),
            "loops": dict(self.loops) if self.loops is not None else None,
            "round_trips": int(self.round_trips),
            "barrier": round(float(self.barrier), 4),
            "final_acceptance": [round(float(a), 3) for a in self.acceptance[-1]] if len(self.acceptance) else [],
            "final_swap_acceptance": [round(float(a), 3) for a in self.swap_acceptance[-1]]
            if len(self.swap_acceptance)
            else [],
            "proposals": int(self.proposals),
            "exact_evaluations": int(self.exact_evaluations),
            "compile_seconds": round(self.compile_seconds, 3),
            "kernel_seconds": round(self.kernel_seconds, 3),
            "stage_seconds": {k: round(float(v), 3) for k, v in self.stage_seconds.items()},
        }


@dataclass
class RouteCost:
    """Exact float64 evaluation of one unpadded route."""

    route: np.ndarray
    eta_hours: np.ndarray
    leg_length_nm: np.ndarray
    leg_cost: np.ndarray
    S: float
    T: float
    C: float
    length_nm: float
    inside_field: bool
    clear_of_land: bool
    member_S: np.ndarray | None = None  # (M,) the route's cost in each ensemble member, when the cost combines members
    blocked_legs: list = dataclass_field(default_factory=list)
    headway: bool = True  # the ship makes headway on every piece (currents)
    reasons: list = dataclass_field(default_factory=list)  # why it is infeasible, when it is

    @property
    def feasible(self) -> bool:
        return bool(self.inside_field and self.clear_of_land and self.headway)

    def cost_dict(self) -> dict:
        return {"S": self.S, "T": self.T, "C": self.C, "length_nm": self.length_nm}


@dataclass
class Result:
    """The outcome of :func:`solve` (see docs/cli.md for its JSON form)."""

    route: np.ndarray
    eta_hours: np.ndarray
    cost: dict
    feasible: bool
    initial_routes: int
    evaluations: int
    wall_seconds: float
    seed: int
    leg_length_nm: np.ndarray
    leg_cost: np.ndarray
    families: list
    best_family: str
    diagnostics: Diagnostics
    initial_polylines: list
    warnings: list = dataclass_field(default_factory=list)
    snapped: list = dataclass_field(default_factory=list)
    alpha: float = 0.5
    ensemble: dict | None = None  # {"mode", "members", "weights", "member_S"} when the cost combines ensemble members
    reasons: list = dataclass_field(default_factory=list)  # why the route is infeasible (empty when feasible)

    def to_json(self) -> dict:
        return {
            "route": self.route.tolist(),
            "eta_hours": self.eta_hours.tolist(),
            "cost": {k: float(v) for k, v in self.cost.items()},
            "feasible": bool(self.feasible),
            "initial_routes": int(self.initial_routes),
            "evaluations": int(self.evaluations),
            "wall_seconds": float(self.wall_seconds),
            "seed": int(self.seed),
            "alpha": float(self.alpha),
            "best_family": self.best_family,
            "families": self.families,
            "snapped": self.snapped,
            "warnings": self.warnings,
            "diagnostics": self.diagnostics.summary(),
            **({"ensemble": self.ensemble} if self.ensemble is not None else {}),
            **({} if self.feasible else {"reasons": list(self.reasons) or ["no feasible route was found"]}),
        }


# --------------------------------------------------------------------------
# Exact evaluation


def problem_land(problem: Problem):
    from .geography.obstacles import land_raster

    return land_raster(problem) if problem.obstacles else empty_land()


_evaluate64 = jax.jit(evaluate_route, static_argnames=("model",))


def evaluate_exact(problem: Problem, route, alpha=None, departure_offset=None, member_weights=None) -> RouteCost:
    """Exact cost of ``route[(n, 2)]`` as given, in float64, with shapely validation.

    For an ensemble objective, ``S`` and ``C`` are the combined cost (mean or
    worst over the members, as the problem says) and ``member_S`` each member's.
    An infeasible route carries ``reasons``: sentences saying why.
    """
    from .finishing import padded_size
    from .geography.exact import obstacle_index

    route = problem.route_on_turn(np.asarray(route, dtype=np.float64))
    n = route.shape[0]
    # Padding to a few sizes lets routes of any length share one compile.
    padded, _ = pad_route(route, padded_size(n))
    model = problem.cost_model(exact=True)
    with jax.enable_x64(True):
        params = jax.tree_util.tree_map(
            jnp.asarray, problem.cost_params(alpha, departure_offset, np.float64, member_weights)
        )
        ev = _evaluate64(jnp.asarray(padded), jnp.int64(n), params, problem.kernel_arrays(jnp.float64), model)
        ev = jax.tree_util.tree_map(np.asarray, ev)
    blocked = obstacle_index(problem.obstacles).blocked_legs(route) if problem.obstacles else []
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
        reasons=infeasibility_reasons(problem, route, ev, blocked),
    )


def infeasibility_reasons(problem: Problem, route, ev, blocked) -> list[str]:
    """Why a route is infeasible, in words a user can act on (empty when it is feasible)."""
    reasons = []
    n = route.shape[0]
    field = problem.field
    hours_axis = field.hours - problem.departure_offset_hours
    last_hour = float(hours_axis[-1])
    names = ("x", "y") if problem.geometry == "plane" else ("lon", "lat")
    for k in range(n - 1):
        bad = np.flatnonzero(~ev.piece_inside[k])
        if bad.size:
            j = int(bad[0])
            point, when = ev.piece_points[k, j], float(ev.piece_start_hours[k, j])
            outside = not (field.x[0] <= point[0] <= field.x[-1] and field.y[0] <= point[1] <= field.y[-1])
            if outside or field.steady:
                reasons.append(
                    f"leg {k} (waypoint {k} to {k + 1}): the sample at {names[0]} {point[0]:.4f}, {names[1]} "
                    f"{point[1]:.4f} lies outside the field's extent"
                )
            else:
                reasons.append(
                    f"leg {k}: the ship reaches it at {when:.2f} h after departure, after the forecast's last "
                    f"step at {last_hour:.2f} h (waypoint {k + 1} would be reached at {float(ev.arrival_hours[k + 1]):.2f} h)"
                )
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


def preference(cost: RouteCost) -> tuple:
    """Sort key of exact costs: feasible routes first, then the lower ``S``."""
    return (not cost.feasible, cost.S)


def best_exact(problem: Problem, routes, **options) -> RouteCost:
    """The best of candidate ``routes`` by exact cost, feasible ones first."""
    return min((evaluate_exact(problem, route, **options) for route in routes), key=preference)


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


def default_families(problem: Problem) -> list[tuple[str, np.ndarray]]:
    """Named initial polylines (see ``seeding.initial_routes``)."""
    from .seeding import initial_routes

    return [(seed.name, seed.polyline) for seed in initial_routes(problem)]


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
    """The problems of one compiled batch (host arrays): initial route x alpha x departure x member weighting.

    Problems are ordered route-major:
    ``p = ((route * len(alphas) + a) * len(departures) + d) * len(weightings) + w``.
    ``initial[r][c]`` is route ``r``'s polyline for combination ``c``.
    """

    combos: list  # per problem: (route index, alpha, departure offset, weighting index)
    params: CostParams  # leading (P,)
    points: np.ndarray  # (P, n, 2)
    counts: np.ndarray  # (P,)
    ids: np.ndarray  # (P,) stream ids
    initial: list  # per route, its unpadded polyline for each (alpha, departure, weighting) combination

    @property
    def size(self) -> int:
        return len(self.combos)


def build_batch(
    problem: Problem, initial, alphas, departures=None, member_weights=None, problem_ids=None, combos=None
) -> Batch:
    """Enumerate the problems and lay out their routes and cost parameters.

    ``combos`` (optional) lists ``(alpha, departure, weighting index)``
    triples to use instead of the product of the three axes. Each entry of
    ``initial`` is one polyline for every combination, or a list of one per
    combination (a study seeding each problem as it would be alone).
    """
    departures = [problem.departure_offset_hours] if departures is None else list(departures)
    weightings = [problem.weights()] if member_weights is None else [np.asarray(w, np.float64) for w in member_weights]
    if combos is None:
        combos = [(a, d, w) for a in alphas for d in departures for w in range(len(weightings))]
    per_combo = [list(route) if isinstance(route, list) else [route] * len(combos) for route in initial]
    if any(len(routes) != len(combos) for routes in per_combo):
        raise ValueError(f"build_batch: every per-combination route list needs {len(combos)} polylines")
    combos = [(r, float(a), float(d), w) for r in range(len(initial)) for a, d, w in combos]
    P = len(combos)
    capacity = working_capacity(problem, [p.shape[0] for routes in per_combo for p in routes])
    padded = [pad_route(p, capacity) for routes in per_combo for p in routes]  # route-major, as the problems
    params = CostParams(
        alpha=np.array([a for _, a, _, _ in combos], np.float32),
        speed=np.full((P,), problem.speed, np.float32),
        Zw=np.broadcast_to(problem.Zw.astype(np.float32), (P, 2, 2)),
        Zv=np.broadcast_to(problem.Zv.astype(np.float32), (P, 2, 2)),
        departure_offset=np.array([d for _, _, d, _ in combos], np.float32),
        member_weights=None
        if problem.members == 1
        else np.stack([weightings[w] for *_, w in combos]).astype(np.float32),
        land_weight=np.zeros((P,), np.float32),
        ship=_batched_ship(problem, P),
    )
    return Batch(
        combos=combos,
        params=params,
        points=np.stack([route for route, _ in padded]),
        counts=np.array([count for _, count in padded], dtype=np.int32),
        ids=np.arange(P) if problem_ids is None else np.asarray(problem_ids),
        initial=per_combo,
    )


def _batched_ship(problem: Problem, P: int):
    """The ship's particulars repeated for ``P`` problems (None without a speed-loss model)."""
    ship = problem.ship_particulars(np.float32)
    if ship is None:
        return None
    return type(ship)(*(np.full((P,), np.asarray(v), np.float32) for v in ship))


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
    )


def _group_params(runtime: Runtime, params: CostParams) -> CostParams:
    return jax.tree_util.tree_map(lambda a: jnp.asarray(runtime.groups(np.asarray(a))), params)


def _chains_from(runtime: Runtime, context: Context, points, counts):
    """Chains of every slot (each group's levels start from its problem's route)."""
    G, K = points.shape[0] * runtime.replicas, runtime.levels
    capacity = points.shape[-2]
    slot_points = np.broadcast_to(runtime.groups(points)[:, None], (G, K, capacity, 2)).astype(np.float32)
    slot_counts = np.broadcast_to(runtime.groups(counts)[:, None], (G, K)).astype(np.int32)
    slot_points, slot_counts = runtime.placement.by_group((jnp.asarray(slot_points), jnp.asarray(slot_counts)))
    return build_chains(slot_points, slot_counts, np.float32(runtime.spacing), context, runtime.model, runtime.has_land)


def start_state(problem: Problem, batch: Batch, runtime: Runtime, keys, points=None, counts=None, weights=None):
    """The tempering state of every slot; the land weight set per problem from its own cost scale.

    Returns ``(state, context, scale)`` with ``scale[(G,)]`` the groups' cost scales.
    """
    points = batch.points if points is None else points
    counts = batch.counts if counts is None else counts
    params = batch.params if weights is None else batch.params._replace(land_weight=weights)
    context = runtime.context(_group_params(runtime, params))
    chains = _chains_from(runtime, context, points, counts)
    ev = chains.evaluation
    hours = np.asarray(ev.T)[:, 0]
    alpha = runtime.groups(batch.params.alpha)
    scale = alpha * hours + (1 - alpha) * np.abs(np.asarray(ev.leg_comfort)[:, 0]).sum(-1)
    scale = np.maximum(scale, 1e-6 * np.maximum(hours, 1e-6))
    if runtime.has_land and weights is None:
        # A nm of missing provable clearance costs ten of the problem's own cost
        # scales per waypoint spacing: per problem, so that a problem's energy
        # never depends on what else shares the batch.
        weights = (LAND_WEIGHT * scale.reshape(-1, runtime.replicas)[:, 0] / runtime.spacing).astype(np.float32)
        return start_state(problem, batch, runtime, keys, points, counts, weights)
    return runtime.placement.by_group(init_state(keys, chains)), context, scale


@dataclass
class PhaseLog:
    """Per-round records of one phase (lists of NumPy arrays), and its counters."""

    best_energy: list = dataclass_field(default_factory=list)
    best_S: list = dataclass_field(default_factory=list)
    acceptance: list = dataclass_field(default_factory=list)
    bump_acceptance: list = dataclass_field(default_factory=list)
    swap_acceptance: list = dataclass_field(default_factory=list)
    temperatures: list = dataclass_field(default_factory=list)
    proposals: int = 0
    evaluations: int = 0
    first_round_seconds: float = 0.0
    seconds: float = 0.0
    problem_proposals: np.ndarray | None = None  # (P,) waypoint proposals made by each problem's chains
    converged_round: np.ndarray | None = None  # (P,) the round after which each problem froze (-1: never)
    lanes: list = dataclass_field(default_factory=list)  # problems each round ran (fewer once compacted)

    def count(self, stats, P: int) -> None:
        """Add a round's proposals and evaluations, in total and per problem."""
        self.proposals += int(stats.proposals)
        self.evaluations += int(stats.evaluations)
        per_problem = stats.move_proposed.sum(-1).reshape(P, -1).sum(-1).astype(np.int64)
        self.problem_proposals = per_problem if self.problem_proposals is None else self.problem_proposals + per_problem

    def observe(self, state, P: int) -> None:
        energy = np.asarray(state.best_energy).reshape(P, -1)
        clear_S = np.where(np.asarray(state.best_clear), np.asarray(state.best_S), np.inf).reshape(P, -1)
        self.best_energy.append(energy.min(-1))
        previous = self.best_S[-1] if self.best_S else np.full(P, np.inf)
        self.best_S.append(np.minimum(previous, clear_S.min(-1)))


class Progress:
    """A progress bar over rounds that shows the best cost S so far (never rising)."""

    def __init__(self, total: int, enabled: bool):
        self.best = math.inf
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(
                total=total, desc="annealing", unit="round", file=sys.stderr, delay=2.0, mininterval=0.5, leave=False
            )

    def update(self, best_S) -> None:
        self.best = min(self.best, float(np.min(best_S)))
        if self.bar is not None:
            self.bar.update(1)
            if math.isfinite(self.best):
                self.bar.set_postfix_str(f"best S={self.best:.5g}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _schedule(
    runtime: Runtime, ladder: Ladder, opt, max_leg_nm: float, min_leg_nm: float = 0.0, active=None
) -> Schedule:
    put = lambda a: runtime.placement.by_group(jnp.asarray(np.asarray(a, np.float32)))  # noqa: E731
    return Schedule(
        temperature=put(ladder.temperature),
        step_nm=put(ladder.step_nm),
        bump_nm=put(ladder.bump_nm),
        guided_fraction=np.float32(opt.guided_fraction),
        bump_fraction=np.float32(opt.bump_fraction),
        max_leg_nm=np.float32(max_leg_nm),
        min_leg_nm=np.float32(min_leg_nm),
        active=None if active is None else runtime.placement.by_group(jnp.asarray(runtime.groups(active))),
    )


@dataclass(frozen=True)
class PhasePlan:
    """How one phase runs: its budget, its leg limits, when to re-adapt waypoints and when to stop.

    ``patience``: the phase stops once every problem's best has stalled
    (``kernel.tempering.stalled``); with ``budgets`` each problem stops on its
    own once it has converged (``kernel.tempering.converged`` over
    ``min(patience, BUDGET_PATIENCE)`` rounds): its chains and ladder freeze,
    its proposals stop counting, and the phase ends when every problem has.
    Frozen chains would still occupy their vmapped lanes; ``compaction``
    ("auto", "always", "never") drops them from the batch in eighths
    (:mod:`shiproute_jax.lanes`), so the rounds get cheaper as problems converge.
    """

    rounds: int
    max_leg_nm: float
    min_leg_nm: float = 0.0
    readapt_every: int = 0
    patience: int = 0
    budgets: bool = False
    compaction: str = "auto"  # with budgets: drop frozen problems' lanes (see shiproute_jax.lanes)


def run_phase(
    state, ladder: Ladder, context: Context, runtime: Runtime, opt, plan: PhasePlan, progress: Progress, log: PhaseLog
):
    """``plan.rounds`` compiled rounds, each followed by the host-side :func:`~kernel.tempering.adapt`.

    Every ``plan.readapt_every`` rounds the paper's split/merge rule is
    applied to every chain; sweeps never shorten a leg below
    ``plan.min_leg_nm``. See :class:`PhasePlan` for when it stops.
    """
    P = state.best_energy.shape[0] // runtime.replicas
    settings = AdaptSettings(runtime.replicas, runtime.spacing, opt.cooling, opt.adapt_ladder, opt.t_hot / opt.t_cold)
    log.observe(state, P)
    log.converged_round = np.full(P, -1, np.int32)
    active = np.ones(P, bool) if plan.budgets else None
    lanes = Lanes(P, runtime.replicas, plan.compaction, runtime.placement.count)
    for round_index in range(plan.rounds):
        schedule = _schedule(
            runtime, lanes.ladder(ladder), opt, plan.max_leg_nm, plan.min_leg_nm, lanes.problems_of(active)
        )
        live, stats, seconds = _timed_round(
            lanes.gather(state), schedule, lanes.context(context), opt.kernel(), runtime, log, round_index == 0
        )
        state, stats = lanes.scatter(state, live), lanes.full_stats(stats)
        log.count(stats, P)
        log.lanes.append(lanes.size)
        adapted = adapt(ladder, stats, settings)
        ladder = adapted if active is None else freeze_ladder(adapted, ladder, runtime.groups(active))
        _record_round(log, stats, ladder, runtime.replicas)
        if plan.readapt_every and (round_index + 1) % plan.readapt_every == 0 and round_index + 1 < plan.rounds:
            state = _readapt(state, context, runtime)
        log.observe(state, P)
        progress.update(log.best_S[-1])
        if active is not None:
            active = _still_active(log, state, active, plan, round_index + 1)
            compile_seconds = compile_estimate(log.first_round_seconds, seconds)
            lanes = lanes.narrowed(active, plan.rounds - round_index - 1, seconds, compile_seconds)
        if stalled(log.best_energy, plan.patience, plan.rounds // 3) or (active is not None and not active.any()):
            break
    return state, ladder


def _timed_round(state, schedule, context, kernel, runtime: Runtime, log: PhaseLog, first: bool):
    """One compiled round, its statistics as NumPy; the first round's time (compilation) is kept apart."""
    started = time.perf_counter()
    state, stats = tempering_round(state, schedule, context, kernel, runtime.model, runtime.has_land)
    stats = jax.tree_util.tree_map(np.asarray, stats)
    elapsed = time.perf_counter() - started
    if first:
        log.first_round_seconds = elapsed
    else:
        log.seconds += elapsed
    return state, stats, elapsed


def _readapt(state, context: Context, runtime: Runtime):
    """Every chain under the paper's split/merge rule, each slot keeping its best route."""
    chains = build_chains(
        state.chains.points, state.chains.count, np.float32(runtime.spacing), context, runtime.model, runtime.has_land
    )
    return replace_chains(state, chains)


def _still_active(log: PhaseLog, state, active, plan: PhasePlan, rounds_run: int):
    """``active`` less the problems that converged this round (their round is logged)."""
    P = active.shape[0]
    replica_best = np.asarray(state.best_energy).reshape(P, -1, state.best_energy.shape[-1]).min(-1)
    patience = min(plan.patience, BUDGET_PATIENCE)
    done = converged(log.best_energy, replica_best, patience, plan.rounds // 3) & active
    log.converged_round[done] = rounds_run
    return active & ~done


def _record_round(log: PhaseLog, stats, ladder: Ladder, replicas: int) -> None:
    move = stats.move_accepted.sum(0) / np.maximum(stats.move_proposed.sum(0), 1)
    bump = stats.bump_accepted.sum(0) / np.maximum(stats.bump_proposed.sum(0), 1)
    rejection = stats.swap_rejection.sum(0) / np.maximum(stats.swap_attempts.sum(0), 1)
    log.acceptance.append(move)
    log.bump_acceptance.append(bump)
    log.swap_acceptance.append(1.0 - rejection)
    log.temperatures.append(ladder.relative[0].copy())


def best_routes(state, P: int, spacing: float, model):
    """Per problem, the best route over its chains, split to 2 L_d, with its kernel energy."""
    capacity = state.best_points.shape[-2]
    best_energy = np.asarray(state.best_energy).reshape(P, -1)
    pick = best_energy.argmin(-1)
    points = np.asarray(state.best_points).reshape(P, -1, capacity, 2)[np.arange(P), pick]
    counts = np.asarray(state.best_count).reshape(P, -1)[np.arange(P), pick]
    points, counts = _split_routes(
        jnp.asarray(points.astype(np.float32)), jnp.asarray(counts), np.float32(spacing), model
    )
    return np.asarray(points), np.asarray(counts), best_energy[np.arange(P), pick]


@functools.partial(jax.jit, static_argnames=("model",))
def _split_routes(points, counts, spacing, model):
    """The paper's split rule on final routes: no reported leg is longer than 2 L_d."""
    return jax.vmap(lambda p, c: split_long(p, c, spacing, model.geometry))(points, counts)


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
    return _group_keys(seed, jnp.asarray(group_ids.astype(np.uint32)), replica_ids)


def polish_candidates(points, counts, params: CostParams, runtime: Runtime, context: Context, opt):
    """L-BFGS polish of candidate routes (``points[(C, n, 2)]``, ``params`` leading ``(C,)``)."""
    stacked = jax.tree_util.tree_map(jnp.asarray, params)
    polished, chains = polish_routes(
        jnp.asarray(points.astype(np.float32)),
        jnp.asarray(counts),
        Context(stacked, runtime.field, context.land),
        runtime.model,
        runtime.has_land,
        opt.polish_steps,
        np.float32(2.0 * runtime.spacing),
    )
    return np.asarray(polished), np.asarray(chains.energy)


@dataclass
class BatchOutcome:
    """Best routes per problem of a batch, with diagnostics."""

    points: list  # per problem, (count, 2) float64: the refined best
    energies: np.ndarray  # (P,) float32 kernel energies of ``points`` after polish
    diagnostics: Diagnostics
    evaluations: int
    candidates: list = None  # per problem, every candidate route (``points[p]`` first), to be chosen exactly
    problem_proposals: np.ndarray | None = None  # (P,) waypoint proposals each problem's chains made
    converged_round: np.ndarray | None = None  # (P,) main-phase round after which each problem froze (-1: never)


def run_batch(
    problem: Problem,
    initial: list,
    alphas,
    departures=None,
    seed=0,
    config=None,
    progress=False,
    problem_ids=None,
    member_weights=None,
    budgets=False,
    combos=None,
    compaction="auto",
) -> BatchOutcome:
    """Anneal every (initial route, alpha, departure, member weighting) combination in one compiled batch.

    ``initial`` holds unpadded ``(n, 2)`` polylines at waypoint spacing
    (or, per route, a list of one per combination: :func:`build_batch`);
    ``member_weights`` (ensemble problems only) lists ``(M,)`` weightings of
    the members, one batch entry each; ``combos`` may list the
    ``(alpha, departure, weighting index)`` triples instead of their full
    product. ``config`` overrides the problem's optimiser settings. With
    ``budgets`` each problem stops drawing work once it has converged
    (:class:`PhasePlan`), and ``compaction`` says whether their lanes are
    dropped; without budgets the batch runs as one. See :class:`Batch` for
    the order of the problems.
    """
    release_compiled_code_if_needed()
    opt = config or problem.optimiser
    batch = build_batch(problem, initial, alphas, departures, member_weights, problem_ids, combos)
    runtime = runtime_for(problem, batch)
    main, refine = PhaseLog(), PhaseLog()
    state, context, finals = _anneal(
        problem, batch, runtime, opt, seed, progress, (budgets, compaction), (main, refine)
    )
    points = np.concatenate([f[0] for f in finals])
    counts = np.concatenate([f[1] for f in finals])
    energies, polish_seconds, polish_evaluations = finals[0][2], 0.0, 0
    if opt.polish and opt.polish_steps > 0:
        started = time.perf_counter()
        points, energies = _polish_finals(batch, runtime, context, opt, points, counts, len(finals))
        polish_seconds = time.perf_counter() - started
        polish_evaluations = len(finals) * batch.size * opt.polish_steps * 2
    refine_rounds = opt.refine_rounds if opt.adapt_waypoints else 0
    diagnostics = _diagnostics(main, refine, state, refine_rounds, polish_seconds, polish_evaluations)
    candidates = _candidates(batch, points, counts, len(finals))
    return BatchOutcome(
        points=[c[0] for c in candidates],
        energies=energies,
        diagnostics=diagnostics,
        evaluations=diagnostics.proposals + diagnostics.exact_evaluations,
        candidates=candidates,
        problem_proposals=sum(log.problem_proposals for log in (main, refine) if log.problem_proposals is not None),
        converged_round=main.converged_round,
    )


def _anneal(problem: Problem, batch: Batch, runtime: Runtime, opt, seed, progress, stopping, logs):
    """The main phase, then the refinement; returns ``(state, context, finals)``.

    ``stopping`` is ``(budgets, compaction)`` of :class:`PhasePlan`'s main phase.

    ``finals`` lists ``(points, counts, energies)`` of each problem's best
    route: after the refinement first, then the main phase's draft.
    """
    P, spacing = batch.size, runtime.spacing
    main, refine = logs
    state, context, scale = start_state(problem, batch, runtime, stream_keys(seed, batch.ids, runtime.replicas, 0))
    ladder = init_ladder(scale, runtime.levels, opt.t_cold, opt.t_hot, spacing)
    refine_rounds = opt.refine_rounds if opt.adapt_waypoints else 0
    bar = Progress(opt.rounds + refine_rounds, progress)
    # Moves may stretch a leg to 3 L_d so the split rule (above 2 L_d) can fire.
    plan = PhasePlan(opt.rounds, 3.0 * spacing, 0.0, 4 if opt.adapt_waypoints else 0, opt.patience, *stopping)
    state, ladder = run_phase(state, ladder, context, runtime, opt, plan, bar, main)
    draft = best_routes(state, P, spacing, runtime.model)
    if refine_rounds:
        # Refinement: every chain restarts from its problem's best route split
        # to 2 L_d, and no leg may exceed 2 L_d any more: the kernel ends by
        # optimising exactly the routes that can be reported.
        weights = np.asarray(context.params.land_weight).reshape(P, -1)[:, 0]
        keys = stream_keys(seed, batch.ids, runtime.replicas, 1)
        state, context, _ = start_state(problem, batch, runtime, keys, draft[0], draft[1], weights)
        refine.best_S.append(main.best_S[-1])
        plan = PhasePlan(refine_rounds, 2.0 * spacing, 0.5 * spacing)
        state, ladder = run_phase(state, ladder, context, runtime, opt, plan, bar, refine)
    bar.close()
    finals = [best_routes(state, P, spacing, runtime.model)] + ([draft] if refine_rounds else [])
    return state, context, finals


def _polish_finals(batch: Batch, runtime: Runtime, context: Context, opt, points, counts, n_finals: int):
    """Every final route polished; returns the routes and the polished energies of the first ``P``."""
    P = batch.size
    weights = np.asarray(context.params.land_weight).reshape(P, -1)[:, 0]
    stacked = jax.tree_util.tree_map(
        lambda a: np.concatenate([np.asarray(a)] * n_finals), batch.params._replace(land_weight=weights)
    )
    points, polished_energy = polish_candidates(points, counts, stacked, runtime, context, opt)
    return points, polished_energy[:P]


def _candidates(batch: Batch, points, counts, n_finals: int) -> list:
    """Per problem, its final routes as float64 with the exact start and end."""
    P, candidates = batch.size, []
    per_route = P // len(batch.initial)
    for p, (r, *_) in enumerate(batch.combos):
        start = batch.initial[r][p % per_route]
        routes = [points[c * P + p, : int(counts[c * P + p])].astype(np.float64) for c in range(n_finals)]
        for route in routes:
            route[0], route[-1] = start[0], start[-1]  # start and end exact
        candidates.append(routes)
    return candidates


def _diagnostics(
    main: PhaseLog, refine: PhaseLog, state, refine_rounds: int, polish_seconds: float, polish_evaluations: int
):
    rounds = main.acceptance + refine.acceptance
    swaps = main.swap_acceptance + refine.swap_acceptance
    return Diagnostics(
        best_energy=np.array(main.best_energy),
        acceptance=np.array(rounds),
        bump_acceptance=np.array(main.bump_acceptance + refine.bump_acceptance),
        swap_acceptance=np.array(swaps),
        temperatures=np.array(main.temperatures[:1] + main.temperatures + refine.temperatures),
        round_trips=int(np.asarray(state.round_trips).sum()),
        barrier=global_barrier(1.0 - swaps[-1]) if swaps else 0.0,
        proposals=main.proposals + refine.proposals,
        exact_evaluations=main.evaluations + refine.evaluations + polish_evaluations,
        compile_seconds=main.first_round_seconds,
        kernel_seconds=main.seconds + refine.first_round_seconds + refine.seconds + polish_seconds,
        refine_energy=np.array(refine.best_energy) if refine_rounds else None,
        best_S=np.array(main.best_S + refine.best_S[1:]),
        lanes=list(main.lanes),
    )


# --------------------------------------------------------------------------
# Solve


def finish(problem: Problem, routes, **options) -> RouteCost:
    """The best of candidate routes after the waypoint rule, by exact cost (feasible first)."""
    return best_exact(problem, [ruled(problem, route) for route in routes], **options)


def ruled(problem: Problem, route) -> np.ndarray:
    """``route`` under the waypoint rule that every reported route keeps (long legs split, short ones merged)."""
    from .geography.exact import obstacle_index
    from .geography.waypoint_rule import apply_waypoint_rule

    index = obstacle_index(problem.obstacles) if problem.obstacles else None
    return apply_waypoint_rule(route, problem.spacing, problem.geometry_object, index)


def tighten_best(problem: Problem, candidates: list, count: int = FINISH_CANDIDATES, **options) -> list:
    """``candidates`` with the ``count`` best feasible ones polished against the exact coast (``finishing.tighten``).

    Only candidates within ``FINISH_WITHIN`` of the best can overtake it once
    polished; a polished route replaces its candidate when it is cheaper.
    """
    from .finishing import tighten

    candidates = list(candidates)
    order = [
        i for i in sorted(range(len(candidates)), key=lambda i: preference(candidates[i])) if candidates[i].feasible
    ]
    for i in [i for i in order if candidates[i].S <= FINISH_WITHIN * candidates[order[0]].S][:count]:
        tightened = evaluate_exact(problem, ruled(problem, tighten(problem, candidates[i].route, **options)), **options)
        if tightened.feasible and tightened.S < candidates[i].S:
            candidates[i] = tightened
    return candidates


def finish_seeds(problem: Problem, seeds, initial, annealed_routes) -> tuple[list, list]:
    """Per seed, its best exact route after the finish, and a row describing it.

    Each seed offers two candidates: the annealed best and the initial route
    itself. The kernel's land test is conservative, so an initial route
    hugging a coast may beat what the annealer could vouch for; and polished
    against the exact coast, a lattice corridor can settle in a better basin
    than the one the annealing drifted to. The best few of both are polished.
    """
    rows, pool = [], []
    for seed_route, routes, start in zip(seeds, annealed_routes, initial):
        annealed, unannealed = finish(problem, routes), finish(problem, [start])
        rows.append(
            {
                "name": seed_route.name,
                "origin": seed_route.origin,
                "initial_S": evaluate_exact(problem, start).S,
                "annealed_S": min((annealed, unannealed), key=preference).S,
            }
        )
        pool += [annealed, unannealed]
    pool = tighten_best(problem, pool, count=FINISH_CANDIDATES + 1)
    chosen = [min(pool[2 * i : 2 * i + 2], key=preference) for i in range(len(seeds))]
    for row, cost in zip(rows, chosen):
        row.update(S=cost.S, feasible=cost.feasible)
    return rows, chosen


def straightened(problem: Problem, best: RouteCost) -> tuple[RouteCost, dict]:
    """``best`` without the loops of a constant-speed ship waiting for the weather, when they are cheap (``straightening``)."""
    from .finishing import tighten
    from .straightening import remove_loops

    def polished(route):
        return evaluate_exact(problem, ruled(problem, tighten(problem, route, keep_loops=False)))

    def exact(route):
        return evaluate_exact(problem, ruled(problem, route))

    return remove_loops(problem, best, exact, polished, problem.optimiser.loop_tolerance)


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


def solve(problem: Problem, seed: int | None = None, progress: bool = False) -> Result:
    """Optimise the route of ``problem``; see the module docstring."""
    from .seeding import densified, initial_routes

    wall = time.perf_counter()
    seed = problem.optimiser.seed if seed is None else int(seed)
    check_endpoints(problem)
    notes = warn_if_ill_posed(problem)
    stages = {}
    started = time.perf_counter()
    seeds = initial_routes(problem, stages)
    initial = densified(problem, seeds)
    stages["seeding"] = time.perf_counter() - started
    started = time.perf_counter()
    # The finish polishes the best routes against the exact coast, so the
    # kernel's own (raster-bounded) polish is not needed here.
    outcome = run_batch(
        problem, initial, [problem.alpha], seed=seed, progress=progress, config=problem.optimiser.replace(polish=False)
    )
    stages["annealing"] = time.perf_counter() - started
    started = time.perf_counter()
    family_rows, candidates = finish_seeds(problem, seeds, initial, outcome.candidates)
    stages["finishing"] = time.perf_counter() - started
    order = sorted(range(len(candidates)), key=lambda i: preference(candidates[i]))
    started = time.perf_counter()
    best, outcome.diagnostics.loops = straightened(problem, candidates[order[0]])
    stages["loops"] = time.perf_counter() - started
    outcome.diagnostics.stage_seconds.update(stages)
    notes_on_convergence = assess_convergence(outcome.diagnostics, order[0], best.S, problem.optimiser.rounds)
    outcome.diagnostics.converged = not notes_on_convergence
    outcome.diagnostics.convergence_notes = notes_on_convergence
    if not best.feasible:
        notes.append("no feasible route was found: the reported route is infeasible")
    return Result(
        route=best.route,
        eta_hours=best.eta_hours,
        cost=best.cost_dict(),
        feasible=best.feasible,
        initial_routes=len(seeds),
        evaluations=outcome.evaluations,
        wall_seconds=time.perf_counter() - wall,
        seed=seed,
        leg_length_nm=best.leg_length_nm,
        leg_cost=best.leg_cost,
        families=family_rows,
        best_family=seeds[order[0]].name,
        diagnostics=outcome.diagnostics,
        initial_polylines=initial,
        warnings=notes,
        snapped=list(problem.snapped),
        alpha=problem.alpha,
        ensemble=ensemble_summary(problem, best),
        reasons=list(best.reasons),
    )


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


def evaluate(problem: Problem, route) -> dict:
    """The ``evaluate`` command: cost parts plus ``feasible`` of a route as given."""
    cost = evaluate_exact(problem, route)
    extra = (
        {} if cost.member_S is None else {"ensemble": problem.ensemble, "member_S": [float(v) for v in cost.member_S]}
    )
    return {**cost.cost_dict(), "feasible": cost.feasible, **extra}


__all__ = [
    "solve",
    "evaluate",
    "Result",
    "Diagnostics",
    "run_batch",
    "evaluate_exact",
    "straight_route",
    "InfeasibleProblemError",
]
