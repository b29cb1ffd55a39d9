"""Batch studies: alpha x departure x ensemble-member studies in compiled batches.

Alpha, departure and the member weighting are vmapped axes of the kernel's
problem batch, not a Python loop: every (initial route, alpha, departure,
member) combination anneals in the same compiled rounds, and the best family
is chosen per entry by an exact float64 evaluation. Each problem stops
drawing work once it has converged (``solver.PhasePlan``), and a study larger
than memory is streamed in chunks. :func:`run_study` takes
any combination of the three axes (docs/cli.md, ``shiproute sweep``);
``sweep_alpha``, ``sweep_departure`` and ``sweep_members`` are one-axis
shortcuts. A study is checked before any work: no axis empty, no value
repeated, every departure inside the forecast's time range.

A study in chunks (``chunk_size``) can send its chunks to a Dask cluster
(``client``, :mod:`shiproute_jax.distributed`) and keep each finished chunk
in a folder (``chunks``, :mod:`shiproute_jax.io.study_chunks`) so that an
interrupted study resumes; a chunk's answer depends only on its problems and
their seeds, so every layout gives the same study (docs/studies.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import NamedTuple

import numpy as np

from .annealing import run_batch
from .batch import starting_speeds, working_capacity
from .errors import InfeasibleProblemError, ShiprouteError
from .evaluation import best_exact, evaluate_exact, preference
from .finishing import FINISH_CANDIDATES, tighten_best
from .io.field_extent import describe_range
from .io.validate import describe_departure
from .memory import available_memory_bytes, fixed_bytes, format_bytes, problem_bytes, study_memory_bytes
from .neighbours import borrow_from_neighbours
from .problem import Problem
from .problem_checks import check_arrival, check_endpoints
from .seeding import densify_polyline, items_bar, study_initial_routes
from .study_results import ChunkOutcome, Study, StudyAxes, StudyEntry

# --------------------------------------------------------------------------
# Checks


def check_axis(name: str, values) -> list:
    """``values`` as a list; an empty axis or a repeated value is refused, naming it."""
    values = list(values)
    if not values:
        raise ShiprouteError(f"study: the {name} axis is empty; give at least one value")
    seen = set()
    for value in values:
        if value in seen:
            raise ShiprouteError(f"study: {name} {value!r} is given twice; each value of an axis must be distinct")
        seen.add(value)
    return values


def check_departures(problem: Problem, departure_hours) -> None:
    """Refuse a departure outside the forecast's time range (hours after the scenario's departure)."""
    field = problem.field
    if field.steady:
        return
    base = problem.departure_offset_hours
    first, last = float(field.hours[0]) - base, float(field.hours[-1]) - base
    for hours in departure_hours:
        if not first <= hours <= last:
            raise InfeasibleProblemError(
                f"{problem.source}: departure {describe_departure(problem.departure, hours)} lies outside the forecast's time "
                f"range ({describe_range(field, base, problem.departure)})"
            )


def check_arrivals(problem: Problem, arrival_hours, departure_hours) -> None:
    """Refuse an arrival that is not after departure, or that lies beyond the forecast from the latest departure."""
    for hours in arrival_hours:
        if not hours > 0:
            raise ShiprouteError(f"{problem.source}: arrival {hours:g} h after departure is not after departure")
    field = problem.field
    if field.steady:
        return
    last = float(field.hours[-1]) - problem.departure_offset_hours - max(departure_hours)
    late = [hours for hours in arrival_hours if hours > last + 1e-9]
    if late:
        raise InfeasibleProblemError(
            f"{problem.source}: arrival {late[0]:g} h after departure lies beyond the forecast, whose last step is "
            f"{last:g} h after the latest departure of the study "
            f"(the forecast's time range: {describe_range(field, problem.departure_offset_hours, problem.departure)})"
        )


# --------------------------------------------------------------------------
# Running


def run_study(
    problem: Problem,
    alphas=None,
    departure_hours=None,
    members=None,
    arrival_hours=None,
    seed=None,
    progress=False,
    memory_limit: int | None = None,
    budgets: bool = True,
    finish: bool = True,
    compaction: str = "auto",
    chunk_size: int | None = None,
    client=None,
    chunks=None,
) -> Study:
    """Solve every (alpha, departure, member) of the given axes in one compiled batch.

    ``alphas``: cost weights in [0, 1] (the paper's objective only);
    ``departure_hours``: hours after the scenario's departure; ``members``:
    ensemble member indices, each optimised alone; ``arrival_hours``: the
    latest arrival, hours after each departure (the energy against passage
    time curve). An axis left None is not studied (the scenario's value holds).
    ``memory_limit`` (bytes, default: the machine's available memory): a study
    whose estimate (:func:`study_memory_bytes`) exceeds it runs in chunks of
    one compiled shape (:func:`chunk_size`), with a progress bar over them;
    one whose single combination exceeds it is refused. ``budgets=False``
    runs every problem its whole budget (to measure what the per-problem
    budgets save). With obstacles, each problem's best
    ``STUDY_FINISH_CANDIDATES`` routes, from the annealed bests and the
    initial routes of its families, are polished against the exact coast, as
    ``solve`` finishes its seeds (seconds per problem on the demo, serial);
    in open water its best route is polished in float64 (a twentieth of a
    second); ``finish=False`` skips it. ``compaction`` ("auto", "always", "never"):
    whether converged problems' lanes are dropped from the batch
    (:mod:`shiproute_jax.lanes`). ``chunk_size``: at most this many
    combinations per batch (the memory limit may make them fewer; default:
    :data:`DISTRIBUTED_CHUNK_SIZE` with a ``client``, else the memory's
    size). ``client``: a ``dask.distributed.Client`` whose workers solve the
    chunks, one task each (docs/studies.md). ``chunks``: a
    :class:`~shiproute_jax.io.study_chunks.ChunkStore` that keeps each
    finished chunk and hands back those of an earlier run. The study is the
    same, value for value, for the same chunk size with or without a client
    (with any of the three, ``compaction="auto"`` means "never":
    :meth:`ChunkLayout.compaction`).
    """
    axes = StudyAxes(
        alphas=None if alphas is None else check_axis("alpha", [float(a) for a in alphas]),
        departure_hours=None
        if departure_hours is None
        else check_axis("departure", [float(h) for h in departure_hours]),
        members=None if members is None else check_axis("member", [int(m) for m in members]),
        arrival_hours=None if arrival_hours is None else check_axis("arrival", [float(h) for h in arrival_hours]),
    )
    problem = _checked(problem, axes)
    layout = ChunkLayout(memory_limit, chunk_size, client, chunks)
    return _study(problem, axes, seed, progress, layout, (budgets, layout.compaction(compaction)), finish)


def _checked(problem: Problem, axes: StudyAxes) -> Problem:
    """Refuse axes the problem cannot take; the problem that studies them (single members for a member axis)."""
    if axes.alphas is not None and problem.objective is not None:
        raise ShiprouteError(
            f"{problem.source}: an alpha axis weighs time against comfort as the paper does, "
            "but the scenario sets [objective]; study an arrival or departure axis instead"
        )
    if axes.departure_hours is not None:
        check_departures(problem, axes.departure_hours)
    if axes.arrival_hours is not None:
        check_arrivals(problem, axes.arrival_hours, axes.departure_hours or [0.0])
    return problem if axes.members is None else _single_members(problem, axes.members)


def _single_members(problem: Problem, members: list) -> Problem:
    """The problem whose one-hot member weightings select single members (checked to exist)."""
    if problem.member_values is None:
        raise ShiprouteError(f"{problem.source}: a member axis needs a field with a member (or number) dimension")
    problem = problem.with_ensemble("mean")
    bad = [m for m in members if not 0 <= m < problem.members]
    if bad:
        raise ShiprouteError(
            f"{problem.source}: ensemble member {bad[0]} does not exist (the field has {problem.members} members)"
        )
    return problem


DISTRIBUTED_CHUNK_SIZE = 8  # combinations per task when a client is given and no chunk size is


@dataclass
class ChunkLayout:
    """How a study is cut and where its chunks run: the memory limit, a chunk size, a Dask client, a chunk store."""

    memory_limit: int | None = None
    chunk_size: int | None = None
    client: object = None
    store: object = None
    timings: list = dataclass_field(default_factory=list)  # each chunk solved: its distributed.TaskTiming

    def size(self, problem: Problem, longest: list, combinations: int) -> int:
        """Combinations per chunk: the memory's size, capped by the chunk size asked for (or the distributed default)."""
        size = chunk_size(problem, longest, combinations, self.memory_limit)
        asked = self.chunk_size or (DISTRIBUTED_CHUNK_SIZE if self.client is not None else None)
        if asked is not None:
            if int(asked) < 1:
                raise ShiprouteError(f"study: chunk size {asked} must be at least 1")
            size = min(size, int(asked))
        return size

    def compaction(self, asked: str) -> str:
        """``asked``, except that a study in chunks does not compact by the clock.

        "auto" drops converged lanes only when the rounds it saves, timed as
        they run, outweigh a compilation, so the batch shapes (and the last
        bits of the results) would depend on the machine's speed and load; a
        study whose chunks run anywhere keeps its lanes ("never"), so that
        every layout gives the same answer. "always" is deterministic and kept.
        """
        return "never" if asked == "auto" and not self.plain else asked

    @property
    def plain(self) -> bool:
        """The study as it always ran: in this process, nothing kept."""
        return self.chunk_size is None and self.client is None and self.store is None


@dataclass
class _Setup:
    """What every chunk of a study shares.

    ``families[r][c]`` and ``initial[r][c]``: the name and the polyline (at
    waypoint spacing) of initial route ``r`` of combination ``c``.
    """

    problem: Problem
    axes: StudyAxes
    families: list
    initial: list
    weightings: list | None
    seed: int
    budgets: bool = True
    compaction: str = "auto"
    finish: bool = True


def _study(
    problem: Problem, axes: StudyAxes, seed, progress, layout: ChunkLayout, stopping=(True, "auto"), finish=True
) -> Study:
    wall = time.perf_counter()
    check_endpoints(problem)
    check_arrival(problem, axes.arrival_hours)
    base = problem.departure_offset_hours
    departures = [base + h for h in axes.departure_hours] if axes.departure_hours is not None else [base]
    weightings = None if axes.members is None else [np.eye(problem.members)[m] for m in axes.members]
    combos = [
        (a, d, w, arrival)
        for a in axes.alphas or [problem.alpha if problem.objective is None else None]
        for d in departures
        for w in range(1 if weightings is None else len(weightings))
        for arrival in axes.arrival_hours or [problem.arrival_hours]
    ]
    names, initial = _seeded(problem, combos, progress)
    setup = _Setup(
        problem,
        axes,
        names,
        initial,
        weightings,
        problem.optimiser.seed if seed is None else int(seed),
        *stopping,
        finish,
    )
    longest = [max(routes, key=len) for routes in initial]
    work = ChunkWork(setup, combos, layout.size(problem, longest, len(combos)))
    if layout.plain:
        outcomes = _chunks_in_process(work, progress)
    else:
        from .distributed import run_chunks

        outcomes = run_chunks(solve_chunk, work, layout, ChunkOutcome.from_record, progress)
    entries = [entry for outcome in outcomes for entry in outcome.entries]
    evaluations = sum(outcome.evaluations for outcome in outcomes)
    diagnostics = next((outcome.diagnostics for outcome in outcomes if outcome.diagnostics is not None), None)
    members = 1 if setup.weightings is None else len(setup.weightings)
    arrivals = len(axes.arrival_hours or [None])
    alphas = len(combos) // (len(departures) * members * arrivals)
    borrow_from_neighbours(problem, entries, combos, (alphas, len(departures), members, arrivals), weightings)
    wall = time.perf_counter() - wall
    return Study(entries, wall, evaluations, diagnostics, axes, chunks=len(outcomes), timings=layout.timings)


class ChunkWork(NamedTuple):
    """What every chunk of a study shares (sent once to each worker): the setup, the combinations, the chunk size."""

    setup: _Setup
    combos: list
    size: int

    def starts(self) -> list[int]:
        return list(range(0, len(self.combos), self.size))

    def problems(self, start: int) -> int:
        """The combinations of the chunk that begins at ``start`` (the last one may hold fewer)."""
        return len(self.combos[start : start + self.size])


def solve_chunk(work: ChunkWork, start: int, progress: bool = False) -> ChunkOutcome:
    """Solve the chunk of ``work`` that begins at combination ``start`` (a task of a distributed study)."""
    entries, outcome = _run_chunk(work.setup, work.combos, start, work.size, progress)
    return ChunkOutcome(entries, outcome.evaluations, outcome.diagnostics)


def _chunks_in_process(work: ChunkWork, progress: bool) -> list[ChunkOutcome]:
    starts = work.starts()
    alone = progress and len(starts) == 1
    return [solve_chunk(work, start, alone) for start in items_bar(starts, progress, "study", "chunk")]


def _seeded(problem: Problem, combos: list, progress: bool) -> tuple[list, list]:
    """Per initial route, its name and polyline for each combination (``seeding.study_initial_routes``)."""

    # An arrival sets the corridors' search speed only when the speeds are free.
    def key(combo):
        return combo[0], combo[1], combo[3] if problem.free_speed else problem.arrival_hours

    pairs = list(dict.fromkeys(key(combo) for combo in combos))
    seeds = dict(zip(pairs, study_initial_routes(problem, pairs, progress)))
    dense = {}  # by seed object: a seed shared by several combinations is split once
    per_combo = [seeds[key(combo)] for combo in combos]
    names = [[row[r].name for row in per_combo] for r in range(len(per_combo[0]))]
    initial = [
        [dense.setdefault(id(row[r]), densify_polyline(problem, row[r].polyline)) for row in per_combo]
        for r in range(len(per_combo[0]))
    ]
    return names, initial


def _run_chunk(setup: _Setup, combos: list, start: int, size: int, progress: bool):
    """Anneal ``combos[start:start + size]`` in one batch (padded to ``size``: one compiled shape for all chunks).

    Problem ids are the problems' places in the whole study, so a problem's
    random streams (and its per-problem budget) do not depend on its chunk.
    """
    real = combos[start : start + size]
    chunk = real + [real[-1]] * (size - len(real))
    indices = [min(start + j, len(combos) - 1) for j in range(size)]
    ids = [r * len(combos) + i for r in range(len(setup.initial)) for i in indices]
    # Each problem stops drawing work once it has converged (solver.PhasePlan).
    outcome = run_batch(
        setup.problem,
        [[routes[i] for i in indices] for routes in setup.initial],
        None,
        seed=setup.seed,
        progress=progress,
        member_weights=setup.weightings,
        budgets=setup.budgets,
        compaction=setup.compaction,
        combos=chunk,
        problem_ids=ids,
    )
    return [_entry(setup, outcome, j, size, combo, start + j) for j, combo in enumerate(real)], outcome


STUDY_FINISH_CANDIDATES = FINISH_CANDIDATES + 1  # per problem, as many polished against the exact coast as solve


def _entry(setup: _Setup, outcome, index: int, n_combos: int, combo, index_in_study: int) -> StudyEntry:
    """The best family's exact route for combination ``index`` of the batch (problems are route-major)."""
    alpha, departure, w, arrival = combo
    problem, axes, families = setup.problem, setup.axes, setup.families
    weights = None if setup.weightings is None else setup.weightings[w]
    options = dict(alpha=alpha, departure_offset=departure, member_weights=weights, arrival_hours=arrival)
    pool = []  # per family: its annealed best, then its initial route
    for r in range(len(families)):
        p = r * n_combos + index
        pool.append(best_exact(problem, outcome.candidates[p], outcome.candidate_speeds[p], **options))
        start = setup.initial[r][index_in_study]
        start_speeds = starting_speeds(problem, start, arrival, start.shape[0])[:-1]
        pool.append(evaluate_exact(problem, start, speeds=start_speeds, **options))
    if setup.finish:
        # As solve finishes its seeds: the best few of both polished against
        # the exact coast (the kernel's land test is conservative near a coast),
        # and a lattice corridor polished as it is can settle in a better basin
        # than the one its annealing drifted to. In open water the best alone is
        # polished in float64: the kernel's float32 polish leaves the longest
        # tacking routes about 1e-4 above their optimum (beam sea at alpha 0.3:
        # 1.1e-4 before, 2e-10 after, 0.05 s each).
        count = STUDY_FINISH_CANDIDATES if problem.obstacles else 1
        pool = tighten_best(problem, pool, count=count, **options)
    best = min(range(len(pool)), key=lambda i: preference(pool[i]))
    r = best // 2
    p, cost, name = r * n_combos + index, pool[best], families[r][index_in_study]
    return StudyEntry(
        problem.alpha if alpha is None else alpha,
        departure,
        cost.route,
        cost.eta_hours,
        cost.cost_dict(),
        cost.feasible,
        name,
        member=None if axes.members is None else int(axes.members[w]),
        member_S=None if cost.member_S is None else list(cost.member_S),
        converged_round=None if outcome.converged_round[p] < 0 else int(outcome.converged_round[p]),
        proposals=int(sum(outcome.problem_proposals[r * n_combos + index] for r in range(len(families)))),
        arrival_hours=arrival,
        speeds=cost.speeds if problem.free_speed else None,
        reasons=list(cost.reasons),
    )


def sweep_alpha(problem: Problem, alphas, seed=None, progress=False) -> Study:
    """Solve ``problem`` for every alpha in one compiled batch (the Pareto front)."""
    return run_study(problem, alphas=alphas, seed=seed, progress=progress)


def sweep_departure(problem: Problem, departure_hours, seed=None, progress=False) -> Study:
    """Solve ``problem`` for departures ``departure_hours`` after the scenario's, in one batch."""
    return run_study(problem, departure_hours=departure_hours, seed=seed, progress=progress)


def sweep_arrival(problem: Problem, arrival_hours, seed=None, progress=False) -> Study:
    """Solve ``problem`` for every latest arrival (hours after departure) in one batch: energy against passage time."""
    return run_study(problem, arrival_hours=arrival_hours, seed=seed, progress=progress)


def sweep_members(problem: Problem, members=None, seed=None, progress=False) -> Study:
    """Solve every ensemble member on its own (or those listed in ``members``), in one compiled batch.

    Each entry is the best route for one member's forecast; its ``member_S``
    is that route's cost in every member, so the spread of the optimum over
    the ensemble can be read off. Needs a field with a member dimension.
    """
    if problem.member_values is None:
        raise ShiprouteError(f"{problem.source}: sweep_members needs a field with a member (or number) dimension")
    members = list(range(problem.with_ensemble("mean").members)) if members is None else members
    return run_study(problem, members=members, seed=seed, progress=progress)


# --------------------------------------------------------------------------
# Memory


def chunk_size(problem: Problem, initial: list, combinations: int, limit: int | None) -> int:
    """Combinations per batch so that the memory estimate stays within ``limit`` (default: the available memory).

    The chunks split the study evenly (the last one padded to the same
    shape, so one compilation serves all). A study whose single combination
    (every initial route of it) exceeds the limit is refused, naming both.
    """
    capacity = working_capacity(problem, [route.shape[0] for route in initial])
    limit = available_memory_bytes(physical_fallback=True) if limit is None else int(limit)
    need = study_memory_bytes(problem, len(initial) * combinations, capacity)
    if need <= limit:
        return combinations
    one = study_memory_bytes(problem, len(initial), capacity)
    if one > limit:
        raise ShiprouteError(
            f"study: its memory estimate is {format_bytes(need)} for {combinations} combinations and "
            f"{format_bytes(one)} for even one ({len(initial)} initial route(s), {capacity} waypoints each), "
            f"above the limit of {format_bytes(limit)}"
        )
    fits = max(1, int((limit - fixed_bytes(problem)) // (len(initial) * problem_bytes(problem, capacity))))
    chunks = -(-combinations // fits)
    return -(-combinations // chunks)
