"""Read a route back from a file as ``solve`` writes it: result JSON, GeoJSON, GPX or CSV (docs/cli.md, evaluate).

:func:`read_route_file` returns the waypoints as an ``(n, 2)`` float64
array in the scenario's coordinates and the legs' speeds through the water
(knots, ``(n - 1,)``) when the file carries them, else None. The format is
chosen by the suffix: ``.gpx`` and ``.csv``; anything else is read as JSON
(a ``route`` key, or GeoJSON: the first LineString).

- **GPX**: the points of the first ``<rte>`` (else of the first track
  segment); ``lat``/``lon`` degrees. On the plane, degrees are mapped back
  to nautical miles by ``x = 60 lon``, ``y = 60 lat`` (the inverse of the
  writer's mapping). Speeds come from the ``speed_kn`` extension of every
  point but the last, where all carry one.
- **CSV**: a header with ``lon,lat`` (sphere) or ``x,y`` (plane) columns,
  one row per waypoint; speeds from a ``speed_kn`` column (empty on the
  last row).

Every problem with the file is one :class:`~shiproute_jax.errors.ShiprouteError`
line naming the file and, where there is one, the point, row or column.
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
from .gpx import EXTENSION_NAMESPACE, NM_PER_DEGREE
from .validate import MAX_SPEED_KNOTS, MIN_SPEED_KNOTS

# Route longitudes beyond one and a half turns are junk, not a route that crosses the antimeridian.
MAX_ROUTE_LONGITUDE = 540.0
ROUTE_FORMATS = ("JSON (a 'route' key, as solve writes it)", "GeoJSON", "GPX", "CSV")


def short(value) -> str:
    """``repr(value)`` on one line, at most 60 characters."""
    text = " ".join(repr(value).splitlines())
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def read_route_file(path: pathlib.Path, geometry: str | None = "plane"):
    """``(route (n, 2), speeds_kn (n - 1,) or None)`` of the route file at ``path``; see the module docstring.

    ``geometry`` None reads the file before the scenario is known: a CSV may
    then have either pair of position columns, and nothing is checked against the sphere.
    """
    path = pathlib.Path(path)
    text = _read_text(path)
    suffix = path.suffix.lower()
    if suffix == ".gpx":
        coordinates, speeds = _gpx_route(text, path, geometry)
    elif suffix == ".csv":
        coordinates, speeds = _csv_route(text, path, geometry)
    else:
        coordinates, speeds = _json_route(text, path)
    points = route_points(coordinates, path)
    if geometry == "sphere":
        _check_on_sphere(points, path)
    return np.asarray(points, dtype=np.float64), leg_speeds(speeds, len(points), path)


def _read_text(path: pathlib.Path) -> str:
    try:
        return path.read_bytes().decode("utf-8").removeprefix("\ufeff")
    except FileNotFoundError:
        raise ShiprouteError(f"{path}: no such route file") from None
    except IsADirectoryError:
        raise ShiprouteError(f"{path}: is a folder, not a route file") from None
    except OSError as error:
        raise ShiprouteError(f"{path}: cannot read route file ({error.strerror or type(error).__name__})") from None
    except UnicodeDecodeError as error:
        raise ShiprouteError(f"{path}: route file is not UTF-8 text ({error.reason} at byte {error.start})") from None


def route_points(coordinates, path) -> list[tuple[float, float]]:
    """``[x, y]`` (or ``[x, y, z]``) pairs of real numbers, at least two, all finite."""
    if not isinstance(coordinates, list) or len(coordinates) < 2:
        count = len(coordinates) if isinstance(coordinates, list) else type(coordinates).__name__
        raise ShiprouteError(f"{path}: a route needs at least two [x, y] points, got {count}")
    points = []
    for index, point in enumerate(coordinates):
        if not isinstance(point, list) or len(point) < 2 or not all(_is_number(v) for v in point[:2]):
            raise ShiprouteError(f"{path}: route point {index} = {short(point)} is not a pair of numbers [x, y]")
        x, y = (float(v) if abs(v) < 1e308 else math.inf for v in point[:2])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ShiprouteError(f"{path}: route point {index} = {short(point)} has non-finite coordinates")
        points.append((x, y))
    return points


def _check_on_sphere(points, path) -> None:
    for index, (lon, lat) in enumerate(points):
        if not -90.0 <= lat <= 90.0:
            raise ShiprouteError(f"{path}: route point {index} latitude = {lat:g} is outside [-90, 90]")
        if not -MAX_ROUTE_LONGITUDE <= lon <= MAX_ROUTE_LONGITUDE:
            raise ShiprouteError(
                f"{path}: route point {index} longitude = {lon:g} is outside "
                f"[{-MAX_ROUTE_LONGITUDE:g}, {MAX_ROUTE_LONGITUDE:g}]"
            )


def leg_speeds(speeds, points: int, path):
    """A route file's ``speeds_kn`` checked: one speed per leg, each a ship's speed in [0.1, 100] kn (None stays None).

    The bounds are the scenario's ``speed``'s: beyond them a leg's hours or
    power leave float64 (at 1e300 kn the energy is NaN).
    """
    if speeds is None:
        return None
    if not isinstance(speeds, list) or len(speeds) != points - 1:
        count = len(speeds) if isinstance(speeds, list) else type(speeds).__name__
        raise ShiprouteError(f"{path}: speeds_kn must list one speed per leg ({points - 1}), got {count}")
    for index, value in enumerate(speeds):
        if not _is_number(value) or not (math.isfinite(float(value)) and value > 0):
            raise ShiprouteError(f"{path}: speeds_kn[{index}] = {short(value)} is not a positive number of knots")
        if not MIN_SPEED_KNOTS <= value <= MAX_SPEED_KNOTS:
            raise ShiprouteError(
                f"{path}: speeds_kn[{index}] = {short(value)} kn is outside [{MIN_SPEED_KNOTS:g}, "
                f"{MAX_SPEED_KNOTS:g}] kn (a ship's speed through the water)"
            )
    return np.asarray(speeds, dtype=np.float64)


# --------------------------------------------------------------------------
# JSON and GeoJSON


def _json_route(text: str, path):
    try:
        payload = json.loads(text)
    except json.JSONDecodeError as error:
        raise ShiprouteError(f"{path}: not valid JSON ({error.msg} at line {error.lineno})") from None
    except RecursionError:
        raise ShiprouteError(f"{path}: not valid JSON (nested too deeply)") from None
    coordinates, speeds = _json_coordinates(payload)
    if coordinates is None:
        raise ShiprouteError(
            f"{path}: no route found (expected a 'route' key or a GeoJSON LineString; "
            "a .gpx or .csv file is read by its suffix)"
        )
    return coordinates, speeds


def _json_coordinates(payload, speeds=None):
    """``(coordinates, speeds_kn)`` of the first route in ``payload`` (either None where there is none)."""
    if not isinstance(payload, dict):
        return None, None
    if "route" in payload:
        return payload["route"], payload.get("speeds_kn")
    kind = payload.get("type")
    if kind == "LineString":
        return payload.get("coordinates"), speeds
    if kind == "Feature":
        geometry = payload.get("geometry")
        properties = payload.get("properties")
        speeds = properties.get("speeds_kn") if isinstance(properties, dict) else None
        return _json_coordinates(geometry if isinstance(geometry, dict) else {}, speeds)
    if kind == "FeatureCollection":
        for feature in payload.get("features") or []:
            found = _json_coordinates(feature if isinstance(feature, dict) else {})
            if found[0] is not None:
                return found
    return None, None


# --------------------------------------------------------------------------
# GPX


def _local(tag: str) -> str:
    """An XML tag without its namespace."""
    return tag.rsplit("}", 1)[-1]


def _gpx_route(text: str, path, geometry: str):
    try:
        root = ET.fromstring(text)
    except ET.ParseError as error:
        raise ShiprouteError(f"{path}: not valid GPX (XML: {error})") from None
    if _local(root.tag) != "gpx":
        raise ShiprouteError(f"{path}: not a GPX file (its root element is <{_local(root.tag)}>, not <gpx>)")
    points = _gpx_points(root)
    if not points:
        raise ShiprouteError(f"{path}: no route found (expected <rte> with <rtept> points, or <trk> with <trkpt>)")
    coordinates = []
    for index, point in enumerate(points):
        lat, lon = (_gpx_degrees(point, name, index, path) for name in ("lat", "lon"))
        coordinates.append([lon, lat] if geometry == "sphere" else [lon * NM_PER_DEGREE, lat * NM_PER_DEGREE])
    return coordinates, _gpx_speeds(points[:-1])


def _gpx_points(root) -> list:
    """The ``<rtept>`` of the first ``<rte>`` holding any, else the ``<trkpt>`` of the first track segment."""
    for container, point in (("rte", "rtept"), ("trkseg", "trkpt")):
        for element in root.iter():
            if _local(element.tag) != container:
                continue
            found = [child for child in element if _local(child.tag) == point]
            if found:
                return found
    return []


def _gpx_degrees(point, name: str, index: int, path) -> float:
    text = point.get(name)
    try:
        value = float(text)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value):
        raise ShiprouteError(f"{path}: GPX point {index} has {name} = {short(text)}, not a number of degrees")
    return value


def _gpx_speeds(points) -> list | None:
    """The ``speed_kn`` extension of every point given (None unless every one has it)."""
    speeds = []
    for point in points:
        found = point.find(f".//{{{EXTENSION_NAMESPACE}}}speed_kn")
        try:
            speeds.append(float(found.text))
        except (AttributeError, TypeError, ValueError):
            return None
    return speeds or None


# --------------------------------------------------------------------------
# CSV


def _csv_route(text: str, path, geometry: str):
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise ShiprouteError(f"{path}: empty CSV file (expected a header row, then one row per waypoint)")
    header = [cell.strip().lower() for cell in rows[0]]
    if geometry is None:  # read before the scenario says its geometry: either pair of columns
        geometry = "sphere" if {"lon", "lat"} <= set(header) else "plane"
    names = ("lon", "lat") if geometry == "sphere" else ("x", "y")
    other = ("x", "y") if geometry == "sphere" else ("lon", "lat")
    if not set(names) <= set(header):
        given = ",".join(header)[:60]
        hint = f" (a {'plane' if geometry == 'sphere' else 'sphere'} route?)" if set(other) <= set(header) else ""
        raise ShiprouteError(f"{path}: the CSV header needs {names[0]},{names[1]} columns, got {given!r}{hint}")
    columns = [header.index(name) for name in names]
    body = [row for row in rows[1:] if any(cell.strip() for cell in row)]
    coordinates = [[_csv_number(row, k, header, i + 2, path) for k in columns] for i, row in enumerate(body)]
    speeds = None
    if "speed_kn" in header and body:
        k = header.index("speed_kn")
        speeds = [_csv_number(row, k, header, i + 2, path) for i, row in enumerate(body[:-1])]
    return coordinates, speeds


def _csv_number(row, column: int, header, line: int, path) -> float:
    cell = row[column].strip() if column < len(row) else ""
    try:
        value = float(cell)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ShiprouteError(f"{path}: line {line}, column {header[column]} = {short(cell)} is not a number")
    return value
