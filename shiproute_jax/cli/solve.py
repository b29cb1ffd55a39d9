"""``shiproute solve`` and ``shiproute demo``: a scenario's route, and the paper's field test on shipped data.

The demo goes from Thessaloniki (40.5197N, 22.9709E) to Agios Nikolaos
(35.1508N, 25.7227E) through the Aegean islands, on the shipped GSHHS-h
coastline subset and the shipped synthetic, time-dependent forecast.
"""

from __future__ import annotations

import json
import sys

from ..io.shipped import demo_scenario_path
from ..straightening import loop_note
from .outputs import check_outputs, reported_result, write_outputs

EXIT_INFEASIBLE = 1


def load_problem_from(args):
    """The problem of ``args.scenario`` with the command's ``--budget``, ``--snap`` and ``--ensemble``."""
    from ..io.scenario import load_scenario
    from ..loading import problem_from_scenario

    scenario = with_budget(load_scenario(args.scenario), getattr(args, "budget", None))
    if getattr(args, "snap", False) and scenario.obstacles is not None:
        import dataclasses

        scenario = dataclasses.replace(scenario, obstacles=dataclasses.replace(scenario.obstacles, snap=True))
    problem = problem_from_scenario(scenario)
    mode = getattr(args, "ensemble", None)
    if mode is not None:
        from ..problem import with_ensemble

        mode = int(mode) if mode.strip().isdecimal() else mode.strip()
        problem = with_ensemble(problem, mode, problem.member_weights, origin=f"--ensemble {args.ensemble}")
    return problem


def with_budget(scenario, budget: str | None, shipped: bool = False):
    """``scenario`` with ``--budget`` as its ``optimiser.budget`` (unchanged for None).

    The scenario's explicit ``[optimiser]`` keys still override the preset, except in the
    ``shipped`` demo scenario, whose own budget keys the preset replaces.
    """
    if budget is None:
        return scenario
    import dataclasses

    from ..config import BUDGET_SETTINGS

    keys = {k: v for k, v in scenario.optimiser.items() if not (shipped and k in BUDGET_SETTINGS)}
    return dataclasses.replace(scenario, optimiser={**keys, "budget": budget})


def say(args, message: str) -> None:
    if not getattr(args, "quiet", False):
        print(message, file=sys.stderr)


def summary(args, result) -> None:
    cost = result.cost
    status = "feasible" if result.feasible else "INFEASIBLE"
    say(
        args,
        f"S = {cost['S']:.6g}  T = {cost['T']:.6g} h  C = {cost['C']:.6g}  length = {cost['length_nm']:.6g} nm  "
        f"({status}; {result.initial_routes} initial route(s), best family {result.best_family}; "
        f"{result.wall_seconds:.1f} s)",
    )
    line = voyage_line(result)
    if line:
        say(args, line)
    if not result.feasible:
        for reason in result.reasons or ["no feasible route was found"]:
            say(args, f"infeasible: {reason}")
    for note in result.warnings:
        say(args, f"warning: {note}")
    for note in getattr(result.diagnostics, "convergence_notes", []):
        say(args, f"note: not converged: {note}")
    loops = getattr(result.diagnostics, "loops", None)
    if loops and loops["loops_found"] > loops["loops_removed"]:
        say(args, f"note: {loop_note(loops)}")
    for snap in result.snapped:
        say(args, f"note: {snap['point']} moved {snap['moved_nm']:.3f} nm to open water at {snap['to']}")
    if getattr(args, "verbose", False):
        say(args, json.dumps(result.diagnostics.summary()))
        for row in result.families:
            say(args, f"  family {row['name']}: S = {row['S']:.6g} ({'feasible' if row['feasible'] else 'infeasible'})")


def voyage_line(result) -> str:
    """The voyage's second summary line: energy, fuel, CO2, the speeds and the arrival ("" in the paper's mode)."""
    cost, parts = result.cost, []
    if "energy_MWh" in cost:
        parts.append(
            f"energy = {cost['energy_MWh']:.6g} MWh  fuel = {cost['fuel_t']:.4g} t  CO2 = {cost['co2_t']:.4g} t"
        )
    if result.speeds_kn is not None and len(result.speeds_kn):
        speeds = result.speeds_kn
        mean = cost["length_nm"] / cost["T"] if cost["T"] > 0 else float("nan")
        low, high = f"{min(speeds):.3g}", f"{max(speeds):.3g}"
        shown = low if low == high else f"{low}-{high}"
        parts.append(f"speed {shown} kn through the water (mean {mean:.3g} kn over ground)")
    if result.arrival_hours is not None:
        parts.append(f"arrives {cost['T']:.4g} h after departure (due by {result.arrival_hours:.4g} h)")
    return "  ".join(parts)


def cmd_solve(args) -> int:
    check_outputs(args)
    problem = load_problem_from(args)
    from ..solver import solve

    result = solve(problem, seed=args.seed, progress=not args.quiet)
    write_outputs(args, problem, result)
    summary(args, reported_result(problem, result))
    return 0 if result.feasible else EXIT_INFEASIBLE


def cmd_demo(args) -> int:
    """Solve the demo and write its outputs (checked before solving, written whole).

    Returns the exit status: 0 for a feasible route, 1 for an infeasible one.
    """
    from ..io.scenario import load_scenario
    from ..loading import problem_from_scenario
    from ..solver import solve

    check_outputs(args)
    problem = problem_from_scenario(with_budget(load_scenario(demo_scenario_path()), args.budget, shipped=True))
    result = solve(problem, seed=args.seed, progress=not args.quiet)
    write_outputs(args, problem, result)
    if not args.quiet:
        print(
            f"Thessaloniki -> Agios Nikolaos: {result.initial_routes} bypass families tried, best '{result.best_family}'",
            file=sys.stderr,
        )
    summary(args, result)
    if args.verbose:
        print(json.dumps(result.families, indent=1), file=sys.stderr)
    return 0 if result.feasible else EXIT_INFEASIBLE
