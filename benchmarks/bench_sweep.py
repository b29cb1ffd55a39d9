"""Large batch studies: cold `shiproute sweep` against the NumPy paper SA, the Aegean study, per-problem budgets.

Usage: python benchmarks/bench_sweep.py [--case beam|aegean|budgets|all] [--sizes 16,64,256,1024]
       [--numpy-alphas 32] [--numpy-limit 25] [--markdown PATH] [--quick]

beam: alphas evenly spread over [0.3, 0.95] on examples/beam_uniform.toml
(closed form S* of SPEC 4 for each). The project: one cold
`python -m shiproute_jax.cli sweep SCENARIO --alpha A1,... --out study.json`
process per study size, SHIPROUTE_CACHE=off (Python start-up, import, JAX
compilation included; wall measured around the process; peak RSS of the
process from getrusage). Every alpha must land within 1e-4 of S*. NumPy:
`paper_sa` (the paper's serial SA, 19 interior waypoints) on ``--numpy-alphas``
alphas spread over the same range, each stopped when it reaches
(1 + 1e-4) S* (its cooling schedule: ``--numpy-evaluations`` evaluations,
limit ``--numpy-limit`` s); NumPy is serial, so a study of n alphas is timed as
n times the sample's mean time per alpha (linear scaling, stated in the
table). An alpha that did not reach the target counts with its whole time,
and the ratio is then a lower bound (>=).

aegean: the demo's ports and forecast, 16 departures 3 h apart x 8 alphas
(128 problems x the initial routes) in one batch with land, through the
Python API (`run_study`) in this process: wall and peak RSS; then a sample
of its problems solved alone with 4x the budget (rounds x 4), and each
sample problem's gap to that solve.

budgets: a beam study of ``--budget-alphas`` alphas (and with
``--budget-aegean`` a 3 alphas x 2 departures Aegean study) with per-problem
budgets off, on with frozen lanes, and on with compaction (frozen lanes leave
the batch), in this process after a warm-up of the whole batch's shape:
proposals, wall, the batch size of each round, quality. ``--budget-rounds-factor
F`` gives the beam study F times its rounds: a generous budget, in which
problems converge early and compaction has work to drop.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from benchmarks.common import (  # noqa: E402
    add_common_arguments,
    closed_form_beam,
    emit,
    get_baseline,
    machine_line,
    markdown_table,
    reference_problem,
)

SCENARIO = ROOT / "examples" / "beam_uniform.toml"
ALPHA_RANGE = (0.3, 0.95)
QUALITY = 1e-4


def beam_constants():
    from shiproute_jax.loading import load_problem

    problem = load_problem(SCENARIO)
    z = float(np.hypot(*problem.field.values[0, 0, 0, :2]))
    L = float(np.hypot(*(problem.end - problem.start)))
    return problem, L, float(problem.speed), z


def spread_alphas(n):
    return [float(round(a, 8)) for a in np.linspace(*ALPHA_RANGE, n)]


def cold_cli_sweep(alphas):
    """Wall, peak RSS (MiB) and the payload of one cold `shiproute sweep` process."""
    env = dict(os.environ, SHIPROUTE_CACHE="off", PYTHONPATH=str(ROOT))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "study.json"
        listing = ",".join(repr(a) for a in alphas)
        cmd = [sys.executable, "-m", "shiproute_jax.cli", "sweep", str(SCENARIO), "--alpha", listing]
        cmd += ["--out", str(out), "-q"]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
        _, usage = os.wait4(proc.pid, 0)[1:]
        wall = time.perf_counter() - t0
        stderr = proc.stderr.read()
        if not out.exists():
            raise RuntimeError(f"shiproute sweep failed: {stderr[-2000:]}")
        payload = json.loads(out.read_text())
    return wall, usage.ru_maxrss / 1024.0, payload


def numpy_sample(problem, alphas, closed, args):
    sa = get_baseline("paper_sa")
    runs = []
    for a in alphas:
        ref = reference_problem(problem.replace(alpha=a))
        S_star = closed(a)
        res = sa(ref, 19, 0, args.numpy_evaluations, args.numpy_limit, target_S=(1 + QUALITY) * S_star)
        runs.append({"alpha": a, "wall": res["wall_seconds"], "gap": res["S"] / S_star - 1})
        print(f"[numpy] alpha {a:.4f}: {res['wall_seconds']:.1f} s, gap {runs[-1]['gap']:.1e}", file=sys.stderr)
    return runs


def beam_case(args):
    problem, L, speed, z = beam_constants()
    closed = lambda a: closed_form_beam(L, a, speed, z)[1]  # noqa: E731
    rows, curve = [], []
    sample = numpy_sample(problem, spread_alphas(args.numpy_alphas), closed, args)
    per_alpha = float(np.mean([r["wall"] for r in sample]))
    bound = any(r["gap"] > QUALITY for r in sample)
    for n in args.sizes:
        alphas = spread_alphas(n)
        wall, rss, payload = cold_cli_sweep(alphas)
        if args.keep:
            args.keep.mkdir(parents=True, exist_ok=True)
            (args.keep / f"beam_{n}.json").write_text(json.dumps(payload))
        gaps = [entry["cost"]["S"] / closed(entry["alpha"]) - 1 for entry in payload["results"]]
        within = sum(abs(g) <= QUALITY for g in gaps)
        numpy_total = per_alpha * n
        proposals = sum(entry["proposals"] for entry in payload["results"])
        converged = sum(entry["converged_round"] is not None for entry in payload["results"])
        ratio = ("≥ " if bound else "") + f"{numpy_total / wall:.2f}"
        rows.append(
            [n, f"{wall:.1f}", f"{payload['wall_seconds']:.1f}", f"{rss:.0f}", f"{max(gaps):.1e}", f"{within}/{n}",
             f"{converged}/{n}", f"{proposals:.3g}", f"{numpy_total:.1f}", ratio]
        )  # fmt: skip
        curve.append((n, numpy_total / wall))
        print(f"[sweep {n}] {wall:.1f} s, worst {max(gaps):.1e}", file=sys.stderr, flush=True)
    headers = [
        "alphas",
        "project cold CLI wall s",
        "in-run wall s",
        "peak RSS MiB",
        "worst S/S* - 1",
        f"within {QUALITY:g}",
        "problems frozen early",
        "proposals",
        "NumPy s (sample mean x n)",
        "ratio NumPy / project",
    ]
    reached = sum(r["gap"] <= QUALITY for r in sample)
    text = markdown_table(headers, rows)
    text += (
        f"\n\nNumPy paper_sa sample: {len(sample)} alphas spread over [{ALPHA_RANGE[0]}, {ALPHA_RANGE[1]}], "
        f"{reached}/{len(sample)} reached {QUALITY:g}, mean {per_alpha:.2f} s per alpha (median "
        f"{np.median([r['wall'] for r in sample]):.2f} s, worst gap {max(r['gap'] for r in sample):.1e}); "
        f"schedule {args.numpy_evaluations} evaluations, limit {args.numpy_limit:g} s per alpha; a study of n alphas "
        "is timed as n x the mean (NumPy is serial: linear scaling)."
    )
    return text


def aegean_axes(args):
    alphas = [round(float(a), 4) for a in np.linspace(0.3, 0.9, args.aegean_alphas)]
    departures = [3.0 * i for i in range(args.aegean_departures)]
    n = len(alphas) * len(departures)
    pick = np.unique(np.round(np.linspace(0, n - 1, min(args.aegean_solos, n))).astype(int))
    problems = [(a, d) for a in alphas for d in departures]  # the study's order: alpha-major
    return alphas, departures, [(int(i), *problems[i]) for i in pick]


def aegean_study(args) -> dict:
    """The 128-problem study in this process: its wall, peak RSS and each problem's S."""
    from shiproute_jax.io.shipped import demo_scenario_path
    from shiproute_jax.loading import load_problem
    from shiproute_jax.studies import run_study

    problem = load_problem(demo_scenario_path())
    alphas, departures, _ = aegean_axes(args)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    study = run_study(problem, alphas=alphas, departure_hours=departures, seed=0)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    entries = [
        dict(
            alpha=e.alpha,
            departure=e.departure_offset_hours,
            S=float(e.cost["S"]),
            feasible=bool(e.feasible),
            converged_round=None if e.converged_round is None else int(e.converged_round),
        )
        for e in study.entries
    ]
    routes = len(study.diagnostics.best_energy[0]) // len(entries)
    return dict(wall=study.wall_seconds, peak=peak, before=before, routes=routes, entries=entries)


def aegean_solos(args) -> dict:
    """The sample problems solved alone with 4x the rounds: each one's S."""
    from shiproute_jax.io.shipped import demo_scenario_path
    from shiproute_jax.loading import load_problem
    from shiproute_jax.solver import solve

    problem = load_problem(demo_scenario_path())
    longer = problem.optimiser.replace(rounds=4 * problem.optimiser.rounds)
    solos = []
    shard, shards = args.aegean_shard
    for index, alpha, departure in aegean_axes(args)[2][shard::shards]:
        alone = problem.replace(alpha=alpha, departure_offset_hours=departure, optimiser=longer)
        started = time.perf_counter()
        result = solve(alone, seed=0)
        wall = time.perf_counter() - started
        solos.append(dict(index=index, alpha=alpha, departure=departure, S=float(result.cost["S"]), wall=wall))
        print(
            f"[aegean solo {index}] alpha {alpha} +{departure:g} h: S {result.cost['S']:.4f}, {wall:.0f} s",
            file=sys.stderr,
        )
    return dict(rounds=longer.rounds, solos=solos)


def aegean_case(args):
    """Study and solos in this process (``--aegean-part all``), or one of them kept for a later table.

    ``--aegean-part study`` and ``--aegean-part solos`` (with ``--keep``) run
    the two halves in separate processes, e.g. on separate cores, and
    ``--aegean-shard K/M`` splits the solos over M processes; the table is
    printed by whichever process finds the study and every solo kept
    (``--aegean-part table`` only gathers them).
    """
    found = {}
    if args.aegean_part in ("all", "study"):
        found["study"] = aegean_study(args)
        _keep(args, "aegean_study.json", found["study"])
    if args.aegean_part in ("all", "solos"):
        shard, shards = args.aegean_shard
        found["solos"] = aegean_solos(args)
        _keep(args, "aegean_solos.json" if shards == 1 else f"aegean_solos_{shard}of{shards}.json", found["solos"])
    if args.keep:
        found.setdefault("study", _kept(args.keep / "aegean_study.json"))
        parts = [_kept(path) for path in sorted(args.keep.glob("aegean_solos*.json"))]
        solos = sorted((s for kept in parts for s in kept["solos"]), key=lambda s: s["index"])
        found["solos"] = dict(rounds=parts[0]["rounds"], solos=solos) if parts else None
    wanted = len(aegean_axes(args)[2])
    if found["study"] is None or found["solos"] is None or len(found["solos"]["solos"]) < wanted:
        return f"Aegean {args.aegean_part} kept in {args.keep}; the table needs the study and all {wanted} solos."
    return aegean_table(args, found["study"], found["solos"])


def _keep(args, name: str, figures: dict) -> None:
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=True)
        (args.keep / name).write_text(json.dumps(figures, indent=1))


def _kept(path: pathlib.Path):
    return json.loads(path.read_text()) if path.exists() else None


def aegean_table(args, study: dict, solos: dict) -> str:
    alphas, departures, _ = aegean_axes(args)
    entries = study["entries"]
    n = len(entries)
    gaps = [entries[s["index"]]["S"] / s["S"] - 1 for s in solos["solos"]]
    rows = [
        [
            f"{len(alphas)} alphas x {len(departures)} departures = {n}",
            f"{study['wall']:.1f}",
            f"{study['peak']:.0f} (before {study['before']:.0f})",
            f"{sum(e['feasible'] for e in entries)}/{n}",
            f"{sum(e['converged_round'] is not None for e in entries)}/{n}",
            f"{len(gaps)}",
            f"{100 * np.median(gaps):+.2f} %",
            f"{100 * max(gaps):+.2f} %",
        ]
    ]
    headers = [
        "study",
        "wall s (one process, compile incl.)",
        "peak RSS MiB",
        "feasible",
        "frozen early",
        "problems solved alone (4x rounds)",
        "median gap",
        "worst gap",
    ]
    text = markdown_table(headers, rows)
    each = ", ".join(f"{s['alpha']:g}/+{s['departure']:g} h {100 * g:+.2f} %" for s, g in zip(solos["solos"], gaps))
    text += (
        f"\n\nGap = study S / S of `solve` of that problem alone with {solos['rounds']} rounds (4x; the solve also "
        "polishes against the exact coast); negative: the study did better. The solos are a sample of the "
        f"{n} problems, evenly spread over the study's order (alpha-major): {each}. "
        f"Initial routes per problem: {study['routes']}."
    )
    return text


def budgets_case(args):
    from shiproute_jax.io.shipped import demo_scenario_path
    from shiproute_jax.loading import load_problem
    from shiproute_jax.studies import run_study

    beam, L, speed, z = beam_constants()
    closed = lambda a: closed_form_beam(L, a, speed, z)[1]  # noqa: E731
    label = "beam"
    if args.budget_rounds_factor > 1:  # a generous budget: problems converge early in it
        beam = beam.replace(optimiser=beam.optimiser.replace(rounds=args.budget_rounds_factor * beam.optimiser.rounds))
        label = f"beam, {args.budget_rounds_factor}x rounds ({beam.optimiser.rounds})"
    cases = [(label, beam, dict(alphas=spread_alphas(args.budget_alphas)))]
    if args.budget_aegean:
        aegean = load_problem(demo_scenario_path())
        cases.append(("aegean", aegean, dict(alphas=[0.3, 0.6, 0.9], departure_hours=[0.0, 12.0])))
    rows = []
    modes = {"off": dict(budgets=False), "frozen": dict(compaction="never"), "compacted": dict(compaction="auto")}
    for name, problem, axes in cases:
        run_study(problem, **axes, seed=0, **modes["frozen"])  # compile the whole batch's shape for every mode
        run_study(problem, **axes, seed=0, **modes["off"])
        # Compaction's smaller shapes compile inside its measured run: its wall pays for them.
        results = {mode: run_study(problem, **axes, seed=0, **options) for mode, options in modes.items()}
        work = {mode: sum(e.proposals for e in s.entries) for mode, s in results.items()}
        if name.startswith("beam"):
            quality = {m: max(e.cost["S"] / closed(e.alpha) - 1 for e in s.entries) for m, s in results.items()}
            shown = {m: f"worst S/S* - 1 {q:.1e}" for m, q in quality.items()}
        else:
            shown = {"off": "reference"}
            for mode in ("frozen", "compacted"):
                ratio = [b.cost["S"] / a.cost["S"] - 1 for a, b in zip(results["off"].entries, results[mode].entries)]
                shown[mode] = f"S median {np.median(ratio):+.2%}, worst {max(ratio):+.2%}"
        lanes = results["compacted"].diagnostics.lanes
        rows.append(
            [name, len(results["off"].entries), f"{work['off']:.3g}", f"{work['frozen']:.3g}",
             f"{1 - work['frozen'] / work['off']:.0%}", f"{results['off'].wall_seconds:.1f}",
             f"{results['frozen'].wall_seconds:.1f}", f"{results['compacted'].wall_seconds:.1f}",
             f"{1 - results['compacted'].wall_seconds / results['off'].wall_seconds:.0%}",
             " ".join(str(n) for n in lanes), shown["off"], shown["frozen"], shown["compacted"]]
        )  # fmt: skip
    headers = [
        "case",
        "problems",
        "proposals, budgets off",
        "on",
        "work saved",
        "wall s: off",
        "frozen",
        "compacted",
        "wall saved",
        "batch problems per round (compacted)",
        "quality: off",
        "frozen",
        "compacted",
    ]
    return markdown_table(headers, rows) + (
        "\n\nOff: every problem runs its whole budget. Frozen: each problem stops drawing work once it has "
        "converged, but its vmapped lanes still compute. Compacted: frozen problems' lanes leave the batch in "
        "eighths (shiproute_jax.lanes; a smaller batch only when the rounds it saves outlast a compilation). "
        "Walls after a warm-up run of the whole batch's shape; the compacted run compiles its smaller shapes "
        "inside its own wall. Batch problems = initial routes x study problems."
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_common_arguments(parser)
    parser.add_argument("--case", default="all", choices=["beam", "aegean", "budgets", "all"])
    parser.add_argument("--sizes", default=None, help="beam study sizes (default 16,64,256,1024; quick 16)")
    parser.add_argument("--numpy-alphas", type=int, default=None, help="NumPy sample size (default 32; quick 4)")
    parser.add_argument("--numpy-evaluations", type=int, default=100000, help="paper_sa cooling budget")
    parser.add_argument("--numpy-limit", type=float, default=25.0, help="paper_sa limit per alpha, s")
    parser.add_argument("--aegean-alphas", type=int, default=8)
    parser.add_argument("--aegean-departures", type=int, default=16)
    parser.add_argument("--aegean-solos", type=int, default=16, help="problems solved alone with 4x budget")
    parser.add_argument("--budget-alphas", type=int, default=256)
    parser.add_argument("--keep", type=pathlib.Path, help="beam: each study's JSON; aegean: each part's, here")
    parser.add_argument(
        "--aegean-part", default="all", choices=["all", "study", "solos", "table"], help="see aegean_case"
    )
    parser.add_argument("--aegean-shard", default="0/1", help="solos: K/M runs every M-th solo from the K-th")
    parser.add_argument("--budget-aegean", action="store_true", help="budgets: also a 3 x 2 Aegean study")
    parser.add_argument("--budget-rounds-factor", type=int, default=1, help="budgets: the beam study's rounds x this")
    args = parser.parse_args(argv)
    args.aegean_shard = tuple(int(v) for v in args.aegean_shard.split("/"))
    args.sizes = sorted(int(s) for s in (args.sizes or ("16" if args.quick else "16,64,256,1024")).split(","))
    args.numpy_alphas = args.numpy_alphas or (4 if args.quick else 32)
    if args.quick:
        args.numpy_limit, args.budget_alphas = min(args.numpy_limit, 5.0), 8
        args.aegean_alphas, args.aegean_departures, args.aegean_solos = 2, 2, 1
    started = time.perf_counter()
    machine = machine_line()
    command = "python benchmarks/bench_sweep.py " + " ".join(argv if argv is not None else sys.argv[1:])
    cases = {"beam": beam_case, "aegean": aegean_case, "budgets": budgets_case}
    for name in cases if args.case == "all" else [args.case]:
        text = cases[name](args)
        text += f"\n\nCommand: `{command}`. Machine: {machine}. Elapsed {time.perf_counter() - started:.0f} s."
        emit(text, args.markdown, title=f"bench_sweep: {name}")


if __name__ == "__main__":
    main()
