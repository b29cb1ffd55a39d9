"""Solve: the stages of one voyage's optimisation, in order (docs/algorithm.md).

:func:`solve` checks the problem, seeds the batch (``seeding``), anneals
every initial route at once (``annealing.run_batch``: a main phase, then a
refinement with every leg held to ``2 L_d``), and finishes on the host
(``finishing``): the waypoint rule with the exact obstacle test, an exact
float64 evaluation of every candidate, a polish against the exact coast,
and the best route kept (``evaluation``).
"""

from __future__ import annotations

import time

from .annealing import run_batch
from .evaluation import ensemble_summary, evaluate, evaluate_exact, preference
from .finishing import assess_convergence, finish_seeds, straightened
from .problem import Problem
from .problem_checks import check_arrival, check_endpoints, warn_if_ill_posed
from .results import Diagnostics, Result
from .seeding import densified, initial_routes
from .stages import announce


def solve(problem: Problem, seed: int | None = None, progress: bool = False) -> Result:
    """Optimise the route of ``problem``; see the module docstring."""
    wall = time.perf_counter()
    seed = problem.optimiser.seed if seed is None else int(seed)
    check_endpoints(problem)
    check_arrival(problem)
    notes = warn_if_ill_posed(problem)
    stages = {}
    started = time.perf_counter()
    announce(progress, "seeding: the island-bypass families and the lattice corridors")
    seeds = initial_routes(problem, stages)
    initial = densified(problem, seeds)
    stages["seeding"] = time.perf_counter() - started
    started = time.perf_counter()
    announce(progress, f"annealing {len(initial)} initial route(s); the first round also compiles the kernel")
    # The finish polishes the best routes against the exact coast, so the
    # kernel's own (raster-bounded) polish is not needed here.
    outcome = run_batch(
        problem, initial, [None], seed=seed, progress=progress, config=problem.optimiser.replace(polish=False)
    )
    stages["annealing"] = time.perf_counter() - started
    started = time.perf_counter()
    announce(progress, "finishing: the waypoint rule, the exact coast and a float64 polish of the best routes")
    family_rows, candidates = finish_seeds(problem, seeds, initial, outcome.candidates, outcome.candidate_speeds)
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
        notes.append(_no_feasible_note(problem, best))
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
        speeds_kn=best.speeds if problem.free_speed else None,
        objective=None if problem.objective is None else dict(zip(("time", "comfort", "energy"), problem.objective)),
        arrival_hours=problem.arrival_hours,
        exact=best,
    )


def _no_feasible_note(problem: Problem, best) -> str:
    """What the warning says when the best route found is infeasible (naming the limits it breaks)."""
    if best.inside_field and best.clear_of_land and best.headway and not best.within_limits:
        return (
            "no route found within the budget keeps the weather limits: the reported route breaks them "
            "(see reasons); raise the limits, or give the optimiser more rounds"
        )
    if best.inside_field and best.clear_of_land and best.headway and not best.on_time:
        return "no route found within the budget arrives in time: the reported route is late (see reasons)"
    return "no feasible route was found: the reported route is infeasible"


__all__ = ["solve", "evaluate", "evaluate_exact", "Result", "Diagnostics", "check_endpoints"]
