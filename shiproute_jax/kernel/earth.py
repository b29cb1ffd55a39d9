"""The Earth the project measures on (docs/model.md, Geometry): its radius and host-side distances.

One sphere of radius ``EARTH_RADIUS_NM`` serves every layer: the compiled
geometry (:mod:`.geometry`), the land raster, the obstacle planning and the
scenario checks. This module imports NumPy only, never JAX, so host-side
code (shapely planning, file checks) can use it without loading JAX.
"""

from __future__ import annotations

import numpy as np

EARTH_RADIUS_NM = 3440.065
NM_PER_DEGREE = EARTH_RADIUS_NM * np.pi / 180.0  # along a meridian (and along the equator)
KM_PER_NM = 1.852


def haversine_nm(a, b, radius_nm: float = EARTH_RADIUS_NM) -> np.ndarray:
    """Great-circle distance in nm (float64) between positions ``a[(..., 2)]`` and ``b`` in ``(lon, lat)`` degrees."""
    a = np.radians(np.asarray(a, dtype=float))
    b = np.radians(np.asarray(b, dtype=float))
    h = (
        np.sin((b[..., 1] - a[..., 1]) / 2) ** 2
        + np.cos(a[..., 1]) * np.cos(b[..., 1]) * np.sin((b[..., 0] - a[..., 0]) / 2) ** 2
    )
    return 2 * radius_nm * np.arcsin(np.sqrt(np.clip(h, 0, 1)))


def nm_per_degree(latitude) -> tuple:
    """The local metric at ``latitude`` (degrees): nm per degree of longitude and per degree of latitude."""
    return NM_PER_DEGREE * np.cos(np.radians(latitude)), NM_PER_DEGREE
