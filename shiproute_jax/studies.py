"""Batch studies: many alphas (or departures) in one compiled batch.

Alpha and departure are vmapped axes of the kernel's problem batch, not a
Python loop: every (initial route, alpha, departure) combination anneals in
the same compiled rounds, and the best family is chosen per alpha by an
exact float64 evaluation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .problem import Problem
from .route import densify
from .solver import check_endpoints, default_families, evaluate_exact, run_batch


@dataclass
class StudyEntry:
    """The best route found for one value of the studied parameter."""

    alpha: float
    departure_offset_hours: float
    route: np.ndarray
    eta_hours: np.ndarray
    cost: dict
    feasible: bool
    family: str

    def to_json(self) -> dict:
        return {
            "alpha": float(self.alpha),
            "departure_offset_hours": float(self.departure_offset_hours),
            "route": self.route.tolist(),
            "eta_hours": self.eta_hours.tolist(),
            "cost": {k: float(v) for k, v in self.cost.items()},
            "feasible": bool(self.feasible),
            "family": self.family,
        }


@dataclass
class Study:
    entries: list
    wall_seconds: float
    evaluations: int
    diagnostics: object

    def results_json(self) -> list:
        return [entry.to_json() for entry in self.entries]

    def pareto(self) -> np.ndarray:
        """``(n, 2)`` voyage time (h) against comfort for each entry, in entry order."""
        return np.array([[e.cost["T"], e.cost["C"]] for e in self.entries])


def _study(problem: Problem, alphas, departures, seed, progress) -> Study:
    wall = time.perf_counter()
    check_endpoints(problem)
    seed = problem.optimiser.seed if seed is None else int(seed)
    families = default_families(problem)
    initial = [densify(poly, problem.spacing, problem.geometry_object) for _, poly in families]
    outcome = run_batch(problem, initial, alphas, departures=departures, seed=seed, progress=progress)
    n_alpha, n_dep = len(alphas), len(departures)
    entries = []
    for a, alpha in enumerate(alphas):
        for d, departure in enumerate(departures):
            best = None
            for r, (name, _) in enumerate(families):
                p = (r * n_alpha + a) * n_dep + d
                annealed = evaluate_exact(problem, outcome.points[p], alpha=alpha, departure_offset=departure)
                start = evaluate_exact(problem, initial[r], alpha=alpha, departure_offset=departure)
                cost = min((annealed, start), key=lambda c: (not c.feasible, c.S))
                key = (not cost.feasible, cost.S)
                if best is None or key < best[0]:
                    best = (key, cost, name)
            _, cost, name = best
            entries.append(StudyEntry(alpha, departure, cost.route, cost.eta_hours, cost.cost_dict(), cost.feasible, name))
    return Study(entries, time.perf_counter() - wall, outcome.evaluations, outcome.diagnostics)


def sweep_alpha(problem: Problem, alphas, seed=None, progress=False) -> Study:
    """Solve ``problem`` for every alpha in one compiled batch (the Pareto front)."""
    return _study(problem, [float(a) for a in alphas], [problem.departure_offset_hours], seed, progress)


def sweep_departure(problem: Problem, departure_hours, seed=None, progress=False) -> Study:
    """Solve ``problem`` for departures ``departure_hours`` after the scenario's, in one batch."""
    offsets = [problem.departure_offset_hours + float(h) for h in departure_hours]
    return _study(problem, [problem.alpha], offsets, seed, progress)
