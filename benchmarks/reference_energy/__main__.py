"""``python -m benchmarks.reference_energy SCENARIO.toml --out ROUTE.json``: the independent energy reference.

Route and per-leg speeds for a scenario with a power model, a speed range
and an arrival; the result is cached under benchmarks/.cache (key: the
scenario's bytes, the code's bytes, the options and the input arrays).
"""

from __future__ import annotations

import os

# the small dense QPs of SLSQP run several times faster on one BLAS thread than on a shared machine's many
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.reference_energy", description=__doc__)
    parser.add_argument("scenario", type=pathlib.Path)
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument(
        "--lattice-deg",
        type=float,
        default=None,
        help="lattice step (degrees on the sphere, nm on the plane); default 0.05 deg / L_d/4 nm",
    )
    parser.add_argument("--bucket-hours", type=float, default=0.5, help="width of an arrival-time bucket (h)")
    parser.add_argument(
        "--levels",
        default=None,
        help="speed levels of the search, knots, comma-separated (clipped to the speed range); "
        "default every whole knot of the range (at most 9 levels)",
    )
    parser.add_argument("--samples-per-leg", type=int, default=None, help="Q (default: the scenario's)")
    parser.add_argument("--polish-seconds", type=float, default=240.0, help="time budget of the polish")
    parser.add_argument(
        "--no-dominance",
        action="store_true",
        help="keep labels that an earlier, cheaper label of the same node dominates",
    )
    parser.add_argument("--no-cache", action="store_true", help="do not read or write benchmarks/.cache")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on standard error")
    return parser


def _levels(text, v_min: float, v_max: float) -> tuple:
    from benchmarks.reference_energy.optimise import default_levels

    if text is None:
        return default_levels(v_min, v_max)
    levels = sorted({min(max(float(v), v_min), v_max) for v in text.split(",") if v.strip()})
    return tuple(levels) or (v_min, v_max)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    warnings.simplefilter("ignore")
    from benchmarks.reference.lattice import CACHE_DIR
    from benchmarks.reference_energy.optimise import cache_key, energy_reference, result_json
    from benchmarks.reference_energy.scenario import load_energy_scenario

    t0 = time.perf_counter()
    einputs = load_energy_scenario(args.scenario, args.samples_per_leg)
    levels = _levels(args.levels, einputs.v_min, einputs.v_max)
    options = {
        "lattice_step": args.lattice_deg,
        "bucket_hours": args.bucket_hours,
        "levels": list(levels),
        "polish_seconds": args.polish_seconds,
        "dominance": not args.no_dominance,
        "samples_per_leg": einputs.problem.samples_per_leg,
    }
    path = CACHE_DIR / f"energy-{cache_key(einputs, args.scenario.read_bytes(), options)}.json"
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    if not args.no_cache and path.exists():
        payload = json.loads(path.read_text())
        payload["cache_hit"] = True
    else:
        result = energy_reference(
            einputs,
            lattice_step=args.lattice_deg,
            bucket_hours=args.bucket_hours,
            levels=levels,
            polish_seconds=args.polish_seconds,
            dominance=not args.no_dominance,
            use_cache=not args.no_cache,
            log=log,
        )
        result["wall_seconds"] = time.perf_counter() - t0
        payload = result_json(result, str(args.scenario))
        if not args.no_cache:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text(json.dumps(payload, indent=1))
            os.replace(tmp, path)
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1))
    os.replace(tmp, args.out)
    cost = payload["cost"]
    energy = cost["energy_MWh"]
    print(
        f"S = {cost['S']:.4f}  E = {energy if energy is None else round(energy, 4)} MWh  T = {cost['T']:.3f} h  "
        f"length = {cost['length_nm']:.1f} nm  legs = {len(payload['speeds_kn'])}  "
        f"feasible = {payload['feasible']}  rule ok = {payload['waypoint_rule']['ok']}  "
        f"wall = {payload['wall_seconds']:.1f} s{'  (cached)' if payload.get('cache_hit') else ''}"
    )
    return 0 if payload["feasible"] else 1


if __name__ == "__main__":
    sys.exit(main())
