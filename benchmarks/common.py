"""Shared helpers of the benchmark scripts.

* One definition per benchmark case: :func:`make_case` builds the project's
  :class:`~shiproute_jax.problem.Problem` (``create_problem``) and
  :func:`reference_problem` turns that very object into the independent
  :class:`~benchmarks.baselines.reference_cost.ReferenceProblem` the baselines
  evaluate (same field arrays, obstacles, alpha, speed, Z tensors, departure).
* :func:`timed_solve`: ``solve`` with the wall time from the call (compile
  included) and the time at which the best kernel energy of a round first
  reached a target (a timestamp is taken after every compiled round by
  wrapping ``shiproute_jax.annealing.tempering_round``; nothing in the library is
  changed).
* :func:`cold_project_runs`: the same in a *fresh* Python process per seed, so
  that the reported wall includes JAX's compilation (and a warm repeat in that
  process); run as ``python benchmarks/common.py solve-case ...``.
* Markdown tables, machine description, ``--markdown`` appending.

Every script runs as ``python benchmarks/<name>.py`` from the repository root.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import math
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from benchmarks.baselines import get_baseline  # noqa: E402
from benchmarks.baselines.reference_cost import ReferenceProblem, closed_form_beam, route_cost  # noqa: E402

BASELINE_NAMES = ("paper_sa", "ga_pymoo", "dual_annealing", "cmaes")


# ---------------------------------------------------------------------------
# Markdown and machine


def markdown_table(headers, rows) -> str:
    lines = ["| " + " | ".join(str(h) for h in headers) + " |", "|" + "---|" * len(headers)]
    for row in rows:
        lines.append("| " + " | ".join(str(c) for c in row) + " |")
    return "\n".join(lines)


def fmt(value, spec=".3g", none="n/a") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return none
    return format(value, spec)


def machine_info() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        import jax

        jax_version = jax.__version__
        backend = jax.default_backend()
    except Exception:  # noqa: BLE001 - informational only
        jax_version, backend = "unknown", "unknown"
    return {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "jax": jax_version,
        "backend": backend,
        "python": platform.python_version(),
        "load": _loadavg(),
    }


def _loadavg() -> str:
    try:
        return " ".join(pathlib.Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


def machine_line(info=None) -> str:
    info = info or machine_info()
    return (f"{info['date']}; nproc {info['nproc']}; CPU {info['cpu']}; jax {info['jax']} ({info['backend']}); "
            f"Python {info['python']}; load average at start {info['load']}")


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="a short run that checks the script works")
    parser.add_argument("--markdown", type=pathlib.Path, help="append the table(s) to this Markdown file")


def emit(text: str, markdown: pathlib.Path | None, title: str | None = None) -> None:
    """Print ``text`` (a table plus notes) and append it to ``markdown`` if given."""
    block = (f"### {title}\n\n" if title else "") + text.rstrip() + "\n"
    print(block, flush=True)
    if markdown is not None:
        markdown.parent.mkdir(parents=True, exist_ok=True)
        with open(markdown, "a", encoding="utf-8") as handle:
            handle.write(block + "\n")


def median(values):
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return statistics.median(values) if values else None


# ---------------------------------------------------------------------------
# The same problem for the project and for the baselines


def reference_problem(problem) -> ReferenceProblem:
    """The baselines' ``ReferenceProblem`` of a project ``Problem`` (same arrays)."""
    field = problem.field
    obstacles = []
    for polygon in problem.obstacles or ():
        parts = getattr(polygon, "geoms", [polygon])
        for part in parts:
            # a hole (a basin closed off by the clearance) stays water: pass the polygon itself
            obstacles.append(part if len(part.interiors) else np.asarray(part.exterior.coords, dtype=np.float64))
    return ReferenceProblem(
        geometry=problem.geometry,
        start=np.asarray(problem.start, float),
        end=np.asarray(problem.end, float),
        speed=float(problem.speed),
        alpha=float(problem.alpha),
        model=problem.comfort_model,
        Zw=np.asarray(problem.Zw, float),
        Zv=np.asarray(problem.Zv, float),
        x=np.asarray(field.x, float),
        y=np.asarray(field.y, float),
        hours=np.asarray(field.hours, float),
        values=np.asarray(field.values, float),
        departure_offset_hours=float(problem.departure_offset_hours),
        obstacles=obstacles or None,
        # SPEC 4 quadrature: the project's Q once it has one, else the SPEC default
        samples_per_leg=int(getattr(problem, "samples_per_leg", 4)),
    )


class Case:
    """A benchmark case: the project's problem, its reference twin, metadata."""

    def __init__(self, name, problem, n_waypoints, note="", closed_form=None, polygons=None):
        self.name = name
        self.problem = problem
        self.reference = reference_problem(problem)
        self.n_waypoints = int(n_waypoints)  # interior waypoints given to the baselines
        self.note = note
        self.closed_form = closed_form  # S* when known in closed form
        self.polygons = polygons or []

    def with_optimiser(self, **changes):
        return self.problem.replace(optimiser=self.problem.optimiser.replace(**changes))


def _grid_field(x, y, wave_fn):
    from shiproute_jax.kernel.field import Field

    gx, gy = np.meshgrid(x, y)  # (ny, nx)
    wx, wy = wave_fn(gx, gy)
    values = np.zeros((1, y.size, x.size, 2))
    values[0, ..., 0] = wx
    values[0, ..., 1] = wy
    return Field(np.asarray(x, float), np.asarray(y, float), np.array([0.0]), values)


def _square(cx, cy, half, angle_deg=0.0):
    from shapely import affinity
    from shapely.geometry import box

    return affinity.rotate(box(cx - half, cy - half, cx + half, cy + half), angle_deg, origin=(cx, cy))


def _hexagon(cx, cy, radius, angle_deg=0.0):
    from shapely.geometry import Polygon

    a = np.deg2rad(angle_deg + 60.0 * np.arange(6))
    return Polygon(np.stack([cx + radius * np.cos(a), cy + radius * np.sin(a)], axis=1))


def make_case(name: str, **overrides) -> Case:
    """Build a named case; keyword overrides: alpha, length (beam), islands (count)."""
    from shiproute_jax.loading import create_problem

    if name == "beam":
        # SPEC 4 closed form: plane, L = 100 nm, u = 10 kn, |z| = 1.2 on the beam.
        L = float(overrides.get("length", 100.0))
        alpha = float(overrides.get("alpha", 0.88))
        spacing = float(overrides.get("spacing", 5.0))
        problem = create_problem([0.0, 0.0], [L, 0.0], wave=[0.0, 1.2], alpha=alpha, speed=10.0,
                                 comfort_model="beam", spacing=spacing, capacity=int(overrides.get("capacity", 256)))
        c_star, s_star = closed_form_beam(L, alpha, 10.0, 1.2)
        return Case(name, problem, n_waypoints=max(1, round(L / spacing) - 1), closed_form=s_star,
                    note=f"beam, uniform |z| = 1.2 perpendicular, L = {L:g} nm, alpha = {alpha:g}, c* = {c_star:.3f}; S* closed form")
    if name == "inverted":
        # The paper's Fig. 3c: linear model, z = (0, +a), (0, -a), (0, +a) over thirds of the line.
        a = 0.6
        x = np.arange(-10.0, 110.0 + 0.5, 1.0)
        y = np.arange(-60.0, 60.0 + 0.5, 5.0)
        third = 100.0 / 3.0

        def waves(gx, gy):
            sign = np.where((gx >= third) & (gx < 2 * third), -1.0, 1.0)
            return np.zeros_like(gx), a * sign

        problem = create_problem([0.0, 0.0], [100.0, 0.0], field=_grid_field(x, y, waves), alpha=0.9, speed=10.0,
                                 comfort_model="linear", spacing=float(overrides.get("spacing", 5.0)))
        return Case(name, problem, n_waypoints=19,
                    note="linear, z = (0,+0.6),(0,-0.6),(0,+0.6) over thirds, alpha = 0.9, grid dx = 1, dy = 5 nm")
    if name == "islands":
        count = int(overrides.get("islands", 3))
        alpha = float(overrides.get("alpha", 1.0))
        wave = list(overrides.get("wave", (0.0, 0.0)))
        polygons = island_row(count)
        problem = create_problem([0.0, 0.0], [100.0, 0.0], wave=wave, alpha=alpha, speed=10.0,
                                 comfort_model="beam", obstacles=polygons, spacing=5.0)
        note = (f"alpha = 1, zero waves, {count} islands across A-B; S* = exact visibility-graph shortest path / u"
                if alpha == 1.0 and not any(wave) else f"beam, alpha = {alpha:g}, uniform wave {wave}, {count} islands across A-B")
        return Case(name, problem, n_waypoints=19, polygons=polygons, note=note)
    if name == "sheltered":
        # One island across the line; strong beam sea north of it (x in 30..70), weak elsewhere.
        x = np.arange(-10.0, 110.0 + 0.5, 2.0)
        y = np.arange(-60.0, 60.0 + 0.5, 2.0)

        def waves(gx, gy):
            box_x = 0.5 * (np.tanh((gx - 30.0) / 3.0) - np.tanh((gx - 70.0) / 3.0))
            north = 0.5 * (1.0 + np.tanh(gy / 2.0))
            hs = 0.4 + 0.6 * box_x * north
            return np.zeros_like(gx), hs

        from shapely.geometry import box

        polygons = [box(42.0, -18.0, 58.0, 6.0)]
        problem = create_problem([0.0, 0.0], [100.0, 0.0], field=_grid_field(x, y, waves), alpha=0.5, speed=10.0,
                                 comfort_model="beam", obstacles=polygons, spacing=5.0)
        return Case(name, problem, n_waypoints=19, polygons=polygons,
                    note="beam, alpha = 0.5, island [42,58]x[-18,6]; Hs 1.0 m north of it (x 30..70, y > 0), 0.4 m elsewhere, "
                         "waves going north: the shorter north side is exposed, the longer south side sheltered")
    raise ValueError(f"unknown case {name!r}")


def island_row(count: int) -> list:
    """``count`` islands (squares, hexagons, a rotated square) strung along A = (0,0) -> B = (100,0)."""
    if count <= 0:
        return []
    shapes = []
    xs = np.linspace(0.0, 100.0, count + 2)[1:-1]
    size = min(7.0, 0.3 * 100.0 / (count + 1))
    for i, cx in enumerate(xs):
        cy = (1.5, -2.0, 0.8, -1.2, 2.2)[i % 5] * size / 7.0
        kind = i % 3
        if kind == 0:
            shapes.append(_square(cx, cy, size, 0.0))
        elif kind == 1:
            shapes.append(_hexagon(cx, cy, 1.15 * size, 15.0))
        else:
            shapes.append(_square(cx, cy, 0.9 * size, 30.0))
    return shapes


def exact_shortest_S(case: Case) -> float:
    """alpha = 1: S* = (exact shortest path length) / u."""
    from shiproute_jax.geography.visibility import visibility_shortest_path

    _, length = visibility_shortest_path(case.problem.start, case.problem.end, list(case.problem.obstacles))
    return float(length) / case.problem.speed


def powell_reference(case: Case, n_interior=(19, 39), starts=4, seed=0, maxfev=60000, max_leg=None, shapes=()):
    """Best of scipy Powell over all interior waypoint coordinates of the reference cost.

    Starts, for each number of interior waypoints: the straight line, then each
    polyline of ``shapes`` (``(k, 2)`` arrays resampled at the stations), then
    smooth random perturbations of the line, ``starts`` in all. Infeasible
    routes get a penalty; with ``max_leg`` every nm a leg exceeds it costs 10
    (an exact penalty: a nm of route costs about alpha / u). Returns
    ``(S, route, details)``; S is the reference cost of the best route.
    """
    from scipy.optimize import minimize

    ref = case.reference
    rng = np.random.default_rng(seed)
    best = (math.inf, None)
    details = []
    for n in n_interior:
        base = np.linspace(ref.start, ref.end, n + 2)
        f = np.linspace(0, 1, n + 2)
        inits = [base[1:-1].copy()]
        for shape in shapes:
            shape = np.asarray(shape, float)
            along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(shape, axis=0).T))])
            t = f * along[-1]
            inits.append(np.stack([np.interp(t, along, shape[:, 0]), np.interp(t, along, shape[:, 1])], axis=1)[1:-1])
        while len(inits) < starts:
            x0 = base[1:-1].copy()
            amp = rng.normal(0.0, 15.0, size=3)
            x0[:, 1] += sum(amp[k] * np.sin((k + 1) * np.pi * f[1:-1]) for k in range(3))
            inits.append(x0)

        def objective(flat, n=n):
            route = np.vstack([ref.start, flat.reshape(n, 2), ref.end])
            res = route_cost(ref, route)
            value = res["S"] if res["feasible"] else 1e3 + 1e2 * res["violations"]
            if max_leg is not None:
                value += 10.0 * float(np.sum(np.maximum(res["leg_length"] - max_leg, 0.0)))
            return value

        for s, x0 in enumerate(inits[:max(starts, 1)]):
            out = minimize(objective, x0.ravel(), method="Powell", options={"maxfev": maxfev, "xtol": 1e-6, "ftol": 1e-12})
            # a second pass from the result (Powell restarts its directions)
            out = minimize(objective, out.x, method="Powell", options={"maxfev": maxfev, "xtol": 1e-7, "ftol": 1e-13})
            route = np.vstack([ref.start, out.x.reshape(n, 2), ref.end])
            res = route_cost(ref, route)
            legs_ok = max_leg is None or float(res["leg_length"].max()) <= max_leg * (1 + 1e-6)
            S = res["S"] if res["feasible"] and legs_ok else math.inf
            details.append((n, s, S, int(out.nfev)))
            if S < best[0]:
                best = (S, route)
    return best[0], best[1], details


# ---------------------------------------------------------------------------
# Running the project


@contextlib.contextmanager
def round_clock():
    """Timestamps after every compiled tempering round of ``solve``/``run_batch``."""
    import jax
    import shiproute_jax.annealing as solver_module

    original = solver_module.tempering_round
    stamps = {"first_start": None, "starts": [], "ends": []}

    def wrapped(*args, **kwargs):
        now = time.perf_counter()
        if stamps["first_start"] is None:
            stamps["first_start"] = now
        stamps["starts"].append(now)
        out = original(*args, **kwargs)
        jax.block_until_ready(out)
        stamps["ends"].append(time.perf_counter())
        return out

    solver_module.tempering_round = wrapped
    try:
        yield stamps
    finally:
        solver_module.tempering_round = original


def first_time_at(best_per_round, stamps, t_call, target):
    """Seconds from the call to the end of the first round whose best energy is <= target."""
    if target is None:
        return None, None
    hits = np.nonzero(np.asarray(best_per_round) <= target)[0]
    if hits.size == 0:
        return None, None
    r = int(hits[0])
    if r == 0:
        return stamps["first_start"] - t_call, 0
    return stamps["ends"][r - 1] - t_call, r


def timed_solve(problem, seed=0, target=None, reference=None) -> dict:
    """``solve`` with wall (from the call), time to target and the reference cost of the route."""
    from shiproute_jax.solver import solve

    with round_clock() as stamps:
        t_call = time.perf_counter()
        result = solve(problem, seed=seed)
        wall = time.perf_counter() - t_call
    diag = result.diagnostics
    best_per_round = np.asarray(diag.best_energy).min(axis=-1)
    S_ref = route_cost(reference, result.route)["S"] if reference is not None else None
    S = float(result.cost["S"])
    t_target, round_hit = first_time_at(best_per_round, stamps, t_call, target)
    kept_initial = any(row["name"] == result.best_family and abs(row["S"] - row["initial_S"]) <= 1e-9 * abs(row["initial_S"])
                       for row in result.families)
    kernel_round_hit = round_hit
    if target is not None and S > target:
        # the kernel's best energy was within target but the returned route is not (its legs were
        # split, or the kernel energy differs from the exact cost): the target was not reached
        t_target, round_hit = None, None
    if t_target is None and target is not None and S <= target:
        # only the returned route is within target: the polish, or the initial route kept by solve
        t_target, round_hit = wall, ("initial route" if kept_initial else "final")
    finite = best_per_round[np.isfinite(best_per_round)]
    kernel_below = float((finite.min() - S) / abs(S)) if finite.size else None
    rounds = max(len(diag.acceptance), 1)
    durations = np.array(stamps["ends"]) - np.array(stamps["starts"])
    return {
        "seed": int(seed),
        "S": S,
        "S_reference": S_ref,
        "feasible": bool(result.feasible),
        "wall_s": wall,
        "time_to_target_s": t_target,
        "round_hit": round_hit,
        "kernel_round_hit": kernel_round_hit,  # first round whose kernel best was within target
        "kernel_best_vs_final": kernel_below,  # (min kernel best energy - returned S) / |S|; < 0: kernel saw better
        "evaluations": int(result.evaluations),
        "proposals": int(diag.proposals),
        "exact_evaluations": int(diag.exact_evaluations),
        "compile_s": float(diag.compile_seconds),
        "kernel_s": float(diag.kernel_seconds),
        "rounds": rounds,
        "round_s": durations.tolist(),  # per compiled round (round 0 includes its compilation)
        "median_round_s": float(np.median(durations[1:])) if durations.size > 1 else None,
        "setup_s": (stamps["first_start"] - t_call) if stamps["first_start"] is not None else None,
        "round_end_s": [e - t_call for e in stamps["ends"]],  # from the call to the end of each round
        "best_per_round": best_per_round.tolist(),
        "points": int(result.route.shape[0]),
        "family": result.best_family,
        "kept_initial": bool(kept_initial),  # solve returned the family's initial polyline (better than annealed)
        "kernel_feasible_rounds": int(np.isfinite(best_per_round).sum()),
        "families": int(result.initial_routes),
        "route": result.route.tolist(),
    }


def _case_from_spec(spec: dict) -> tuple:
    spec = dict(spec)
    name = spec.pop("case")
    optimiser = spec.pop("optimiser", {}) or {}
    case = make_case(name, **spec)
    problem = case.problem
    if optimiser:
        problem = problem.replace(optimiser=problem.optimiser.replace(**optimiser))
    return case, problem


def cold_project_runs(spec: dict, seeds, target=None, warm_repeat=True, timeout=900) -> list[dict]:
    """One fresh Python process per seed: a cold ``solve`` (compile included) then a warm repeat."""
    runs = []
    env = dict(os.environ)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env["SHIPROUTE_CACHE"] = "off"
    for seed in seeds:
        cmd = [sys.executable, str(pathlib.Path(__file__).resolve()), "solve-case", "--spec", json.dumps(spec),
               "--seed", str(seed)]
        if target is not None:
            cmd += ["--target", repr(float(target))]
        if warm_repeat:
            cmd.append("--warm")
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=str(ROOT), timeout=timeout)
        if proc.returncode != 0:
            raise RuntimeError(f"solve-case failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return runs


def _solve_case_main(argv) -> int:
    parser = argparse.ArgumentParser(prog="common.py solve-case")
    parser.add_argument("--spec", required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--target", type=float)
    parser.add_argument("--warm", action="store_true")
    args = parser.parse_args(argv)
    import warnings

    warnings.simplefilter("ignore")
    case, problem = _case_from_spec(json.loads(args.spec))
    run = timed_solve(problem, seed=args.seed, target=args.target, reference=case.reference)
    if args.warm:
        warm = timed_solve(problem, seed=args.seed, target=args.target, reference=case.reference)
        run["warm_wall_s"] = warm["wall_s"]
        run["warm_time_to_target_s"] = warm["time_to_target_s"]
    print(json.dumps(run))
    return 0


# ---------------------------------------------------------------------------
# Running a baseline


def run_baseline(name, case: Case, seed, time_limit_s, target_S=None, max_evaluations=None, **options) -> dict:
    """A baseline on the case's reference problem; adds the time the target was first reached."""
    fn = get_baseline(name)
    res = fn(case.reference, case.n_waypoints, seed, max_evaluations, time_limit_s, target_S=target_S, **options)
    t_target = None
    evals_target = None
    if target_S is not None:
        for evals, wall, best in res["history"]:
            if best <= target_S:
                t_target, evals_target = wall, evals
                break
    res["time_to_target_s"] = t_target
    res["evaluations_to_target"] = evals_target
    return res


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "solve-case":
        sys.exit(_solve_case_main(sys.argv[2:]))
    print(__doc__)
