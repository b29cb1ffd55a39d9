"""Annealing a batch: the main phase, the refinement, the kernel's polish (docs/algorithm.md).

:func:`run_batch` anneals every problem of a batch at once: a main phase of
compiled rounds (each followed by the host-side ladder and step adaptation,
with per-problem budgets and compaction in studies), then a refinement phase
that restarts from each problem's best route split to ``2 L_d`` and holds
every leg within that limit, then (for studies) an L-BFGS polish. It returns
every problem's final routes for the exact finish (``finishing``).
"""

from __future__ import annotations

import functools
import math
import sys
import time
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .batch import Batch, Runtime, build_batch, runtime_for, start_state, stream_keys
from .kernel.cost import CostParams
from .kernel.ladder import (
    AdaptSettings,
    Ladder,
    adapt,
    converged,
    freeze_ladder,
    global_barrier,
    init_ladder,
    stalled,
)
from .kernel.moves import Context
from .kernel.polish import polish_routes
from .kernel.route import split_long
from .kernel.tempering import Schedule, TemperingConfig, build_chains, replace_chains, tempering_round
from .lanes import Lanes, compile_estimate
from .problem import Problem
from .process_limits import release_compiled_code_if_needed
from .results import Diagnostics

# With per-problem budgets, a problem converges once its best has stalled for
# this many rounds (at most the optimiser's patience): later main-phase gains
# are ~1e-5 relative, which the refinement and polish that follow make anyway.
BUDGET_PATIENCE = 2


def tempering_config(opt, free_speed: bool = False) -> TemperingConfig:
    """The static part of the compiled round from the optimiser's settings (shapes come from the arrays).

    With ``free_speed`` each step also tries a move of the legs' speeds.
    """
    return TemperingConfig(
        steps_per_round=opt.steps_per_round,
        move=opt.move,
        bumps_per_step=1 if opt.bump_fraction > 0 else 0,
        speed_moves_per_step=1 if free_speed else 0,
    )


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
    """A progress bar over one phase's rounds that shows the best cost S so far (never rising).

    The rate behind its ETA follows the latest rounds (``smoothing=1``), so
    the first round's compilation stops inflating the ETA once a second
    round is done. ``best`` carries the best S into the next phase's bar.
    """

    def __init__(self, total: int, enabled: bool, desc: str = "annealing", best: float = math.inf):
        self.best = best
        self.bar = None
        if enabled and total > 0:
            from tqdm.auto import tqdm

            self.bar = tqdm(
                total=total, desc=desc, unit="round", file=sys.stderr, delay=2.0, mininterval=0.5, leave=False,
                smoothing=1.0,
            )  # fmt: skip

    def update(self, best_S) -> None:
        self.best = min(self.best, float(np.min(best_S)))
        if self.bar is not None:
            self.bar.update(1)
            if math.isfinite(self.best):
                self.bar.set_postfix_str(f"best S={self.best:.5g}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def round_schedule(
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
        speed_step=put(ladder.speed_step) if runtime.free_speed else None,
    )


@dataclass(frozen=True)
class PhasePlan:
    """How one phase runs: its budget, its leg limits, when to re-adapt waypoints and when to stop.

    ``patience``: the phase stops once every problem's best has stalled
    (``kernel.ladder.stalled``); with ``budgets`` each problem stops on its
    own once it has converged (``kernel.ladder.converged`` over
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
    """``plan.rounds`` compiled rounds, each followed by the host-side :func:`~kernel.ladder.adapt`.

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
        schedule = round_schedule(
            runtime, lanes.ladder(ladder), opt, plan.max_leg_nm, plan.min_leg_nm, lanes.problems_of(active)
        )
        live, stats, seconds = _timed_round(
            lanes.gather(state),
            schedule,
            lanes.context(context),
            tempering_config(opt, runtime.free_speed),
            runtime,
            log,
            round_index == 0,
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
    chains = state.chains
    spacing = np.float32(runtime.spacing)
    chains = build_chains(chains.points, chains.count, spacing, context, runtime.model, runtime.has_land, chains.speeds)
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


class Finals(NamedTuple):
    """Per problem, the best route of a phase: ``points[(P, n, 2)]``, ``counts``, kernel ``energies``, ``speeds[(P, n)]``."""

    points: np.ndarray
    counts: np.ndarray
    energies: np.ndarray
    speeds: np.ndarray


def best_routes(state, P: int, spacing: float, model) -> Finals:
    """Per problem, the best route over its chains (and its legs' speeds), split to 2 L_d, with its kernel energy."""
    capacity = state.best_points.shape[-2]
    best_energy = np.asarray(state.best_energy).reshape(P, -1)
    pick = best_energy.argmin(-1)
    points = np.asarray(state.best_points).reshape(P, -1, capacity, 2)[np.arange(P), pick]
    counts = np.asarray(state.best_count).reshape(P, -1)[np.arange(P), pick]
    speeds = np.asarray(state.best_speeds).reshape(P, -1, capacity)[np.arange(P), pick]
    points, counts, speeds = _split_routes(
        jnp.asarray(points.astype(np.float32)), jnp.asarray(counts), np.float32(spacing), model, jnp.asarray(speeds)
    )
    return Finals(np.asarray(points), np.asarray(counts), best_energy[np.arange(P), pick], np.asarray(speeds))


@functools.partial(jax.jit, static_argnames=("model",))
def _split_routes(points, counts, spacing, model, speeds):
    """The paper's split rule on final routes: no reported leg is longer than 2 L_d (the pieces keep its speed)."""
    return jax.vmap(lambda p, c, s: split_long(p, c, spacing, model.geometry, s))(points, counts, speeds)


def polish_candidates(points, counts, speeds, params: CostParams, runtime: Runtime, context: Context, opt):
    """L-BFGS polish of candidate routes (``points[(C, n, 2)]``, ``speeds[(C, n)]``, ``params`` leading ``(C,)``)."""
    stacked = jax.tree_util.tree_map(jnp.asarray, params)
    polished, chains = polish_routes(
        jnp.asarray(points.astype(np.float32)),
        jnp.asarray(counts),
        jnp.asarray(speeds.astype(np.float32)),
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
    candidate_speeds: list = None  # per problem, each candidate's legs' speeds ``(n - 1,)``, as ``candidates``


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
    """Anneal every (initial route, alpha, departure, member weighting, arrival) combination in one compiled batch.

    ``initial`` holds unpadded ``(n, 2)`` polylines at waypoint spacing
    (or, per route, a list of one per combination: :func:`build_batch`);
    an alpha of None keeps the problem's objective; ``member_weights``
    (ensemble problems only) lists ``(M,)`` weightings of the members, one
    batch entry each; ``combos`` may list the ``(alpha, departure, weighting
    index[, arrival])`` combinations instead of their full product. ``config``
    overrides the problem's optimiser settings. With ``budgets`` each problem
    stops drawing work once it has converged (:class:`PhasePlan`), and
    ``compaction`` says whether their lanes are dropped; without budgets the
    batch runs as one. See :class:`Batch` for the order of the problems.
    """
    release_compiled_code_if_needed()
    opt = config or problem.optimiser
    batch = build_batch(problem, initial, alphas, departures, member_weights, problem_ids, combos)
    runtime = runtime_for(problem, batch)
    main, refine = PhaseLog(), PhaseLog()
    state, context, finals = _anneal(
        problem, batch, runtime, opt, seed, progress, (budgets, compaction), (main, refine)
    )
    points = np.concatenate([f.points for f in finals])
    counts = np.concatenate([f.counts for f in finals])
    speeds = np.concatenate([f.speeds for f in finals])
    energies, polish_seconds, polish_evaluations = finals[0].energies, 0.0, 0
    if opt.polish and opt.polish_steps > 0:
        started = time.perf_counter()
        points, energies = _polish_finals(batch, runtime, context, opt, (points, counts, speeds), len(finals))
        polish_seconds = time.perf_counter() - started
        polish_evaluations = len(finals) * batch.size * opt.polish_steps * 2
    refine_rounds = opt.refine_rounds if opt.adapt_waypoints else 0
    diagnostics = _diagnostics(main, refine, state, refine_rounds, polish_seconds, polish_evaluations)
    candidates, candidate_speeds = _candidates(batch, points, counts, speeds, len(finals))
    return BatchOutcome(
        points=[c[0] for c in candidates],
        energies=energies,
        diagnostics=diagnostics,
        evaluations=diagnostics.proposals + diagnostics.exact_evaluations,
        candidates=candidates,
        problem_proposals=sum(log.problem_proposals for log in (main, refine) if log.problem_proposals is not None),
        converged_round=main.converged_round,
        candidate_speeds=candidate_speeds,
    )


def _anneal(problem: Problem, batch: Batch, runtime: Runtime, opt, seed, progress, stopping, logs):
    """The main phase, then the refinement; returns ``(state, context, finals)``.

    ``stopping`` is ``(budgets, compaction)`` of :class:`PhasePlan`'s main phase.

    ``finals`` lists the :class:`Finals` of each problem's best route: after
    the refinement first, then the main phase's draft.
    """
    P, spacing = batch.size, runtime.spacing
    main, refine = logs
    keys = stream_keys(seed, batch.ids, runtime.replicas, 0)
    state, context, scale, penalties = start_state(problem, batch, runtime, keys)
    ladder = init_ladder(scale, runtime.levels, opt.t_cold, opt.t_hot, spacing)
    refine_rounds = opt.refine_rounds if opt.adapt_waypoints else 0
    bar = Progress(opt.rounds, progress)  # the rounds as the user set them; the refinement has its own bar
    # Moves may stretch a leg to 3 L_d so the split rule (above 2 L_d) can fire.
    plan = PhasePlan(opt.rounds, 3.0 * spacing, 0.0, 4 if opt.adapt_waypoints else 0, opt.patience, *stopping)
    state, ladder = run_phase(state, ladder, context, runtime, opt, plan, bar, main)
    draft = best_routes(state, P, spacing, runtime.model)
    if refine_rounds:
        # Refinement: every chain restarts from its problem's best route split
        # to 2 L_d, and no leg may exceed 2 L_d any more: the kernel ends by
        # optimising exactly the routes that can be reported.
        keys = stream_keys(seed, batch.ids, runtime.replicas, 1)
        start = (draft.points, draft.counts, penalties, draft.speeds)
        state, context, _, _ = start_state(problem, batch, runtime, keys, *start)
        refine.best_S.append(main.best_S[-1])
        plan = PhasePlan(refine_rounds, 2.0 * spacing, 0.5 * spacing)
        bar.close()
        bar = Progress(refine_rounds, progress, "refining", bar.best)
        state, ladder = run_phase(state, ladder, context, runtime, opt, plan, bar, refine)
    bar.close()
    finals = [best_routes(state, P, spacing, runtime.model)] + ([draft] if refine_rounds else [])
    return state, context, finals


def _polish_finals(batch: Batch, runtime: Runtime, context: Context, opt, routes, n_finals: int):
    """Every final route ``(points, counts, speeds)`` polished; returns the routes and the energies of the first ``P``."""
    P = batch.size
    per_problem = jax.tree_util.tree_map(
        lambda a: np.asarray(a).reshape((P, -1) + np.shape(a)[1:])[:, 0], context.params
    )
    stacked = jax.tree_util.tree_map(lambda a: np.concatenate([np.asarray(a)] * n_finals), per_problem)
    points, polished_energy = polish_candidates(*routes, stacked, runtime, context, opt)
    return points, polished_energy[:P]


def _candidates(batch: Batch, points, counts, speeds, n_finals: int) -> tuple[list, list]:
    """Per problem, its final routes as float64 with the exact start and end, and their legs' speeds."""
    P, candidates, candidate_speeds = batch.size, [], []
    per_route = P // len(batch.initial)
    for p, (r, *_) in enumerate(batch.combos):
        start = batch.initial[r][p % per_route]
        routes, legs = [], []
        for c in range(n_finals):
            count = int(counts[c * P + p])
            route = points[c * P + p, :count].astype(np.float64)
            route[0], route[-1] = start[0], start[-1]  # start and end exact
            routes.append(route)
            legs.append(speeds[c * P + p, : count - 1].astype(np.float64))
        candidates.append(routes)
        candidate_speeds.append(legs)
    return candidates, candidate_speeds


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
