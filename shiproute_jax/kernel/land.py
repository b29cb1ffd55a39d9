"""A cheap, conservative land test for use inside the kernel (docs/algorithm.md).

Obstacles are rasterised once, on the host (``geography.raster``), into a
lower bound of the distance to land (nm, negative on land) at the nodes of a
uniform grid. Bilinear interpolation of that 1-Lipschitz function errs by at
most ``error_nm``, so ``clearance(p) = raster(p) - error_nm`` never exceeds
the true distance from ``p`` to land.

A leg is cut into ``PIECES_PER_LEG`` pieces (straight in the route
coordinates, as the exact obstacle test reads a leg). A piece from ``p`` to
``q`` of length at most ``l`` is clear of land when the two balls of radius
``clearance(p)`` and ``clearance(q)`` cover it, i.e. when
``clearance(p) + clearance(q) > l`` (the distance to land is 1-Lipschitz).
So one lookup per probe, shared by neighbouring pieces, proves a leg clear,
and a leg judged clear never meets land. The shortfall
``max(0, l - clearance(p) - clearance(q))`` summed over pieces is the
kernel's penalty: zero exactly when the leg is provably clear, and growing
the deeper a leg cuts into land. Every reported route is still validated
exactly with shapely.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .earth import NM_PER_DEGREE

PIECES_PER_LEG = 8


class LandRaster(NamedTuple):
    """Lower bounds of the distance to land on a uniform grid of the route coordinates.

    x, y: ``(nx,)``, ``(ny,)`` ascending uniform axes (route coordinates).
    distance_nm: ``(ny, nx)`` a lower bound of the distance to land in nm at
      each node, negative on land.
    error_nm: () the most by which bilinear interpolation of the nodes may
      overstate the distance (half a cell diagonal).
    ports: ``(2, 2)`` start and end. Pieces within ``port_radius_nm`` of them
      are not tested: a port next to the coast is closer to land than the
      raster can prove. Routes there are validated exactly afterwards.
    port_radius_nm: () that radius.
    metric: ``(2,)`` nm per coordinate unit along x and y near the ports
      (for the port radius only).
    """

    x: np.ndarray
    y: np.ndarray
    distance_nm: np.ndarray
    error_nm: np.ndarray
    ports: np.ndarray
    port_radius_nm: np.ndarray
    metric: np.ndarray


def empty_land() -> LandRaster:
    """A raster that is open water everywhere (for problems without obstacles)."""
    return LandRaster(
        x=np.array([-1e7, 1e7]),
        y=np.array([-1e7, 1e7]),
        distance_nm=np.full((2, 2), 1e9),
        error_nm=np.array(0.0),
        ports=np.zeros((2, 2)),
        port_radius_nm=np.array(0.0),
        metric=np.ones((2,)),
    )


def bilinear(land: LandRaster, points):
    """The raster's interpolated distance (nm) at ``points[(..., 2)]`` (clamped to the grid)."""
    nx, ny = land.x.shape[0], land.y.shape[0]
    fx = jnp.clip((points[..., 0] - land.x[0]) / (land.x[1] - land.x[0]), 0.0, nx - 1.0)
    fy = jnp.clip((points[..., 1] - land.y[0]) / (land.y[1] - land.y[0]), 0.0, ny - 1.0)
    ix = jnp.clip(jnp.floor(fx).astype(jnp.int32), 0, nx - 2)
    iy = jnp.clip(jnp.floor(fy).astype(jnp.int32), 0, ny - 2)
    tx, ty = fx - ix, fy - iy
    grid = land.distance_nm
    bottom = grid[iy, ix] + tx * (grid[iy, ix + 1] - grid[iy, ix])
    top = grid[iy + 1, ix] + tx * (grid[iy + 1, ix + 1] - grid[iy + 1, ix])
    return bottom + ty * (top - bottom)


def clearance(land: LandRaster, points):
    """A lower bound (nm) of the distance from ``points`` to land."""
    return bilinear(land, points) - land.error_nm


def coordinate_length_bound(a, b, sphere: bool):
    """An upper bound (nm) of the length of the straight line ``a -> b`` in the route coordinates.

    On the sphere the line in (lon, lat) is at most as long as it would be at
    the latitude nearest the equator that it reaches.
    """
    step = b - a
    if not sphere:
        return jnp.sqrt(jnp.sum(step * step, axis=-1))
    lat_a, lat_b = a[..., 1], b[..., 1]
    nearest_equator = jnp.where(lat_a * lat_b <= 0, 0.0, jnp.minimum(jnp.abs(lat_a), jnp.abs(lat_b)))
    east = step[..., 0] * jnp.cos(jnp.radians(nearest_equator))
    return NM_PER_DEGREE * jnp.sqrt(east * east + step[..., 1] ** 2)


def legs_shortfall(a, b, land: LandRaster, sphere: bool):
    """For legs ``a[..., 2] -> b[..., 2]``: nm by which their pieces miss provable clearance.

    Zero exactly when every piece is provably clear (or near a port).
    """
    fractions = jnp.linspace(0.0, 1.0, PIECES_PER_LEG + 1, dtype=a.dtype)
    probes = a[..., None, :] + fractions[:, None] * (b - a)[..., None, :]
    reach = clearance(land, probes)
    piece = coordinate_length_bound(a, b, sphere)[..., None] / PIECES_PER_LEG
    short = jnp.maximum(piece - reach[..., :-1] - reach[..., 1:], 0.0)
    near = _near_port(probes, land)
    exempt = near[..., :-1] | near[..., 1:]
    return jnp.sum(jnp.where(exempt, 0.0, short), axis=-1)


def _near_port(probes, land: LandRaster):
    offsets = (probes[..., None, :] - land.ports) * land.metric
    return jnp.any(jnp.sum(offsets * offsets, axis=-1) < land.port_radius_nm**2, axis=-1)


def route_leg_shortfall(points, count, land: LandRaster, sphere: bool):
    """``(n-1,)`` shortfall of each leg of a padded route (zero on padding)."""
    shortfall = legs_shortfall(points[:-1], points[1:], land, sphere)
    return jnp.where(jnp.arange(points.shape[0] - 1) < count - 1, shortfall, 0.0)
