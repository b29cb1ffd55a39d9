"""The route as a GPX 1.1 route (docs/cli.md, Exports): one ``<rte>``, one ``<rtept>`` per waypoint.

GPX needs latitudes and longitudes: on the sphere the longitude is wrapped
into ``[-180, 180)``; on the plane a position ``(x, y)`` in nm is mapped to
degrees by the equirectangular rule ``lat = y / 60``, ``lon = x / 60`` about
``(0, 0)`` (one nm = one arc minute), which is said in the GPX ``<desc>``.
Such a GPX file places the route near 0N 0E: the shape and the distances
near the origin are right, the place is not.
"""

from __future__ import annotations

import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import ShiprouteError
from .export_common import (
    cost_parts,
    departure_of,
    eta_iso,
    finite,
    geometry_name,
    route_array,
    voyage_legs,
    write_document,
)

GPX_NAMESPACE = "http://www.topografix.com/GPX/1/1"
GPX_SCHEMA_LOCATION = "http://www.topografix.com/GPX/1/1 http://www.topografix.com/GPX/1/1/gpx.xsd"
EXTENSION_NAMESPACE = "urn:shiproute_jax:gpx:voyage:1"  # the per-leg speed, power and energy of a route point
CREATOR = "shiproute_jax"
NM_PER_DEGREE = 60.0
PLANE_MAPPING_NOTE = (
    "plane geometry: positions in nautical miles mapped to degrees by lat = y/60, lon = x/60 "
    "(equirectangular about (0, 0), 1 nm = 1 arc minute); not geographic positions"
)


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
    (ISO-8601 UTC) when the problem has a departure, and, for a voyage with
    free speeds or a power model, the leg that starts there in
    ``<extensions>``: ``shiproute:speed_kn``, ``shiproute:power_kW`` and
    ``shiproute:energy_MWh`` (namespace ``EXTENSION_NAMESPACE``; GPX readers
    that do not know it skip it). On the plane, positions
    are mapped to degrees as ``lat = y/60, lon = x/60`` (see the module
    docstring) and the ``<desc>`` says so.
    """
    geometry = geometry_name(problem)
    latlon = _gpx_positions(route_array(result), geometry)
    etas = eta_iso(departure_of(problem), result.eta_hours)
    title = name or _gpx_title(getattr(problem, "source", "<python>"))
    description = _gpx_description(result, geometry)
    ET.register_namespace("", GPX_NAMESPACE)
    ET.register_namespace("shiproute", EXTENSION_NAMESPACE)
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
    _gpx_route_points(root, title, description, latlon, etas, voyage_legs(result, latlon.shape[0]))
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _gpx_title(source) -> str:
    return "shiproute_jax route" + ("" if source in (None, "", "<python>") else f" ({pathlib.Path(source).name})")


def _gpx_description(result, geometry: str) -> str:
    """One line of the route's cost, alpha, feasibility, seed and family (and the plane's mapping to degrees)."""
    cost = cost_parts(result)

    def fmt(value):
        return "nan" if value is None else f"{value:.6g}"

    energy = (
        f"energy = {fmt(cost.get('energy_MWh'))} MWh, fuel = {fmt(cost.get('fuel_t'))} t, "
        f"CO2 = {fmt(cost.get('co2_t'))} t, "
        if "energy_MWh" in cost
        else ""
    )
    weights = (
        f"alpha = {fmt(finite(result.alpha))}"
        if getattr(result, "objective", None) is None
        else "objective " + ", ".join(f"{k} = {fmt(v)}" for k, v in result.objective.items())
    )
    summary = (
        f"shiproute_jax optimal route: S = {fmt(cost.get('S'))}, T = {fmt(cost.get('T'))} h, "
        f"C = {fmt(cost.get('C'))}, length = {fmt(cost.get('length_nm'))} nm, {energy}{weights}, "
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


def _gpx_route_points(root, title: str, description: str, latlon, etas, legs: dict) -> None:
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
        _leg_extensions(point, {name: values[i] for name, values in legs.items() if i < values.size})


def _leg_extensions(point, values: dict) -> None:
    """``<extensions>`` of a route point: the finite values of the leg that starts there (none at the last point)."""
    values = {name: value for name, value in values.items() if math.isfinite(value)}
    if not values:
        return
    extensions = _sub(point, "extensions")
    for name, value in values.items():
        element = ET.SubElement(extensions, f"{{{EXTENSION_NAMESPACE}}}{name}")
        element.text = repr(float(value))


def write_gpx(path, result, problem=None, name: str | None = None) -> pathlib.Path:
    """Write :func:`route_gpx` to ``path`` (UTF-8)."""
    return write_document(path, route_gpx(result, problem, name=name), "GPX")
