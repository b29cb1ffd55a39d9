"""Independent NumPy float64 reference of the shiproute cost (SPEC sections 1-4b).

Written from /work/shared/SPEC.md alone; it deliberately imports nothing from
``shiproute_jax`` so that it can cross-check that implementation and serve as
the cost function of the benchmark baselines and of the reference search
(``benchmarks/reference``).

Conventions (SPEC):

* plane: positions (x, y) in nm; sphere: (lon, lat) in degrees, haversine
  distance on a sphere of radius ``EARTH_RADIUS_NM``; the tangent of a segment
  is the unit vector of its initial bearing in the local (east, north) frame
  at its first point.
* quadrature (SPEC 4): every segment r_k -> r_{k+1} is cut into
  Q = ``samples_per_leg`` equal pieces (plane: straight; sphere: along the
  great circle). Piece j has its own first point p_j, length l_j, tangent
  t_j (sphere: initial bearing of the piece at p_j) and start time h_j; the
  cost of a route is the Q = 1 rule applied to the route with Q - 1 equally
  spaced points inserted in every segment. Q = 1 is the paper's rule.
* samples are taken at (p_j, departure_offset_hours + h_j); the current grid
  (if any) is sampled on the same time axis as the field.
* z_j = Zv^T v + Zw^T w, i.e. z_i = sum_k Z[k, i] vec_k.
* speed (SPEC 4b): water speed u_j = max(u + F, 0.1 u), F from the
  ``speed_loss`` hook (default 0). With current c_j (knots, where the water
  goes) the ship holds its track:
      g_j = c_j . t_j + sqrt(u_j^2 - (c_j x t_j)^2)      (speed over ground, kn)
      time_j = l_j / g_j,   h_{j+1} = h_j + time_j        (sequential times)
      infeasible ("no headway") where u_j <= |c_j x t_j| or g_j <= 0
      heading e_j = unit(g_j t_j - c_j); with no current e_j = t_j.
  Without speed loss and current, time_j = l_j / u and h_j = sum_{i<j} l_i / u.
* comfort uses the heading e_j in place of t_j:
      linear:  C = sum_j (z_j . e_j) l_j
      beam:    C = sum_j (z_j x e_j)^2 l_j,   a x b = a_x b_y - a_y b_x
  T = sum_j time_j,  S = alpha T + (1 - alpha) C.
* where the SPEC is silent: the speed-loss hook sees the heading the ship
  would hold at its calm-water speed u in the current (the unit of
  g0 t - c with g0 = c . t + sqrt(max(u^2 - (c x t)^2, 0))); a piece without
  headway is timed at l / u_j and flagged, so S stays finite.
* feasible: every sample inside the field (and the current grid), every
  piece with headway, and no segment, a straight line in the coordinates,
  meets the interior of an obstacle (SPEC 5).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Callable

import numpy as np

EARTH_RADIUS_NM = 3440.065
NM_PER_DEG = EARTH_RADIUS_NM * math.pi / 180.0  # ~60.0405 nm per degree of a great circle

__all__ = [
    "EARTH_RADIUS_NM",
    "NM_PER_DEG",
    "PIECE_REASONS",
    "CurrentGrid",
    "ReferenceProblem",
    "uniform_problem",
    "wave_vector_from_vhm0",
    "haversine_nm",
    "initial_bearing_tangent",
    "segment_lengths_and_tangents",
    "pair_lengths_and_tangents",
    "piece_points",
    "densify",
    "sample_field",
    "sample_field_many",
    "sample_current_many",
    "z_vectors",
    "price_legs",
    "route_costs_batch",
    "route_cost",
    "route_cost_loop",
    "closed_form_beam",
    "straight_route",
    "move_waypoint",
]

# Why a piece is infeasible (index = code in the ``reason`` arrays).
PIECE_OK, OUTSIDE_FIELD, OUTSIDE_CURRENT, NO_HEADWAY = 0, 1, 2, 3
PIECE_REASONS = ("", "sample outside the field", "sample outside the current field", "no headway against the current")


# --------------------------------------------------------------------------
# Problem
# --------------------------------------------------------------------------
@dataclass
class CurrentGrid:
    """A gridded current (SPEC 4b): ``values`` (nt, ny, nx, 2) in knots
    (east, north; where the water goes) on its own ascending ``x``, ``y``
    (scenario coordinates) and ``hours`` (same time axis as the field; nt == 1
    means steady)."""

    x: np.ndarray
    y: np.ndarray
    hours: np.ndarray
    values: np.ndarray

    def __post_init__(self):
        self.x = np.asarray(self.x, dtype=np.float64).reshape(-1)
        self.y = np.asarray(self.y, dtype=np.float64).reshape(-1)
        self.hours = np.asarray(self.hours, dtype=np.float64).reshape(-1)
        self.values = np.asarray(self.values, dtype=np.float64)
        _check_grid(self.x, self.y, self.hours, self.values, (2,), "current")


def _check_grid(x, y, hours, values, channel_counts, what):
    for name, ax in (("x", x), ("y", y)):
        if ax.size < 2:
            raise ValueError(f"{what}: spatial axis {name} needs at least 2 points")
        if not np.all(np.diff(ax) > 0):
            raise ValueError(f"{what}: axis {name} must be strictly ascending")
    if hours.size < 1:
        raise ValueError(f"{what}: hours needs at least one entry")
    if hours.size > 1 and not np.all(np.diff(hours) > 0):
        raise ValueError(f"{what}: hours must be strictly ascending")
    nt, ny, nx = hours.size, y.size, x.size
    if values.ndim != 4 or values.shape[:3] != (nt, ny, nx):
        raise ValueError(
            f"{what}: values must have shape (nt, ny, nx, C) = ({nt}, {ny}, {nx}, C), got {values.shape}")
    if values.shape[3] not in channel_counts:
        raise ValueError(f"{what}: values needs {' or '.join(map(str, channel_counts))} channels")
    if np.isnan(values).any():
        raise ValueError(f"{what}: values must not contain NaN")


@dataclass
class ReferenceProblem:
    geometry: str            # "plane" | "sphere"
    start: np.ndarray        # (2,)
    end: np.ndarray          # (2,)
    speed: float             # knots
    alpha: float
    model: str               # "linear" | "beam"
    Zw: np.ndarray           # (2,2)
    Zv: np.ndarray           # (2,2)
    x: np.ndarray            # (nx,) ascending (plane nm, sphere lon deg)
    y: np.ndarray            # (ny,) ascending (plane nm, sphere lat deg)
    hours: np.ndarray        # (nt,) ascending; nt == 1 means steady
    values: np.ndarray       # (nt, ny, nx, C): wave_e, wave_n[, wind_e, wind_n]
    departure_offset_hours: float = 0.0
    obstacles: list | None = None   # (n,2) exterior rings, or shapely polygons (holes allowed)
    samples_per_leg: int = 4        # Q of SPEC 4 (1 = the paper's rule)
    # SPEC 4b: None, a uniform (east, north) vector in knots, or a CurrentGrid
    current: object = None
    # SPEC 4b: F(u, wind (m, 2) m/s, wave (m, 2) m, heading (m, 2) unit) -> (m,) knots
    speed_loss: Callable | None = None
    _obstacle_geom: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.geometry not in ("plane", "sphere"):
            raise ValueError(f"geometry must be 'plane' or 'sphere', got {self.geometry!r}")
        if self.model not in ("linear", "beam"):
            raise ValueError(f"model must be 'linear' or 'beam', got {self.model!r}")
        self.start = np.asarray(self.start, dtype=np.float64).reshape(2)
        self.end = np.asarray(self.end, dtype=np.float64).reshape(2)
        self.speed = float(self.speed)
        self.alpha = float(self.alpha)
        self.Zw = np.asarray(self.Zw, dtype=np.float64).reshape(2, 2)
        self.Zv = np.asarray(self.Zv, dtype=np.float64).reshape(2, 2)
        self.x = np.asarray(self.x, dtype=np.float64).reshape(-1)
        self.y = np.asarray(self.y, dtype=np.float64).reshape(-1)
        self.hours = np.asarray(self.hours, dtype=np.float64).reshape(-1)
        self.values = np.asarray(self.values, dtype=np.float64)
        self.departure_offset_hours = float(self.departure_offset_hours)
        if self.speed <= 0:
            raise ValueError("speed must be positive")
        _check_grid(self.x, self.y, self.hours, self.values, (2, 4), "field")
        q = self.samples_per_leg
        if isinstance(q, bool) or int(q) != q or int(q) < 1:
            raise ValueError(f"samples_per_leg must be an integer >= 1, got {q!r}")
        self.samples_per_leg = int(q)
        if self.current is not None and not isinstance(self.current, CurrentGrid):
            self.current = np.asarray(self.current, dtype=np.float64).reshape(2)
        if self.speed_loss is not None and not callable(self.speed_loss):
            raise ValueError("speed_loss must be callable (or None)")
        if self.obstacles:
            import shapely
            from shapely.geometry import Polygon
            polys = [p if isinstance(p, shapely.Geometry) else Polygon(np.asarray(p, dtype=np.float64))
                     for p in self.obstacles]
            geom = shapely.union_all(polys)
            shapely.prepare(geom)
            self._obstacle_geom = geom
        else:
            self._obstacle_geom = None

    @property
    def n_channels(self) -> int:
        return int(self.values.shape[3])

    @property
    def steady_speed(self) -> bool:
        """True when every piece is sailed at u (no current, no speed loss):
        arrival times are then known before sampling."""
        return self.current is None and self.speed_loss is None


def uniform_problem(*, geometry="plane", start, end, speed, alpha, model="beam",
                    wave=(0.0, 0.0), wind=(0.0, 0.0), Zw=None, Zv=None,
                    extent=None, obstacles=None, samples_per_leg=4, current=None,
                    speed_loss=None) -> ReferenceProblem:
    """Convenience: a steady uniform field on a 2x2 grid covering ``extent``
    ((xmin, xmax, ymin, ymax)); default: the start/end box padded generously.
    ``current``: a uniform (east, north) current in knots, or a CurrentGrid."""
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    if extent is None:
        lo = np.minimum(start, end)
        hi = np.maximum(start, end)
        pad = max(float(np.max(hi - lo)), 1.0)
        lo, hi = lo - pad, hi + pad
        if geometry == "sphere":
            lo[1] = max(lo[1], -89.0)
            hi[1] = min(hi[1], 89.0)
        extent = (lo[0], hi[0], lo[1], hi[1])
    xmin, xmax, ymin, ymax = extent
    vals = np.empty((1, 2, 2, 4))
    vals[..., 0:2] = np.asarray(wave, float)
    vals[..., 2:4] = np.asarray(wind, float)
    return ReferenceProblem(
        geometry=geometry, start=start, end=end, speed=speed, alpha=alpha, model=model,
        Zw=np.eye(2) if Zw is None else Zw, Zv=np.zeros((2, 2)) if Zv is None else Zv,
        x=np.array([xmin, xmax]), y=np.array([ymin, ymax]), hours=np.array([0.0]),
        values=vals, obstacles=obstacles, samples_per_leg=samples_per_leg, current=current,
        speed_loss=speed_loss)



def plane_wave_problem(end, x, y, hours, values, speed=12.0) -> ReferenceProblem:
    """Convenience: a plane voyage from (0, 0) to ``end`` through the gridded
    ``values`` ((time, y, x, 2) waves, or (..., 4) waves and wind) on ``x``,
    ``y`` and ``hours``; beam comfort on the waves alone (Zw = I, Zv = 0),
    alpha 0.5."""
    return ReferenceProblem(
        geometry="plane", start=[0, 0], end=list(end), speed=speed, alpha=0.5, model="beam",
        Zw=np.eye(2), Zv=np.zeros((2, 2)), x=x, y=y, hours=hours, values=values)

def wave_vector_from_vhm0(hs, vmdr_deg):
    """Copernicus-style (VHM0, VMDR) -> propagation vector (east, north) (SPEC 3).

    VMDR is where the waves come FROM, clockwise from north, so the waves go
    towards VMDR + 180 deg: w = Hs * (-sin VMDR, -cos VMDR). VMDR = 0 -> (0, -Hs).
    """
    hs = np.asarray(hs, float)
    th = np.deg2rad(np.asarray(vmdr_deg, float))
    return np.stack([-hs * np.sin(th), -hs * np.cos(th)], axis=-1)


# --------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------
def haversine_nm(p, q):
    """Great-circle distance (nm) between (lon, lat) degree points (broadcasts)."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    lon1, lat1 = np.deg2rad(p[..., 0]), np.deg2rad(p[..., 1])
    lon2, lat2 = np.deg2rad(q[..., 0]), np.deg2rad(q[..., 1])
    a = (np.sin((lat2 - lat1) / 2.0) ** 2
         + np.cos(lat1) * np.cos(lat2) * np.sin((lon2 - lon1) / 2.0) ** 2)
    a = np.clip(a, 0.0, 1.0)
    return 2.0 * EARTH_RADIUS_NM * np.arcsin(np.sqrt(a))


def initial_bearing_tangent(p, q):
    """Unit (east, north) vector of the initial great-circle bearing p -> q.

    Returns (0, 0) where p == q (zero-length segment). Broadcasts."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    lon1, lat1 = np.deg2rad(p[..., 0]), np.deg2rad(p[..., 1])
    lon2, lat2 = np.deg2rad(q[..., 0]), np.deg2rad(q[..., 1])
    dlon = lon2 - lon1
    east = np.sin(dlon) * np.cos(lat2)
    north = np.cos(lat1) * np.sin(lat2) - np.sin(lat1) * np.cos(lat2) * np.cos(dlon)
    norm = np.hypot(east, north)
    safe = np.where(norm > 0, norm, 1.0)
    t = np.stack([east / safe, north / safe], axis=-1)
    return np.where((norm > 0)[..., None], t, 0.0)


def segment_lengths_and_tangents(geometry, route):
    """d (n-1,), t (n-1, 2) for a route (n, 2). Zero-length -> d = 0, t = 0."""
    route = np.asarray(route, float)
    return pair_lengths_and_tangents(geometry, route[:-1], route[1:])


def pair_lengths_and_tangents(geometry, a, b):
    """Length d (...,) and tangent t (..., 2) of the segments a -> b, for points
    a, b of any shape (..., 2): plane straight lines; sphere great-circle
    length and initial bearing at a (SPEC 1). Zero-length -> d = 0, t = 0."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if geometry == "plane":
        diff = b - a
        d = np.hypot(diff[..., 0], diff[..., 1])
        safe = np.where(d > 0, d, 1.0)
        t = np.where((d > 0)[..., None], diff / safe[..., None], 0.0)
    elif geometry == "sphere":
        d = haversine_nm(a, b)
        t = initial_bearing_tangent(a, b)
        # exact repeats: force a clean zero
        same = np.all(a == b, axis=-1)
        d = np.where(same, 0.0, d)
        t = np.where(same[..., None], 0.0, t)
        t = np.where((d > 0)[..., None], t, 0.0)
    else:
        raise ValueError(geometry)
    return d, t


def move_waypoint(geometry, point, eps_nm, direction):
    """Move ``point`` by ``eps_nm`` along the unit (east, north) ``direction``,
    applied in the local frame (SPEC 1; on the sphere a local tangent-plane step)."""
    point = np.asarray(point, float)
    direction = np.asarray(direction, float)
    if geometry == "plane":
        return point + eps_nm * direction
    lat = math.radians(point[1])
    dlat = eps_nm * direction[1] / NM_PER_DEG
    dlon = eps_nm * direction[0] / (NM_PER_DEG * max(math.cos(lat), 1e-12))
    return np.array([point[0] + dlon, point[1] + dlat])


def straight_route(problem: ReferenceProblem, n_interior: int) -> np.ndarray:
    """Start, ``n_interior`` equally spaced waypoints, end: on the plane the
    straight line, on the sphere the great circle."""
    m = n_interior + 1
    f = np.linspace(0.0, 1.0, m + 1)
    a, b = problem.start, problem.end
    if problem.geometry == "plane":
        r = a[None, :] + f[:, None] * (b - a)[None, :]
    else:
        r = _great_circle_points(a, b, f)
    r[0] = a
    r[-1] = b
    return r


def _to_xyz(p):
    lon, lat = np.deg2rad(p[..., 0]), np.deg2rad(p[..., 1])
    return np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)


def _from_xyz(v):
    lon = np.rad2deg(np.arctan2(v[..., 1], v[..., 0]))
    lat = np.rad2deg(np.arctan2(v[..., 2], np.hypot(v[..., 0], v[..., 1])))
    return np.stack([lon, lat], axis=-1)


def _great_circle_points(a, b, f):
    va, vb = _to_xyz(a), _to_xyz(b)
    omega = math.acos(float(np.clip(np.dot(va, vb), -1.0, 1.0)))
    if omega < 1e-15:
        return np.repeat(a[None, :], len(f), axis=0).astype(float)
    s = math.sin(omega)
    v = (np.sin((1 - f) * omega)[:, None] * va + np.sin(f * omega)[:, None] * vb) / s
    out = _from_xyz(v)
    # keep longitudes continuous with the start (no wrap-around jump)
    out[:, 0] = a[0] + ((out[:, 0] - a[0] + 180.0) % 360.0 - 180.0)
    return out


def piece_points(geometry, a, b, samples_per_leg):
    """The Q + 1 points that cut each segment a -> b into Q equal pieces
    (SPEC 4 quadrature): plane straight, sphere along the great circle.

    a, b: (..., 2) -> (..., Q + 1, 2); the first and last points are a and b
    exactly (so Q = 1 returns the segment's own end points)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    q = int(samples_per_leg)
    if q == 1:
        return np.stack([a, b], axis=-2)
    f = np.arange(q + 1, dtype=np.float64) / q
    if geometry == "plane":
        pts = a[..., None, :] + f[:, None] * (b - a)[..., None, :]
    else:
        va, vb = _to_xyz(a), _to_xyz(b)
        # atan2 of (|va x vb|, va . vb): accurate for short legs, where acos is not
        omega = np.arctan2(np.linalg.norm(np.cross(va, vb), axis=-1), np.sum(va * vb, axis=-1))
        tiny = omega < 1e-15
        safe = np.where(tiny, 1.0, omega)
        wa = np.sin((1.0 - f) * safe[..., None]) / np.sin(safe)[..., None]
        wb = np.sin(f * safe[..., None]) / np.sin(safe)[..., None]
        wa = np.where(tiny[..., None], 1.0 - f, wa)   # (equal points: any weights summing to 1)
        wb = np.where(tiny[..., None], f, wb)
        pts = _from_xyz(wa[..., None] * va[..., None, :] + wb[..., None] * vb[..., None, :])
        # keep longitudes continuous with the segment's start (no wrap-around jump)
        lon0 = a[..., None, 0]
        pts[..., 0] = lon0 + ((pts[..., 0] - lon0 + 180.0) % 360.0 - 180.0)
        # a repeated waypoint: every piece point is that point, exactly
        pts = np.where(np.all(a == b, axis=-1)[..., None, None], a[..., None, :], pts)
    pts[..., 0, :] = a
    pts[..., -1, :] = b
    return pts


def densify(geometry, route, samples_per_leg):
    """The route with Q - 1 equally spaced points inserted in every segment:
    (n, 2) -> ((n - 1) Q + 1, 2). Q = 1 returns a copy of the route."""
    route = np.asarray(route, float)
    q = int(samples_per_leg)
    if q == 1:
        return route.copy()
    pts = piece_points(geometry, route[:-1], route[1:], q)
    return np.vstack([pts[:, :-1].reshape(-1, 2), route[-1:]])


# --------------------------------------------------------------------------
# Field sampling (SPEC 3): bilinear in space, linear in time
# --------------------------------------------------------------------------
def _axis_tol(ax):
    return 1e-9 * max(1.0, float(ax[-1] - ax[0]))


def _cell(ax, q):
    """Cell index i (0 .. n-2) and fraction f in [0, 1] for queries q on an
    ascending axis; also whether q lies within [ax[0], ax[-1]] (tiny tolerance)."""
    q = np.asarray(q, float)
    tol = _axis_tol(ax)
    inside = (q >= ax[0] - tol) & (q <= ax[-1] + tol)
    qc = np.clip(q, ax[0], ax[-1])
    i = np.clip(np.searchsorted(ax, qc, side="right") - 1, 0, ax.size - 2)
    f = (qc - ax[i]) / (ax[i + 1] - ax[i])
    return i, np.clip(f, 0.0, 1.0), inside


def sample_field(problem: ReferenceProblem, point, hours):
    """Field channels (C,) at one point and time since departure, and whether
    the sample lies inside the grid (space, and time when nt > 1).

    Written as plain scalar arithmetic (the reference of the reference);
    outside samples return the value clamped to the grid edge."""
    return _sample_grid_scalar(problem.x, problem.y, problem.hours, problem.values,
                               point, problem.departure_offset_hours + float(hours))


def _sample_grid_scalar(x, y, hrs, V, point, t):
    px, py = float(point[0]), float(point[1])

    def locate(ax, q):
        tol = _axis_tol(ax)
        ok = (ax[0] - tol) <= q <= (ax[-1] + tol)
        q = min(max(q, ax[0]), ax[-1])
        i = 0
        while i < ax.size - 2 and q >= ax[i + 1]:
            i += 1
        f = (q - ax[i]) / (ax[i + 1] - ax[i])
        return i, min(max(f, 0.0), 1.0), ok

    i, fx, okx = locate(x, px)
    j, fy, oky = locate(y, py)

    def bilinear(slab):
        return ((1 - fx) * (1 - fy) * slab[j, i] + fx * (1 - fy) * slab[j, i + 1]
                + (1 - fx) * fy * slab[j + 1, i] + fx * fy * slab[j + 1, i + 1])

    if hrs.size == 1:
        val = bilinear(V[0])
        okt = True
    else:
        k, ft, okt = locate(hrs, t)
        val = (1 - ft) * bilinear(V[k]) + ft * bilinear(V[k + 1])
    return np.array(val, dtype=np.float64), bool(okx and oky and okt)


def sample_field_many(problem: ReferenceProblem, points, hours):
    """Vectorised ``sample_field``: points (m, 2), hours (m,) since departure ->
    values (m, C), inside (m,) bool."""
    points = np.asarray(points, float).reshape(-1, 2)
    t = problem.departure_offset_hours + np.asarray(hours, float).reshape(-1)
    return _sample_grid(problem.x, problem.y, problem.hours, problem.values, points, t)


def _sample_grid(x, y, hours, V, points, t):
    """Bilinear-in-space, linear-in-time samples of grid values V (nt, ny, nx, C)
    at points (m, 2) and absolute grid times t (m,) -> (m, C), inside (m,)."""
    i, fx, okx = _cell(x, points[:, 0])
    j, fy, oky = _cell(y, points[:, 1])
    fx = fx[:, None]
    fy = fy[:, None]

    def bilinear(k):
        return ((1 - fx) * (1 - fy) * V[k, j, i] + fx * (1 - fy) * V[k, j, i + 1]
                + (1 - fx) * fy * V[k, j + 1, i] + fx * fy * V[k, j + 1, i + 1])

    if hours.size == 1:
        zeros = np.zeros(points.shape[0], dtype=np.intp)
        val = bilinear(zeros)
        okt = np.ones(points.shape[0], dtype=bool)
    else:
        k, ft, okt = _cell(hours, t)
        ft = ft[:, None]
        val = (1 - ft) * bilinear(k) + ft * bilinear(k + 1)
    return val, okx & oky & okt


def sample_current_many(problem: ReferenceProblem, points, hours):
    """Current (m, 2) in knots at points (m, 2) and hours (m,) since departure,
    and whether each sample lies inside the current grid (SPEC 4b). No current:
    zeros, all inside; a uniform current: that vector everywhere."""
    points = np.asarray(points, float).reshape(-1, 2)
    m = points.shape[0]
    cur = problem.current
    if cur is None:
        return np.zeros((m, 2)), np.ones(m, dtype=bool)
    if not isinstance(cur, CurrentGrid):
        return np.broadcast_to(cur, (m, 2)).copy(), np.ones(m, dtype=bool)
    t = problem.departure_offset_hours + np.asarray(hours, float).reshape(-1)
    return _sample_grid(cur.x, cur.y, cur.hours, cur.values, points, t)


def _sample_current_scalar(problem: ReferenceProblem, point, hours):
    cur = problem.current
    if cur is None:
        return np.zeros(2), True
    if not isinstance(cur, CurrentGrid):
        return np.array(cur, dtype=np.float64), True
    return _sample_grid_scalar(cur.x, cur.y, cur.hours, cur.values, point,
                               problem.departure_offset_hours + float(hours))


def z_vectors(problem: ReferenceProblem, channels):
    """z = Zv^T v + Zw^T w for channels (..., C): z_i = sum_j Z[j, i] vec_j."""
    channels = np.asarray(channels, float)
    w = channels[..., 0:2]
    z = w @ problem.Zw            # (w @ Zw)_i = sum_j w_j Zw[j, i]
    if channels.shape[-1] >= 4:
        z = z + channels[..., 2:4] @ problem.Zv
    return z


# --------------------------------------------------------------------------
# Cost (SPEC 4, 4b)
# --------------------------------------------------------------------------
def _obstacle_hits(problem: ReferenceProblem, route):
    """(n-1,) bool: segment k meets the interior of an obstacle polygon."""
    route = np.asarray(route, dtype=np.float64)
    a, b = route[:-1], route[1:]
    hits = np.zeros(a.shape[0], dtype=bool)
    geom = problem._obstacle_geom
    if geom is None:
        return hits
    import shapely
    zero = np.all(a == b, axis=1)
    if (~zero).any():
        lines = shapely.linestrings(np.stack([a[~zero], b[~zero]], axis=1))
        # "meets the interior": line interior intersects polygon interior
        # (running along a coastline edge, or touching a vertex, is allowed)
        hits[~zero] = shapely.intersects(lines, geom) & ~shapely.touches(lines, geom)
    if zero.any():
        pts = shapely.points(a[zero])
        hits[zero] = shapely.contains_properly(geom, pts)
    return hits


def _obstacle_violations(problem: ReferenceProblem, route):
    """Number of segments that meet the interior of an obstacle polygon."""
    return int(np.count_nonzero(_obstacle_hits(problem, route)))


def _comfort(model, z, heading, length):
    """Comfort of pieces (...,): linear (z . e) l, beam (z x e)^2 l."""
    if model == "linear":
        return np.einsum("...i,...i->...", z, heading) * length
    cross = z[..., 0] * heading[..., 1] - z[..., 1] * heading[..., 0]
    return cross * cross * length


def _unit_or(vec, fallback):
    norm = np.hypot(vec[..., 0], vec[..., 1])
    safe = np.where(norm > 0, norm, 1.0)
    return np.where((norm > 0)[..., None], vec / safe[..., None], fallback)


def _motion(problem: ReferenceProblem, tangent, channels, current):
    """SPEC 4b for pieces (m,): water speed u_j, ground speed g_j (kn), heading
    e_j (m, 2) and whether the piece makes headway."""
    u = problem.speed
    m = tangent.shape[0]
    along = current[:, 0] * tangent[:, 0] + current[:, 1] * tangent[:, 1]
    cross = current[:, 0] * tangent[:, 1] - current[:, 1] * tangent[:, 0]   # c x t
    if problem.speed_loss is None:
        water = np.full(m, u)
    else:
        calm_ground = along + np.sqrt(np.maximum(u * u - cross * cross, 0.0))
        calm_heading = _unit_or(calm_ground[:, None] * tangent - current, tangent)
        wave = channels[:, 0:2]
        wind = channels[:, 2:4] if channels.shape[1] >= 4 else np.zeros((m, 2))
        loss = np.broadcast_to(np.asarray(problem.speed_loss(u, wind, wave, calm_heading), float), (m,))
        water = np.maximum(u + loss, 0.1 * u)
    ground = along + np.sqrt(np.maximum(water * water - cross * cross, 0.0))
    headway = (water > np.abs(cross)) & (ground > 0)
    if problem.current is None:
        heading = tangent
    else:
        heading = _unit_or(ground[:, None] * tangent - current, tangent)
    return water, ground, heading, headway


def _price_pieces(problem: ReferenceProblem, points, lengths, tangents, t0):
    """Price B chains of P pieces sailed one after the other.

    points (B, P, 2) first point of each piece, lengths (B, P) nm, tangents
    (B, P, 2), t0 (B,) hours since departure at the first piece. Returns
    hours (B, P) start time of each piece, arrival (B, P) its end time,
    time (B, P) h, comfort (B, P), z (B, P, 2), heading (B, P, 2) and
    reason (B, P) codes (PIECE_REASONS; 0 = feasible)."""
    B, P = lengths.shape
    if problem.steady_speed:
        # every piece at u: the times are known before sampling
        time = lengths / problem.speed
        arrival = t0[:, None] + np.cumsum(time, axis=1)
        hours = np.concatenate([t0[:, None], arrival[:, :-1]], axis=1)
        vals, inside = sample_field_many(problem, points.reshape(-1, 2), hours.reshape(-1))
        z = z_vectors(problem, vals).reshape(B, P, 2)
        comfort = _comfort(problem.model, z, tangents, lengths)
        reason = np.where(inside.reshape(B, P), PIECE_OK, OUTSIDE_FIELD).astype(np.int8)
        return {"hours": hours, "arrival": arrival, "time": time, "comfort": comfort, "z": z,
                "heading": tangents, "reason": reason}
    hours = np.empty((B, P))
    arrival = np.empty((B, P))
    time = np.empty((B, P))
    z = np.empty((B, P, 2))
    heading = np.empty((B, P, 2))
    reason = np.empty((B, P), dtype=np.int8)
    clock = np.asarray(t0, float).copy()
    for j in range(P):
        # sequential: piece j is sampled at the time the previous ones took
        hours[:, j] = clock
        vals, inside = sample_field_many(problem, points[:, j], clock)
        current, current_inside = sample_current_many(problem, points[:, j], clock)
        water, ground, heading[:, j], headway = _motion(problem, tangents[:, j], vals, current)
        time[:, j] = np.where(headway, lengths[:, j] / np.where(headway, ground, 1.0), lengths[:, j] / water)
        z[:, j] = z_vectors(problem, vals)
        reason[:, j] = np.select([~inside, ~current_inside, ~headway],
                                 [OUTSIDE_FIELD, OUTSIDE_CURRENT, NO_HEADWAY], PIECE_OK)
        clock = clock + time[:, j]
        arrival[:, j] = clock
    comfort = _comfort(problem.model, z, heading, lengths)
    return {"hours": hours, "arrival": arrival, "time": time, "comfort": comfort, "z": z,
            "heading": heading, "reason": reason}


def _legs_as_pieces(problem: ReferenceProblem, a, b):
    """Pieces of segments a -> b (..., 2): first points (..., Q, 2),
    lengths (..., Q), tangents (..., Q, 2)."""
    pts = piece_points(problem.geometry, a, b, problem.samples_per_leg)
    lengths, tangents = pair_lengths_and_tangents(problem.geometry, pts[..., :-1, :], pts[..., 1:, :])
    return pts[..., :-1, :], lengths, tangents


def price_legs(problem: ReferenceProblem, a, b, start_hours=0.0) -> dict:
    """Independent legs a (m, 2) -> b (m, 2), each started at ``start_hours``
    (m,) or a scalar (hours since departure) and priced as Q pieces (SPEC 4,
    4b). Obstacles are NOT checked. Returns per leg: cost (alpha time +
    (1 - alpha) comfort), time (h), comfort, length (nm), arrival (h), ok
    (every sample inside and headway on every piece) and reason (m, Q)
    piece codes (PIECE_REASONS)."""
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    m = a.shape[0]
    t0 = np.broadcast_to(np.asarray(start_hours, float), (m,)).copy()
    first, lengths, tangents = _legs_as_pieces(problem, a, b)
    price = _price_pieces(problem, first, lengths, tangents, t0)
    time = price["time"].sum(axis=1)
    comfort = price["comfort"].sum(axis=1)
    return {"cost": problem.alpha * time + (1.0 - problem.alpha) * comfort, "time": time,
            "comfort": comfort, "length": lengths.sum(axis=1), "arrival": price["arrival"][:, -1],
            "ok": np.all(price["reason"] == PIECE_OK, axis=1), "reason": price["reason"]}


def route_costs_batch(problem: ReferenceProblem, routes, start_hours=0.0) -> dict:
    """S, T, C, length_nm (B,) of B routes (B, n, 2) of the same size, and
    ``ok`` (B,): every piece sampled inside and with headway. Obstacles are
    NOT checked (use ``route_cost`` for the verdict on a route)."""
    routes = np.asarray(routes, float)
    B, n = routes.shape[:2]
    first, lengths, tangents = _legs_as_pieces(problem, routes[:, :-1], routes[:, 1:])
    q = problem.samples_per_leg
    t0 = np.broadcast_to(np.asarray(start_hours, float), (B,)).copy()
    price = _price_pieces(problem, first.reshape(B, (n - 1) * q, 2), lengths.reshape(B, -1),
                          tangents.reshape(B, -1, 2), t0)
    T = price["time"].sum(axis=1)
    C = price["comfort"].sum(axis=1)
    return {"S": problem.alpha * T + (1.0 - problem.alpha) * C, "T": T, "C": C,
            "length_nm": lengths.reshape(B, -1).sum(axis=1),
            "ok": np.all(price["reason"] == PIECE_OK, axis=1)}


def route_cost(problem: ReferenceProblem, route) -> dict:
    """Cost of a route (n, 2), vectorised over its Q (n-1) pieces.

    Returns dict with S, T, C, length_nm, feasible, eta_hours (n,) at the
    waypoints, leg_length, leg_time, leg_cost (n-1,), z (n-1, 2) and tangent
    (n-1, 2) of each leg's first piece, inside (n-1,) (every sample of the
    leg inside the field), violations (infeasible pieces + obstacle
    crossings; 0 iff feasible), the per-piece arrays piece_points (P, 2),
    piece_hours, piece_length, piece_time, piece_cost (P,), piece_z,
    piece_heading (P, 2), piece_reason (P strings, "" when feasible), and
    reasons (sentences naming each infeasible piece and leg)."""
    route = np.asarray(route, dtype=np.float64)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 2:
        raise ValueError("route must have shape (n, 2) with n >= 2")
    alpha, q = problem.alpha, problem.samples_per_leg
    n_legs = route.shape[0] - 1
    first, lengths, tangents = _legs_as_pieces(problem, route[:-1], route[1:])
    first, lengths, tangents = first.reshape(-1, 2), lengths.reshape(-1), tangents.reshape(-1, 2)
    price = _price_pieces(problem, first[None], lengths[None], tangents[None], np.zeros(1))
    time, comfort, reason = price["time"][0], price["comfort"][0], price["reason"][0]
    T = float(np.sum(time))
    C = float(np.sum(comfort))
    S = alpha * T + (1.0 - alpha) * C
    leg_time = time.reshape(n_legs, q).sum(axis=1)
    leg_comfort = comfort.reshape(n_legs, q).sum(axis=1)
    eta = np.concatenate([[0.0], price["arrival"][0][q - 1::q]])
    hits = _obstacle_hits(problem, route)
    bad_pieces = np.flatnonzero(reason != PIECE_OK)
    violations = int(bad_pieces.size) + int(np.count_nonzero(hits))
    reasons = []
    for p in bad_pieces:
        k, j = divmod(int(p), q)
        reasons.append(f"leg {k} (piece {j + 1} of {q}): {PIECE_REASONS[reason[p]]} at "
                       f"({first[p, 0]:.5f}, {first[p, 1]:.5f}), {price['hours'][0, p]:.2f} h after departure")
    reasons += [f"leg {k} meets an obstacle" for k in np.flatnonzero(hits)]
    z = price["z"][0]
    return {
        "S": float(S), "T": T, "C": C, "length_nm": float(np.sum(lengths)),
        "feasible": violations == 0,
        "eta_hours": eta, "leg_length": lengths.reshape(n_legs, q).sum(axis=1), "leg_time": leg_time,
        "leg_cost": alpha * leg_time + (1.0 - alpha) * leg_comfort,
        "z": z[::q], "tangent": tangents[::q],
        "inside": np.all((reason != OUTSIDE_FIELD).reshape(n_legs, q), axis=1),
        "violations": violations, "samples_per_leg": q,
        "piece_points": first, "piece_hours": price["hours"][0], "piece_length": lengths,
        "piece_time": time, "piece_cost": alpha * time + (1.0 - alpha) * comfort, "piece_z": z,
        "piece_heading": price["heading"][0], "piece_reason": [PIECE_REASONS[c] for c in reason],
        "reasons": reasons,
    }


def route_cost_loop(problem: ReferenceProblem, route) -> dict:
    """The same cost as ``route_cost`` written as a plain loop over segments
    and their pieces with the scalar ``sample_field`` (slow; a cross-check of
    the vectorised one, written again from the SPEC)."""
    route = np.asarray(route, dtype=np.float64)
    n = route.shape[0]
    u, alpha, q = problem.speed, problem.alpha, problem.samples_per_leg
    eta = np.zeros(n)
    leg_len = np.zeros(n - 1)
    leg_cost = np.zeros(n - 1)
    T = C = 0.0
    clock = 0.0
    feasible = True
    for k in range(n - 1):
        p, q_end = route[k], route[k + 1]
        if q == 1:
            cuts = [p, q_end]
        elif problem.geometry == "plane":
            cuts = [p + (j / q) * (q_end - p) for j in range(q)] + [q_end]
        else:
            cuts = list(_great_circle_points(p, q_end, np.arange(q + 1) / q))
            cuts[0], cuts[-1] = p, q_end
        for j in range(q):
            a, b = cuts[j], cuts[j + 1]
            if problem.geometry == "plane":
                dk = math.hypot(b[0] - a[0], b[1] - a[1])
                tk = (b - a) / dk if dk > 0 else np.zeros(2)
            else:
                dk = float(haversine_nm(a, b)) if not np.array_equal(a, b) else 0.0
                tk = initial_bearing_tangent(a, b) if dk > 0 else np.zeros(2)
            vals, ok = sample_field(problem, a, clock)
            feasible = feasible and ok
            w = vals[0:2]
            v = vals[2:4] if vals.size >= 4 else np.zeros(2)
            Zw, Zv = problem.Zw, problem.Zv
            z = np.array([Zv[0, i] * v[0] + Zv[1, i] * v[1] + Zw[0, i] * w[0] + Zw[1, i] * w[1]
                          for i in range(2)])
            if problem.steady_speed:
                dt, heading = dk / u, tk
            else:
                c, ok_c = _sample_current_scalar(problem, a, clock)
                along = c[0] * tk[0] + c[1] * tk[1]
                cross = c[0] * tk[1] - c[1] * tk[0]
                uk = u
                if problem.speed_loss is not None:
                    g0 = along + math.sqrt(max(u * u - cross * cross, 0.0))
                    h0 = g0 * tk - c
                    h0 = h0 / math.hypot(*h0) if math.hypot(*h0) > 0 else tk
                    loss = problem.speed_loss(u, v[None, :], w[None, :], np.asarray(h0, float)[None, :])
                    uk = max(u + float(np.asarray(loss).reshape(-1)[0]), 0.1 * u)
                g = along + math.sqrt(max(uk * uk - cross * cross, 0.0))
                headway = uk > abs(cross) and g > 0
                feasible = feasible and ok_c and headway
                dt = dk / g if headway else dk / uk
                heading = tk
                if problem.current is not None:
                    h = g * tk - c
                    heading = h / math.hypot(*h) if math.hypot(*h) > 0 else tk
            if problem.model == "linear":
                ck = (z[0] * heading[0] + z[1] * heading[1]) * dk
            else:
                ck = (z[0] * heading[1] - z[1] * heading[0]) ** 2 * dk
            leg_len[k] += dk
            # (alpha * dk / u, not alpha * dt: the Q = 1 rounding of the original loop)
            leg_cost[k] += (alpha * dk / u if problem.steady_speed else alpha * dt) + (1 - alpha) * ck
            T += dt
            C += ck
            clock += dt
        eta[k + 1] = clock
    if _obstacle_violations(problem, route):
        feasible = False
    return {"S": alpha * T + (1 - alpha) * C, "T": T, "C": C,
            "length_nm": float(leg_len.sum()), "feasible": bool(feasible),
            "eta_hours": eta, "leg_length": leg_len, "leg_cost": leg_cost}


def closed_form_beam(L, alpha, speed, z_norm):
    """SPEC 4 closed form for the beam model, uniform field of size |z|
    perpendicular to the straight line of length L.

    c* = sqrt(alpha / (u (1-alpha) |z|^2)); if c* < 1 the optimum zigzags at
    |cos theta| = c* with S* = 2 L sqrt(alpha (1-alpha) |z|^2 / u); otherwise
    the straight line is optimal, c* is reported as 1 and
    S* = alpha L / u + (1 - alpha) |z|^2 L (its time plus its beam comfort;
    this equals alpha L / u when |z| = 0)."""
    L, alpha, u, zn = float(L), float(alpha), float(speed), float(z_norm)
    z2 = zn * zn
    denom = u * (1.0 - alpha) * z2
    c_star = math.inf if denom <= 0 else math.sqrt(alpha / denom)
    if c_star >= 1.0:
        return 1.0, alpha * L / u + (1.0 - alpha) * z2 * L
    return c_star, 2.0 * L * math.sqrt(alpha * (1.0 - alpha) * z2 / u)
