"""Kernel throughput: waypoint proposals per second, built with the solver's own stages.

Usage:
  python benchmarks/bench_kernel.py [--chains 64,256,1024] [--numpy-seconds 5]
  python benchmarks/bench_kernel.py --aegean [--chains 64,256]

Each row times compiled tempering rounds (``kernel.tempering.tempering_round``)
on a batch laid out exactly as ``solve`` lays it out (``batch.build_batch``,
``runtime_for``, ``start_state``), after a compile round: the median of three
timed rounds, the compile time and the resident memory.

- Default: a 100 nm plane beam problem on a time-dependent gridded field; in
  the same run, the NumPy baseline (the paper's serial SA,
  ``benchmarks/baselines/paper_sa.py``, one waypoint proposal per full-route
  evaluation of the reference cost) on the same field, route size and cost.
- ``--aegean``: the shipped field test (demo ports, the shipped coast and
  forecast) against the very same batch with the coast removed (open sea):
  the last column is the throughput with the coast relative to open sea.
"""

from __future__ import annotations

import argparse
import pathlib
import resource
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import numpy as np  # noqa: E402

import shiproute_jax as sr  # noqa: E402
from shiproute_jax.annealing import round_schedule, tempering_config  # noqa: E402
from shiproute_jax.batch import build_batch, runtime_for, start_state, stream_keys  # noqa: E402
from shiproute_jax.kernel.ladder import init_ladder  # noqa: E402
from shiproute_jax.kernel.tempering import tempering_round  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
TEMPERATURES = 8
MAX_REPLICAS = 64


def gridded_dataset(nt=49, n=128):
    import xarray as xr

    x = np.linspace(-20, 120, n)
    y = np.linspace(-70, 70, n)
    hours = np.linspace(0, 48, nt)
    gx, gy = np.meshgrid(x, y)
    t = hours[:, None, None]
    return xr.Dataset(
        {
            "wave_u": (("time", "y", "x"), np.sin(gx / 30 + t / 10)),
            "wave_v": (("time", "y", "x"), 1.5 + np.cos(gy / 25 - t / 12)),
            "wind_u": (("time", "y", "x"), np.broadcast_to(5 * np.cos(gx / 40), (nt, n, n)).copy()),
            "wind_v": (("time", "y", "x"), np.full((nt, n, n), 3.0)),
        },
        coords={"time": hours, "x": x, "y": y},
    )


def measure(problem, route, chains: int, steps: int = 40, repeats: int = 3) -> dict:
    """Proposals/s of ``chains`` chains (groups of TEMPERATURES levels), every group starting from ``route``."""
    groups = max(1, chains // TEMPERATURES)
    # At most MAX_REPLICAS replicas per problem (the optimiser's bound): more
    # groups are copies of the same problem, which the kernel runs alike.
    replicas = min(groups, MAX_REPLICAS)
    opt = problem.optimiser.replace(replicas=replicas, temperatures=TEMPERATURES, steps_per_round=steps)
    problem = problem.replace(optimiser=opt)
    batch = build_batch(problem, [route], [problem.alpha] * (groups // replicas))
    runtime = runtime_for(problem, batch)
    state, context, scale, _ = start_state(problem, batch, runtime, stream_keys(0, batch.ids, runtime.replicas, 0))
    ladder = init_ladder(scale, runtime.levels, opt.t_cold, opt.t_hot, runtime.spacing)
    schedule = round_schedule(runtime, ladder, opt, 2.0 * runtime.spacing)
    kernel = tempering_config(opt)

    def one_round(state):
        started = time.perf_counter()
        state, stats = tempering_round(state, schedule, context, kernel, runtime.model, runtime.has_land)
        jax.block_until_ready(state)
        return state, stats, time.perf_counter() - started

    state, stats, compile_s = one_round(state)
    times = []
    for _ in range(repeats):
        state, stats, seconds = one_round(state)
        times.append(seconds)
    median = float(np.median(times))
    return dict(
        chains=groups * TEMPERATURES,
        capacity=int(batch.points.shape[1]),
        compile_s=compile_s,
        round_s=median,
        proposals_per_s=float(stats.proposals) / median,
        routes_per_s=float(stats.evaluations) / median,
        rss_gib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
    )


def numpy_rate(problem, waypoints: int, seconds: float) -> float:
    """Proposals per second of the NumPy paper SA on the same problem (same points per route)."""
    from benchmarks.baselines.paper_sa import paper_sa
    from benchmarks.common import reference_problem

    res = paper_sa(reference_problem(problem), waypoints - 2, 0, None, seconds)
    return res["evaluations"] / res["wall_seconds"]


def synthetic(args) -> None:
    problem = sr.create_problem(
        [0.0, 0.0],
        [100.0, 0.0],
        field=gridded_dataset(),
        speed=10.0,
        alpha=0.5,
        comfort_model="beam",
        Zv=0.1 * np.eye(2),
        spacing=100 / 63,
    )
    route = np.linspace([0.0, 0.0], [100.0, 0.0], 64)
    reference = numpy_rate(problem, route.shape[0], args.numpy_seconds)
    print(
        f"NumPy paper SA (serial, {route.shape[0]} points per route, gridded time-dependent field): "
        f"{reference:.4g} proposals/s over {args.numpy_seconds:g} s\n"
    )
    print(
        "| chains | capacity | compile s | round s | proposals/s | exact routes/s | peak RSS GiB | proposals/s vs NumPy |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for chains in args.chains:
        r = measure(problem, route, chains)
        print(
            f"| {r['chains']} | {r['capacity']} | {r['compile_s']:.2f} | {r['round_s']:.3f} | {r['proposals_per_s']:.3g} | "
            f"{r['routes_per_s']:.3g} | {r['rss_gib']:.2f} | {r['proposals_per_s'] / reference:.0f}x |",
            flush=True,
        )


def aegean(args) -> None:
    from shiproute_jax.seeding import densified, initial_routes

    coast = sr.load_problem(ROOT / "shiproute_jax" / "data" / "demo_aegean.toml")
    seeds = initial_routes(coast)
    route = densified(coast, seeds[:1])[0]  # the best lattice corridor, at waypoint spacing
    open_sea = coast.replace(obstacles=())
    print(
        f"Demo ports, {route.shape[0]} waypoints (the first lattice corridor), shipped forecast; "
        f"the same batch with the coast and without it.\n"
    )
    print("| chains | capacity | sea | compile s | round s | proposals/s | peak RSS GiB | coast vs open sea |")
    print("|---|---|---|---|---|---|---|---|")
    for chains in args.chains:
        free = measure(open_sea, route, chains)
        land = measure(coast, route, chains)
        for name, r in (("open sea", free), ("Aegean coast", land)):
            ratio = f"{land['proposals_per_s'] / free['proposals_per_s']:.2f}" if r is land else ""
            print(
                f"| {r['chains']} | {r['capacity']} | {name} | {r['compile_s']:.2f} | {r['round_s']:.3f} | "
                f"{r['proposals_per_s']:.3g} | {r['rss_gib']:.2f} | {ratio} |",
                flush=True,
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", default="64,256,1024", type=lambda s: [int(c) for c in s.split(",")])
    parser.add_argument("--aegean", action="store_true", help="the shipped field test, with the coast against open sea")
    parser.add_argument("--numpy-seconds", type=float, default=5.0, help="how long the NumPy paper SA runs")
    args = parser.parse_args()
    aegean(args) if args.aegean else synthetic(args)


if __name__ == "__main__":
    main()
