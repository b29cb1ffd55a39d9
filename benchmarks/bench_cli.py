"""Wall time of the default `shiproute solve` of a 100 nm plane problem, import and compile included.

Usage: python benchmarks/bench_cli.py [--repeats 3]

Runs the CLI in fresh processes on examples/beam_uniform.toml, cold (no
on-disk compilation cache: SHIPROUTE_CACHE=off) and warm (cache primed by the
first warm run), and reports medians and the result's distance to the closed
form of SPEC section 4.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.baselines.reference_cost import closed_form_beam  # noqa: E402

SCENARIO = ROOT / "examples" / "beam_uniform.toml"


def run_once(cache: str | None, out: pathlib.Path) -> float:
    env = dict(os.environ)
    env["SHIPROUTE_CACHE"] = cache or "off"
    shiproute = pathlib.Path(sys.executable).with_name("shiproute")
    t0 = time.perf_counter()
    subprocess.run([str(shiproute), "solve", str(SCENARIO), "--out", str(out), "-q"], check=True, env=env)
    return time.perf_counter() - t0


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "r.json"
        cold = [run_once(None, out) for _ in range(args.repeats)]
        cache = str(pathlib.Path(tmp) / "cache")
        run_once(cache, out)
        warm = [run_once(cache, out) for _ in range(args.repeats)]
        result = json.loads(out.read_text())
    _, s_star = closed_form_beam(100.0, 0.9, 10.0, 1.2)
    print("| run | median wall s | runs | S / S* - 1 |")
    print("|---|---|---|---|")
    gap = result["cost"]["S"] / s_star - 1
    print(f"| cold (no compile cache) | {statistics.median(cold):.2f} | {args.repeats} | {gap:.2e} |")
    print(f"| warm (on-disk compile cache) | {statistics.median(warm):.2f} | {args.repeats} | {gap:.2e} |")


if __name__ == "__main__":
    main()
