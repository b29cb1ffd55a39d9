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
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from dataclasses import field as dataclass_field

import numpy as np

from .errors import InfeasibleProblemError, ShiprouteError
from .problem import Problem
from .seeding import densify_polyline, items_bar, study_initial_routes
from .solver import (
    FINISH_CANDIDATES,
    best_exact,
    check_endpoints,
    evaluate_exact,
    preference,
    run_batch,
    tighten_best,
)


@dataclass
class StudyEntry:
    """The best route found for one (alpha, departure, member) of a study.

    ``departure_offset_hours`` is on the field's own time axis (as
    ``Problem.departure_offset_hours``); ``converged_round`` is the main-phase
    round at which the best family's chains froze (None: it used its whole
    budget) and ``proposals`` the waypoint proposals made for it (all families).
    """

    alpha: float
    departure_offset_hours: float
    route: np.ndarray
    eta_hours: np.ndarray
    cost: dict
    feasible: bool
    family: str
    member: int | None = None  # the ensemble member optimised alone (sweep_members)
    member_S: list | None = None  # the route's cost in every member, for an ensemble problem
    converged_round: int | None = None
    proposals: int = 0
    borrowed_from: int | None = None  # the neighbouring entry whose route this is, when it was cheaper here

    def to_json(self) -> dict:
        extra = {}
        if self.member is not None:
            extra["member"] = int(self.member)
        if self.member_S is not None:
            extra["member_S"] = [float(v) for v in self.member_S]
        return {
            "alpha": float(self.alpha),
            **extra,
            "departure_offset_hours": float(self.departure_offset_hours),
            "route": self.route.tolist(),
            "eta_hours": self.eta_hours.tolist(),
            "cost": {k: float(v) for k, v in self.cost.items()},
            "feasible": bool(self.feasible),
            "family": self.family,
            "converged_round": None if self.converged_round is None else int(self.converged_round),
            "proposals": int(self.proposals),
            "borrowed_from": None if self.borrowed_from is None else int(self.borrowed_from),
        }


@dataclass
class StudyAxes:
    """The axes a study spans (None: not an axis, the scenario's value holds).

    ``departure_hours`` are hours after the scenario's departure.
    """

    alphas: list | None = None
    departure_hours: list | None = None
    members: list | None = None

    def present(self) -> list[str]:
        names = (("alpha", self.alphas), ("departure", self.departure_hours), ("member", self.members))
        return [name for name, values in names if values is not None]


@dataclass
class Study:
    """Entries in axis order (alpha outermost, then departure, then member), and what the study cost."""

    entries: list
    wall_seconds: float
    evaluations: int
    diagnostics: object
    axes: StudyAxes = dataclass_field(default_factory=StudyAxes)
    chunks: int = 1

    def results_json(self) -> list:
        return [entry.to_json() for entry in self.entries]

    def pareto(self) -> np.ndarray:
        """``(n, 2)`` voyage time (h) against comfort for each entry, in entry order."""
        return np.array([[e.cost["T"], e.cost["C"]] for e in self.entries])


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
                f"{problem.source}: departure {describe_departure(problem, hours)} lies outside the forecast's time "
                f"range ({describe_departure(problem, first)} to {describe_departure(problem, last)})"
            )


def describe_departure(problem: Problem, hours: float) -> str:
    """A departure ``hours`` after the scenario's, as a date-time when the scenario has one."""
    if problem.departure is None:
        return f"{hours:+g} h"
    moment = problem.departure + np.timedelta64(int(round(hours * 3600.0)), "s")
    return str(moment.astype("datetime64[m]"))


# --------------------------------------------------------------------------
# Running


def run_study(
    problem: Problem,
    alphas=None,
    departure_hours=None,
    members=None,
    seed=None,
    progress=False,
    memory_limit: int | None = None,
    budgets: bool = True,
    finish: bool = True,
    compaction: str = "auto",
) -> Study:
    """Solve every (alpha, departure, member) of the given axes in one compiled batch.

    ``alphas``: cost weights in [0, 1]; ``departure_hours``: hours after the
    scenario's departure; ``members``: ensemble member indices, each optimised
    alone. An axis left None is not studied (the scenario's value holds).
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
    (:mod:`shiproute_jax.lanes`).
    """
    axes = StudyAxes(
        alphas=None if alphas is None else check_axis("alpha", [float(a) for a in alphas]),
        departure_hours=None
        if departure_hours is None
        else check_axis("departure", [float(h) for h in departure_hours]),
        members=None if members is None else check_axis("member", [int(m) for m in members]),
    )
    if axes.departure_hours is not None:
        check_departures(problem, axes.departure_hours)
    if axes.members is not None:
        problem = _single_members(problem, axes.members)
    return _study(problem, axes, seed, progress, memory_limit, (budgets, compaction), finish)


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
    problem: Problem, axes: StudyAxes, seed, progress, memory_limit, stopping=(True, "auto"), finish=True
) -> Study:
    wall = time.perf_counter()
    check_endpoints(problem)
    base = problem.departure_offset_hours
    departures = [base + h for h in axes.departure_hours] if axes.departure_hours is not None else [base]
    weightings = None if axes.members is None else [np.eye(problem.members)[m] for m in axes.members]
    combos = [
        (a, d, w)
        for a in axes.alphas or [problem.alpha]
        for d in departures
        for w in range(1 if weightings is None else len(weightings))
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
    size = chunk_size(problem, longest, len(combos), memory_limit)
    starts = list(range(0, len(combos), size))
    entries, evaluations, diagnostics = [], 0, None
    for start in items_bar(starts, progress, "study", "chunk"):
        chunk_entries, outcome = _run_chunk(setup, combos, start, size, progress and len(starts) == 1)
        entries += chunk_entries
        evaluations += outcome.evaluations
        diagnostics = diagnostics or outcome.diagnostics
    members = 1 if setup.weightings is None else len(setup.weightings)
    _borrow_from_neighbours(
        setup, entries, combos, (len(combos) // (len(departures) * members), len(departures), members)
    )
    return Study(entries, time.perf_counter() - wall, evaluations, diagnostics, axes, chunks=len(starts))


def _seeded(problem: Problem, combos: list, progress: bool) -> tuple[list, list]:
    """Per initial route, its name and polyline for each combination (``seeding.study_initial_routes``)."""
    pairs = list(dict.fromkeys((a, d) for a, d, _ in combos))
    seeds = dict(zip(pairs, study_initial_routes(problem, pairs, progress)))
    dense = {}  # by seed object: a seed shared by several combinations is split once
    per_combo = [seeds[a, d] for a, d, _ in combos]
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
NEIGHBOUR_PASSES = 4  # passes of borrowing; a good route travels one step along an axis per pass


def _borrow_from_neighbours(setup: _Setup, entries: list, combos: list, shape: tuple) -> None:
    """Each entry takes its neighbours' routes along every axis when one of them is cheaper for it.

    Neighbouring problems of a study (the next alpha, departure or member) have
    nearly the same optimum, so a chain that got stuck (seen: 6 of 1024 beam
    alphas, up to 74 % above the closed form while their neighbours were
    within 1e-4) is repaired by re-pricing the neighbours' routes exactly,
    with its own alpha, departure and member. Repeated passes carry a route
    along an axis. A borrowed route keeps the neighbour's family and says
    where it came from (``borrowed_from``).
    """
    strides = [shape[1] * shape[2], shape[2], 1]
    # A neighbour's route is priced again only once it has changed: the entry
    # itself can only have become cheaper since, so an unchanged neighbour
    # that did not beat it still would not.
    version = [0] * len(entries)
    priced = {}
    for _ in range(NEIGHBOUR_PASSES):
        changed = False
        for i in range(len(entries)):
            where = np.unravel_index(i, shape)
            for axis, stride in enumerate(strides):
                for step in (-1, 1):
                    j = i + step * stride
                    if 0 <= where[axis] + step < shape[axis] and priced.get((i, j)) != version[j]:
                        priced[i, j] = version[j]
                        if _borrow(setup, entries, combos, i, j):
                            version[i] += 1
                            changed = True
        if not changed:
            return


def _borrow(setup: _Setup, entries: list, combos: list, i: int, j: int) -> bool:
    """Entry ``i`` takes entry ``j``'s route when it is cheaper for ``i``'s problem; whether it did."""
    alpha, departure, w = combos[i]
    weights = None if setup.weightings is None else setup.weightings[w]
    cost = evaluate_exact(
        setup.problem, entries[j].route, alpha=alpha, departure_offset=departure, member_weights=weights
    )
    mine = entries[i]
    better = cost.feasible and not mine.feasible
    if not better and not (cost.feasible == mine.feasible and cost.S < mine.cost["S"] - 1e-9 * abs(mine.cost["S"])):
        return False
    entries[i] = replace(
        mine,
        route=cost.route,
        eta_hours=cost.eta_hours,
        cost=cost.cost_dict(),
        feasible=cost.feasible,
        family=entries[j].family,
        member_S=None if cost.member_S is None else list(cost.member_S),
        borrowed_from=j,
    )
    return True


def _entry(setup: _Setup, outcome, index: int, n_combos: int, combo, index_in_study: int) -> StudyEntry:
    """The best family's exact route for combination ``index`` of the batch (problems are route-major)."""
    alpha, departure, w = combo
    problem, axes, families = setup.problem, setup.axes, setup.families
    weights = None if setup.weightings is None else setup.weightings[w]
    options = dict(alpha=alpha, departure_offset=departure, member_weights=weights)
    pool = []  # per family: its annealed best, then its initial route
    for r in range(len(families)):
        pool.append(best_exact(problem, outcome.candidates[r * n_combos + index], **options))
        pool.append(evaluate_exact(problem, setup.initial[r][index_in_study], **options))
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
        alpha,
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
    )


def sweep_alpha(problem: Problem, alphas, seed=None, progress=False) -> Study:
    """Solve ``problem`` for every alpha in one compiled batch (the Pareto front)."""
    return run_study(problem, alphas=alphas, seed=seed, progress=progress)


def sweep_departure(problem: Problem, departure_hours, seed=None, progress=False) -> Study:
    """Solve ``problem`` for departures ``departure_hours`` after the scenario's, in one batch."""
    return run_study(problem, departure_hours=departure_hours, seed=seed, progress=progress)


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

# Floats held per waypoint slot of one chain: its route, its best route and
# per-leg facts (lengths, tangents, times, shortfall), plus the working copies
# of a round (proposal, pieces, samples), which scale with Q pieces x M members.
# Calibrated on the beam study (benchmarks/RESULTS.md): 1024 problems of 64
# waypoints at 8 levels peaked at 1171 MiB, about 0.56 MiB per problem.
_FLOATS_PER_WAYPOINT = 72
_FLOATS_PER_PIECE = 48
# The JAX runtime, compiled rounds and host-side results, measured (bytes).
_BASELINE_BYTES = 600 * 2**20


def chunk_size(problem: Problem, initial: list, combinations: int, limit: int | None) -> int:
    """Combinations per batch so that the memory estimate stays within ``limit`` (default: the available memory).

    The chunks split the study evenly (the last one padded to the same
    shape, so one compilation serves all). A study whose single combination
    (every initial route of it) exceeds the limit is refused, naming both.
    """
    from .solver import working_capacity

    capacity = working_capacity(problem, [route.shape[0] for route in initial])
    limit = available_memory_bytes() if limit is None else int(limit)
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
    fits = max(1, int((limit - _fixed_bytes(problem)) // (len(initial) * _problem_bytes(problem, capacity))))
    chunks = -(-combinations // fits)
    return -(-combinations // chunks)


def study_memory_bytes(problem: Problem, problems: int, capacity: int) -> int:
    """Estimated peak memory (bytes) of annealing ``problems`` batch problems of ``capacity`` waypoints."""
    return _fixed_bytes(problem) + problems * _problem_bytes(problem, capacity)


def _fixed_bytes(problem: Problem) -> int:
    """The runtime, the compiled rounds and the field (held twice: host and device)."""
    return int(_BASELINE_BYTES + 8 * np.asarray(problem.field.values).size * max(problem.members, 1))


def _problem_bytes(problem: Problem, capacity: int) -> int:
    """One batch problem: its replicas' ladders of chains."""
    opt = problem.optimiser
    per_waypoint = _FLOATS_PER_WAYPOINT + _FLOATS_PER_PIECE * problem.samples_per_leg * max(problem.members, 1)
    return int(4 * opt.replicas * opt.temperatures * capacity * per_waypoint)


def available_memory_bytes() -> int:
    """Memory this process may still take: MemAvailable (Linux), else physical memory."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import os

    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def format_bytes(count: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(count) < 1024 or unit == "TiB":
            return f"{count:.0f} {unit}" if unit == "B" else f"{count:.1f} {unit}"
        count /= 1024.0
    return f"{count:.1f} TiB"
