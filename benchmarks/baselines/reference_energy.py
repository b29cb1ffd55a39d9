"""Independent NumPy float64 reference of power, energy, fuel and CO2, with one speed per leg.

Written from the project's contract (power, energy, fuel and CO2; speed as a
choice; arrival; weather limits), on top of the sampling and geometry of
``benchmarks.baselines.reference_cost``. It imports nothing from
``shiproute_jax``, so that it can check that implementation.

Conventions:

* Every leg k of a route (n, 2) sails at its own speed through the water
  ``u_k`` (knots, before speed loss); by default every leg at
  ``problem.speed``. Each leg is cut into Q = ``problem.samples_per_leg``
  pieces (plane: straight; sphere: along the great circle); the pieces are
  sailed one after the other, piece j sampled at its first point and at the
  hour it starts.
* Water speed of a piece: ``w = max(u_k + F, 0.1 u_k)``, F (knots) from the
  ``problem.speed_loss`` hook evaluated at the leg's speed u_k and at the
  heading the ship would hold at u_k in the current (as ``reference_cost``
  does at the one speed of the paper). With a current c (knots) the ship
  holds its track t: ground speed ``g = c.t + sqrt(w^2 - (c x t)^2)``,
  heading ``h = unit(g t - c)`` (t without current), the piece lasts
  ``length / g`` hours; no headway where ``w <= |c x t|`` or ``g <= 0``
  (such a piece is timed at ``length / w`` and flagged).
* Power (kW) of the SWOPP3 closed form at the water speed ``v = 0.514444 w``
  m/s, the heading h, the wind (m/s, where the air goes; channels 2-3 of the
  field, zero when absent) and the wave propagation vector (m, ``|w| = Hs``;
  channels 0-1)::

      P = max(0, K_h v^3 + K_a v (V_R u_x - v^2) + A_w H^2 v^1.5 exp(-K_w theta^3))
      u_x = v - wind.h,  u_y = |wind x h|,  V_R = hypot(u_x, u_y),  H = |wave|,
      theta in [0, pi] the angle between h and -wave (0: head seas); no wave term at H = 0.

* Energy ``E = sum_j P_j dt_j / 1000`` (MWh), fuel ``sfoc E / 1000`` (t, sfoc
  in g/kWh), CO2 ``factor * fuel`` (t). Comfort as ``reference_cost`` (the
  heading replaces the tangent). ``S = w_T T + w_C C + w_E E``; by default
  ``(w_T, w_C, w_E) = (alpha, 1 - alpha, 0)``.
* Infeasible: a sample outside the field (space, or time outside its steps)
  or the current grid, a piece without headway, a leg meeting an obstacle, an
  arrival later than ``arrival_hours``, a piece sampled above
  ``max_wave_height`` (Hs, m) or ``max_wind`` (m/s) (strictly above), a leg
  speed outside ``speed_range`` when one is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from benchmarks.baselines.reference_cost import (
    ReferenceProblem,
    _axis_tol,
    _cell,
    _comfort,
    _obstacle_hits,
    _sample_current_scalar,
    _unit_or,
    pair_lengths_and_tangents,
    piece_points,
    sample_current_many,
    sample_field,
    sample_field_many,
    z_vectors,
)

KNOT_MS = 0.514444  # m/s per knot, as the contract fixes it
FUEL_FACTORS = {"HFO": 3.114, "LFO": 3.151, "MDO": 3.206, "LNG": 2.750, "methanol": 1.375}
ARRIVAL_TOLERANCE_H = 1e-9  # hours: float noise allowed on the arrival limit

__all__ = [
    "KNOT_MS",
    "FUEL_FACTORS",
    "PowerModel",
    "Voyage",
    "power_kw",
    "power_kw_scalar",
    "price_chains",
    "price_voyage_legs",
    "voyage_costs_batch",
    "voyage_cost",
    "voyage_cost_loop",
]


@dataclass(frozen=True)
class PowerModel:
    """Coefficients of the SWOPP3 closed form (kW with v in m/s, Hs in m, wind in m/s)."""

    K_h: float = 969.0 / 226.0
    K_a: float = 0.153125
    A_w: float = 11.1395
    K_w: float = 125.0 / 432.0


@dataclass
class Voyage:
    """What the energy pricing adds to a ``ReferenceProblem``.

    power: a PowerModel, or None (no energy; then w_E must be 0). weights:
    (w_T per hour, w_C per unit of comfort, w_E per MWh), or None for
    (alpha, 1 - alpha, 0) of the problem. sfoc: g/kWh. fuel: a key of
    FUEL_FACTORS. arrival_hours: latest arrival, hours after departure, or
    None. max_wave_height (m), max_wind (m/s): limits, or None.
    speed_range: (v_min, v_max) knots, or None (leg speeds then unchecked)."""

    power: PowerModel | None = None
    weights: tuple | None = None
    sfoc: float = 190.0
    fuel: str = "HFO"
    arrival_hours: float | None = None
    max_wave_height: float | None = None
    max_wind: float | None = None
    speed_range: tuple | None = None

    def __post_init__(self):
        if self.fuel not in FUEL_FACTORS:
            raise ValueError(f"fuel must be one of {sorted(FUEL_FACTORS)}, got {self.fuel!r}")
        if self.weights is not None:
            self.weights = tuple(float(w) for w in self.weights)
            if len(self.weights) != 3:
                raise ValueError("weights must be (w_T, w_C, w_E)")
            if self.weights[2] != 0.0 and self.power is None:
                raise ValueError("an energy weight needs a power model")
        if self.speed_range is not None:
            lo, hi = (float(v) for v in self.speed_range)
            if not 0.0 < lo <= hi:
                raise ValueError(f"speed_range must satisfy 0 < v_min <= v_max, got {self.speed_range}")
            self.speed_range = (lo, hi)

    def resolved_weights(self, problem: ReferenceProblem) -> tuple:
        """(w_T, w_C, w_E) for this problem."""
        if self.weights is None:
            return (problem.alpha, 1.0 - problem.alpha, 0.0)
        return self.weights

    @property
    def co2_factor(self) -> float:
        return FUEL_FACTORS[self.fuel]


# --------------------------------------------------------------------------
# Power
# --------------------------------------------------------------------------
def power_kw(model: PowerModel, v_ms, heading, wind, wave):
    """SWOPP3 power (kW) of pieces: water speed v_ms (m,) m/s (or a scalar),
    unit heading (m, 2), wind (m, 2) m/s (where the air goes), wave (m, 2)
    propagation vector of length Hs (m). Returns (m,)."""
    heading = np.asarray(heading, float).reshape(-1, 2)
    wind = np.asarray(wind, float).reshape(-1, 2)
    wave = np.asarray(wave, float).reshape(-1, 2)
    v = np.broadcast_to(np.asarray(v_ms, float), heading.shape[:1])
    hx, hy = heading[:, 0], heading[:, 1]
    u_x = v - (wind[:, 0] * hx + wind[:, 1] * hy)
    u_y = np.abs(wind[:, 0] * hy - wind[:, 1] * hx)
    apparent = np.hypot(u_x, u_y)
    hs = np.hypot(wave[:, 0], wave[:, 1])
    # angle between h and -wave: atan2(|h x (-wave)|, h . (-wave)), in [0, pi]
    dot = -(hx * wave[:, 0] + hy * wave[:, 1])
    cross = np.abs(hx * wave[:, 1] - hy * wave[:, 0])
    theta = np.arctan2(cross, dot)
    waves = np.where(hs > 0, model.A_w * hs * hs * v**1.5 * np.exp(-model.K_w * theta**3), 0.0)
    power = model.K_h * v**3 + model.K_a * v * (apparent * u_x - v * v) + waves
    return np.maximum(power, 0.0)


def power_kw_scalar(model: PowerModel, v_ms: float, heading, wind, wave) -> float:
    """The same power for one piece, written with scalar arithmetic."""
    hx, hy = float(heading[0]), float(heading[1])
    wx, wy = float(wind[0]), float(wind[1])
    ex, ey = float(wave[0]), float(wave[1])
    u_x = v_ms - (wx * hx + wy * hy)
    u_y = abs(wx * hy - wy * hx)
    apparent = math.sqrt(u_x * u_x + u_y * u_y)
    hs = math.sqrt(ex * ex + ey * ey)
    p = model.K_h * v_ms**3 + model.K_a * v_ms * (apparent * u_x - v_ms * v_ms)
    if hs > 0.0:
        theta = math.atan2(abs(hx * ey - hy * ex), -(hx * ex + hy * ey))
        p += model.A_w * hs * hs * v_ms**1.5 * math.exp(-model.K_w * theta**3)
    return max(p, 0.0)


# --------------------------------------------------------------------------
# Pieces sailed one after the other
# --------------------------------------------------------------------------
def _speed_loss(problem: ReferenceProblem, u, wind, wave, heading):
    """F (m,) knots of the hook at leg speeds u (m,): called with the float
    speed when every piece shares one, else with the (m,) array."""
    if u.size == 0:
        return np.zeros(0)
    if np.all(u == u[0]):
        loss = problem.speed_loss(float(u[0]), wind, wave, heading)
    else:
        loss = problem.speed_loss(u, wind, wave, heading)
    return np.broadcast_to(np.asarray(loss, float), u.shape)


def _motion(problem: ReferenceProblem, u, tangent, wave, wind, current):
    """Water speed, ground speed (kn), heading (m, 2) and headway of pieces
    sailed at leg speeds u (m,) (knots, before speed loss); wave, wind (m, 2)
    are only read by the speed-loss hook."""
    along = current[:, 0] * tangent[:, 0] + current[:, 1] * tangent[:, 1]
    cross = current[:, 0] * tangent[:, 1] - current[:, 1] * tangent[:, 0]
    if problem.speed_loss is None:
        water = u.copy()
    else:
        calm_ground = along + np.sqrt(np.maximum(u * u - cross * cross, 0.0))
        calm_heading = _unit_or(calm_ground[:, None] * tangent - current, tangent)
        water = np.maximum(u + _speed_loss(problem, u, wind, wave, calm_heading), 0.1 * u)
    ground = along + np.sqrt(np.maximum(water * water - cross * cross, 0.0))
    headway = (water > np.abs(cross)) & (ground > 0)
    heading = tangent if problem.current is None else _unit_or(ground[:, None] * tangent - current, tangent)
    return water, ground, heading, headway


def _wave_wind(channels):
    """Wave propagation vector (m, 2) and wind (m, 2) of field samples (m, C); no wind channels: zero wind."""
    wind = channels[..., 2:4] if channels.shape[-1] >= 4 else np.zeros(channels.shape[:-1] + (2,))
    return channels[..., 0:2], wind


def _inside_axes(problem: ReferenceProblem, points, hours):
    """(space inside, time inside) of field samples (m,) at points (m, 2) and hours (m,) after departure."""
    space = _cell(problem.x, points[:, 0])[2] & _cell(problem.y, points[:, 1])[2]
    if problem.hours.size == 1:
        return space, np.ones(points.shape[0], dtype=bool)
    return space, _cell(problem.hours, problem.departure_offset_hours + hours)[2]


def _clock(problem: ReferenceProblem, points, lengths, tangents, speeds, t0) -> dict:
    """Sequential times of B chains of P pieces: hours (start), time, water,
    ground, heading, headway, current_ok and the field samples taken on the
    way (None when the times did not need them)."""
    B, P = lengths.shape
    if problem.speed_loss is None and problem.current is None:
        time = lengths / speeds
        clock = np.cumsum(np.concatenate([t0[:, None], time], axis=1), axis=1)
        ones = np.ones((B, P), dtype=bool)
        return {
            "hours": clock[:, :-1],
            "time": time,
            "water": speeds.copy(),
            "ground": speeds.copy(),
            "heading": tangents,
            "headway": ones,
            "current_ok": ones,
            "channels": None,
        }
    out = {k: np.empty((B, P)) for k in ("hours", "time", "water", "ground")}
    out.update(heading=np.empty((B, P, 2)), headway=np.empty((B, P), bool), current_ok=np.empty((B, P), bool))
    channels = None if problem.speed_loss is None else np.empty((B, P, problem.n_channels))
    clock = t0.copy()
    zeros = np.zeros((B, 2))
    for j in range(P):
        pts = points[:, j]
        out["hours"][:, j] = clock
        wave = wind = zeros
        if channels is not None:
            channels[:, j], _ = sample_field_many(problem, pts, clock)
            wave, wind = _wave_wind(channels[:, j])
        current, out["current_ok"][:, j] = sample_current_many(problem, pts, clock)
        water, ground, out["heading"][:, j], headway = _motion(
            problem, speeds[:, j], tangents[:, j], wave, wind, current
        )
        dt = lengths[:, j] / np.where(headway, ground, water)
        out["time"][:, j], out["water"][:, j], out["ground"][:, j], out["headway"][:, j] = dt, water, ground, headway
        clock = clock + dt
    out["channels"] = channels
    return out


def price_chains(problem: ReferenceProblem, voyage: Voyage, points, lengths, tangents, speeds, t0) -> dict:
    """Price B chains of P pieces sailed one after the other.

    points (B, P, 2) first point of each piece, lengths (B, P) nm, tangents
    (B, P, 2), speeds (B, P) knots before speed loss (the leg's speed on each
    of its pieces), t0 (B,) hours after departure at the first piece.
    Returns (B, P) arrays: hours (start), time (h), arrival, comfort, power
    (kW, NaN without a power model), energy (MWh, 0 without), water and
    ground (kn), hs (m), wind (m/s), heading (B, P, 2), and the flags
    space_ok, time_ok, current_ok, headway, wave_ok, wind_ok, ok (all)."""
    B, P = lengths.shape
    t0 = np.broadcast_to(np.asarray(t0, float), (B,)).copy()
    out = _clock(problem, points, lengths, tangents, speeds, t0)
    channels = out.pop("channels")
    flat_points, flat_hours = points.reshape(-1, 2), out["hours"].reshape(-1)
    if channels is None:
        channels = sample_field_many(problem, flat_points, flat_hours)[0]
    channels = channels.reshape(B * P, -1)
    wave, wind = _wave_wind(channels)
    heading = out["heading"].reshape(-1, 2)
    out["arrival"] = out["hours"] + out["time"]
    out["arrival"][:, :-1] = out["hours"][:, 1:]  # the next piece starts where this one ends, exactly
    out["hs"] = np.hypot(wave[:, 0], wave[:, 1]).reshape(B, P)
    out["wind"] = np.hypot(wind[:, 0], wind[:, 1]).reshape(B, P)
    if voyage.power is None:
        out["power"], out["energy"] = np.full((B, P), np.nan), np.zeros((B, P))
    else:
        power = power_kw(voyage.power, KNOT_MS * out["water"].reshape(-1), heading, wind, wave)
        out["power"] = power.reshape(B, P)
        out["energy"] = out["power"] * out["time"] / 1000.0
    z = z_vectors(problem, channels).reshape(B, P, 2)
    out["comfort"] = _comfort(problem.model, z, out["heading"], lengths)
    space, when = _inside_axes(problem, flat_points, flat_hours)
    out["space_ok"], out["time_ok"] = space.reshape(B, P), when.reshape(B, P)
    out["wave_ok"] = np.ones((B, P), bool) if voyage.max_wave_height is None else out["hs"] <= voyage.max_wave_height
    out["wind_ok"] = np.ones((B, P), bool) if voyage.max_wind is None else out["wind"] <= voyage.max_wind
    out["ok"] = out["space_ok"] & out["time_ok"] & out["current_ok"] & out["headway"] & out["wave_ok"] & out["wind_ok"]
    return out


def _pieces(problem: ReferenceProblem, a, b):
    """First points (..., Q, 2), lengths (..., Q) and tangents (..., Q, 2) of segments a -> b."""
    pts = piece_points(problem.geometry, a, b, problem.samples_per_leg)
    lengths, tangents = pair_lengths_and_tangents(problem.geometry, pts[..., :-1, :], pts[..., 1:, :])
    return pts[..., :-1, :], lengths, tangents


def _objective(problem, voyage, T, C, E):
    w_T, w_C, w_E = voyage.resolved_weights(problem)
    return w_T * T + w_C * C + (w_E * E if w_E != 0.0 else 0.0)


def price_voyage_legs(problem: ReferenceProblem, voyage: Voyage, a, b, speeds_kn, start_hours=0.0) -> dict:
    """Independent legs a (m, 2) -> b (m, 2) at speeds_kn (m,) (or a scalar),
    each started at start_hours (m,) (or a scalar) and priced as Q pieces.
    Obstacles and the arrival limit are NOT checked. Returns per leg (m,):
    cost (w_T time + w_C comfort + w_E energy), time (h), comfort, energy
    (MWh), length (nm), arrival (h) and ok (every piece sampled inside, with
    headway and within the weather limits)."""
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    m, q = a.shape[0], problem.samples_per_leg
    first, lengths, tangents = _pieces(problem, a, b)
    speeds = np.repeat(np.broadcast_to(np.asarray(speeds_kn, float), (m,))[:, None], q, axis=1)
    price = price_chains(problem, voyage, first, lengths, tangents, speeds, np.broadcast_to(start_hours, (m,)))
    T, C, E = price["time"].sum(axis=1), price["comfort"].sum(axis=1), price["energy"].sum(axis=1)
    return {
        "cost": _objective(problem, voyage, T, C, E),
        "time": T,
        "comfort": C,
        "energy": E,
        "length": lengths.sum(axis=1),
        "arrival": price["arrival"][:, -1],
        "ok": price["ok"].all(axis=1),
    }


def voyage_costs_batch(problem: ReferenceProblem, voyage: Voyage, routes, speeds_kn, start_hours=0.0) -> dict:
    """S, T, C, E (MWh), length_nm (B,) of B routes (B, n, 2) sailed at
    speeds_kn (B, n-1) (or (n-1,), shared), and ok (B,): every piece inside,
    with headway and within the limits, and the arrival met. Obstacles are
    NOT checked."""
    routes = np.asarray(routes, float)
    B, n = routes.shape[:2]
    q = problem.samples_per_leg
    speeds = np.broadcast_to(np.asarray(speeds_kn, float), (B, n - 1))
    first, lengths, tangents = _pieces(problem, routes[:, :-1], routes[:, 1:])
    price = price_chains(
        problem,
        voyage,
        first.reshape(B, -1, 2),
        lengths.reshape(B, -1),
        tangents.reshape(B, -1, 2),
        np.repeat(speeds, q, axis=1),
        np.broadcast_to(start_hours, (B,)),
    )
    T, C, E = price["time"].sum(axis=1), price["comfort"].sum(axis=1), price["energy"].sum(axis=1)
    ok = price["ok"].all(axis=1)
    if voyage.arrival_hours is not None:
        ok &= price["arrival"][:, -1] <= voyage.arrival_hours + ARRIVAL_TOLERANCE_H
    return {
        "S": _objective(problem, voyage, T, C, E),
        "T": T,
        "C": C,
        "E": E,
        "length_nm": lengths.reshape(B, -1).sum(axis=1),
        "ok": ok,
    }


# --------------------------------------------------------------------------
# One route, with its reasons
# --------------------------------------------------------------------------
def _leg_speeds(problem: ReferenceProblem, n_legs: int, speeds_kn):
    if speeds_kn is None:
        return np.full(n_legs, problem.speed)
    speeds = np.asarray(speeds_kn, dtype=np.float64).reshape(-1)
    if speeds.shape != (n_legs,):
        raise ValueError(f"speeds_kn needs one speed per leg ({n_legs}), got {speeds.size}")
    if not np.all(np.isfinite(speeds)) or np.any(speeds <= 0):
        raise ValueError("every leg speed must be a positive number of knots")
    return speeds


def _piece_reasons(problem: ReferenceProblem, voyage: Voyage, first, hours, price) -> list[str]:
    """Sentences naming every infeasible piece of one route (flags of shape (P,))."""
    q = problem.samples_per_leg
    last_step = problem.hours[-1] - problem.departure_offset_hours
    out = []
    for p in range(first.shape[0]):
        k, j = divmod(p, q)
        where = (
            f"leg {k} (piece {j + 1} of {q}) at ({first[p, 0]:.5f}, {first[p, 1]:.5f}), "
            f"{hours[p]:.2f} h after departure"
        )
        if not price["space_ok"][p]:
            out.append(f"{where}: sample outside the field")
        if not price["time_ok"][p]:
            out.append(
                f"{where}: sampled at {hours[p]:.2f} h, outside the field's time steps "
                f"(its last step is {last_step:.2f} h after departure)"
            )
        if not price["current_ok"][p]:
            out.append(f"{where}: sample outside the current field")
        if not price["headway"][p]:
            out.append(f"{where}: no headway against the current")
        if not price["wave_ok"][p]:
            out.append(
                f"{where}: Hs {price['hs'][p]:.3f} m above the limit max_wave_height = {voyage.max_wave_height:g} m"
            )
        if not price["wind_ok"][p]:
            out.append(f"{where}: wind {price['wind'][p]:.3f} m/s above the limit max_wind = {voyage.max_wind:g} m/s")
    return out


def _route_reasons(problem, voyage, route, speeds, T, first, price) -> list[str]:
    out = _piece_reasons(problem, voyage, first, price["hours"], price)
    out += [f"leg {k} meets an obstacle" for k in np.flatnonzero(_obstacle_hits(problem, route))]
    if voyage.arrival_hours is not None and T > voyage.arrival_hours + ARRIVAL_TOLERANCE_H:
        out.append(
            f"arrives {T:.3f} h after departure, later than the arrival limit of "
            f"{voyage.arrival_hours:.3f} h after departure"
        )
    if voyage.speed_range is not None:
        lo, hi = voyage.speed_range
        for k in np.flatnonzero((speeds < lo * (1 - 1e-12)) | (speeds > hi * (1 + 1e-12))):
            out.append(f"leg {k} sails at {speeds[k]:.4f} kn, outside the speed range [{lo:g}, {hi:g}] kn")
    return out


def voyage_cost(problem: ReferenceProblem, voyage: Voyage, route, speeds_kn=None) -> dict:
    """Cost of a route (n, 2) sailed at speeds_kn (n-1,) knots per leg
    (before speed loss; default problem.speed on every leg).

    Returns S, T (h), C, energy_MWh, fuel_t, co2_t (None without a power
    model), length_nm, eta_hours (n,), per leg (n-1,): leg_speed_kn,
    leg_length_nm, leg_hours, leg_energy_MWh, leg_mean_power_kW; per piece
    (P = Q (n-1),): piece_points (P, 2), piece_hours (start), piece_time
    (h), piece_water_kn, piece_ground_kn, piece_power_kW, piece_hs_m,
    piece_wind_ms, piece_heading (P, 2); feasible and reasons."""
    route = np.asarray(route, dtype=np.float64)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 2:
        raise ValueError("route must have shape (n, 2) with n >= 2")
    n_legs, q = route.shape[0] - 1, problem.samples_per_leg
    speeds = _leg_speeds(problem, n_legs, speeds_kn)
    first, lengths, tangents = _pieces(problem, route[:-1], route[1:])
    first, lengths, tangents = first.reshape(-1, 2), lengths.reshape(-1), tangents.reshape(-1, 2)
    price = price_chains(
        problem, voyage, first[None], lengths[None], tangents[None], np.repeat(speeds, q)[None], np.zeros(1)
    )
    price = {k: v[0] for k, v in price.items()}
    T, C = float(np.sum(price["time"])), float(np.sum(price["comfort"]))
    E = float(np.sum(price["energy"]))
    leg_hours = price["time"].reshape(n_legs, q).sum(axis=1)
    leg_energy = price["energy"].reshape(n_legs, q).sum(axis=1)
    reasons = _route_reasons(problem, voyage, route, speeds, T, first, price)
    has_power = voyage.power is not None
    fuel = voyage.sfoc * E / 1000.0
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_power = np.where(leg_hours > 0, 1000.0 * leg_energy / leg_hours, 0.0)
    return {
        "S": float(_objective(problem, voyage, T, C, E)),
        "T": T,
        "C": C,
        "energy_MWh": E if has_power else None,
        "fuel_t": fuel if has_power else None,
        "co2_t": voyage.co2_factor * fuel if has_power else None,
        "length_nm": float(np.sum(lengths)),
        "eta_hours": np.concatenate([[0.0], price["arrival"][q - 1 :: q]]),
        "leg_speed_kn": speeds,
        "leg_length_nm": lengths.reshape(n_legs, q).sum(axis=1),
        "leg_hours": leg_hours,
        "leg_energy_MWh": leg_energy if has_power else np.full(n_legs, np.nan),
        "leg_mean_power_kW": mean_power if has_power else np.full(n_legs, np.nan),
        "piece_points": first,
        "piece_hours": price["hours"],
        "piece_time": price["time"],
        "piece_water_kn": price["water"],
        "piece_ground_kn": price["ground"],
        "piece_power_kW": price["power"],
        "piece_hs_m": price["hs"],
        "piece_wind_ms": price["wind"],
        "piece_heading": price["heading"],
        "samples_per_leg": q,
        "feasible": not reasons,
        "reasons": reasons,
    }


# --------------------------------------------------------------------------
# The same, written a second way: scalar loops over legs and pieces
# --------------------------------------------------------------------------
def _slerp_scalar(a, b, f):
    """Point at fraction f of the great circle a -> b ((lon, lat) degrees), scalar arithmetic."""
    lon1, lat1, lon2, lat2 = (math.radians(float(v)) for v in (a[0], a[1], b[0], b[1]))
    va = (math.cos(lat1) * math.cos(lon1), math.cos(lat1) * math.sin(lon1), math.sin(lat1))
    vb = (math.cos(lat2) * math.cos(lon2), math.cos(lat2) * math.sin(lon2), math.sin(lat2))
    cx = va[1] * vb[2] - va[2] * vb[1]
    cy = va[2] * vb[0] - va[0] * vb[2]
    cz = va[0] * vb[1] - va[1] * vb[0]
    omega = math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), va[0] * vb[0] + va[1] * vb[1] + va[2] * vb[2])
    if omega < 1e-15:
        return np.array([float(a[0]), float(a[1])])
    wa, wb = math.sin((1 - f) * omega) / math.sin(omega), math.sin(f * omega) / math.sin(omega)
    v = [wa * va[i] + wb * vb[i] for i in range(3)]
    lon = math.degrees(math.atan2(v[1], v[0]))
    lat = math.degrees(math.atan2(v[2], math.hypot(v[0], v[1])))
    lon = float(a[0]) + ((lon - float(a[0]) + 180.0) % 360.0 - 180.0)
    return np.array([lon, lat])


def _segment_scalar(geometry, a, b):
    """Length (nm) and unit tangent of the piece a -> b, scalar arithmetic."""
    if a[0] == b[0] and a[1] == b[1]:
        return 0.0, np.zeros(2)
    if geometry == "plane":
        d = math.hypot(b[0] - a[0], b[1] - a[1])
        return d, np.array([(b[0] - a[0]) / d, (b[1] - a[1]) / d])
    lon1, lat1, lon2, lat2 = (math.radians(float(v)) for v in (a[0], a[1], b[0], b[1]))
    s = math.sin((lat2 - lat1) / 2) ** 2 + math.cos(lat1) * math.cos(lat2) * math.sin((lon2 - lon1) / 2) ** 2
    d = 2.0 * 3440.065 * math.asin(math.sqrt(min(max(s, 0.0), 1.0)))
    east = math.sin(lon2 - lon1) * math.cos(lat2)
    north = math.cos(lat1) * math.sin(lat2) - math.sin(lat1) * math.cos(lat2) * math.cos(lon2 - lon1)
    norm = math.hypot(east, north)
    return (d, np.array([east / norm, north / norm])) if norm > 0 and d > 0 else (0.0, np.zeros(2))


def _cuts_scalar(problem, p, q_end):
    q = problem.samples_per_leg
    if problem.geometry == "plane":
        cuts = [p + (j / q) * (q_end - p) for j in range(q)] + [q_end]
    else:
        cuts = [_slerp_scalar(p, q_end, j / q) for j in range(q + 1)]
    cuts[0], cuts[-1] = p, q_end
    return cuts


def _piece_scalar(problem, voyage, a, b, u, clock):
    """One piece sailed from a at leg speed u (kn) starting at clock (h):
    (length, time, comfort, power or NaN, ok)."""
    d, t = _segment_scalar(problem.geometry, a, b)
    vals, inside = sample_field(problem, a, clock)
    tol = _axis_tol(problem.hours)
    t_abs = problem.departure_offset_hours + clock
    inside = inside and (problem.hours.size == 1 or problem.hours[0] - tol <= t_abs <= problem.hours[-1] + tol)
    wave = vals[0:2]
    wind = vals[2:4] if vals.size >= 4 else np.zeros(2)
    c, c_ok = _sample_current_scalar(problem, a, clock)
    along = c[0] * t[0] + c[1] * t[1]
    cross = c[0] * t[1] - c[1] * t[0]
    water = u
    if problem.speed_loss is not None:
        calm = along + math.sqrt(max(u * u - cross * cross, 0.0))
        h0 = np.array([calm * t[0] - c[0], calm * t[1] - c[1]])
        h0 = h0 / math.hypot(*h0) if math.hypot(*h0) > 0 else t
        loss = problem.speed_loss(u, wind[None, :], wave[None, :], h0[None, :])
        water = max(u + float(np.asarray(loss, float).reshape(-1)[0]), 0.1 * u)
    ground = along + math.sqrt(max(water * water - cross * cross, 0.0))
    headway = water > abs(cross) and ground > 0
    dt = d / ground if headway else d / water
    heading = t
    if problem.current is not None:
        h = np.array([ground * t[0] - c[0], ground * t[1] - c[1]])
        heading = h / math.hypot(*h) if math.hypot(*h) > 0 else t
    Zw, Zv = problem.Zw, problem.Zv
    z = [Zw[0, i] * wave[0] + Zw[1, i] * wave[1] + Zv[0, i] * wind[0] + Zv[1, i] * wind[1] for i in range(2)]
    if problem.model == "linear":
        comfort = (z[0] * heading[0] + z[1] * heading[1]) * d
    else:
        comfort = (z[0] * heading[1] - z[1] * heading[0]) ** 2 * d
    power = math.nan if voyage.power is None else power_kw_scalar(voyage.power, KNOT_MS * water, heading, wind, wave)
    ok = inside and c_ok and headway
    if voyage.max_wave_height is not None:
        ok = ok and math.hypot(*wave) <= voyage.max_wave_height
    if voyage.max_wind is not None:
        ok = ok and math.hypot(*wind) <= voyage.max_wind
    return d, dt, comfort, power, ok


def voyage_cost_loop(problem: ReferenceProblem, voyage: Voyage, route, speeds_kn=None) -> dict:
    """The same figures as ``voyage_cost`` (S, T, C, energy_MWh, fuel_t,
    co2_t, length_nm, eta_hours, leg_hours, leg_energy_MWh, feasible) written
    as plain loops over legs and pieces with the scalar ``sample_field``
    (slow; a cross-check of the vectorised pricing)."""
    route = np.asarray(route, dtype=np.float64)
    n = route.shape[0]
    speeds = _leg_speeds(problem, n - 1, speeds_kn)
    eta, leg_hours, leg_energy = np.zeros(n), np.zeros(n - 1), np.zeros(n - 1)
    T = C = E = length = clock = 0.0
    feasible = True
    for k in range(n - 1):
        cuts = _cuts_scalar(problem, route[k], route[k + 1])
        for j in range(problem.samples_per_leg):
            d, dt, comfort, power, ok = _piece_scalar(problem, voyage, cuts[j], cuts[j + 1], float(speeds[k]), clock)
            feasible = feasible and ok
            energy = 0.0 if voyage.power is None else power * dt / 1000.0
            length += d
            T += dt
            C += comfort
            E += energy
            leg_hours[k] += dt
            leg_energy[k] += energy
            clock += dt
        eta[k + 1] = clock
    if np.any(_obstacle_hits(problem, route)):
        feasible = False
    if voyage.arrival_hours is not None and T > voyage.arrival_hours + ARRIVAL_TOLERANCE_H:
        feasible = False
    if voyage.speed_range is not None:
        lo, hi = voyage.speed_range
        feasible = feasible and all(lo * (1 - 1e-12) <= s <= hi * (1 + 1e-12) for s in speeds)
    w_T, w_C, w_E = voyage.resolved_weights(problem)
    fuel = voyage.sfoc * E / 1000.0
    has_power = voyage.power is not None
    return {
        "S": w_T * T + w_C * C + w_E * E,
        "T": T,
        "C": C,
        "energy_MWh": E if has_power else None,
        "fuel_t": fuel if has_power else None,
        "co2_t": voyage.co2_factor * fuel if has_power else None,
        "length_nm": length,
        "eta_hours": eta,
        "leg_hours": leg_hours,
        "leg_energy_MWh": leg_energy if has_power else np.full(n - 1, np.nan),
        "feasible": bool(feasible),
    }
