"""The kernel's land raster, built once on the host (see ``kernel.land``).

Each node of a uniform grid over the region the routes may visit gets a lower
bound of its distance to land, in nm:

- nodes within a few cells of a coastline get their exact distance to it
  (a shapely STRtree of the coastline's edges), signed negative on land;
- every other node gets a Euclidean distance transform to the nearest node
  that is on land or within half a cell diagonal of a coast, less half a
  diagonal: every coastline point has such a node within half a diagonal,
  so this never overstates the distance.

Bilinear interpolation of a 1-Lipschitz function between such nodes errs by
at most half a cell diagonal, which is the raster's ``error_nm``. On the
sphere, distances are measured in an equirectangular frame scaled at the
raster's highest latitude, which can only understate east-west distances.
"""

from __future__ import annotations

import numpy as np
import shapely

from ..kernel.earth import nm_per_degree
from ..kernel.land import LandRaster

BAND_CELLS = 3


def metric_scale(geometry: str, latitudes) -> np.ndarray:
    """nm per coordinate unit (x, y); on the sphere at the largest ``|latitude|`` (a lower bound)."""
    if geometry != "sphere":
        return np.array([1.0, 1.0])
    return np.array(nm_per_degree(min(89.0, float(np.max(np.abs(latitudes))))))


def _rings(union):
    parts = getattr(union, "geoms", [union])
    rings = []
    for part in parts:
        if part.geom_type != "Polygon" or part.is_empty:
            continue
        rings.append(np.asarray(part.exterior.coords))
        rings.extend(np.asarray(hole.coords) for hole in part.interiors)
    return rings


def _edges(rings):
    starts = np.concatenate([r[:-1] for r in rings]) if rings else np.zeros((0, 2))
    ends = np.concatenate([r[1:] for r in rings]) if rings else np.zeros((0, 2))
    return starts, ends


def polygon_mask(union, x, y) -> np.ndarray:
    """``(ny, nx)`` True at grid nodes inside ``union`` (scanline fill, even-odd over its rings)."""
    a, b = _edges(_rings(union))
    mask = np.zeros((y.size, x.size + 1), np.int32)
    if a.shape[0]:
        dy, dx = y[1] - y[0], x[1] - x[0]
        low, high = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
        first = np.ceil((low - y[0]) / dy).astype(np.int64)
        last = np.ceil((high - y[0]) / dy).astype(np.int64) - 1  # rows with low <= y < high
        first, last = np.clip(first, 0, y.size), np.clip(last, -1, y.size - 1)
        counts = np.maximum(last - first + 1, 0)
        edge = np.repeat(np.arange(a.shape[0]), counts)
        row = first[edge] + np.arange(edge.size) - np.repeat(np.cumsum(counts) - counts, counts)
        yr = y[row]
        t = (yr - a[edge, 1]) / (b[edge, 1] - a[edge, 1])
        xs = a[edge, 0] + t * (b[edge, 0] - a[edge, 0])
        column = np.clip(np.ceil((xs - x[0]) / dx).astype(np.int64), 0, x.size)
        np.add.at(mask, (row, column), 1)
    return (np.cumsum(mask, axis=1)[:, :-1] % 2) == 1


def _band(union, x, y, cells: int) -> np.ndarray:
    """Nodes within about ``cells`` cells of any coastline edge."""
    from scipy.ndimage import binary_dilation

    a, b = _edges(_rings(union))
    band = np.zeros((y.size, x.size), bool)
    if not a.shape[0]:
        return band
    dx, dy = x[1] - x[0], y[1] - y[0]
    steps = np.maximum(1, np.ceil(np.max(np.abs(b - a) / [dx, dy], axis=1) * 2)).astype(np.int64)
    edge = np.repeat(np.arange(a.shape[0]), steps)
    fraction = (np.arange(edge.size) - np.repeat(np.cumsum(steps) - steps, steps)) / steps[edge]
    points = a[edge] + fraction[:, None] * (b[edge] - a[edge])
    ix = np.clip(np.rint((points[:, 0] - x[0]) / dx).astype(np.int64), 0, x.size - 1)
    iy = np.clip(np.rint((points[:, 1] - y[0]) / dy).astype(np.int64), 0, y.size - 1)
    band[iy, ix] = True
    return binary_dilation(band, np.ones((2 * cells + 1, 2 * cells + 1), bool))


def _exact_distance_nm(union, points, scale) -> np.ndarray:
    """Distance (nm, in the scaled frame) from ``points`` to the nearest coastline edge."""
    a, b = _edges(_rings(union))
    lines = shapely.linestrings(np.stack([a * scale, b * scale], axis=1))
    tree = shapely.STRtree(lines)
    _, distance = tree.query_nearest(shapely.points(points * scale), return_distance=True, all_matches=False)
    return np.asarray(distance)


def rasterise(
    polygons,
    extent,
    geometry: str,
    ports,
    cell_nm: float = 0.25,
    max_cells: int = 6_000_000,
    port_radius_nm: float | None = None,
) -> LandRaster:
    """Land raster of ``polygons`` (shapely, route coordinates) over ``extent = (xmin, xmax, ymin, ymax)``.

    The cell is ``cell_nm`` nm (coarsened if the grid would exceed
    ``max_cells``). ``ports`` are the start and end; the default port radius
    is two cell diagonals plus 0.1 nm.
    """
    from scipy.ndimage import distance_transform_edt

    xmin, xmax, ymin, ymax = extent
    scale = metric_scale(geometry, [ymin, ymax])
    span = np.array([(xmax - xmin) * scale[0], (ymax - ymin) * scale[1]])
    cell = max(cell_nm, float(np.sqrt(span[0] * span[1] / max_cells)))
    nx, ny = (max(2, int(np.ceil(s / cell)) + 1) for s in span)
    x, y = np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny)
    sampling = ((y[1] - y[0]) * scale[1], (x[1] - x[0]) * scale[0])
    half_diagonal = 0.5 * float(np.hypot(*sampling))
    union = shapely.union_all(list(polygons))
    land = polygon_mask(union, x, y)
    distance = np.full((ny, nx), 1e9)
    if land.any() or not union.is_empty:
        band = _band(union, x, y, BAND_CELLS)
        gx, gy = np.meshgrid(x, y)
        nodes = np.column_stack([gx[band], gy[band]])
        exact = _exact_distance_nm(union, nodes, scale) if nodes.size else np.zeros(0)
        seeds = land.copy()
        seeds[band] |= exact <= half_diagonal
        to_seed = distance_transform_edt(~seeds, sampling=sampling) if seeds.any() else np.full((ny, nx), 1e9)
        to_water = distance_transform_edt(land, sampling=sampling) if (~land).any() else np.full((ny, nx), 1e9)
        distance = np.where(land, -to_water, to_seed - half_diagonal)
        distance[band] = np.where(land[band], -exact, exact)
    if port_radius_nm is None:
        port_radius_nm = 4.0 * half_diagonal + 0.1
    return LandRaster(
        x=x,
        y=y,
        distance_nm=distance,
        error_nm=np.array(half_diagonal),
        ports=np.asarray(ports, dtype=np.float64).reshape(2, 2),
        port_radius_nm=np.array(port_radius_nm),
        metric=metric_scale(geometry, np.asarray(ports)[:, 1]),
    )
