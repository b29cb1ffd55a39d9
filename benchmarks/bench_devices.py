"""Gain of splitting the batch over host CPU devices (jax.sharding).

Usage: python benchmarks/bench_devices.py  (spawns one process per device count)

Each process sets XLA_FLAGS=--xla_force_host_platform_device_count=2 and runs
the same 8-alpha x 16-replica batch (1024 chains) for 6 rounds on 1 or 2
devices; the table reports the compiled rounds' wall time and the ratio.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
CHILD = r"""
import sys, time, numpy as np
from shiproute_jax import create_problem, OptimiserConfig
from shiproute_jax.annealing import run_batch
from shiproute_jax.kernel.route import densify
n = int(sys.argv[1])
p = create_problem([0, 0], [100, 0], wave=[0, 1.2], speed=10, alpha=0.9, comfort_model="beam", spacing=5,
                   optimiser=OptimiserConfig(devices=n, replicas=16, rounds=6, patience=0, polish=False))
init = [densify(np.array([p.start, p.end]), 5, p.geometry_object)]
out = run_batch(p, init, list(np.linspace(0.5, 0.9, 8)))
d = out.diagnostics
print(f"{d.kernel_seconds / 5:.4f} {d.compile_seconds:.2f} {d.proposals / 6 * 5 / d.kernel_seconds:.4g}")
"""


def main():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", SHIPROUTE_CACHE="off")
    rows = {}
    for n in (1, 2):
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(n)], capture_output=True, text=True, env=env, cwd=ROOT, check=True
        )
        rows[n] = [float(v) for v in out.stdout.split()[-3:]]
    print("| devices | round s | compile + first round s | proposals/s | speed-up |")
    print("|---|---|---|---|---|")
    for n, (round_s, compile_s, rate) in rows.items():
        print(f"| {n} | {round_s:.3f} | {compile_s:.1f} | {rate:.3g} | {rows[1][0] / round_s:.2f} |")


if __name__ == "__main__":
    main()
