"""Do theorem-guided moves (shifts along +-z, the paper's theorem) speed convergence?

Usage: python benchmarks/bench_theorem.py [--quick] [--markdown PATH] [--seeds 0,1,2] [--sa-evaluations 60000]

For both comfort models: the ``beam`` case (uniform beam sea, closed form S*)
and the ``inverted`` case (linear model, the paper's Fig. 3c field, best known
= the analytic bound 100 sqrt((alpha/u)^2 - ((1-alpha) a)^2), attained by a
4-leg route; see bench_quality.py). Solvers:

* the project, ``solve`` with OptimiserConfig(guided_fraction = 0.0 / 0.3 /
  1.0), everything else default; all runs in one process after a warm-up
  solve (guided_fraction is a traced scalar: no recompilation), so the times
  are warm;
* ``paper_sa`` (NumPy) with guided False / True, a fixed evaluation budget
  (its cooling schedule spans the budget) and no target.

Reported per solver, median over the seeds: (a) the final S / S_best - 1 and
(b) the effort to first come within 0.1 % of S_best: tempering rounds (and
their warm seconds, and proposals pro rata) for the project, route
evaluations (and seconds) for paper_sa. A run that never gets there counts as
not reached; its effort is left out of the median, and the count is shown.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
import warnings

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from benchmarks.common import (  # noqa: E402
    add_common_arguments, emit, fmt, get_baseline, machine_line, make_case, markdown_table, median, timed_solve,
)
from benchmarks.bench_quality import inverted_bound  # noqa: E402

WITHIN = 1e-3
FRACTIONS = (0.0, 0.3, 1.0)


def best_known(case):
    if case.name == "beam":
        return case.closed_form, "closed form"
    bound, _ = inverted_bound(case)
    return bound, "analytic bound (attained by a 4-leg route)"


def project_runs(case, S_best, seeds):
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        timed_solve(case.problem, seed=999)  # compile once
        for fraction in FRACTIONS:
            problem = case.with_optimiser(guided_fraction=fraction)
            runs = []
            for seed in seeds:
                r = timed_solve(problem, seed=seed, target=(1 + WITHIN) * S_best, reference=case.reference)
                hit = r["round_hit"]
                per_round = r["proposals"] / max(r["rounds"], 1)
                # a string: only the returned route (after the polish) is within: count all rounds
                rounds_hit = None if hit is None else (r["rounds"] if isinstance(hit, str) else int(hit))
                runs.append({
                    "gap": r["S_reference"] / S_best - 1,
                    "rounds": rounds_hit,
                    "seconds": r["time_to_target_s"],
                    "proposals": None if rounds_hit is None else rounds_hit * per_round,
                    "wall": r["wall_s"],
                })
            out[f"project guided_fraction={fraction:g}"] = runs
    return out


def sa_runs(case, S_best, seeds, budget):
    sa = get_baseline("paper_sa")
    out = {}
    for guided in (False, True):
        runs = []
        for seed in seeds:
            res = sa(case.reference, case.n_waypoints, seed, budget, None, guided=guided)
            hit = next(((e, w) for e, w, s in res["history"] if s <= (1 + WITHIN) * S_best), None)
            runs.append({"gap": res["S"] / S_best - 1, "evaluations": None if hit is None else hit[0],
                         "seconds": None if hit is None else hit[1], "wall": res["wall_seconds"]})
        out[f"paper_sa guided={guided}"] = runs
    return out


def _median_reached(runs, key, spec, unit=""):
    values = [r[key] for r in runs if r[key] is not None]
    if not values:
        return "not reached"
    text = fmt(median(values), spec) + unit
    return text if len(values) == len(runs) else f"{text} (median of the {len(values)} that reached)"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(parser)
    parser.add_argument("--seeds", default=None, help="default 0,1,2 (quick: 0,1)")
    parser.add_argument("--sa-evaluations", type=int, default=None, help="paper_sa budget per run (default 60000; quick 8000)")
    parser.add_argument("--cases", default="beam,inverted")
    args = parser.parse_args(argv)
    seeds = [int(s) for s in (args.seeds or ("0,1" if args.quick else "0,1,2")).split(",")]
    budget = args.sa_evaluations or (8000 if args.quick else 60000)
    t0 = time.perf_counter()
    machine = machine_line()
    rows, notes = [], []
    for name in args.cases.split(","):
        case = make_case(name.strip())
        S_best, how = best_known(case)
        notes.append(f"- `{case.name}`: {case.note}; S_best = {S_best:.6g} ({how}).")
        results = project_runs(case, S_best, seeds)
        for solver, runs in results.items():
            reached = sum(r["rounds"] is not None for r in runs)
            rows.append([case.name, case.problem.comfort_model, solver, fmt(median([r["gap"] for r in runs]), ".2e"),
                         f"{reached}/{len(runs)}",
                         _median_reached(runs, "rounds", ".0f", " rounds") if reached == 0 else
                         _median_reached(runs, "rounds", ".0f", " rounds") + ", "
                         + _median_reached(runs, "proposals", ".3g", " proposals"), _median_reached(runs, "seconds", ".2f"), fmt(median([r["wall"] for r in runs]), ".2f")])
        for solver, runs in sa_runs(case, S_best, seeds, budget).items():
            reached = sum(r["evaluations"] is not None for r in runs)
            rows.append([case.name, case.problem.comfort_model, solver, fmt(median([r["gap"] for r in runs]), ".2e"),
                         f"{reached}/{len(runs)}", _median_reached(runs, "evaluations", ".3g", " evaluations"),
                         _median_reached(runs, "seconds", ".2f"), fmt(median([r["wall"] for r in runs]), ".2f")])
        print(f"[{name}] done at {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    headers = ["case", "model", "solver", "median final S/S_best - 1", "reached 0.1%", "median effort to 0.1%",
               "median s to 0.1%", "median wall s"]
    text = markdown_table(headers, rows)
    text += (
        f"\n\nSeeds {','.join(map(str, seeds))}. Project: default settings but guided_fraction; warm runs (one compile "
        "per case, excluded); rounds to 0.1% read from Diagnostics.best_energy (float32 kernel energy; 0 = an initial "
        "route already within), proposals pro rata of the run's total. paper_sa: "
        f"{budget} evaluations per run, 19 interior waypoints, no target. Total benchmark time "
        f"{time.perf_counter() - t0:.0f} s. Machine: {machine}.\n\n" + "\n".join(notes)
    )
    emit(text, args.markdown)


if __name__ == "__main__":
    main()
