"""What a solve writes: the result JSON, its exports and its map, checked before and written whole."""

from __future__ import annotations

import pathlib

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..errors import ShiprouteError
from ..io.outputs import PendingOutputs, check_output_paths
from ..io.shipped import BUILTIN_FORECASTS, forecast_path

OUTPUT_OPTIONS = ("out", "geojson", "gpx", "csv", "plot")
NO_FEASIBLE_ROUTE = "no feasible route was found"


def check_outputs(args) -> None:
    """Before any work: every output path of ``args`` distinct, none an input, each writable.

    The inputs are the scenario, the route file and every file the scenario names (its field,
    currents and obstacles files), so that no output can overwrite data a later run needs.
    """
    outputs = [(f"--{name}", getattr(args, name, None)) for name in OUTPUT_OPTIONS]
    scenario = getattr(args, "scenario", None)
    inputs = [("the scenario", scenario), ("the route file", getattr(args, "route", None))]
    check_output_paths(outputs, inputs + scenario_files(scenario))


def scenario_files(scenario) -> list[tuple[str, pathlib.Path]]:
    """``(role, path)`` of every file a scenario names (``file`` keys of its tables), relative to its folder.

    A scenario that cannot be read yields none: loading it reports that, naming the file.
    """
    if scenario is None:
        return []
    path = pathlib.Path(scenario)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return []
    found = []
    for table, values in raw.items():
        if isinstance(values, dict) and isinstance(values.get("file"), str):
            found.append((f"the scenario's {table}.file", path.parent / values["file"]))
    builtin = raw.get("field", {}).get("builtin") if isinstance(raw.get("field"), dict) else None
    if builtin in BUILTIN_FORECASTS:
        found.append(("the shipped forecast (field.builtin)", forecast_path(builtin)))
    return found


def stage_plot(pending: PendingOutputs, path, draw) -> None:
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
    from ..evaluation import evaluate_exact  # jax: imported once there is work to do

    return list(evaluate_exact(problem, route).reasons)


def result_payload(problem, result) -> dict:
    """The result's JSON object; an infeasible one carries ``reasons``.

    With a departure date-time it adds ``departure_time``, ``arrival_time`` and ``eta`` (one per
    waypoint) as ISO 8601 UTC date-times; then ``baseline``, the shortest sea route at the scenario's
    speed priced the same way (:mod:`shiproute_jax.baseline`); it always ends with ``units`` (:func:`result_units`).
    """
    payload = reported_result(problem, result).to_json()
    if not result.feasible and not [reason for reason in payload.get("reasons") or [] if reason != NO_FEASIBLE_ROUTE]:
        payload["reasons"] = infeasibility_reasons(problem, result.route) or [NO_FEASIBLE_ROUTE]
    payload.update(result_times(problem, payload["eta_hours"]))
    from ..baseline import baseline_payload

    payload["baseline"] = baseline_payload(problem, result.cost["S"])
    payload["units"] = result_units(problem, payload)
    return payload


def result_times(problem, eta_hours) -> dict:
    """``departure_time``, ``arrival_time`` and ``eta`` (ISO 8601, UTC), or {} without a departure date-time."""
    from ..io.export_common import departure_of, eta_iso

    departure = departure_of(problem)
    if departure is None or not len(eta_hours):
        return {}
    eta = eta_iso(departure, eta_hours)
    return {"departure_time": eta_iso(departure, [0.0])[0], "arrival_time": eta[-1], "eta": eta}


# The comfort penalty's unit for each comfort model (docs/model.md, Cost).
COMFORT_UNITS = {"beam": "|z|^2 nm (z = Zv^T v + Zw^T w)", "linear": "|z| nm (z = Zv^T v + Zw^T w)"}
ISO_TIME = "ISO 8601 date-time, UTC"
FIXED_UNITS = {
    "eta_hours": "hours after departure",
    "initial_routes": "count",
    "evaluations": "count (cost evaluations)",
    "wall_seconds": "seconds",
    "seed": "integer, no unit",
    "alpha": "dimensionless weight of T against C, in [0, 1]",
    "speeds_kn": "knots through the water, one per leg",
    "arrival_hours": "hours after departure",
    "departure_time": ISO_TIME,
    "arrival_time": ISO_TIME,
    "eta": f"{ISO_TIME}, one per waypoint",
    "length_nm": "nautical miles",
    "T": "hours",
    "energy_MWh": "MWh",
    "fuel_t": "tonnes",
    "co2_t": "tonnes",
    "baseline": "cost and route in the units of cost and route, speed_kn in knots, S_vs_baseline a fraction",
}


def result_units(problem, payload) -> dict:
    """The unit of every numeric entry of ``payload`` (and of each ``cost`` part) present in it."""
    comfort = COMFORT_UNITS.get(getattr(problem, "comfort_model", None), "comfort units (docs/model.md)")
    plane = getattr(problem, "geometry", "plane") == "plane"
    objective = "w_T T + w_C C + w_E E" if payload.get("objective") else "alpha T + (1 - alpha) C"
    named = {
        **FIXED_UNITS,
        "route": "(x, y) in nautical miles" if plane else "(lon, lat) in degrees",
        "S": f"{objective}: hours and comfort units as the objective weighs them (docs/model.md)",
        "C": comfort,
        "objective": "weights: time per hour, comfort per unit of C, energy per MWh",
    }
    units = {key: named[key] for key in payload if key in named}
    units["cost"] = {key: named.get(key, "see docs/model.md") for key in payload.get("cost", {})}
    return units


def write_outputs(args, problem, result) -> None:
    """Write ``--out`` and every export of ``args`` whole, all renamed into place together."""
    from ..io import export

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
            from ..plotting import result_plot

            stage_plot(pending, args.plot, lambda temporary: result_plot(problem, result, temporary))
        pending.commit()
