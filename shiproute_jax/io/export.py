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

Times
  ``eta_hours`` are hours since departure. When the problem has a departure
  datetime (taken as UTC), ETAs are also written as ISO-8601 UTC strings,
  ``YYYY-MM-DDTHH:MM:SSZ``, rounded to the second.
"""

from __future__ import annotations

import csv
import io
import json
import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import ShiprouteError
from .outputs import write_text_whole

GPX_NAMESPACE = "http://www.topografix.com/GPX/1/1"
GPX_SCHEMA_LOCATION = "http://www.topografix.com/GPX/1/1 http://www.topografix.com/GPX/1/1/gpx.xsd"
CREATOR = "shiproute_jax"
NM_PER_DEGREE = 60.0
PLANE_MAPPING_NOTE = (
    "plane geometry: positions in nautical miles mapped to degrees by lat = y/60, lon = x/60 "
    "(equirectangular about (0, 0), 1 nm = 1 arc minute); not geographic positions"
)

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
# Helpers


def _finite(value):
    """A JSON-safe float: NaN and infinities become None (JSON has neither)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _floats(values) -> list:
    return [_finite(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)]


def _geometry_name(problem, geometry=None) -> str:
    if geometry is not None:
        name = str(geometry)
    elif problem is not None:
        name = str(problem.geometry)
    else:
        name = "plane"
    if name not in ("plane", "sphere"):
        raise ShiprouteError(f"geometry must be 'plane' or 'sphere', got {name!r}")
    return name


def _departure(problem):
    departure = None if problem is None else getattr(problem, "departure", None)
    if departure is None:
        return None
    return np.datetime64(departure, "ms")


def eta_iso(departure, eta_hours) -> list[str] | None:
    """ETAs as ISO-8601 UTC strings (``...Z``, whole seconds), or None without a departure.

    ``departure`` is a ``numpy.datetime64`` (or anything it accepts), taken as
    UTC; ``eta_hours`` are hours since departure.
    """
    if departure is None:
        return None
    start = np.datetime64(departure, "ms")
    stamps = []
    for hours in np.asarray(eta_hours, dtype=np.float64).reshape(-1):
        if not math.isfinite(hours):
            stamps.append(None)
            continue
        milliseconds = int(round(hours * 3_600_000.0))
        moment = start + np.timedelta64(milliseconds, "ms")
        # Round to the nearest second (astype truncates towards the epoch).
        moment = (moment + np.timedelta64(500, "ms")).astype("datetime64[s]")
        stamps.append(np.datetime_as_string(moment, unit="s") + "Z")
    return stamps


def _route(result) -> np.ndarray:
    route = np.asarray(result.route, dtype=np.float64)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 1:
        raise ShiprouteError(f"result route must be an (n, 2) array of positions, got shape {route.shape}")
    return route


def _legs(result, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Leg lengths and costs, each ``(n - 1,)`` (NaN where the result lacks them)."""
    out = []
    for name in ("leg_length_nm", "leg_cost"):
        values = np.asarray(getattr(result, name, np.zeros(0)), dtype=np.float64).reshape(-1)
        padded = np.full(max(n - 1, 0), np.nan)
        k = min(values.size, padded.size)
        padded[:k] = values[:k]
        out.append(padded)
    return out[0], out[1]


def _cost(result) -> dict:
    """The cost parts, S, T, C, length_nm first, as JSON-safe floats."""
    order = [k for k in ("S", "T", "C", "length_nm") if k in result.cost]
    order += [k for k in result.cost if k not in order]
    return {key: _finite(result.cost[key]) for key in order}


def _write(path, text: str, what: str, newline=None) -> pathlib.Path:
    """Write ``text`` to ``path`` whole; an OS error becomes a one-line ShiprouteError naming the path."""
    return write_text_whole(path, text, what, newline=newline)


def _non_finite_entry(value, where: str = "") -> tuple[str, float] | None:
    """The first NaN or infinity in a JSON-like value: ``(dotted path, number)``, or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else (where or "(the value)", value)
    if isinstance(value, dict):
        items = ((f"{where}.{key}" if where else str(key), item) for key, item in value.items())
    elif isinstance(value, (list, tuple)):
        items = ((f"{where}[{index}]", item) for index, item in enumerate(value))
    else:
        return None
    for path, item in items:
        found = _non_finite_entry(item, path)
        if found is not None:
            return found
    return None


def json_text(payload, what: str = "result", indent: int | None = 2) -> str:
    """``payload`` as JSON text (with a final newline); a NaN or infinity is a ShiprouteError naming it.

    JSON has no NaN or infinities (Python would write the non-standard
    ``NaN``), so a non-finite number is an error that says where it was.
    """
    try:
        return json.dumps(payload, indent=indent, allow_nan=False) + "\n"
    except ValueError:
        found = _non_finite_entry(payload)
        if found is None:
            raise
        where, number = found
        raise ShiprouteError(
            f"{what}: {where} is {number!r}, not a finite number, so it cannot be written as JSON"
        ) from None


# --------------------------------------------------------------------------
# JSON


def result_json(result) -> dict:
    """The result's JSON object (``Result.to_json``; docs/cli.md, Result JSON)."""
    return result.to_json()


def write_json(path, result) -> pathlib.Path:
    """Write :func:`result_json` to ``path`` (indented JSON, never NaN)."""
    return _write(path, json_text(result_json(result), "result"), "JSON")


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
    route = _route(result)
    departure = _departure(problem)
    etas = eta_iso(departure, result.eta_hours)
    legs = _legs(result, route.shape[0])
    features = [_route_feature(result, problem, route, legs, departure, etas)]
    if waypoints:
        features += _waypoint_features(result, route, legs, etas)
    if initial:
        features += _initial_features(result)
    return {"type": "FeatureCollection", "features": features}


def _route_feature(result, problem, route, legs, departure, etas) -> dict:
    """The route as a LineString feature, with its times and costs as properties."""
    geometry = _geometry_name(problem) if problem is not None else None
    legs_nm, legs_cost = legs
    cost = _cost(result)
    properties = {
        "role": "route",
        "name": "optimal route",
        "eta_hours": _floats(result.eta_hours),
        "cost": cost,
        **{key: cost.get(key) for key in ("S", "T", "C", "length_nm")},
        "feasible": bool(result.feasible),
        "seed": int(result.seed),
        "alpha": _finite(result.alpha),
        "best_family": result.best_family,
        "waypoints": int(route.shape[0]),
        "leg_length_nm": _floats(legs_nm),
        "leg_cost": _floats(legs_cost),
    }
    if geometry is not None:
        properties["geometry"] = geometry
        properties["units"] = "degrees (lon, lat)" if geometry == "sphere" else "nautical miles (x, y), not geographic"
    if etas is not None:
        properties["departure"] = eta_iso(departure, [0.0])[0]
        properties["eta"] = etas
    return {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": [_floats(p) for p in route]},
        "properties": properties,
    }


def _waypoint_features(result, route, legs, etas) -> list:
    """One Point feature per waypoint, with the leg that starts there."""
    eta_hours = _floats(result.eta_hours)
    legs_nm, legs_cost = legs
    n = route.shape[0]
    features = []
    for i, point in enumerate(route):
        props = {
            "role": "waypoint",
            "index": i,
            "name": f"WP{i:03d}",
            "eta_hours": eta_hours[i] if i < len(eta_hours) else None,
            "leg_length_nm": _finite(legs_nm[i]) if i < n - 1 else None,
            "leg_cost": _finite(legs_cost[i]) if i < n - 1 else None,
        }
        if etas is not None and i < len(etas):
            props["eta"] = etas[i]
        features.append(
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": _floats(point)}, "properties": props}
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
                "geometry": {"type": "LineString", "coordinates": [_floats(p) for p in poly]},
                "properties": {"role": "initial", "index": i, "family": family},
            }
        )
    return features


def geojson_text(result, problem=None, **options) -> str:
    """:func:`route_geojson` as JSON text; options as for ``route_geojson``."""
    return json_text(route_geojson(result, problem, **options), "GeoJSON", indent=1)


def write_geojson(path, result, problem=None, **options) -> pathlib.Path:
    """Write :func:`route_geojson` to ``path``; options as for ``route_geojson``."""
    return _write(path, geojson_text(result, problem, **options), "GeoJSON")


# --------------------------------------------------------------------------
# GPX


def plane_to_latlon(points) -> np.ndarray:
    """Plane positions ``(n, 2)`` in nm as ``(n, 2)`` ``(lat, lon)`` degrees: ``y/60, x/60``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return np.stack([points[:, 1] / NM_PER_DEGREE, points[:, 0] / NM_PER_DEGREE], axis=-1)


def _wrap_lon(lon: np.ndarray) -> np.ndarray:
    inside = (lon >= -180.0) & (lon < 180.0)
    return np.where(inside, lon, np.mod(lon + 180.0, 360.0) - 180.0)


def _gpx_positions(route: np.ndarray, geometry: str) -> np.ndarray:
    """``(n, 2)`` (lat, lon) in GPX's ranges, or a ShiprouteError naming the point."""
    if geometry == "sphere":
        latlon = np.stack([route[:, 1], route[:, 0]], axis=-1)
    else:
        latlon = plane_to_latlon(route)
    for i, (lat, lon) in enumerate(latlon):
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise ShiprouteError(f"waypoint {i} has a non-finite position {tuple(route[i])}: cannot write GPX")
        if not -90.0 <= lat <= 90.0:
            where = f"y = {route[i, 1]:g} nm maps to latitude {lat:g}" if geometry == "plane" else f"latitude {lat:g}"
            raise ShiprouteError(f"waypoint {i}: {where}, outside [-90, 90]: cannot write GPX")
    latlon[:, 1] = _wrap_lon(latlon[:, 1])
    return latlon


def _sub(parent, tag: str, text=None, **attributes):
    element = ET.SubElement(parent, f"{{{GPX_NAMESPACE}}}{tag}", {k: str(v) for k, v in attributes.items()})
    if text is not None:
        element.text = str(text)
    return element


def route_gpx(result, problem=None, name: str | None = None) -> str:
    """The route as a GPX 1.1 document (a string): one ``<rte>``, one ``<rtept>`` per waypoint.

    Waypoints are named ``WP000``, ``WP001``...; each carries its ``<time>``
    (ISO-8601 UTC) when the problem has a departure. On the plane, positions
    are mapped to degrees as ``lat = y/60, lon = x/60`` (see the module
    docstring) and the ``<desc>`` says so.
    """
    geometry = _geometry_name(problem)
    latlon = _gpx_positions(_route(result), geometry)
    etas = eta_iso(_departure(problem), result.eta_hours)
    title = name or _gpx_title(getattr(problem, "source", "<python>"))
    description = _gpx_description(result, geometry)
    ET.register_namespace("", GPX_NAMESPACE)
    ET.register_namespace("xsi", "http://www.w3.org/2001/XMLSchema-instance")
    root = ET.Element(
        f"{{{GPX_NAMESPACE}}}gpx",
        {
            "version": "1.1",
            "creator": CREATOR,
            "{http://www.w3.org/2001/XMLSchema-instance}schemaLocation": GPX_SCHEMA_LOCATION,
        },
    )
    # Element order follows the GPX 1.1 schema (metadataType, rteType, wptType).
    _gpx_metadata(root, title, description, latlon, etas)
    _gpx_route_points(root, title, description, latlon, etas)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _gpx_title(source) -> str:
    return "shiproute_jax route" + ("" if source in (None, "", "<python>") else f" ({pathlib.Path(source).name})")


def _gpx_description(result, geometry: str) -> str:
    """One line of the route's cost, alpha, feasibility, seed and family (and the plane's mapping to degrees)."""
    cost = _cost(result)

    def fmt(value):
        return "nan" if value is None else f"{value:.6g}"

    summary = (
        f"shiproute_jax optimal route: S = {fmt(cost.get('S'))}, T = {fmt(cost.get('T'))} h, "
        f"C = {fmt(cost.get('C'))}, length = {fmt(cost.get('length_nm'))} nm, alpha = {fmt(_finite(result.alpha))}, "
        f"feasible = {str(bool(result.feasible)).lower()}, seed = {int(result.seed)}, family = {result.best_family}"
    )
    return f"{summary}; {PLANE_MAPPING_NOTE}" if geometry == "plane" else summary


def _gpx_metadata(root, title: str, description: str, latlon, etas) -> None:
    """``<metadata>``: name, description, departure time, bounds."""
    metadata = _sub(root, "metadata")
    _sub(metadata, "name", title)
    _sub(metadata, "desc", description)
    if etas is not None:
        _sub(metadata, "time", etas[0])
    lat_min, lon_min = latlon.min(axis=0)
    lat_max, lon_max = latlon.max(axis=0)
    _sub(
        metadata,
        "bounds",
        minlat=f"{lat_min:.9f}",
        minlon=f"{lon_min:.9f}",
        maxlat=f"{lat_max:.9f}",
        maxlon=f"{lon_max:.9f}",
    )


def _gpx_route_points(root, title: str, description: str, latlon, etas) -> None:
    """``<rte>``: its name, description and source, then one named ``<rtept>`` per waypoint, timed when known."""
    rte = _sub(root, "rte")
    _sub(rte, "name", title)
    _sub(rte, "desc", description)
    _sub(rte, "src", CREATOR)
    for i, (lat, lon) in enumerate(latlon):
        point = _sub(rte, "rtept", lat=f"{lat:.9f}", lon=f"{lon:.9f}")
        if etas is not None and i < len(etas) and etas[i] is not None:
            _sub(point, "time", etas[i])
        _sub(point, "name", f"WP{i:03d}")


def write_gpx(path, result, problem=None, name: str | None = None) -> pathlib.Path:
    """Write :func:`route_gpx` to ``path`` (UTF-8)."""
    return _write(path, route_gpx(result, problem, name=name), "GPX")


# --------------------------------------------------------------------------
# CSV


def route_csv(result, problem=None, *, geometry: str | None = None) -> str:
    """The route as CSV text: ``index,x,y,eta_hours,leg_length_nm,leg_cost``.

    On the sphere the position columns are ``lon,lat``. The geometry comes
    from ``geometry`` or the problem (default: plane). The leg columns
    describe the leg that starts at the waypoint, so they are empty on the
    last row. Numbers are written in full (``repr``) precision.
    """
    geometry = _geometry_name(problem, geometry)
    route = _route(result)
    n = route.shape[0]
    eta = np.asarray(result.eta_hours, dtype=np.float64).reshape(-1)
    legs_nm, legs_cost = _legs(result, n)

    def cell(value):
        return "" if value is None or not math.isfinite(value) else repr(float(value))

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    position = ["lon", "lat"] if geometry == "sphere" else ["x", "y"]
    writer.writerow(["index", *position, "eta_hours", "leg_length_nm", "leg_cost"])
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
            ]
        )
    return buffer.getvalue()


def write_csv(path, result, problem=None, *, geometry: str | None = None) -> pathlib.Path:
    """Write :func:`route_csv` to ``path``."""
    return _write(path, route_csv(result, problem, geometry=geometry), "CSV", newline="")
