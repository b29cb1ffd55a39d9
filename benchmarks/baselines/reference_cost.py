"""Independent NumPy float64 reference of the shiproute cost (SPEC sections 1-4).

Written from /work/shared/SPEC.md alone; it deliberately imports nothing from
``shiproute_jax`` so that it can cross-check that implementation and serve as
the cost function of the benchmark baselines.

Conventions (SPEC):

* plane: positions (x, y) in nm; sphere: (lon, lat) in degrees, haversine
  distance on a sphere of radius ``EARTH_RADIUS_NM``; the tangent of a segment
  is the unit vector of its initial bearing in the local (east, north) frame
  at its first point.
* segment k joins r_k to r_{k+1}; arrival T_k = sum_{j<k} d_j / u;
  samples are taken at (r_k, departure_offset_hours + T_k), k = 0 .. n-2.
* z_k = Zv^T v + Zw^T w, i.e. z_i = sum_j Z[j, i] vec_j.
* linear:  C = sum_k (z_k . t_k) d_k
  beam:    C = sum_k (z_k x t_k)^2 d_k,  a x b = a_x b_y - a_y b_x
  S = alpha T + (1 - alpha) C.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

EARTH_RADIUS_NM = 3440.065
NM_PER_DEG = EARTH_RADIUS_NM * math.pi / 180.0  # ~60.0405 nm per degree of a great circle

__all__ = [
    "EARTH_RADIUS_NM",
    "NM_PER_DEG",
    "ReferenceProblem",
    "uniform_problem",
    "wave_vector_from_vhm0",
    "haversine_nm",
    "initial_bearing_tangent",
    "segment_lengths_and_tangents",
    "sample_field",
    "sample_field_many",
    "z_vectors",
    "route_cost",
    "route_cost_loop",
    "closed_form_beam",
    "straight_route",
    "move_waypoint",
]


# --------------------------------------------------------------------------
# Problem
# --------------------------------------------------------------------------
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
    obstacles: list | None = None   # list of (n,2) exterior rings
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
        for name, ax in (("x", self.x), ("y", self.y)):
            if ax.size < 2:
                raise ValueError(f"spatial axis {name} needs at least 2 points")
            if not np.all(np.diff(ax) > 0):
                raise ValueError(f"axis {name} must be strictly ascending")
        if self.hours.size < 1:
            raise ValueError("hours needs at least one entry")
        if self.hours.size > 1 and not np.all(np.diff(self.hours) > 0):
            raise ValueError("hours must be strictly ascending")
        nt, ny, nx = self.hours.size, self.y.size, self.x.size
        if self.values.ndim != 4 or self.values.shape[:3] != (nt, ny, nx):
            raise ValueError(
                f"values must have shape (nt, ny, nx, C) = ({nt}, {ny}, {nx}, C), got {self.values.shape}")
        if self.values.shape[3] not in (2, 4):
            raise ValueError("values needs 2 (waves) or 4 (waves + wind) channels")
        if np.isnan(self.values).any():
            raise ValueError("values must not contain NaN")
        if self.obstacles:
            import shapely
            from shapely.geometry import Polygon
            polys = [Polygon(np.asarray(p, dtype=np.float64)) for p in self.obstacles]
            geom = shapely.union_all(polys)
            shapely.prepare(geom)
            self._obstacle_geom = geom
        else:
            self._obstacle_geom = None

    @property
    def n_channels(self) -> int:
        return int(self.values.shape[3])


def uniform_problem(*, geometry="plane", start, end, speed, alpha, model="beam",
                    wave=(0.0, 0.0), wind=(0.0, 0.0), Zw=None, Zv=None,
                    extent=None, obstacles=None) -> ReferenceProblem:
    """Convenience: a steady uniform field on a 2x2 grid covering ``extent``
    ((xmin, xmax, ymin, ymax)); default: the start/end box padded generously."""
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
        values=vals, obstacles=obstacles)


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
    a, b = route[:-1], route[1:]
    if geometry == "plane":
        diff = b - a
        d = np.hypot(diff[:, 0], diff[:, 1])
        safe = np.where(d > 0, d, 1.0)
        t = np.where((d > 0)[:, None], diff / safe[:, None], 0.0)
    elif geometry == "sphere":
        d = haversine_nm(a, b)
        t = initial_bearing_tangent(a, b)
        # exact repeats: force a clean zero
        same = np.all(a == b, axis=1)
        d = np.where(same, 0.0, d)
        t = np.where(same[:, None], 0.0, t)
        t = np.where((d > 0)[:, None], t, 0.0)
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
    px, py = float(point[0]), float(point[1])
    t = problem.departure_offset_hours + float(hours)
    x, y, hrs, V = problem.x, problem.y, problem.hours, problem.values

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
    V = problem.values
    i, fx, okx = _cell(problem.x, points[:, 0])
    j, fy, oky = _cell(problem.y, points[:, 1])
    fx = fx[:, None]
    fy = fy[:, None]

    def bilinear(k):
        return ((1 - fx) * (1 - fy) * V[k, j, i] + fx * (1 - fy) * V[k, j, i + 1]
                + (1 - fx) * fy * V[k, j + 1, i] + fx * fy * V[k, j + 1, i + 1])

    if problem.hours.size == 1:
        zeros = np.zeros(points.shape[0], dtype=np.intp)
        val = bilinear(zeros)
        okt = np.ones(points.shape[0], dtype=bool)
    else:
        k, ft, okt = _cell(problem.hours, t)
        ft = ft[:, None]
        val = (1 - ft) * bilinear(k) + ft * bilinear(k + 1)
    return val, okx & oky & okt


def z_vectors(problem: ReferenceProblem, channels):
    """z = Zv^T v + Zw^T w for channels (..., C): z_i = sum_j Z[j, i] vec_j."""
    channels = np.asarray(channels, float)
    w = channels[..., 0:2]
    z = w @ problem.Zw            # (w @ Zw)_i = sum_j w_j Zw[j, i]
    if channels.shape[-1] >= 4:
        z = z + channels[..., 2:4] @ problem.Zv
    return z


# --------------------------------------------------------------------------
# Cost (SPEC 4)
# --------------------------------------------------------------------------
def _obstacle_violations(problem: ReferenceProblem, route):
    """Number of segments that meet the interior of an obstacle polygon."""
    geom = problem._obstacle_geom
    if geom is None:
        return 0
    import shapely
    a, b = route[:-1], route[1:]
    zero = np.all(a == b, axis=1)
    n_bad = 0
    if (~zero).any():
        lines = shapely.linestrings(np.stack([a[~zero], b[~zero]], axis=1))
        # "meets the interior": line interior intersects polygon interior
        # (running along a coastline edge, or touching a vertex, is allowed)
        hit = shapely.intersects(lines, geom) & ~shapely.touches(lines, geom)
        n_bad += int(np.count_nonzero(hit))
    if zero.any():
        pts = shapely.points(a[zero])
        n_bad += int(np.count_nonzero(shapely.contains_properly(geom, pts)))
    return n_bad


def route_cost(problem: ReferenceProblem, route) -> dict:
    """Cost of a route (n, 2), vectorised over segments.

    Returns dict with S, T, C, length_nm, feasible, eta_hours (n,),
    leg_length (n-1,), leg_cost (n-1,), plus z (n-1, 2), tangent (n-1, 2),
    inside (n-1,) and violations (count of outside samples + obstacle
    crossings; 0 iff feasible)."""
    route = np.asarray(route, dtype=np.float64)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 2:
        raise ValueError("route must have shape (n, 2) with n >= 2")
    u, alpha = problem.speed, problem.alpha
    d, t = segment_lengths_and_tangents(problem.geometry, route)
    eta = np.concatenate([[0.0], np.cumsum(d / u)])
    vals, inside = sample_field_many(problem, route[:-1], eta[:-1])
    z = z_vectors(problem, vals)
    if problem.model == "linear":
        comfort = np.einsum("ij,ij->i", z, t) * d
    else:
        cross = z[:, 0] * t[:, 1] - z[:, 1] * t[:, 0]
        comfort = cross * cross * d
    leg_time = d / u
    T = float(np.sum(leg_time))
    C = float(np.sum(comfort))
    S = alpha * T + (1.0 - alpha) * C
    violations = int(np.count_nonzero(~inside)) + _obstacle_violations(problem, route)
    return {
        "S": float(S), "T": T, "C": C, "length_nm": float(np.sum(d)),
        "feasible": violations == 0,
        "eta_hours": eta, "leg_length": d,
        "leg_cost": alpha * leg_time + (1.0 - alpha) * comfort,
        "z": z, "tangent": t, "inside": inside, "violations": violations,
    }


def route_cost_loop(problem: ReferenceProblem, route) -> dict:
    """The same cost as ``route_cost`` written as a plain loop over segments
    with the scalar ``sample_field`` (slow; a cross-check of the vectorised one)."""
    route = np.asarray(route, dtype=np.float64)
    n = route.shape[0]
    u, alpha = problem.speed, problem.alpha
    eta = np.zeros(n)
    leg_len = np.zeros(n - 1)
    leg_cost = np.zeros(n - 1)
    T = C = 0.0
    feasible = True
    for k in range(n - 1):
        p, q = route[k], route[k + 1]
        if problem.geometry == "plane":
            dk = math.hypot(q[0] - p[0], q[1] - p[1])
            tk = (q - p) / dk if dk > 0 else np.zeros(2)
        else:
            dk = float(haversine_nm(p, q)) if not np.array_equal(p, q) else 0.0
            tk = initial_bearing_tangent(p, q) if dk > 0 else np.zeros(2)
        vals, ok = sample_field(problem, p, eta[k])
        feasible = feasible and ok
        w = vals[0:2]
        v = vals[2:4] if vals.size >= 4 else np.zeros(2)
        Zw, Zv = problem.Zw, problem.Zv
        z = np.array([Zv[0, i] * v[0] + Zv[1, i] * v[1] + Zw[0, i] * w[0] + Zw[1, i] * w[1]
                      for i in range(2)])
        if problem.model == "linear":
            ck = (z[0] * tk[0] + z[1] * tk[1]) * dk
        else:
            ck = (z[0] * tk[1] - z[1] * tk[0]) ** 2 * dk
        leg_len[k] = dk
        leg_cost[k] = alpha * dk / u + (1 - alpha) * ck
        T += dk / u
        C += ck
        eta[k + 1] = eta[k] + dk / u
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
