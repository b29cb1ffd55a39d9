"""A study on Dask workers against the same study in one process: wall, problems/s, per-chunk overhead, a scaling model.

Usage: python benchmarks/bench_distributed.py [--alphas 48] [--per-chunk 8] [--rounds R]
       [--modes inprocess,workers2,workers1] [--markdown PATH] [--quick]

The study: ``--alphas`` alphas in [0.3, 0.95] of examples/beam_uniform.toml
(a 100 nm plane voyage in a beam sea), in chunks of ``--per-chunk``
alphas. Each mode runs cold in its own process (import, seeding,
compilation, and for the workers the start of a local cluster of worker
processes with one thread each; no on-disk compilation cache):

- inprocess: ``run_study(..., chunk_size=c)`` in the process, chunk after chunk;
- workersN: ``run_study(..., chunk_size=c, client=...)`` on ``local_cluster(N)``.

Per chunk the task measures its compute time inside the worker and counts
the XLA compilations it caused; the client notes when it submitted the
chunks and when each came back. A chunk's client-side wall is the time from
the moment its worker was free for it (the submission, or the arrival of
that worker's previous chunk) to its arrival; its overhead (serialisation,
transfer, scheduling) is that wall minus its compute time. Compile per
worker: a worker's first chunk minus the median of the later chunks. Every
mode's dataset must equal the in-process one value for value. The scaling
model (docs/studies.md) takes its per-worker figures from workers1 (a worker
with the machine's cores to itself) and the tasks' overhead from workers2,
and is checked against the workers2 wall.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from benchmarks.common import add_common_arguments, emit, machine_line, markdown_table, median  # noqa: E402

SCENARIO = ROOT / "examples" / "beam_uniform.toml"


def write_scenario(folder: pathlib.Path, rounds) -> pathlib.Path:
    """The beam-sea example, with ``rounds`` rounds when given (the optimiser's default otherwise)."""
    text = SCENARIO.read_text()
    if rounds is not None:
        text = text.replace("[optimiser]\n", f"[optimiser]\nrounds = {int(rounds)}\n")
    path = folder / "scenario.toml"
    path.write_text(text)
    return path


def spread_alphas(count: int) -> list[float]:
    return [round(float(a), 6) for a in np.linspace(0.3, 0.95, count)]


def run_mode(args) -> None:
    """One mode, cold, in this process: prints its figures as JSON and writes its dataset."""
    started = time.perf_counter()
    from shiproute_jax.distributed import local_cluster
    from shiproute_jax.io.study_dataset import study_dataset
    from shiproute_jax.loading import load_problem
    from shiproute_jax.studies import run_study

    problem = load_problem(args.folder / "scenario.toml")
    options = dict(alphas=spread_alphas(args.alphas), chunk_size=args.per_chunk)
    workers = 0 if args.one == "inprocess" else int(args.one.removeprefix("workers"))
    cluster_start = 0.0
    if workers:
        began = time.perf_counter()
        with local_cluster(workers) as client:
            client.wait_for_workers(workers)
            cluster_start = time.perf_counter() - began
            study = run_study(problem, **options, client=client)
    else:
        study = run_study(problem, **options)
    dataset = study_dataset(study, problem, problem.optimiser.seed)
    dataset.to_netcdf(args.folder / f"{args.one}.nc")
    timings = [t._asdict() for t in study.timings]
    figures = dict(mode=args.one, workers=workers, problems=len(study.entries), chunks=study.chunks)
    figures.update(study_wall=study.wall_seconds, process_wall=time.perf_counter() - started)
    print(json.dumps(dict(figures, cluster_start=cluster_start, timings=timings)))


def chunk_figures(run: dict) -> dict:
    """Per-chunk compute (steady), compile per worker, client-side overhead per chunk, setup."""
    by_worker, overheads, walls = {}, [], []
    for timing in sorted(run["timings"], key=lambda t: t["ended"]):
        by_worker.setdefault(timing["worker_pid"], []).append(timing)
    steady, firsts, compiles_later = [], [], 0
    for chunks in by_worker.values():
        firsts.append(chunks[0]["compute_seconds"])
        steady += [t["compute_seconds"] for t in chunks[1:]]
        compiles_later += sum(t["compiles"] for t in chunks[1:])
        free = None
        for t in chunks:
            if run["workers"]:
                start = t["submitted"] if free is None else free
                walls.append(t["received"] - start)
                overheads.append(t["received"] - start - t["compute_seconds"])
                free = t["received"]
    chunk = median(steady)
    distributed = run["workers"] > 0
    span = max(t["received"] for t in run["timings"]) - min(t["submitted"] for t in run["timings"])
    busy = span if distributed else sum(t["compute_seconds"] for t in run["timings"])
    return dict(
        chunk=chunk,
        compile=None if chunk is None else median(firsts) - chunk,
        compiles_first=[chunks[0]["compiles"] for chunks in by_worker.values()],
        compiles_later=compiles_later,
        overhead=median(overheads) if distributed else None,
        overhead_mean=float(np.mean(overheads)) if distributed else None,
        setup=run["study_wall"] - busy,
        per_worker=[len(chunks) for chunks in by_worker.values()],
    )


def model_wall(problems: int, workers: int, chunk_size: int, fit: dict) -> float:
    """wall = setup + compile + ceil(tasks / W) (chunk + overhead); setup grows with the problems."""
    tasks = math.ceil(problems / chunk_size)
    return fit["setup_per_problem"] * problems + fit["compile"] + math.ceil(tasks / workers) * fit["round"]


def _child(args, mode: str) -> dict:
    command = [sys.executable, __file__, "--one", mode, "--folder", str(args.folder)]
    command += ["--alphas", str(args.alphas)]
    command += ["--per-chunk", str(args.per_chunk)]
    env = dict(os.environ, SHIPROUTE_CACHE="off", PYTHONWARNINGS="ignore")
    began = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=ROOT)
    if done.returncode != 0:
        raise SystemExit(f"{mode} failed:\n{done.stderr[-3000:]}")
    run = json.loads(done.stdout.strip().splitlines()[-1])
    run["elapsed"] = time.perf_counter() - began
    print(f"[{mode}] study {run['study_wall']:.1f} s, process {run['elapsed']:.1f} s", file=sys.stderr)
    return run


def same_as(folder: pathlib.Path, mode: str, reference: str = "inprocess") -> bool:
    import xarray as xr

    a, b = xr.load_dataset(folder / f"{mode}.nc"), xr.load_dataset(folder / f"{reference}.nc")
    try:
        xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())
    except AssertionError:
        return False
    return True


def report(args, runs: dict) -> str:
    base = runs["inprocess"]
    figures = {mode: chunk_figures(run) for mode, run in runs.items()}
    headers = ["mode", "workers", "study wall s", "problems/s", "vs in-process", "chunk s (steady)"]
    headers += ["compile/worker s", "overhead/chunk s", "overhead share", "chunks per worker", "same dataset"]
    rows = []
    for mode, run in runs.items():
        f = figures[mode]
        share = None if f["overhead"] is None or not f["chunk"] else f["overhead"] / f["chunk"]
        rows.append(
            [
                mode,
                run["workers"] or "-",
                f"{run['study_wall']:.1f}",
                f"{run['problems'] / run['study_wall']:.3f}",
                f"{base['study_wall'] / run['study_wall']:.2f}x",
                "n/a" if f["chunk"] is None else f"{f['chunk']:.2f}",
                "n/a" if f["compile"] is None else f"{f['compile']:.1f}",
                "-" if f["overhead"] is None else f"{f['overhead']:.3f} (mean {f['overhead_mean']:.3f})",
                "-" if share is None else f"{100 * share:.1f} %",
                " ".join(map(str, f["per_worker"])),
                "reference" if mode == "inprocess" else ("yes" if same_as(args.folder, mode) else "NO"),
            ]
        )
    text = markdown_table(headers, rows) + "\n\n" + _model_text(args, runs, figures)
    compiles = {mode: (f["compiles_first"], f["compiles_later"]) for mode, f in figures.items()}
    text += (
        "\nXLA compilations per worker in its first chunk, and in all its later chunks together: "
        + "; ".join(f"{mode} {first} then {later}" for mode, (first, later) in compiles.items())
        + ".\n"
    )
    return text


def _model_text(args, runs: dict, figures: dict) -> str:
    """The model fitted to one worker alone (its own cores) and the tasks' overhead on two, checked on two."""
    if "workers1" not in runs or "workers2" not in runs or figures["workers1"]["chunk"] is None:
        return "No scaling model: it needs a workers1 run with two or more chunks and a workers2 run.\n"
    alone, two = figures["workers1"], figures["workers2"]
    fit = dict(
        setup_per_problem=alone["setup"] / runs["workers1"]["problems"],
        compile=alone["compile"],
        round=alone["chunk"] + two["overhead"],
    )
    measured = runs["workers2"]["study_wall"]
    predicted = model_wall(runs["workers2"]["problems"], 2, args.per_chunk, fit)
    lines = [
        f"Scaling model from workers1 (one worker, the machine's cores to itself): setup "
        f"{fit['setup_per_problem'] * 1e3:.0f} ms per problem (seeding and assembly in the study's process), "
        f"compile {fit['compile']:.0f} s per worker (in parallel), chunk {alone['chunk']:.2f} s per task of "
        f"{args.per_chunk} problems; overhead {two['overhead'] * 1e3:.0f} ms per task (workers2).",
        f"Check on 2 workers: predicted {predicted:.0f} s, measured {measured:.0f} s "
        f"({100 * (predicted / measured - 1):+.0f} %); measured chunk {two['chunk']:.2f} s against "
        f"{alone['chunk']:.2f} s alone, compile {two['compile']:.0f} s against {alone['compile']:.0f} s.",
    ]
    for workers in (8, 64):
        wall = model_wall(10_000, workers, args.per_chunk, fit)
        compute = wall - fit["setup_per_problem"] * 10_000
        lines.append(
            f"Predicted 10,000 problems on {workers} workers with their own cores (chunks of {args.per_chunk}): "
            f"{wall / 60:.1f} min, of which {compute / 60:.1f} min on the workers."
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_common_arguments(parser)
    parser.add_argument("--alphas", type=int, default=48)
    parser.add_argument("--per-chunk", type=int, default=8)
    parser.add_argument("--rounds", type=int, default=None, help="the optimiser's rounds (default: its default)")
    parser.add_argument("--modes", default="inprocess,workers2,workers1")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--folder", type=pathlib.Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        run_mode(args)
        return
    if args.quick:
        args.alphas, args.per_chunk, args.rounds = 4, 1, 4
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        args.folder = pathlib.Path(folder)
        write_scenario(args.folder, args.rounds)
        machine = machine_line()
        runs = {mode: _child(args, mode) for mode in args.modes.split(",")}
        text = report(args, runs)
    command = "python benchmarks/bench_distributed.py " + " ".join(sys.argv[1:])
    text += (
        f"\nStudy: {args.alphas} alphas of examples/beam_uniform.toml, chunks of {args.per_chunk}. "
        f"Command: `{command}`. Machine: {machine}. "
        f"Elapsed {time.perf_counter() - started:.0f} s.\n"
    )
    emit(text, args.markdown, "Studies on Dask: in-process against local workers")


if __name__ == "__main__":
    main()
