"""``shiproute sweep``: a study over alphas, departures, ensemble members and arrival times in one batch (docs/cli.md)."""

from __future__ import annotations

import math
import pathlib
import time

from ..errors import ShiprouteError
from ..io.outputs import PendingOutputs
from .outputs import check_outputs, stage_plot
from .solve import load_problem_from, say
from .study_cluster import check_cluster_flags, study_options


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
        # isdecimal, not isdigit: int() refuses digits such as "³" that isdigit accepts.
        if not item.isdecimal():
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


MAX_DEPARTURES = 100_000  # departures of one study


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
    if not args.count.strip().isdecimal():
        raise ShiprouteError(f"--count: {args.count!r} is not a whole number of departures")
    count = int(args.count)
    if count == 0:
        raise ShiprouteError("--count: 0 departures make an empty axis; give at least one")
    if count > MAX_DEPARTURES:
        raise ShiprouteError(
            f"--count: {count} departures is more than a study takes ({MAX_DEPARTURES}; a year of 3-hourly "
            "departures is 2920): split the study"
        )
    return EveryDepartures(step, count)


class EveryDepartures(tuple):
    """``(step, count)``: departures ``0, step, ..., (count - 1) step`` hours, checked against the forecast before
    the list is made."""

    def __new__(cls, step: float, count: int):
        return super().__new__(cls, (float(step), int(count)))


def _departure_hours(problem, spec, args=None) -> list[float] | None:
    """The departure axis in hours after the scenario's departure; repeated departures are refused.

    On a field without a time axis every departure meets the same sea: that is said (not refused).
    """
    if spec is None:
        return None
    if problem.field.steady and args is not None:
        say(args, "note: the field has no time axis, so every departure of the study meets the same sea")
    if isinstance(spec, EveryDepartures):
        from ..studies import check_departures

        step, count = spec
        check_departures(problem, [step * (count - 1)])  # the last one first: a count too large fails at once
        spec = [step * i for i in range(count)]
    hours, shown = [], []
    for item in spec:
        if isinstance(item, float):
            hours.append(item)
            shown.append(f"{item:g} h")
            continue
        try:
            value = float(item)
        except ValueError:
            value = _hours_after_departure(problem, item)
        if not math.isfinite(value):
            raise ShiprouteError(f"--departures: {item!r} is not a finite number of hours after departure")
        hours.append(value)
        shown.append(item)
    return _distinct([round(h, 6) for h in hours], shown, "--departures" if isinstance(spec[0], str) else "--count")


def _hours_after_departure(problem, text: str, option: str = "--departures") -> float:
    import numpy as np

    from ..io.validate import to_datetime64

    moment = to_datetime64(text, option, key="a departure" if option == "--departures" else "an arrival")
    if problem.departure is None:
        raise ShiprouteError(
            f"{option}: {text} is a date-time, but {problem.source} has no departure date "
            "(its field's times are hours); give hours after departure instead"
        )
    return float((moment - problem.departure) / np.timedelta64(1, "s")) / 3600.0


def _is_date_time(text: str) -> bool:
    from ..io.validate import to_datetime64

    try:
        to_datetime64(text, "--arrival")
    except ShiprouteError:
        return False
    return True


def _arrival_hours(problem, text, departure_axis: bool) -> list[float] | None:
    """The ``--arrival`` axis as hours after departure: durations (30, 36h, 1.5d) or ISO date-times.

    A date-time is read against the scenario's departure, so it cannot be
    combined with a departure axis (each departure would need its own).
    """
    if text is None:
        return None
    hours, shown = [], []
    for item in _axis_items(text, "--arrival"):
        try:
            value = _parse_hours(item, "--arrival")
        except ShiprouteError:
            if not _is_date_time(item):
                raise ShiprouteError(
                    f"--arrival: {item!r} is neither a finite duration (30, 36h, 1.5d) nor an ISO date-time"
                ) from None
            if departure_axis:
                raise ShiprouteError(
                    f"--arrival: {item!r} is a date-time, which with a departure axis would mean a different "
                    "passage time for each departure; give hours after departure instead"
                ) from None
            value = _hours_after_departure(problem, item, "--arrival")
        hours.append(value)
        shown.append(item)
    return _distinct([round(h, 6) for h in hours], shown, "--arrival")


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
    if args.alpha is None and args.members is None and departures is None and args.arrival is None:
        raise ShiprouteError(
            "sweep: give at least one axis: --alpha, --departures (or --departure-every), --members or --arrival"
        )
    memory = _parse_memory(args.max_memory)
    check_cluster_flags(args)
    check_outputs(args)
    problem = load_problem_from(args)
    from ..studies import run_study

    if args.members is not None and members is None:
        members = list(range(problem.with_ensemble("mean").members)) if problem.member_values is not None else []
        if not members:
            raise ShiprouteError(f"{problem.source}: --members needs a field with a member (or number) dimension")
    t0 = time.perf_counter()
    axes = dict(
        alphas=alphas,
        departure_hours=_departure_hours(problem, departures, args),
        members=members,
        arrival_hours=_arrival_hours(problem, args.arrival, departures is not None),
    )
    with study_options(args, problem, axes, lambda text: say(args, text)) as options:
        study = run_study(problem, **axes, seed=args.seed, progress=not args.quiet, memory_limit=memory, **options)
        wall = time.perf_counter() - t0
        _write_study(args, problem, study, wall)
    say(args, f"{len(study.entries)} problems ({' x '.join(study.axes.present())}) solved in {wall:.1f} s")
    return 0


def _write_study(args, problem, study, wall: float) -> None:
    """Write ``--out`` (NetCDF or JSON by suffix) and ``--plot`` whole, renamed into place together."""
    from ..io.export import json_text

    results = study.results_json()
    for entry in results:
        entry["route"] = problem.reported_route(entry["route"]).tolist()
    payload = {"results": results, "wall_seconds": wall}
    seed = problem.optimiser.seed if args.seed is None else args.seed
    with PendingOutputs(make_parents=True) as pending:
        if is_netcdf(args.out):
            from ..io.study_dataset import study_dataset, write_study_netcdf

            study.wall_seconds = wall
            dataset = study_dataset(study, problem, seed, reported_route=problem.reported_route)
            pending.stage(args.out, lambda temporary: write_study_netcdf(dataset, temporary), "NetCDF")
        else:
            pending.stage_text(args.out, json_text(payload, "sweep"), "JSON")
        if args.plot:
            from ..plotting import sweep_plot

            stage_plot(pending, args.plot, lambda temporary: sweep_plot(problem, payload["results"], temporary))
        pending.commit()
