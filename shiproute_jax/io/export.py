"""Export a solved route (docs/cli.md, solve): JSON, GeoJSON, GPX and CSV.

Every function takes a :class:`~shiproute_jax.solver.Result` and, where the
geometry or the departure time matters, the :class:`~shiproute_jax.problem.Problem`
it was solved for. Writers build the whole document in memory first and then
write it whole (a temporary file in the same folder, then a rename:
:mod:`shiproute_jax.io.outputs`), so a failure never leaves half a file; a
path that cannot be written is a one-line
:class:`~shiproute_jax.errors.ShiprouteError` naming the path. JSON never
holds NaN or infinities: :func:`json_text` refuses them, naming the entry.

Coordinates
  GeoJSON and CSV carry positions exactly as the solver reports them
  (scenario coordinates: ``[lon, lat]`` degrees on the sphere, ``[x, y]`` nm
  on the plane), so that ``shiproute evaluate`` can read a GeoJSON route back
  unchanged. GPX needs latitudes and longitudes: on the sphere the longitude
  is wrapped into ``[-180, 180)``; on the plane a position ``(x, y)`` in nm is
  mapped to degrees by the equirectangular rule ``lat = y / 60``,
  ``lon = x / 60`` about ``(0, 0)`` (one nm = one arc minute), which is said
  in the GPX ``<desc>``. Such a GPX file places the route near 0N 0E: the
  shape and the distances near the origin are right, the place is not.

Voyages
  A result with free speeds or a power model adds, per leg, ``speed_kn``
  (through the water, before speed loss), ``power_kW`` (the leg's mean:
  its energy over its hours) and ``energy_MWh``: lists in the GeoJSON
  route's properties, values in each waypoint feature and CSV row (of the
  leg that starts there), and GPX ``<extensions>`` (:mod:`.gpx`). The route
  also carries ``speeds_kn`` (as the result JSON does), the objective's
  weights and the arrival time, where the scenario sets them.

Times
  ``eta_hours`` are hours since departure. When the problem has a departure
  datetime (taken as UTC), ETAs are also written as ISO-8601 UTC strings,
  ``YYYY-MM-DDTHH:MM:SSZ``, rounded to the second.
"""

from __future__ import annotations

import csv
import io
import math
import pathlib

import numpy as np

from .export_common import (
    cost_parts,
    departure_of,
    eta_iso,
    finite,
    floats,
    geometry_name,
    json_text,
    leg_arrays,
    route_array,
    voyage_legs,
    voyage_properties,
    write_document,
)
from .gpx import plane_to_latlon, route_gpx, write_gpx

__all__ = [
    "json_text",
    "result_json",
    "write_json",
    "geojson_text",
    "route_geojson",
    "write_geojson",
    "route_gpx",
    "write_gpx",
    "route_csv",
    "write_csv",
    "eta_iso",
    "plane_to_latlon",
]


# --------------------------------------------------------------------------
# JSON


def result_json(result) -> dict:
    """The result's JSON object (``Result.to_json``; docs/cli.md, Result JSON)."""
    return result.to_json()


def write_json(path, result) -> pathlib.Path:
    """Write :func:`result_json` to ``path`` (indented JSON, never NaN)."""
    return write_document(path, json_text(result_json(result), "result"), "JSON")


# --------------------------------------------------------------------------
# GeoJSON


def route_geojson(result, problem=None, *, waypoints: bool = True, initial: bool = True) -> dict:
    """The route as a GeoJSON FeatureCollection (a plain dict, ready for ``json.dump``).

    Features, in order:
      1. the route, a LineString (``role`` "route") with properties
         ``eta_hours`` (list), ``cost`` ({S, T, C, length_nm}) and the same
         four numbers flat (``S``, ``T``, ``C``, ``length_nm``, for GIS
         tables), ``feasible``, ``seed``, ``alpha``, ``best_family``,
         ``geometry`` and, when the problem has a departure, ``departure``
         and ``eta`` (ISO-8601 UTC strings, one per waypoint);
      2. with ``waypoints``: one Point per waypoint (``role`` "waypoint",
         ``index``, ``eta_hours``, ``leg_length_nm`` and ``leg_cost`` of the
         leg starting there, None at the last waypoint, and ``eta``);
      3. with ``initial``: each initial family route (``result.initial_polylines``)
         as a LineString with ``role`` "initial" and its ``family`` name.

    Coordinates are the scenario's: ``[lon, lat]`` on the sphere (RFC 7946
    order), ``[x, y]`` nm on the plane (not geographic; ``geometry`` says so).
    Non-finite numbers are written as null.
    """
    route = route_array(result)
    departure = departure_of(problem)
    etas = eta_iso(departure, result.eta_hours)
    legs = leg_arrays(result, route.shape[0])
    features = [_route_feature(result, problem, route, legs, departure, etas)]
    if waypoints:
        features += _waypoint_features(result, route, legs, etas)
    if initial:
        features += _initial_features(result)
    return {"type": "FeatureCollection", "features": features}


def _route_feature(result, problem, route, legs, departure, etas) -> dict:
    """The route as a LineString feature, with its times and costs as properties."""
    geometry = geometry_name(problem) if problem is not None else None
    legs_nm, legs_cost = legs
    cost = cost_parts(result)
    properties = {
        "role": "route",
        "name": "optimal route",
        "eta_hours": floats(result.eta_hours),
        "cost": cost,
        **{key: cost.get(key) for key in ("S", "T", "C", "length_nm")},
        "feasible": bool(result.feasible),
        "seed": int(result.seed),
        "alpha": None if getattr(result, "objective", None) is not None else finite(result.alpha),
        "best_family": result.best_family,
        "waypoints": int(route.shape[0]),
        "leg_length_nm": floats(legs_nm),
        "leg_cost": floats(legs_cost),
    }
    voyage = voyage_legs(result, route.shape[0])
    if "speed_kn" in voyage:
        properties["speeds_kn"] = floats(voyage["speed_kn"])
    for name in ("power_kW", "energy_MWh"):
        if name in voyage:
            properties[f"leg_{name}"] = floats(voyage[name])
    properties.update(voyage_properties(result))
    if geometry is not None:
        properties["geometry"] = geometry
        properties["units"] = "degrees (lon, lat)" if geometry == "sphere" else "nautical miles (x, y), not geographic"
    if etas is not None:
        properties["departure"] = eta_iso(departure, [0.0])[0]
        properties["eta"] = etas
    return {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": [floats(p) for p in route]},
        "properties": properties,
    }


def _waypoint_features(result, route, legs, etas) -> list:
    """One Point feature per waypoint, with the leg that starts there."""
    eta_hours = floats(result.eta_hours)
    legs_nm, legs_cost = legs
    n = route.shape[0]
    voyage = voyage_legs(result, n)
    features = []
    for i, point in enumerate(route):
        props = {
            "role": "waypoint",
            "index": i,
            "name": f"WP{i:03d}",
            "eta_hours": eta_hours[i] if i < len(eta_hours) else None,
            "leg_length_nm": finite(legs_nm[i]) if i < n - 1 else None,
            "leg_cost": finite(legs_cost[i]) if i < n - 1 else None,
            **{name: finite(values[i]) if i < n - 1 else None for name, values in voyage.items()},
        }
        if etas is not None and i < len(etas):
            props["eta"] = etas[i]
        features.append(
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": floats(point)}, "properties": props}
        )
    return features


def _initial_features(result) -> list:
    """Each initial family route as a LineString feature named by its family."""
    names = [row.get("name") for row in (result.families or []) if isinstance(row, dict)]
    features = []
    for i, polyline in enumerate(result.initial_polylines or []):
        poly = np.asarray(polyline, dtype=np.float64)
        if poly.ndim != 2 or poly.shape[0] < 2:
            continue
        family = names[i] if i < len(names) else f"family {i}"
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": [floats(p) for p in poly]},
                "properties": {"role": "initial", "index": i, "family": family},
            }
        )
    return features


def geojson_text(result, problem=None, **options) -> str:
    """:func:`route_geojson` as JSON text; options as for ``route_geojson``."""
    return json_text(route_geojson(result, problem, **options), "GeoJSON", indent=1)


def write_geojson(path, result, problem=None, **options) -> pathlib.Path:
    """Write :func:`route_geojson` to ``path``; options as for ``route_geojson``."""
    return write_document(path, geojson_text(result, problem, **options), "GeoJSON")


# --------------------------------------------------------------------------
# CSV


def route_csv(result, problem=None, *, geometry: str | None = None) -> str:
    """The route as CSV text: ``index,x,y,eta_hours,leg_length_nm,leg_cost``, then the voyage's columns.

    A voyage adds ``speed_kn``, ``power_kW`` and ``energy_MWh`` of the leg
    (:func:`~.export_common.voyage_legs`, those the result has). On the
    sphere the position columns are ``lon,lat``. The geometry comes
    from ``geometry`` or the problem (default: plane). The leg columns
    describe the leg that starts at the waypoint, so they are empty on the
    last row. Numbers are written in full (``repr``) precision.
    """
    geometry = geometry_name(problem, geometry)
    route = route_array(result)
    n = route.shape[0]
    eta = np.asarray(result.eta_hours, dtype=np.float64).reshape(-1)
    legs_nm, legs_cost = leg_arrays(result, n)

    def cell(value):
        return "" if value is None or not math.isfinite(value) else repr(float(value))

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    position = ["lon", "lat"] if geometry == "sphere" else ["x", "y"]
    voyage = voyage_legs(result, n)
    writer.writerow(["index", *position, "eta_hours", "leg_length_nm", "leg_cost", *voyage])
    for i in range(n):
        last = i == n - 1
        writer.writerow(
            [
                i,
                cell(route[i, 0]),
                cell(route[i, 1]),
                cell(eta[i]) if i < eta.size else "",
                "" if last else cell(legs_nm[i]),
                "" if last else cell(legs_cost[i]),
                *("" if last else cell(values[i]) for values in voyage.values()),
            ]
        )
    return buffer.getvalue()


def write_csv(path, result, problem=None, *, geometry: str | None = None) -> pathlib.Path:
    """Write :func:`route_csv` to ``path``."""
    return write_document(path, route_csv(result, problem, geometry=geometry), "CSV", newline="")
