"""Polish of a route's waypoints and leg speeds together, under the arrival and the waypoint rule.

Rounds of two steps until a round gains less than ``tol`` (relative):

1. the leg speeds, route fixed: ``benchmarks.baselines.speed_profile``
   (SLSQP with T <= arrival), which also gives the price of an hour of the
   arrival, ``lambda = -dS/dT``;
2. the waypoints, speeds fixed: a compass search (8 compass moves and the
   4 slides along its two legs per waypoint, one batch, the best move of
   each waypoint applied greedily, the step halved when nothing improves) on
   ``S + lambda T``: the Lagrangian of the arrival, so a move that saves
   energy but costs time is worth what the speeds will have to pay for it.

A move is kept only when its two legs miss the closed coast (legs at a
snapped port: the interior test), every piece stays inside the field, with
headway and within the limits, and every leg stays within
[0.51, 1.99] L_d (a leg the coast forced shorter may stay as short): the
waypoint rule holds by construction.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from benchmarks.baselines.reference_energy import Voyage, voyage_costs_batch
from benchmarks.baselines.speed_profile import optimise_speeds
from benchmarks.reference.polish import LEG_HIGH, LEG_LOW, _Frame, leg_lengths

__all__ = ["compass_waypoints", "polish_voyage"]

_COMPASS = np.array([[math.cos(a), math.sin(a)] for a in np.arange(8) * math.pi / 4])


def _directions(frame, route_nm):
    """(n_int, 12, 2) unit moves per interior waypoint in the nm frame."""
    legs = np.diff(route_nm, axis=0)
    norm = np.hypot(legs[:, 0], legs[:, 1])
    unit = legs / np.where(norm > 0, norm, 1.0)[:, None]
    along = np.stack([unit[:-1], -unit[:-1], unit[1:], -unit[1:]], axis=1)
    return np.concatenate([np.broadcast_to(_COMPASS, (along.shape[0], 8, 2)), along], axis=1)


class _WaypointObjective:
    """S + lambda T of routes given by their interior waypoints in the nm frame, speeds fixed;
    inf where a piece is infeasible or a leg leaves its length range."""

    def __init__(self, problem, voyage: Voyage, route, speeds, lam, spacing):
        self.problem, self.speeds, self.lam = problem, np.asarray(speeds, float), float(lam)
        self.voyage = dataclasses.replace(voyage, arrival_hours=None)  # the arrival is the speeds' to keep
        self.frame = _Frame(problem, route)
        self.start, self.end = np.asarray(route[0], float), np.asarray(route[-1], float)
        self.low = np.minimum(LEG_LOW * spacing, leg_lengths(problem, route)) * (1 - 1e-12)
        self.high = LEG_HIGH * spacing
        self.evaluations = 0

    def routes(self, X):
        X = np.asarray(X, float).reshape(-1, X.shape[-2], 2)
        B = X.shape[0]
        return np.concatenate(
            [np.broadcast_to(self.start, (B, 1, 2)), self.frame.from_nm(X), np.broadcast_to(self.end, (B, 1, 2))],
            axis=1,
        )

    def values(self, X) -> np.ndarray:
        routes = self.routes(X)
        self.evaluations += routes.shape[0]
        res = voyage_costs_batch(self.problem, self.voyage, routes, self.speeds)
        d = leg_lengths(self.problem, routes)
        legs_ok = np.all((d >= self.low) & (d <= self.high), axis=1)
        return np.where(res["ok"] & legs_ok, res["S"] + self.lam * res["T"], np.inf)


def _legs_clear(coast, route, legs) -> bool:
    """The legs ``legs`` of ``route`` miss the closed coast (the first and
    last legs, whose ends may lie on the grown coast: the interior test)."""
    n_legs = route.shape[0] - 1
    legs = [k for k in legs if 0 <= k < n_legs]
    a, b = route[legs], route[[k + 1 for k in legs]]
    blocked = coast.blocked(a, b)
    for i, k in enumerate(legs):
        if blocked[i] and (k in (0, n_legs - 1)):
            blocked[i] = coast.crosses_interior(a[i], b[i])[0]
    return not blocked.any()


def compass_waypoints(
    problem,
    voyage: Voyage,
    coast,
    route,
    speeds,
    lam,
    spacing,
    step_nm=0.5,
    min_step_nm=0.01,
    deadline=math.inf,
    sweep_tol=1e-9,
    max_sweeps=500,
) -> tuple:
    """Move the interior waypoints of ``route`` (speeds fixed) to lower
    S + lam T; the step halves when a sweep gains less than ``sweep_tol``
    (relative). Returns (route, info)."""
    route = np.asarray(route, float)
    n_int = route.shape[0] - 2
    if n_int <= 0:
        return route.copy(), {"sweeps": 0, "moves": 0}
    obj = _WaypointObjective(problem, voyage, route, speeds, lam, spacing)
    X = obj.frame.to_nm(route[1:-1])
    fx = float(obj.values(X[None])[0])
    sweeps = kept = 0
    while step_nm >= min_step_nm and time.perf_counter() < deadline and math.isfinite(fx) and sweeps < max_sweeps:
        sweeps += 1
        f_sweep = fx
        full = np.vstack([obj.frame.to_nm(obj.start[None]), X, obj.frame.to_nm(obj.end[None])])
        moves = step_nm * _directions(obj.frame, full)  # (n_int, 12, 2)
        m = moves.shape[1]
        trials = np.repeat(X[None], n_int * m, axis=0)
        which = np.repeat(np.arange(n_int), m)
        trials[np.arange(n_int * m), which] += moves.reshape(-1, 2)
        vals = obj.values(trials).reshape(n_int, m)
        best = np.argmin(vals, axis=1)
        gain = fx - vals[np.arange(n_int), best]
        for j in np.argsort(-gain):
            if not gain[j] > 1e-13 * max(abs(fx), 1.0):
                break
            cand = X.copy()
            cand[j] += moves[j, best[j]]
            f_c = float(obj.values(cand[None])[0])
            if f_c < fx and _legs_clear(coast, obj.routes(cand[None])[0], (j, j + 1)):
                X, fx = cand, f_c
                kept += 1
        if f_sweep - fx <= sweep_tol * max(abs(fx), 1.0):
            step_nm *= 0.5
    return obj.routes(X[None])[0], {"sweeps": sweeps, "moves": kept, "objective": fx, "evaluations": obj.evaluations}


def polish_voyage(
    problem,
    voyage: Voyage,
    coast,
    route,
    speeds,
    spacing,
    v_min,
    v_max,
    arrival_hours,
    time_limit_s=180.0,
    step_nm=0.5,
    min_step_nm=0.01,
    max_rounds=12,
    tol=1e-6,
    log=None,
) -> tuple:
    """Polish waypoints and speeds together. Returns (route, speeds, info):
    info has S before and after, the rounds, the multiplier and the seconds."""
    t0 = time.perf_counter()
    deadline = t0 + time_limit_s
    route = np.asarray(route, float).copy()
    sp = optimise_speeds(problem, voyage, route, v_min, v_max, arrival_hours, starts=[speeds], n_random=0)
    speeds, S = sp["speeds_kn"], sp["S"]
    info = {"S_search_route": float(sp["S"]), "rounds": [], "feasible_start": bool(sp["feasible"])}
    step = step_nm
    for r in range(max_rounds):
        if time.perf_counter() > deadline:
            break
        moved, cinfo = compass_waypoints(
            problem, voyage, coast, route, speeds, sp["multiplier"], spacing, step, min_step_nm, deadline
        )
        trial = optimise_speeds(problem, voyage, moved, v_min, v_max, arrival_hours, starts=[speeds], n_random=0)
        gained = S - trial["S"]
        info["rounds"].append(
            {
                "S": float(trial["S"]),
                "multiplier": float(sp["multiplier"]),
                "moves": cinfo["moves"],
                "sweeps": cinfo["sweeps"],
            }
        )
        if log is not None:
            log(
                f"polish round {r}: S {S:.6f} -> {trial['S']:.6f} ({cinfo['moves']} moves, "
                f"{time.perf_counter() - t0:.1f} s)"
            )
        if not (trial["feasible"] and gained > 0):
            break
        route, speeds, S, sp = moved, trial["speeds_kn"], trial["S"], trial
        if gained <= tol * max(abs(S), 1.0):
            break
        step = max(step_nm / 4, 4 * min_step_nm)
    final = optimise_speeds(problem, voyage, route, v_min, v_max, arrival_hours, starts=[speeds], n_random=2)
    if final["feasible"] and final["S"] <= S:
        speeds, S = final["speeds_kn"], final["S"]
    info.update(
        S=float(S), multiplier=float(final["multiplier"]), constant=final["constant"], seconds=time.perf_counter() - t0
    )
    return route, np.asarray(speeds, float), info
