"""Plane and sphere geometry of routes (docs/model.md, Geometry).

A geometry is a frozen, hashable object (static under ``jit``) whose methods
are pure ``jax.numpy`` functions of waypoint arrays. The kernel only ever
calls ``segments`` and ``displace``, so the sphere slots in beside the plane.
Directions are angles ``phi`` from east, anticlockwise, in the local
(east, north) frame; lengths are nautical miles.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from .earth import EARTH_RADIUS_NM, haversine_nm


def safe_norm(vectors, axis=-1):
    """Euclidean norm that is 0 (with a finite gradient) for a zero vector."""
    squared = jnp.sum(vectors * vectors, axis=axis)
    positive = squared > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, squared, 1.0)), 0.0)


def _unit(vectors, norms):
    safe = jnp.where(norms > 0, norms, 1.0)
    return jnp.where((norms > 0)[..., None], vectors / safe[..., None], 0.0)


@dataclass(frozen=True)
class Plane:
    """Positions ``(x, y)`` in nm; straight segments; Euclidean lengths."""

    name: str = "plane"

    def segments(self, points):
        """Lengths ``(n-1,)`` nm and unit tangents ``(n-1, 2)`` of a polyline."""
        steps = points[1:] - points[:-1]
        lengths = safe_norm(steps)
        return lengths, _unit(steps, lengths)

    def segment(self, a, b):
        """Length and unit tangent of the single segment ``a -> b``."""
        step = b - a
        length = safe_norm(step)
        return length, _unit(step, length)

    def displace(self, points, distance_nm, phi):
        """Move ``points`` by ``distance_nm`` in direction ``phi`` (from east, anticlockwise)."""
        offset = jnp.stack([jnp.cos(phi), jnp.sin(phi)], axis=-1) * distance_nm[..., None]
        return points + offset

    def distance(self, a, b):
        return safe_norm(b - a)

    def pieces(self, a, b, count: int):
        """First points ``(..., count, 2)`` and tangents of ``count`` equal pieces of segments ``a -> b``."""
        fractions = jnp.arange(count, dtype=a.dtype) / count
        points = a[..., None, :] + fractions[:, None] * (b - a)[..., None, :]
        _, tangent = self.segment(a, b)
        return points, jnp.broadcast_to(tangent[..., None, :], points.shape)

    def distance_np(self, a, b):
        """Host-side NumPy distance (float64)."""
        return np.hypot(*(np.asarray(b, float) - np.asarray(a, float)).T)


@dataclass(frozen=True)
class Sphere:
    """Positions ``(lon, lat)`` in degrees; haversine lengths on R = 3440.065 nm.

    The tangent of a segment is the unit vector of its initial bearing in the
    local (east, north) frame at its first point.
    """

    name: str = "sphere"
    radius_nm: float = EARTH_RADIUS_NM

    def segment(self, a, b):
        """Great-circle length (nm) and unit initial-bearing tangent (east, north) of ``a -> b``.

        Computed with unit vectors: the angle is ``atan2(|A x B|, A . B)``
        (the haversine distance, and accurate for short legs) and the tangent
        is ``B`` less its component along ``A``, read in the local frame at ``A``.
        """
        A, B = _unit_vector(a), _unit_vector(b)
        angle = jnp.arctan2(safe_norm(jnp.cross(A, B)), jnp.sum(A * B, axis=-1))
        length = self.radius_nm * angle
        return length, _tangent_towards(A, B, length > 0)

    def segments(self, points):
        return self.segment(points[:-1], points[1:])

    def displace(self, points, distance_nm, phi):
        """Destination after ``distance_nm`` along bearing ``90 deg - phi`` (great circle)."""
        lon1, lat1 = jnp.radians(points[..., 0]), jnp.radians(points[..., 1])
        angular = distance_nm / self.radius_nm
        bearing = jnp.pi / 2 - phi
        sin_lat2 = jnp.sin(lat1) * jnp.cos(angular) + jnp.cos(lat1) * jnp.sin(angular) * jnp.cos(bearing)
        lat2 = jnp.arcsin(jnp.clip(sin_lat2, -1.0, 1.0))
        lon2 = lon1 + jnp.arctan2(
            jnp.sin(bearing) * jnp.sin(angular) * jnp.cos(lat1),
            jnp.cos(angular) - jnp.sin(lat1) * sin_lat2,
        )
        return jnp.stack([jnp.degrees(lon2), jnp.degrees(lat2)], axis=-1)

    def distance(self, a, b):
        return self.segment(a, b)[0]

    def pieces(self, a, b, count: int):
        """First points ``(..., count, 2)`` of ``count`` equal pieces of the great circles ``a -> b``,
        and each piece's own tangent (its initial bearing towards ``b``).

        Points are spherical linear interpolations of the end unit vectors;
        longitudes stay continuous with ``a``'s (no wrap inside a leg).
        """
        A, B = _unit_vector(a), _unit_vector(b)
        sin_angle = safe_norm(jnp.cross(A, B))
        angle = jnp.arctan2(sin_angle, jnp.sum(A * B, axis=-1))[..., None]
        fractions = jnp.arange(count, dtype=a.dtype) / count
        tiny = (sin_angle < 1e-9)[..., None]
        safe_sin = jnp.where(tiny, 1.0, sin_angle[..., None])
        from_a = jnp.where(tiny, 1.0 - fractions, jnp.sin((1.0 - fractions) * angle) / safe_sin)
        from_b = jnp.where(tiny, fractions, jnp.sin(fractions * angle) / safe_sin)
        P = from_a[..., None] * A[..., None, :] + from_b[..., None] * B[..., None, :]
        P = P / safe_norm(P)[..., None]
        lon = jnp.degrees(jnp.arctan2(P[..., 1], P[..., 0]))
        lat = jnp.degrees(jnp.arctan2(P[..., 2], jnp.hypot(P[..., 0], P[..., 1])))
        lon = a[..., None, 0] + jnp.remainder(lon - a[..., None, 0] + 180.0, 360.0) - 180.0
        points = jnp.stack([lon, lat], axis=-1)
        first = (jnp.arange(count) == 0)[:, None]
        points = jnp.where(first, a[..., None, :], points)
        moving = (angle > 0)[..., None]
        tangents = _tangent_towards(P, jnp.broadcast_to(B[..., None, :], P.shape), moving[..., 0])
        return points, tangents

    def distance_np(self, a, b):
        """Host-side NumPy distance (float64): the haversine on this sphere."""
        return haversine_nm(a, b, self.radius_nm)


def _unit_vector(lonlat):
    """Unit vectors ``(..., 3)`` of positions ``(lon, lat)`` in degrees."""
    lon, lat = jnp.radians(lonlat[..., 0]), jnp.radians(lonlat[..., 1])
    cos_lat = jnp.cos(lat)
    return jnp.stack([cos_lat * jnp.cos(lon), cos_lat * jnp.sin(lon), jnp.sin(lat)], axis=-1)


def _tangent_towards(A, B, moving):
    """Unit (east, north) direction at unit vector ``A`` of the great circle towards ``B`` (0 where not ``moving``)."""
    along = jnp.sum(A * B, axis=-1)[..., None]
    T = B - along * A
    horizontal = A[..., 0] ** 2 + A[..., 1] ** 2
    # The local east and north at A, both scaled by cos(lat) (which the unit vector removes).
    east = -A[..., 1] * T[..., 0] + A[..., 0] * T[..., 1]
    north = horizontal * T[..., 2] - A[..., 2] * (A[..., 0] * T[..., 0] + A[..., 1] * T[..., 1])
    vector = jnp.stack([east, north], axis=-1)
    tangent = _unit(vector, safe_norm(vector))
    return jnp.where(moving[..., None], tangent, 0.0)


def make_geometry(name: str):
    """The geometry called ``name`` ("plane" or "sphere")."""
    if name == "plane":
        return Plane()
    if name == "sphere":
        return Sphere()
    raise ValueError(f"unknown geometry {name!r}")
