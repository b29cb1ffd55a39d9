"""Shared machinery of the baseline optimisers: a budgeted, counting cost
evaluator, the "offsets normal to the straight line" parametrisation, and
:func:`offset_baseline`, which gives each optimiser over those offsets the
signature every baseline shares."""

from __future__ import annotations

import math
import time

import numpy as np

from .reference_cost import (  # noqa: F401
    NM_PER_DEG,
    ReferenceProblem,
    initial_bearing_tangent,
    route_cost,
    segment_lengths_and_tangents,
    straight_route,
)


class BudgetExhausted(Exception):
    """Raised from inside an objective to stop a third-party optimiser."""


class Evaluator:
    """Counts evaluations of ``route_cost``, keeps the best feasible route,
    the improvement history, and stops (raising ``BudgetExhausted``) when the
    evaluation budget or the time limit is spent or ``target_S`` is reached."""

    def __init__(self, problem: ReferenceProblem, max_evaluations=None, time_limit_s=None, target_S=None):
        self.problem = problem
        self.max_evaluations = None if max_evaluations is None else int(max_evaluations)
        self.time_limit_s = time_limit_s
        self.target_S = target_S
        self.evaluations = 0
        self.best_S = math.inf
        self.best_route = None
        self.history: list[tuple[int, float, float]] = []
        self.t0 = time.perf_counter()
        self.stop_reason = None

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def should_stop(self) -> bool:
        if self.target_S is not None and self.best_S <= self.target_S:
            self.stop_reason = "target"
            return True
        if self.max_evaluations is not None and self.evaluations >= self.max_evaluations:
            self.stop_reason = "max_evaluations"
            return True
        if self.time_limit_s is not None and self.elapsed() >= self.time_limit_s:
            self.stop_reason = "time_limit"
            return True
        return False

    def evaluate(self, route) -> dict:
        """Evaluate one route; raises BudgetExhausted *before* evaluating when
        the budget is already spent (so ``evaluations`` never exceeds it)."""
        if self.should_stop():
            raise BudgetExhausted(self.stop_reason)
        res = route_cost(self.problem, route)
        self.evaluations += 1
        if res["feasible"] and res["S"] < self.best_S:
            self.best_S = res["S"]
            self.best_route = np.array(route, dtype=np.float64, copy=True)
            self.history.append((self.evaluations, self.elapsed(), self.best_S))
        return res

    def result(self, fallback_route=None) -> dict:
        route = self.best_route if self.best_route is not None else fallback_route
        return {
            "route": None if route is None else np.asarray(route),
            "S": float(self.best_S),
            "evaluations": int(self.evaluations),
            "wall_seconds": float(self.elapsed()),
            "history": list(self.history),
            "stop_reason": self.stop_reason,
        }


class OffsetParametrisation:
    """Interior waypoints as signed offsets along the local normal of the
    straight line (plane) / great circle (sphere) between start and end.

    On the sphere each offset (nm) is applied in the local tangent plane at
    its base point on the great circle; the route is always evaluated with
    the exact ``route_cost``."""

    def __init__(self, problem: ReferenceProblem, n_waypoints: int, bound_fraction=0.5):
        self.problem = problem
        self.n = int(n_waypoints)
        base = straight_route(problem, self.n)
        self.base = base
        d, _ = segment_lengths_and_tangents(problem.geometry, base)
        self.L = float(np.sum(d))
        self.bound = bound_fraction * self.L
        interior = base[1:-1]
        if problem.geometry == "plane":
            t = (problem.end - problem.start) / max(self.L, 1e-300)
            normal = np.array([-t[1], t[0]])
            self.normals = np.repeat(normal[None, :], self.n, axis=0)
            self.deg_per_nm = np.ones((self.n, 2))
        else:
            # local direction of the great circle at each base point: the
            # bearing towards the end point (a great circle is its own
            # forward path)
            t = initial_bearing_tangent(interior, np.repeat(problem.end[None, :], self.n, axis=0))
            self.normals = np.stack([-t[:, 1], t[:, 0]], axis=1)
            coslat = np.maximum(np.cos(np.deg2rad(interior[:, 1])), 1e-12)
            self.deg_per_nm = np.stack([1.0 / (NM_PER_DEG * coslat), np.full(self.n, 1.0 / NM_PER_DEG)], axis=1)

    @property
    def lower(self):
        return np.full(self.n, -self.bound)

    @property
    def upper(self):
        return np.full(self.n, self.bound)

    def route(self, offsets) -> np.ndarray:
        offsets = np.asarray(offsets, float).reshape(self.n)
        r = self.base.copy()
        r[1:-1] = self.base[1:-1] + offsets[:, None] * self.normals * self.deg_per_nm
        return r


def penalised(res: dict, scale: float) -> float:
    """Objective for the offset optimisers: S if feasible, else a large
    penalty that still grades how infeasible the route is."""
    if res["feasible"]:
        return res["S"]
    return 1e3 * scale + 1e2 * scale * res["violations"] + abs(res["S"])


def run_offsets(problem, n_waypoints, max_evaluations, time_limit_s, target_S, bound_fraction, body):
    """Shared driver: builds the parametrisation and evaluator, evaluates the
    straight line first, runs ``body(param, objective, ev)`` until it returns
    or the budget stops it, and returns the standard result dict."""
    param = OffsetParametrisation(problem, n_waypoints, bound_fraction)
    ev = Evaluator(problem, max_evaluations, time_limit_s, target_S)
    scale = [1.0]

    def objective(x):
        return penalised(ev.evaluate(param.route(x)), scale[0])

    try:
        first = ev.evaluate(param.base)  # the straight line, counted
        scale[0] = max(1.0, abs(first["S"]))
        body(param, objective, ev)
    except BudgetExhausted:
        pass
    if ev.stop_reason is None:
        ev.should_stop()
    return ev.result(fallback_route=param.base)


def offset_baseline(make_body):
    """A baseline over the offsets of :class:`OffsetParametrisation`, from the optimiser's own part.

    ``make_body(seed, **options)`` returns ``body(param, objective, ev)``,
    which runs the optimiser (see :func:`run_offsets`). The baseline made has
    the signature every baseline shares (see ``benchmarks/baselines/__init__.py``)::

        f(problem, n_waypoints=20, seed=0, max_evaluations=20000, time_limit_s=None, target_S=None,
          *, bound_fraction=0.5, **options)

    where ``bound_fraction * L`` bounds every offset and ``options`` go to ``make_body``.
    """

    def baseline(
        problem: ReferenceProblem,
        n_waypoints: int = 20,
        seed: int = 0,
        max_evaluations: int | None = 20000,
        time_limit_s: float | None = None,
        target_S: float | None = None,
        *,
        bound_fraction: float = 0.5,
        **options,
    ) -> dict:
        body = make_body(seed, **options)
        return run_offsets(problem, n_waypoints, max_evaluations, time_limit_s, target_S, bound_fraction, body)

    baseline.__name__, baseline.__qualname__ = make_body.__name__, make_body.__qualname__
    baseline.__doc__, baseline.__module__ = make_body.__doc__, make_body.__module__
    return baseline
