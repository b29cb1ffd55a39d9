"""Energy voyages on the real Aegean: the default solve against the independent energy reference.

For each case of ``benchmarks/energy_cases/`` (SWOPP3 power, energy as the objective, speeds
8-16 kn, a fixed arrival; Rhodes -> Piraeus also with a 2 m wave limit):

* **ours**: ``shiproute solve CASE.toml`` in a fresh process per seed, without the compile cache
  (the wall includes compilation, as a user meets it);
* **reference**: ``benchmarks/energy_cases/reference/CASE.json``, the route and leg speeds of
  ``python -m benchmarks.reference_energy CASE.toml`` (a time-expanded lattice search with
  SLSQP speeds; its own README tells how it was made and how long it took);
* **baseline, in this run**: what a planner without the optimiser would sail: the shortest sea
  route round the grown coast, at the one constant speed that arrives on time.

Every route is priced by the independent float64 evaluator
``benchmarks/baselines/reference_energy.py`` (fed the raw arrays), which also decides
feasibility (coast, field, arrival, limits). Reported: energy, its ratio to the reference and to
the baseline, feasibility, the slowest and fastest legs, length and the cold wall time.

    python benchmarks/bench_energy.py [--seeds 0,1,2] [--cases demo_energy,...] [--markdown FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from benchmarks.baselines.reference_energy import voyage_cost  # noqa: E402
from benchmarks.common import add_common_arguments, emit, fmt, machine_line, markdown_table  # noqa: E402
from benchmarks.reference_energy.scenario import load_energy_scenario  # noqa: E402

CASES_DIR = ROOT / "benchmarks" / "energy_cases"
CASES = ("demo_energy", "piraeus_heraklion_energy", "rhodes_piraeus_energy")


def cold_solve(case: str, seed: int, folder: pathlib.Path) -> dict:
    """``shiproute solve`` in a fresh process, no compile cache; the result JSON and the wall time."""
    out = folder / f"{case}-{seed}.json"
    env = {**os.environ, "SHIPROUTE_CACHE": "off"}
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    command = [sys.executable, "-m", "shiproute_jax.cli", "solve", str(CASES_DIR / f"{case}.toml"), "--out", str(out)]
    command += ["--seed", str(seed), "-q"]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=str(ROOT), timeout=1800)
    wall = time.perf_counter() - start
    if done.returncode not in (0, 1):
        raise RuntimeError(f"{case} seed {seed}: shiproute solve exited {done.returncode}:\n{done.stderr[-2000:]}")
    result = json.loads(out.read_text())
    result["wall_s"] = wall
    return result


def _densified(route: np.ndarray, spacing_nm: float, geometry: str) -> np.ndarray:
    """Each leg cut into equal parts of at most ``spacing_nm``, along the straight line in the
    scenario's coordinates (the line the obstacle test checks, so the parts stay clear)."""
    from shiproute_jax.geography.visibility import route_length_nm

    points = [route[0]]
    for a, b in zip(route[:-1], route[1:]):
        parts = max(1, int(np.ceil(route_length_nm(np.array([a, b]), geometry) / spacing_nm)))
        points += [a + (b - a) * f for f in np.arange(1, parts + 1) / parts]
    return np.array(points)


def on_time_constant_speed(problem, voyage, route, v_min: float, v_max: float) -> tuple[float, dict]:
    """The constant speed (bisection) at which ``route`` arrives just on time, and its price."""
    low, high = v_min, v_max
    if voyage_cost(problem, voyage, route, np.full(len(route) - 1, high))["T"] > voyage.arrival_hours:
        return high, voyage_cost(problem, voyage, route, np.full(len(route) - 1, high))
    for _ in range(50):
        mid = 0.5 * (low + high)
        late = voyage_cost(problem, voyage, route, np.full(len(route) - 1, mid))["T"] > voyage.arrival_hours
        low, high = (mid, high) if late else (low, mid)
    return high, voyage_cost(problem, voyage, route, np.full(len(route) - 1, high))


def shortest_route_baseline(energy_inputs) -> dict:
    """The shortest sea route round the grown coast at the constant speed that arrives on time."""
    from shiproute_jax.geography.visibility import visibility_shortest_path

    problem, inputs = energy_inputs.problem, energy_inputs.inputs
    path, _ = visibility_shortest_path(problem.start, problem.end, inputs.polygons, problem.geometry)
    route = _densified(np.asarray(path, dtype=float), inputs.spacing, problem.geometry)
    speed, priced = on_time_constant_speed(
        problem, energy_inputs.voyage, route, energy_inputs.v_min, energy_inputs.v_max
    )
    return {"route": route, "speed_kn": speed, "priced": priced}


def _row(label, priced, reference_E, baseline_E, speeds, wall="") -> list:
    E = priced["energy_MWh"]
    return [
        label,
        fmt(E, ".4f"),
        fmt(E / reference_E, ".4f"),
        fmt(E / baseline_E, ".3f"),
        fmt(priced["co2_t"], ".2f"),
        fmt(priced["T"], ".2f"),
        fmt(priced["length_nm"], ".1f"),
        f"{np.min(speeds):.2f}-{np.max(speeds):.2f}",
        "yes" if priced["feasible"] else "NO: " + "; ".join(priced["reasons"])[:80],
        wall,
    ]


def bench_case(case: str, seeds, folder: pathlib.Path) -> tuple[list, dict]:
    energy_inputs = load_energy_scenario(CASES_DIR / f"{case}.toml")
    problem, voyage = energy_inputs.problem, energy_inputs.voyage
    reference = json.loads((CASES_DIR / "reference" / f"{case}.json").read_text())
    ref_priced = voyage_cost(problem, voyage, np.array(reference["route"]), np.array(reference["speeds_kn"]))
    baseline = shortest_route_baseline(energy_inputs)
    ref_E, base_E = ref_priced["energy_MWh"], baseline["priced"]["energy_MWh"]
    rows = [
        _row("reference (lattice search + SLSQP)", ref_priced, ref_E, base_E, reference["speeds_kn"]),
        _row("shortest sea route, one on-time speed", baseline["priced"], ref_E, base_E, [baseline["speed_kn"]]),
    ]
    summary = {"case": case, "reference_E": ref_E, "baseline_E": base_E, "runs": []}
    for seed in seeds:
        result = cold_solve(case, seed, folder)
        priced = voyage_cost(problem, voyage, np.array(result["route"]), np.array(result["speeds_kn"]))
        rows.append(
            _row(f"shiproute_jax, seed {seed}", priced, ref_E, base_E, result["speeds_kn"], f"{result['wall_s']:.0f}")
        )
        summary["runs"].append(
            {
                "seed": seed,
                "E": priced["energy_MWh"],
                "reported_E": result["cost"].get("energy_MWh"),
                "feasible": priced["feasible"],
                "reported_feasible": result["feasible"],
                "wall_s": result["wall_s"],
            }
        )
    return rows, summary


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    parser.add_argument("--json", type=pathlib.Path, help="write the per-run figures here")
    add_common_arguments(parser)
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    cases = CASES[:1] if args.quick else tuple(args.cases.split(","))
    header = machine_line()
    headers = ["route", "E (MWh)", "E / reference", "E / baseline", "CO2 (t)", "T (h)", "length (nm)", "speeds (kn)",
               "feasible (independent check)", "cold wall (s)"]  # fmt: skip
    blocks, summaries = [], []
    with tempfile.TemporaryDirectory() as folder:
        for case in cases:
            rows, summary = bench_case(case, seeds, pathlib.Path(folder))
            blocks.append(f"#### `{case}`\n\n" + markdown_table(headers, rows))
            summaries.append(summary)
    text = f"{header}\n\n" + "\n\n".join(blocks)
    emit(text, args.markdown, title="Energy voyages: default solve against the energy reference")
    if args.json:
        args.json.write_text(json.dumps(summaries, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
