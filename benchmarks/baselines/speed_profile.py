"""Independent per-leg speed optimiser on a fixed route (NumPy float64 + scipy SLSQP).

Given a ``ReferenceProblem``, a ``Voyage`` and a route of n - 1 legs, find
the speeds through the water u_k in [v_min, v_max] (knots, before speed loss)
that minimise the voyage objective ``S = w_T T + w_C C + w_E E`` of
``benchmarks.baselines.reference_energy`` subject to the arrival
``T <= arrival_hours`` (and to the weather limits, which the speeds reach
through the hours at which the pieces are sampled). Every price comes from
``reference_energy``; the gradients are central finite differences priced
in one batch (the route's pieces are cut once), so time dependence stays
exact.

The baseline it is compared with is the constant speed: the speed found by a
1-D root find on ``T(v) = arrival`` (every leg at v), or the best constant
speed above it where the objective also pays for time.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize, minimize_scalar

from benchmarks.baselines.reference_cost import ReferenceProblem
from benchmarks.baselines.reference_energy import Voyage, _pieces, price_chains, voyage_cost

ARRIVAL_MARGIN_H = 1e-7  # hours: the optimiser aims this far inside the arrival limit
LIMIT_MARGIN = 1e-7  # relative: and this far inside the weather limits

__all__ = ["SpeedObjective", "constant_speed_for_arrival", "optimise_speeds"]


class SpeedObjective:
    """S and T of one route (n, 2) as functions of its n - 1 leg speeds,
    priced in batches: ``evaluate(speeds (B, n-1))`` -> dict of (B,) arrays
    S, T, C, E and ok (every piece inside, with headway, within the limits)."""

    def __init__(self, problem: ReferenceProblem, voyage: Voyage, route, start_hours=0.0):
        self.problem, self.voyage = problem, voyage
        self.route = np.asarray(route, dtype=np.float64)
        self.n_legs = self.route.shape[0] - 1
        first, lengths, tangents = _pieces(problem, self.route[:-1], self.route[1:])
        self.first, self.lengths = first.reshape(-1, 2), lengths.reshape(-1)
        self.tangents = tangents.reshape(-1, 2)
        self.start_hours = float(start_hours)
        self.evaluations = 0

    def evaluate(self, speeds) -> dict:
        speeds = np.atleast_2d(np.asarray(speeds, dtype=np.float64))
        B, q = speeds.shape[0], self.problem.samples_per_leg
        self.evaluations += B
        price = price_chains(
            self.problem,
            self.voyage,
            np.broadcast_to(self.first, (B,) + self.first.shape),
            np.broadcast_to(self.lengths, (B, self.lengths.size)),
            np.broadcast_to(self.tangents, (B,) + self.tangents.shape),
            np.repeat(speeds, q, axis=1),
            np.full(B, self.start_hours),
        )
        T, C, E = price["time"].sum(axis=1), price["comfort"].sum(axis=1), price["energy"].sum(axis=1)
        w_T, w_C, w_E = self.voyage.resolved_weights(self.problem)
        return {
            "S": w_T * T + w_C * C + w_E * E,
            "T": T,
            "C": C,
            "E": E,
            "ok": price["ok"].all(axis=1),
            "hs": price["hs"],
            "wind": price["wind"],
        }

    def with_gradients(self, speeds, rel_step=1e-7) -> dict:
        """S, T and the pieces' Hs and wind (P,) at ``speeds`` (n-1,), and
        their gradients dS, dT (n-1,), dhs, dwind (P, n-1) (central
        differences, one batch)."""
        s = np.asarray(speeds, dtype=np.float64)
        h = rel_step * np.maximum(np.abs(s), 1.0)
        eye = np.diag(h)
        res = self.evaluate(np.vstack([s[None], s + eye, s - eye]))
        n = s.size
        out = {
            "S": float(res["S"][0]),
            "T": float(res["T"][0]),
            "ok": bool(res["ok"][0]),
            "hs": res["hs"][0],
            "wind": res["wind"][0],
        }
        for k in ("S", "T", "hs", "wind"):
            diff = (res[k][1 : n + 1] - res[k][n + 1 :]) / (2.0 * (h if res[k].ndim == 1 else h[:, None]))
            out["d" + k] = diff if diff.ndim == 1 else diff.T
        return out


def _bounds(problem: ReferenceProblem, voyage: Voyage, v_min, v_max):
    if v_min is None or v_max is None:
        lo, hi = voyage.speed_range if voyage.speed_range is not None else (problem.speed, problem.speed)
        v_min = lo if v_min is None else v_min
        v_max = hi if v_max is None else v_max
    if not 0.0 < v_min <= v_max:
        raise ValueError(f"need 0 < v_min <= v_max, got [{v_min}, {v_max}]")
    return float(v_min), float(v_max)


def constant_speed_for_arrival(objective: SpeedObjective, v_min: float, v_max: float, arrival_hours) -> dict:
    """The constant speed (every leg) that arrives at ``arrival_hours`` minus a
    hair (a 1-D root find on T(v)), v_min when even v_min is in time, or None
    when v_max is too slow (``needed`` then estimates the speed it would take)."""
    n = objective.n_legs

    def late(v):
        return float(objective.evaluate(np.full((1, n), v))["T"][0]) - (arrival_hours - ARRIVAL_MARGIN_H)

    if arrival_hours is None or late(v_min) <= 0.0:
        return {"speed_kn": v_min, "binding": False}
    if late(v_max) > 0.0:
        T_max = late(v_max) + arrival_hours - ARRIVAL_MARGIN_H
        return {"speed_kn": None, "binding": True, "needed_kn": v_max * T_max / arrival_hours}
    v = brentq(late, v_min, v_max, xtol=1e-13, rtol=4 * np.finfo(float).eps, maxiter=200)
    while late(v) > 0.0:  # the root's bracket side may be a hair late
        v = min(v * (1.0 + 1e-14), v_max)
    return {"speed_kn": float(v), "binding": True}


def _constant_solution(objective: SpeedObjective, v_min, v_max, arrival_hours, scan=65) -> dict:
    """Best constant speed in [v_arrival, v_max] (v_arrival from the root
    find); where the weather limits rule out those found, the cheapest
    feasible one of ``scan`` speeds evenly spaced over the interval."""
    root = constant_speed_for_arrival(objective, v_min, v_max, arrival_hours)
    n = objective.n_legs
    if root["speed_kn"] is None:
        return {**root, "S": math.inf, "T": math.inf, "E": math.inf, "C": math.inf, "feasible": False}
    lo = root["speed_kn"]
    candidates = [lo]
    if v_max > lo * (1 + 1e-9):
        found = minimize_scalar(
            lambda v: float(objective.evaluate(np.full((1, n), v))["S"][0]),
            bounds=(lo, v_max),
            method="bounded",
            options={"xatol": 1e-9},
        )
        candidates.append(float(found.x))
    res = objective.evaluate(np.array([np.full(n, v) for v in candidates]))
    if not res["ok"].any() and v_max > lo * (1 + 1e-9):
        candidates = list(np.linspace(lo, v_max, scan))
        res = objective.evaluate(np.array([np.full(n, v) for v in candidates]))
    best = int(np.argmin(np.where(res["ok"], res["S"], np.inf))) if res["ok"].any() else 0
    return {
        "speed_kn": float(candidates[best]),
        "arrival_speed_kn": lo,
        "binding": root["binding"],
        "S": float(res["S"][best]),
        "T": float(res["T"][best]),
        "E": float(res["E"][best]),
        "C": float(res["C"][best]),
        "feasible": bool(res["ok"][best]),
    }


def _limit_constraints(voyage: Voyage, at) -> list:
    """SLSQP constraints that keep every piece's Hs and wind within the limits
    (a hair inside): moving the speeds moves the hour each piece is sampled."""
    out = []
    for key, limit in (("hs", voyage.max_wave_height), ("wind", voyage.max_wind)):
        if limit is not None:
            bound = limit - LIMIT_MARGIN * max(abs(limit), 1.0)
            scale = max(abs(limit), 1.0)
            out.append(
                {
                    "type": "ineq",
                    "fun": lambda x, k=key, b=bound, c=scale: (b - at(x)[k]) / c,
                    "jac": lambda x, k=key, c=scale: -at(x)["d" + k] / c,
                }
            )
    return out


def _slsqp(objective: SpeedObjective, x0, v_min, v_max, arrival_hours, maxiter):
    """One SLSQP run from x0; returns (speeds, info)."""
    cache = {}

    def at(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = objective.with_gradients(np.clip(x, v_min, v_max))
        return cache[key]

    scale = max(abs(at(np.asarray(x0, float))["S"]), 1e-12)
    constraints = []
    if arrival_hours is not None:
        limit = arrival_hours - ARRIVAL_MARGIN_H
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: (limit - at(x)["T"]) / max(limit, 1.0),
                "jac": lambda x: -at(x)["dT"] / max(limit, 1.0),
            }
        )
    constraints += _limit_constraints(objective.voyage, at)
    out = minimize(
        lambda x: at(x)["S"] / scale,
        np.clip(x0, v_min, v_max),
        jac=lambda x: at(x)["dS"] / scale,
        method="SLSQP",
        bounds=[(v_min, v_max)] * objective.n_legs,
        constraints=constraints,
        options={"maxiter": maxiter, "ftol": 1e-13},
    )
    return np.clip(out.x, v_min, v_max), {"nit": int(out.nit), "success": bool(out.success), "message": out.message}


def _repair_arrival(objective: SpeedObjective, speeds, v_min, v_max, arrival_hours):
    """Raise speeds (towards v_max, one factor for all legs) until the arrival is met."""
    if arrival_hours is None:
        return speeds
    limit = arrival_hours - ARRIVAL_MARGIN_H

    def late(f):
        return float(objective.evaluate(speeds + f * (v_max - speeds))["T"][0]) - limit

    if late(0.0) <= 0.0:
        return speeds
    if late(1.0) > 0.0:
        return np.full_like(speeds, v_max)
    f = brentq(late, 0.0, 1.0, xtol=1e-15)
    while late(f) > 0.0 and f < 1.0:
        f = min(f + 1e-14, 1.0)
    return speeds + f * (v_max - speeds)


def _multiplier(objective: SpeedObjective, speeds, v_min, v_max, arrival_hours) -> float:
    """lambda = -dS/dT at the solution (the price of an hour of the arrival),
    along the free legs' speeds; 0 where the arrival does not bind."""
    if arrival_hours is None:
        return 0.0
    g = objective.with_gradients(speeds)
    if g["T"] < arrival_hours - 1e-4:
        return 0.0
    free = (speeds > v_min * (1 + 1e-6)) & (speeds < v_max * (1 - 1e-6))
    direction = np.where(free, speeds, 0.0)
    dT = float(g["dT"] @ direction)
    return 0.0 if dT == 0.0 else max(-float(g["dS"] @ direction) / dT, 0.0)


def _best_run(objective: SpeedObjective, inits, v_min, v_max, arrival_hours, maxiter):
    """SLSQP from every start; (the best feasible speeds, or the cheapest when none is; the runs)."""
    best, runs = None, []
    for x0 in inits:
        speeds, info = _slsqp(objective, x0, v_min, v_max, arrival_hours, maxiter)
        speeds = _repair_arrival(objective, speeds, v_min, v_max, arrival_hours)
        res = objective.evaluate(speeds[None])
        S, T, ok = float(res["S"][0]), float(res["T"][0]), bool(res["ok"][0])
        on_time = arrival_hours is None or T <= arrival_hours
        runs.append({"S": S, "T": T, "feasible": ok and on_time, **info})
        key = (not (ok and on_time), S)
        if best is None or key < best[0]:
            best = (key, speeds)
    return best[1], runs


def optimise_speeds(
    problem: ReferenceProblem,
    voyage: Voyage,
    route,
    v_min=None,
    v_max=None,
    arrival_hours=None,
    starts=(),
    n_random=2,
    seed=0,
    maxiter=300,
    start_hours=0.0,
) -> dict:
    """Leg speeds (knots) that minimise S on a fixed route with T <= arrival.

    v_min, v_max: bounds (default voyage.speed_range); arrival_hours: default
    voyage.arrival_hours (None: no arrival). With weather limits every
    piece's Hs and wind are constraints too (the speeds move the hour each
    piece is sampled). SLSQP runs from the constant speed that meets the
    arrival, from each of ``starts`` ((n-1,) arrays) and
    from ``n_random`` perturbations of the constant speed; the best feasible
    result is kept. Returns speeds_kn, S, E (MWh), T (h), C, feasible,
    multiplier (-dS/dT at the solution), constant (the constant-speed
    solution: speed_kn, S, E, T, C, feasible), gain (1 - S / S_constant;
    NaN when no constant speed is feasible), runs (per
    start: S, T, nit, success) and cost (``voyage_cost`` of the solution)."""
    v_min, v_max = _bounds(problem, voyage, v_min, v_max)
    arrival_hours = voyage.arrival_hours if arrival_hours is None else float(arrival_hours)
    objective = SpeedObjective(problem, voyage, route, start_hours)
    n = objective.n_legs
    constant = _constant_solution(objective, v_min, v_max, arrival_hours)
    v0 = constant.get("arrival_speed_kn") or constant.get("needed_kn") or v_max
    rng = np.random.default_rng(seed)
    inits = [np.full(n, min(max(v0, v_min), v_max))] + [np.asarray(s, float).reshape(n) for s in starts]
    inits += [np.clip(v0 * (1.0 + 0.08 * rng.standard_normal(n)), v_min, v_max) for _ in range(n_random)]
    speeds, runs = _best_run(objective, inits, v_min, v_max, arrival_hours, maxiter)
    cost = voyage_cost(problem, voyage, route, speeds)
    S = cost["S"]
    comparable = constant["feasible"] and math.isfinite(constant["S"]) and constant["S"] != 0
    gain = 1.0 - S / constant["S"] if comparable else math.nan
    return {
        "speeds_kn": speeds,
        "S": S,
        "E": cost["energy_MWh"],
        "T": cost["T"],
        "C": cost["C"],
        "feasible": bool(cost["feasible"] and (arrival_hours is None or cost["T"] <= arrival_hours)),
        "multiplier": _multiplier(objective, speeds, v_min, v_max, arrival_hours),
        "constant": constant,
        "gain": gain,
        "runs": runs,
        "evaluations": objective.evaluations,
        "cost": cost,
    }
