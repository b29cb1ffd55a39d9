"""The ``shiproute`` command line (docs/cli.md).

Every user mistake ends in one line on standard error naming the file, key or
value, and exit status 2; never a traceback. Set ``SHIPROUTE_DEBUG=1`` to see
tracebacks of internal errors (exit status 3).

Outputs are safe: every output path is checked before solving (all
different, none an input, each writable), and all of a command's files are
written to temporaries and renamed into place together at the end
(:mod:`shiproute_jax.io.outputs`), so a failure or Ctrl-C (exit 130) leaves
the files of an earlier run as they were.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import sys
import time

from .errors import ShiprouteError
from .io.outputs import EXIT_INTERRUPTED, INTERRUPTED_MESSAGE, PendingOutputs, check_output_paths
from .straightening import loop_note

EXIT_INFEASIBLE = 1
EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 3
# Seeds are integers in [0, 2^32) (docs/scenario.md).
MAX_SEED = 2**32 - 1
# A route given to `evaluate` must begin and finish this close to the scenario's ends (nm).
ROUTE_END_TOLERANCE_NM = 0.01
# Route longitudes beyond one and a half turns are junk, not a route that crosses the antimeridian.
_MAX_ROUTE_LONGITUDE = 540.0
OUTPUT_OPTIONS = ("out", "geojson", "gpx", "csv", "plot")
NO_FEASIBLE_ROUTE = "no feasible route was found"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every user error
        raise ShiprouteError(f"{self.prog}: {message}")


def parse_seed(text) -> int:
    """A seed as given on the command line: an integer in [0, 2^32)."""
    try:
        seed = int(str(text).strip(), 10)
    except ValueError:
        seed = None
    if seed is None or not 0 <= seed <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, {MAX_SEED}], got {str(text)!r}")
    return seed


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="shiproute", description="Ship weather routing by parallel-tempering simulated annealing.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def add_run_options(p):
        p.add_argument("--seed", type=parse_seed, help="override the scenario's [optimiser] seed (0 .. 2^32 - 1)")
        p.add_argument("--snap", action="store_true", help="move a start or end on land to the nearest open water")
        p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")
        p.add_argument("--verbose", "-v", action="store_true", help="print a summary of the optimiser's diagnostics")
        p.add_argument(
            "--ensemble", help="for a field with ensemble members: mean (expected cost), worst, or a member index"
        )

    def add_exports(p):
        p.add_argument("--geojson", type=pathlib.Path, help="write the route as a GeoJSON FeatureCollection")
        p.add_argument("--gpx", type=pathlib.Path, help="write the route as a GPX 1.1 route")
        p.add_argument("--csv", type=pathlib.Path, help="write one row per waypoint")
        p.add_argument("--plot", type=pathlib.Path, help="write a PNG map of field, obstacles and routes")

    solve = sub.add_parser("solve", help="optimise the route of a scenario")
    solve.add_argument("scenario", type=pathlib.Path)
    solve.add_argument("--out", type=pathlib.Path, required=True, help="result JSON")
    add_run_options(solve)
    add_exports(solve)

    evaluate = sub.add_parser("evaluate", help="print the cost of a given route")
    evaluate.add_argument("scenario", type=pathlib.Path)
    evaluate.add_argument("route", type=pathlib.Path, help="JSON with a 'route' key, or GeoJSON")
    evaluate.add_argument("--snap", action="store_true", help=argparse.SUPPRESS)

    sweep = sub.add_parser("sweep", help="solve a study: alphas x departures x ensemble members in one batch")
    sweep.add_argument("scenario", type=pathlib.Path)
    sweep.add_argument("--alpha", help="comma-separated alphas, e.g. 0.1,0.5,0.9")
    sweep.add_argument(
        "--departures",
        help="comma-separated departures: ISO date-times (2026-01-15T06:00) or hours after the scenario's",
    )
    sweep.add_argument("--departure-every", help="a departure axis from the scenario's departure: the step, e.g. 3h")
    sweep.add_argument("--count", help="the number of departures of --departure-every")
    sweep.add_argument(
        "--members", help="solve each ensemble member alone, in one batch: all, or indices such as 0,3,5"
    )
    sweep.add_argument("--max-memory", help="memory the study may use, e.g. 8GiB (default: the available memory)")
    sweep.add_argument("--out", type=pathlib.Path, required=True, help="study.nc (xarray Dataset) or sweep JSON")
    sweep.add_argument("--plot", type=pathlib.Path, help="write a PNG of the Pareto front and routes")
    add_run_options(sweep)

    demo = sub.add_parser("demo", help="the paper's field test: Thessaloniki to Agios Nikolaos on shipped data")
    demo.add_argument("--out", type=pathlib.Path, default=pathlib.Path("demo_result.json"))
    demo.add_argument("--plot", type=pathlib.Path, default=None)
    demo.add_argument("--seed", type=parse_seed, default=None)
    demo.add_argument("--quiet", "-q", action="store_true")
    demo.add_argument("--verbose", "-v", action="store_true")
    add_exports_demo = demo.add_argument_group("exports")
    add_exports_demo.add_argument("--geojson", type=pathlib.Path)
    add_exports_demo.add_argument("--gpx", type=pathlib.Path)
    add_exports_demo.add_argument("--csv", type=pathlib.Path)
    return parser


# --------------------------------------------------------------------------
# Outputs


def check_outputs(args) -> None:
    """Before any work: every output path of ``args`` distinct, none an input, each writable."""
    outputs = [(f"--{name}", getattr(args, name, None)) for name in OUTPUT_OPTIONS]
    inputs = [("the scenario", getattr(args, "scenario", None)), ("the route file", getattr(args, "route", None))]
    check_output_paths(outputs, inputs)


def _stage_plot(pending: PendingOutputs, path, draw) -> None:
    """Stage a PNG drawn by ``draw(temporary_path)``; errors name ``path``, not the temporary."""

    def write(temporary):
        try:
            draw(temporary)
        except ShiprouteError as error:
            raise ShiprouteError(str(error).replace(str(temporary), str(path))) from None

    pending.stage(path, write, "PNG")


def reported_result(problem, result):
    """``result`` as it is written: routes in the user's longitude convention (ends as given)."""
    import dataclasses

    snapped = [
        {**entry, "to": problem.reported_route([entry["to"]])[0].tolist()} if "to" in entry else entry
        for entry in (result.snapped or [])
    ]
    return dataclasses.replace(
        result,
        route=problem.reported_route(result.route),
        initial_polylines=[problem.reported_route(polyline) for polyline in (result.initial_polylines or [])],
        snapped=snapped,
    )


def infeasibility_reasons(problem, route) -> list[str]:
    """Why ``route`` is infeasible, in words (the ``reasons`` of docs/cli.md, Result JSON); empty for a feasible route."""
    from .solver import evaluate_exact

    return list(evaluate_exact(problem, route).reasons)


def result_payload(problem, result) -> dict:
    """The result's JSON object; an infeasible one carries ``reasons``."""
    payload = reported_result(problem, result).to_json()
    if not result.feasible and not [reason for reason in payload.get("reasons") or [] if reason != NO_FEASIBLE_ROUTE]:
        payload["reasons"] = infeasibility_reasons(problem, result.route) or [NO_FEASIBLE_ROUTE]
    return payload


def write_outputs(args, problem, result) -> None:
    """Write ``--out`` and every export of ``args`` whole, all renamed into place together."""
    from .io import export

    reported = reported_result(problem, result)
    with PendingOutputs(make_parents=True) as pending:
        pending.stage_text(args.out, export.json_text(result_payload(problem, result), "result"), "JSON")
        if getattr(args, "geojson", None):
            pending.stage_text(args.geojson, export.geojson_text(reported, problem), "GeoJSON")
        if getattr(args, "gpx", None):
            pending.stage_text(args.gpx, export.route_gpx(reported, problem), "GPX")
        if getattr(args, "csv", None):
            pending.stage_text(args.csv, export.route_csv(reported, problem), "CSV", newline="")
        if getattr(args, "plot", None):
            from .plotting import result_plot

            _stage_plot(pending, args.plot, lambda temporary: result_plot(problem, result, temporary))
        pending.commit()


# --------------------------------------------------------------------------
# solve


def _load_problem(args):
    from .io.scenario import load_scenario
    from .problem import problem_from_scenario

    scenario = load_scenario(args.scenario)
    if getattr(args, "snap", False) and scenario.obstacles is not None:
        import dataclasses

        scenario = dataclasses.replace(scenario, obstacles=dataclasses.replace(scenario.obstacles, snap=True))
    problem = problem_from_scenario(scenario)
    mode = getattr(args, "ensemble", None)
    if mode is not None:
        from .problem import with_ensemble

        mode = int(mode) if mode.strip().isdigit() else mode.strip()
        problem = with_ensemble(problem, mode, problem.member_weights, origin=f"--ensemble {args.ensemble}")
    return problem


def _say(args, message: str) -> None:
    if not getattr(args, "quiet", False):
        print(message, file=sys.stderr)


def _summary(args, result) -> None:
    cost = result.cost
    status = "feasible" if result.feasible else "INFEASIBLE"
    _say(
        args,
        f"S = {cost['S']:.6g}  T = {cost['T']:.6g} h  C = {cost['C']:.6g}  length = {cost['length_nm']:.6g} nm  "
        f"({status}; {result.initial_routes} initial route(s), best family {result.best_family}; "
        f"{result.wall_seconds:.1f} s)",
    )
    for note in result.warnings:
        _say(args, f"warning: {note}")
    for note in getattr(result.diagnostics, "convergence_notes", []):
        _say(args, f"note: not converged: {note}")
    loops = getattr(result.diagnostics, "loops", None)
    if loops and loops["loops_found"] > loops["loops_removed"]:
        _say(args, f"note: {loop_note(loops)}")
    for snap in result.snapped:
        _say(args, f"note: {snap['point']} moved {snap['moved_nm']:.3f} nm to open water at {snap['to']}")
    if getattr(args, "verbose", False):
        _say(args, json.dumps(result.diagnostics.summary()))
        for row in result.families:
            _say(
                args, f"  family {row['name']}: S = {row['S']:.6g} ({'feasible' if row['feasible'] else 'infeasible'})"
            )


def cmd_solve(args) -> int:
    check_outputs(args)
    problem = _load_problem(args)
    from .solver import solve

    result = solve(problem, seed=args.seed, progress=not args.quiet)
    write_outputs(args, problem, result)
    _summary(args, reported_result(problem, result))
    return 0 if result.feasible else EXIT_INFEASIBLE


# --------------------------------------------------------------------------
# evaluate


def _short(value) -> str:
    text = " ".join(repr(value).splitlines())
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _route_points(coordinates, path) -> list[tuple[float, float]]:
    """``[x, y]`` (or ``[x, y, z]``) pairs of real numbers, at least two, all finite."""
    if not isinstance(coordinates, list) or len(coordinates) < 2:
        count = len(coordinates) if isinstance(coordinates, list) else type(coordinates).__name__
        raise ShiprouteError(f"{path}: a route needs at least two [x, y] points, got {count}")
    points = []
    for index, point in enumerate(coordinates):
        if not isinstance(point, list) or len(point) < 2 or not all(_is_number(v) for v in point[:2]):
            raise ShiprouteError(f"{path}: route point {index} = {_short(point)} is not a pair of numbers [x, y]")
        x, y = (float(v) if abs(v) < 1e308 else math.inf for v in point[:2])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ShiprouteError(f"{path}: route point {index} = {_short(point)} has non-finite coordinates")
        points.append((x, y))
    return points


def _check_route_on_sphere(points, path) -> None:
    for index, (lon, lat) in enumerate(points):
        if not -90.0 <= lat <= 90.0:
            raise ShiprouteError(f"{path}: route point {index} latitude = {lat:g} is outside [-90, 90]")
        if not -_MAX_ROUTE_LONGITUDE <= lon <= _MAX_ROUTE_LONGITUDE:
            raise ShiprouteError(
                f"{path}: route point {index} longitude = {lon:g} is outside "
                f"[{-_MAX_ROUTE_LONGITUDE:g}, {_MAX_ROUTE_LONGITUDE:g}]"
            )


def check_route_ends(route, problem, path) -> None:
    """Refuse a route that does not begin at the problem's start and finish at its end (0.01 nm).

    ``problem.start``/``problem.end`` are the snapped points when snapping
    moved them. Distances are great-circle on the sphere (longitudes may
    differ by 360), Euclidean on the plane.
    """
    from .io.scenario import straight_line_nm

    snapped = {entry.get("point") for entry in getattr(problem, "snapped", ()) if isinstance(entry, dict)}
    for name, index, verb in (("start", 0, "begin"), ("end", -1, "finish")):
        given, expected = route[index], problem.start if name == "start" else problem.end
        off = straight_line_nm(tuple(map(float, given)), tuple(map(float, expected)), problem.geometry)
        if off > ROUTE_END_TOLERANCE_NM:
            which = "first" if name == "start" else "last"
            where = f"the scenario's {name}" + (" (snapped to open water)" if name in snapped else "")
            raise ShiprouteError(
                f"{path}: the route's {which} point ({float(given[0]):g}, {float(given[1]):g}) is {off:.3f} nm from "
                f"{where} ({float(expected[0]):g}, {float(expected[1]):g}); a route must {verb} there "
                f"(within {ROUTE_END_TOLERANCE_NM:g} nm)"
            )


def _read_route(path: pathlib.Path, geometry: str = "plane"):
    """The route in a JSON file (a ``route`` key, or GeoJSON) as an ``(n, 2)`` float array."""
    import numpy as np

    try:
        payload = json.loads(path.read_bytes().decode("utf-8").removeprefix("\ufeff"))
    except FileNotFoundError:
        raise ShiprouteError(f"{path}: no such route file") from None
    except IsADirectoryError:
        raise ShiprouteError(f"{path}: is a folder, not a route file") from None
    except OSError as error:
        raise ShiprouteError(f"{path}: cannot read route file ({error.strerror or type(error).__name__})") from None
    except UnicodeDecodeError as error:
        raise ShiprouteError(f"{path}: route file is not UTF-8 text ({error.reason} at byte {error.start})") from None
    except json.JSONDecodeError as error:
        raise ShiprouteError(f"{path}: not valid JSON ({error.msg} at line {error.lineno})") from None
    except RecursionError:
        raise ShiprouteError(f"{path}: not valid JSON (nested too deeply)") from None
    coordinates = _route_coordinates(payload)
    if coordinates is None:
        raise ShiprouteError(f"{path}: no route found (expected a 'route' key or a GeoJSON LineString)")
    points = _route_points(coordinates, path)
    if geometry == "sphere":
        _check_route_on_sphere(points, path)
    return np.asarray(points, dtype=np.float64)


def _route_coordinates(payload):
    if not isinstance(payload, dict):
        return None
    if "route" in payload:
        return payload["route"]
    kind = payload.get("type")
    if kind == "LineString":
        return payload.get("coordinates")
    if kind == "Feature":
        geometry = payload.get("geometry")
        return _route_coordinates(geometry if isinstance(geometry, dict) else {})
    if kind == "FeatureCollection":
        for feature in payload.get("features") or []:
            found = _route_coordinates(feature if isinstance(feature, dict) else {})
            if found is not None:
                return found
    return None


def cmd_evaluate(args) -> int:
    _read_route(args.route)  # a broken route file is named before the scenario is loaded
    problem = _load_problem(args)
    route = problem.route_on_turn(_read_route(args.route, problem.geometry))
    check_route_ends(route, problem, args.route)
    from .io.export import json_text

    print(json_text(evaluation_payload(problem, route), "evaluate", indent=None), end="")
    return 0


def evaluation_payload(problem, route) -> dict:
    """``evaluate``'s JSON: the cost parts and ``feasible``, with ``reasons`` when it is not."""
    from .solver import evaluate_exact

    cost = evaluate_exact(problem, route)
    payload = {**cost.cost_dict(), "feasible": cost.feasible}
    if cost.member_S is not None:
        payload.update(ensemble=problem.ensemble, member_S=[float(v) for v in cost.member_S])
    if not cost.feasible:
        payload["reasons"] = list(cost.reasons)
    return payload


# --------------------------------------------------------------------------
# sweep, demo


def _axis_items(text: str, option: str) -> list[str]:
    """The comma-separated items of an axis option; an empty axis is refused."""
    items = [item.strip() for item in text.split(",")]
    if not any(items):
        raise ShiprouteError(f"{option}: the axis is empty; give at least one value")
    return items


def _distinct(values, shown, option: str) -> list:
    """``values`` with a repeated one refused (``shown`` are the values as given)."""
    seen = {}
    for value, text in zip(values, shown):
        if value in seen:
            same = "" if seen[value] == text else f" (the same as {seen[value]})"
            raise ShiprouteError(f"{option}: {text} is given twice{same}; each value of an axis must be distinct")
        seen[value] = text
    return list(values)


def _parse_alphas(text: str):
    values = []
    for item in _axis_items(text, "--alpha"):
        try:
            value = float(item)
        except ValueError:
            raise ShiprouteError(f"--alpha: {item!r} is not a number") from None
        if not 0.0 <= value <= 1.0:
            raise ShiprouteError(f"--alpha: {value} is outside [0, 1]")
        values.append(value)
    return _distinct(values, [str(v) for v in values], "--alpha")


def _parse_members(text: str) -> list[int] | None:
    if text.strip() == "all":
        return None
    members = []
    for item in _axis_items(text, "--members"):
        if not item.isdigit():
            raise ShiprouteError(f"--members: {item!r} is not a member index (or say all)")
        members.append(int(item))
    return _distinct(members, [str(m) for m in members], "--members")


_DURATION_UNITS = {"min": 1 / 60, "m": 1 / 60, "h": 1.0, "d": 24.0}


def _parse_hours(text: str, option: str) -> float:
    """A duration such as 3h, 90min, 1.5d or a bare number of hours."""
    item = text.strip().lower()
    for unit, hours in _DURATION_UNITS.items():
        if item.endswith(unit):
            item, scale = item[: -len(unit)], hours
            break
    else:
        scale = 1.0
    try:
        value = float(item) * scale
    except ValueError:
        raise ShiprouteError(f"{option}: {text!r} is not a duration (say 3h, 90min or 1d)") from None
    if not math.isfinite(value):
        raise ShiprouteError(f"{option}: {text!r} is not a finite duration")
    return value


def _departure_spec(args):
    """What the departure options say, checked before any work: None, or a list of ISO strings or hours."""
    given = args.departures is not None, args.departure_every is not None, args.count is not None
    if given[0] and (given[1] or given[2]):
        raise ShiprouteError("sweep: give either --departures or --departure-every with --count, not both")
    if given[1] != given[2]:
        raise ShiprouteError("sweep: --departure-every and --count go together (e.g. --departure-every 3h --count 16)")
    if given[0]:
        return _axis_items(args.departures, "--departures")
    if not given[1]:
        return None
    step = _parse_hours(args.departure_every, "--departure-every")
    if step <= 0:
        raise ShiprouteError(f"--departure-every: {args.departure_every!r} must be a positive duration")
    if not args.count.strip().isdigit():
        raise ShiprouteError(f"--count: {args.count!r} is not a whole number of departures")
    if int(args.count) == 0:
        raise ShiprouteError("--count: 0 departures make an empty axis; give at least one")
    return [step * i for i in range(int(args.count))]


def _departure_hours(problem, spec) -> list[float] | None:
    """The departure axis in hours after the scenario's departure; repeated departures are refused."""
    if spec is None:
        return None
    hours, shown = [], []
    for item in spec:
        if isinstance(item, float):
            hours.append(item)
            shown.append(f"{item:g} h")
            continue
        try:
            hours.append(float(item))
        except ValueError:
            hours.append(_hours_after_departure(problem, item))
        shown.append(item)
    return _distinct([round(h, 6) for h in hours], shown, "--departures" if isinstance(spec[0], str) else "--count")


def _hours_after_departure(problem, text: str) -> float:
    import numpy as np

    from .io.scenario import to_datetime64

    moment = to_datetime64(text, "--departures", key="a departure")
    if problem.departure is None:
        raise ShiprouteError(
            f"--departures: {text} is a date-time, but {problem.source} has no departure date "
            "(its field's times are hours); give hours after departure instead"
        )
    return float((moment - problem.departure) / np.timedelta64(1, "s")) / 3600.0


def _parse_memory(text) -> int | None:
    if text is None:
        return None
    units = {
        "kib": 2**10,
        "mib": 2**20,
        "gib": 2**30,
        "tib": 2**40,
        "kb": 1e3,
        "mb": 1e6,
        "gb": 1e9,
        "tb": 1e12,
        "b": 1,
    }
    item = text.strip().lower()
    scale = next((units[u] for u in units if item.endswith(u)), 1)
    number = item[: len(item) - next((len(u) for u in units if item.endswith(u)), 0)]
    try:
        value = float(number) * scale
    except ValueError:
        raise ShiprouteError(f"--max-memory: {text!r} is not an amount of memory (say 8GiB or 500MB)") from None
    if not value > 0 or not math.isfinite(value):
        raise ShiprouteError(f"--max-memory: {text!r} must be a positive amount of memory")
    return int(value)


def is_netcdf(path: pathlib.Path) -> bool:
    """``--out`` names a NetCDF study (by its suffix); anything else is written as JSON."""
    return path.suffix.lower() in (".nc", ".nc4", ".netcdf")


def cmd_sweep(args) -> int:
    alphas = _parse_alphas(args.alpha) if args.alpha is not None else None
    members = _parse_members(args.members) if args.members is not None else None
    departures = _departure_spec(args)
    if args.alpha is None and args.members is None and departures is None:
        raise ShiprouteError("sweep: give at least one axis: --alpha, --departures (or --departure-every) or --members")
    memory = _parse_memory(args.max_memory)
    check_outputs(args)
    problem = _load_problem(args)
    from .studies import run_study

    if args.members is not None and members is None:
        members = list(range(problem.with_ensemble("mean").members)) if problem.member_values is not None else []
        if not members:
            raise ShiprouteError(f"{problem.source}: --members needs a field with a member (or number) dimension")
    t0 = time.perf_counter()
    study = run_study(
        problem,
        alphas=alphas,
        departure_hours=_departure_hours(problem, departures),
        members=members,
        seed=args.seed,
        progress=not args.quiet,
        memory_limit=memory,
    )
    wall = time.perf_counter() - t0
    _write_study(args, problem, study, wall)
    _say(args, f"{len(study.entries)} problems ({' x '.join(study.axes.present())}) solved in {wall:.1f} s")
    return 0


def _write_study(args, problem, study, wall: float) -> None:
    """Write ``--out`` (NetCDF or JSON by suffix) and ``--plot`` whole, renamed into place together."""
    from .io.export import json_text

    results = study.results_json()
    for entry in results:
        entry["route"] = problem.reported_route(entry["route"]).tolist()
    payload = {"results": results, "wall_seconds": wall}
    seed = problem.optimiser.seed if args.seed is None else args.seed
    with PendingOutputs(make_parents=True) as pending:
        if is_netcdf(args.out):
            from .io.study_dataset import study_dataset, write_study_netcdf

            study.wall_seconds = wall
            dataset = study_dataset(study, problem, seed, reported_route=problem.reported_route)
            pending.stage(args.out, lambda temporary: write_study_netcdf(dataset, temporary), "NetCDF")
        else:
            pending.stage_text(args.out, json_text(payload, "sweep"), "JSON")
        if args.plot:
            from .plotting import sweep_plot

            _stage_plot(pending, args.plot, lambda temporary: sweep_plot(problem, payload["results"], temporary))
        pending.commit()


def cmd_demo(args) -> int:
    from .demo import run_demo

    return run_demo(args)


COMMANDS = {"solve": cmd_solve, "evaluate": cmd_evaluate, "sweep": cmd_sweep, "demo": cmd_demo}


# --------------------------------------------------------------------------
# Entry point


def _usable_cache(location: str) -> pathlib.Path | None:
    """The cache folder, created if needed, when new files can really be made in it; else None."""
    from .io.outputs import can_create_in

    folder = pathlib.Path(location).expanduser()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError):
        return None
    return folder if folder.is_dir() and can_create_in(folder) is None else None


def enable_compilation_cache() -> None:
    """Keep compiled kernels on disk so that a second run skips XLA compilation.

    The cache lives in ``$SHIPROUTE_CACHE`` (default ``~/.cache/shiproute_jax``);
    ``SHIPROUTE_CACHE=off`` disables it (cold runs, e.g. for benchmarks). A
    cache that cannot be written only costs time: it is skipped silently, and
    jax's warnings about cache entries it fails to read or write are muted.
    """
    location = os.environ.get("SHIPROUTE_CACHE", str(pathlib.Path.home() / ".cache" / "shiproute_jax"))
    if location.strip().lower() in ("off", "0", "none", ""):
        return
    folder = _usable_cache(location)
    if folder is None:
        return
    import logging
    import warnings

    import jax

    warnings.filterwarnings(
        "ignore", message=r"Error (writing|reading) persistent compilation cache", category=UserWarning
    )
    for name in ("jax._src.compilation_cache", "jax._src.compiler", "jax._src.cache_key", "jax._src.lru_cache"):
        logging.getLogger(name).setLevel(logging.ERROR)
    try:
        jax.config.update("jax_compilation_cache_dir", str(folder))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except (OSError, ValueError):
        pass


def main(argv=None) -> int:
    """Run the command line; returns the exit status (docs/cli.md, Exit statuses).

    Called as the program (no ``argv``), Ctrl-C at any moment ends it with
    ``shiproute: interrupted`` and status 130, leaving no half-written file
    (see :func:`shiproute_jax.io.outputs.install_interrupt_guard`).
    """
    if argv is None:
        from .io.outputs import install_interrupt_guard

        install_interrupt_guard()
    import warnings

    from .errors import IllPosedWarning

    try:
        args = _build_parser().parse_args(argv)
        enable_compilation_cache()
        with warnings.catch_warnings():
            # The summary says it once (and -q silences it): no second copy from Python's warnings.
            warnings.simplefilter("ignore", IllPosedWarning)
            return COMMANDS[args.command](args)
    except ShiprouteError as error:
        print(f"shiproute: error: {' '.join(str(error).splitlines())}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(INTERRUPTED_MESSAGE, file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as error:  # noqa: BLE001 - the last line of defence against tracebacks
        if os.environ.get("SHIPROUTE_DEBUG"):
            raise
        print(
            f"shiproute: internal error: {type(error).__name__}: {' '.join(str(error).splitlines())[:300]} "
            "(set SHIPROUTE_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
