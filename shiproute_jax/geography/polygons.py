"""Polygons from what users and files give: the one normaliser of obstacle input (host only, shapely).

Obstacles arrive as shapely polygons, multipolygons, rings of points, or
geometries that clipping and repair leave mixed with lines and points.
:func:`as_polygons` turns user input into polygons; :func:`polygon_parts`
and :func:`valid_parts` take the polygonal parts of any geometry.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from ..errors import ShiprouteError


def as_polygons(obstacles, origin: str | None = None) -> list[Polygon]:
    """Polygons from an iterable of polygons, multipolygons (split) or rings of ``(x, y)`` points; empty ones dropped.

    A ring that is no polygon raises a one-line :class:`ShiprouteError`, prefixed by ``origin`` when given.
    """
    polygons = []
    for item in obstacles:
        if isinstance(item, Polygon):
            polygons.append(item)
        elif isinstance(item, MultiPolygon):
            polygons.extend(item.geoms)
        else:
            try:
                polygons.append(Polygon(np.asarray(item, dtype=float)))
            except Exception as error:  # noqa: BLE001 - any malformed ring is the user's input
                where = "" if origin is None else f"{origin}: "
                raise ShiprouteError(
                    f"{where}an obstacle is neither a polygon nor a ring of points ({error})"
                ) from None
    return [p for p in polygons if not p.is_empty]


def polygon_parts(geometry) -> list[Polygon]:
    """The polygons of any geometry: a polygon, the parts of a multipolygon or collection (lines and points dropped)."""
    if geometry is None or geometry.is_empty:
        return []
    if geometry.geom_type == "Polygon":
        return [geometry]
    if geometry.geom_type in ("MultiPolygon", "GeometryCollection"):
        return [part for g in geometry.geoms for part in polygon_parts(g)]
    return []


def valid_parts(geometry) -> list[Polygon]:
    """The polygons of ``geometry`` repaired with ``shapely.make_valid`` where invalid; empty or zero-area ones dropped."""
    if not geometry.is_valid:
        geometry = shapely.make_valid(geometry)
    return [p for p in polygon_parts(geometry) if not p.is_empty and p.area > 0]
