"""The legs' speeds of a route, optimised in float64 on the host (docs/algorithm.md, Speeds).

With ``ship.speed_range`` each leg's speed through the water is a choice.
The annealing moves speeds with the waypoints; the finish then settles them
exactly for a route whose waypoints are fixed: sequential least squares
(scipy's SLSQP) on the exact cost ``S`` over the ``n - 1`` speeds, within the
speed range, under the arrival time (``T <= arrival``) and under the weather
limits, one constraint per piece (its sampled sea and wind at most the
limits), from the exact float64 cost and its derivatives (``jax``). Where the
result still grazes a limit the start kept, the best point on the way from
the start that keeps it is taken instead. The arrival's multiplier, the price of an hour, comes
back with the speeds: moving the waypoints is then judged on ``S`` plus
that price times ``T`` (``exact_polish``), and the two alternate.

scipy's SLSQP and L-BFGS-B are used rather than optax: the problem is small
(tens of speeds), bounded and constrained, and runs once per route on the
host, where a well-tested active-set method serves better than a
first-order loop.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .kernel.cost import evaluate_route
from .kernel.route import pad_route, padded_size
from .problem import Problem

ARRIVAL_SLACK_HOURS = 1e-6  # the speeds aim this far inside the arrival time, so rounding never makes them late
LIMIT_SLACK = 1e-6  # ... and each piece's sea and wind this far (relative) inside the limits
MAX_ITERATIONS = 200
MAX_EVALUATIONS = 400  # of the cost and its derivatives, per polish (each a few tens of ms)
RETREAT_STEPS = 20  # points tried on the way back from a result that grazes a limit to the start


def _route_parts(points, count, slots, params, field, model):
    """``(S, T, limit excess)`` and the pieces' relative margins to the limits of a padded route at the legs'
    ``slots`` speeds.

    A margin is ``1 - value / limit`` for each piece's wave height and wind
    (``(2, n_padded - 1, Q)``; 1 where there is no limit or no limits at all).
    """
    ev = evaluate_route(points, count, params, field, model, speeds=slots)
    margins = jnp.ones((2,) + ev.piece_start_hours.shape, slots.dtype)
    if model.limits:
        wind = ev.piece_wind if ev.piece_wind is not None else jnp.zeros_like(ev.piece_wave_height)
        margins = jnp.stack(
            [1.0 - ev.piece_wave_height / params.voyage.max_wave_height, 1.0 - wind / params.voyage.max_wind]
        )
    return jnp.stack([ev.S, ev.T, ev.limit_excess]), margins


@functools.partial(jax.jit, static_argnames=("model",))
def _values(points, count, slots, params, field, model):
    """``(S, T, limit excess)`` of a padded route at the legs' ``slots`` speeds."""
    return _route_parts(points, count, slots, params, field, model)[0]


@functools.partial(jax.jit, static_argnames=("model",))
def _parts(points, count, slots, directions, params, field, model):
    """:func:`_route_parts` and their derivatives along ``directions`` ``(B, n_padded)`` (forward mode).

    The directions are the first ``B`` unit vectors, ``B`` the real legs'
    count rounded up to a power of two: the padding's slots are not
    differentiated, and few shapes compile.
    """
    primal, along = jax.linearize(lambda s: _route_parts(points, count, s, params, field, model), slots)
    jacobian, margin_jacobian = jax.vmap(along)(directions)
    return primal, (jnp.moveaxis(jacobian, 0, -1), jnp.moveaxis(margin_jacobian, 0, -1))


class _Voyage:
    """A route with fixed waypoints whose legs' speeds are being chosen (float64, padded once)."""

    def __init__(self, problem: Problem, route, options: dict):
        self.problem, self.n = problem, route.shape[0]
        self.size = padded_size(self.n)
        self.model = problem.cost_model(exact=True)
        with jax.enable_x64(True):
            self.points = jnp.asarray(pad_route(problem.route_on_turn(route), self.size)[0])
            self.count = jnp.int64(self.n)
            self.params = jax.tree_util.tree_map(jnp.asarray, problem.cost_params(dtype=np.float64, **options))
            self.field = problem.kernel_arrays(jnp.float64)
        self.arrival = float(self.params.voyage.arrival_hours) if self.model.deadline else np.inf
        self.directions = np.eye(min(1 << int(math.ceil(math.log2(max(self.n - 1, 1)))), self.size), self.size)
        self.calls = 0

    def slots(self, speeds):
        return np.concatenate([speeds, np.full(self.size - self.n + 1, speeds[-1])])

    def values(self, speeds) -> np.ndarray:
        """``(S, T, excess)`` at ``speeds``."""
        with jax.enable_x64(True):
            values = _values(
                self.points, self.count, jnp.asarray(self.slots(speeds)), self.params, self.field, self.model
            )
        return np.asarray(values)

    def parts(self, speeds):
        """``(S, T, excess)`` and their ``(3, n - 1)`` derivatives at ``speeds``."""
        return self.parts_and_margins(speeds)[:2]

    def parts_and_margins(self, speeds):
        """:meth:`parts`, then the real pieces' margins to the limits ``(2 (n - 1) Q,)`` and their derivatives."""
        with jax.enable_x64(True):
            (values, margins), (jacobian, margin_jacobian) = _parts(
                self.points, self.count, jnp.asarray(self.slots(speeds)), jnp.asarray(self.directions),
                self.params, self.field, self.model,
            )  # fmt: skip
        self.calls += 1
        legs = self.n - 1
        margins = np.asarray(margins)[:, :legs].reshape(-1)
        margin_jacobian = np.asarray(margin_jacobian)[:, :legs, :, :legs].reshape(-1, legs)
        return np.asarray(values), np.asarray(jacobian)[:, :legs], margins, margin_jacobian


def polish_speeds(problem: Problem, route, speeds, **options) -> tuple[np.ndarray, float]:
    """The legs' speeds of ``route`` that minimise ``S`` within the speed range, the arrival time and the limits.

    Returns ``(speeds, time_price)``: ``time_price`` is ``-dS/dT`` at the
    result when the arrival time binds (0 otherwise). Where the result would
    be late or break a weather limit that the starting speeds kept, the
    starting speeds come back. ``options`` as in ``Problem.cost_params``.
    """
    from scipy.optimize import minimize

    route = np.asarray(route, np.float64)
    start = np.clip(np.asarray(speeds, np.float64), *problem.speed_range)
    voyage = _Voyage(problem, route, options)
    values = voyage.values(start)
    search = _Search(voyage, scale=max(abs(values[0]), 1e-9))
    try:
        found = minimize(
            search.objective, start, jac=True, method="SLSQP", bounds=[problem.speed_range] * start.size,
            constraints=search.constraints(), options={"maxiter": MAX_ITERATIONS, "ftol": 1e-12},
        ).x  # fmt: skip
    except _OutOfEvaluations:
        found = start if search.best is None else search.best
    found = meet_arrival(voyage, np.clip(found, *problem.speed_range))
    return _kept(voyage, start, _within_limits(voyage, start, found, values), values)


class _OutOfEvaluations(Exception):
    """SLSQP used its budget of evaluations (a start it cannot bring within the limits, typically)."""


class _Search:
    """SLSQP's view of a voyage: the cost, the arrival and limit constraints, one evaluation per point
    (cached), a budget of evaluations, and the cheapest feasible point met on the way."""

    def __init__(self, voyage: _Voyage, scale: float):
        self.voyage, self.scale, self.cache = voyage, scale, {}
        self.best, self.best_S = None, np.inf

    def at(self, x):
        key = x.tobytes()
        if key not in self.cache:
            if self.voyage.calls >= MAX_EVALUATIONS:
                raise _OutOfEvaluations
            self.cache.clear()
            self.cache[key] = self.voyage.parts_and_margins(x)
            (S, T, excess) = self.cache[key][0]
            if excess <= 0 and T <= self.voyage.arrival and S < self.best_S:
                self.best, self.best_S = x.copy(), S
        return self.cache[key]

    def objective(self, x):
        values, jacobian, _, _ = self.at(x)
        return values[0] / self.scale, jacobian[0] / self.scale

    def constraints(self) -> list:
        constraints = []
        if np.isfinite(self.voyage.arrival):
            target = self.voyage.arrival - ARRIVAL_SLACK_HOURS
            constraints.append(
                {"type": "ineq", "fun": lambda x: target - self.at(x)[0][1], "jac": lambda x: -self.at(x)[1][1]}
            )
        if self.voyage.model.limits:
            constraints.append(
                {"type": "ineq", "fun": lambda x: self.at(x)[2] - LIMIT_SLACK, "jac": lambda x: self.at(x)[3]}
            )
        return constraints


def _within_limits(voyage: _Voyage, start, found, start_values) -> np.ndarray:
    """``found``; or, where it breaks a limit that ``start`` keeps, the cheapest point between the two
    that keeps the limits and arrives in time (``start`` itself if none is cheaper)."""
    if start_values[2] > 0 or voyage.values(found)[2] <= 0:
        return found
    best, best_S = start, start_values[0]
    for fraction in np.linspace(1.0, 0.0, RETREAT_STEPS, endpoint=False)[1:]:
        values = voyage.values(start + fraction * (found - start))
        if values[2] <= 0 and values[1] <= voyage.arrival and values[0] < best_S:
            best, best_S = start + fraction * (found - start), values[0]
    return best


def _kept(voyage: _Voyage, start, found, start_values) -> tuple[np.ndarray, float]:
    """``found`` (and its time price) if it is no worse than ``start``'s feasibility and cheaper; else ``start``."""
    values, jacobian = voyage.parts(found)
    on_time = values[1] <= voyage.arrival
    was_on_time = start_values[1] <= voyage.arrival
    keeps_limits = values[2] <= 0 or values[2] <= start_values[2]
    better = values[0] < start_values[0] or (on_time and not was_on_time)
    if not (keeps_limits and (on_time or not was_on_time) and better):
        values, jacobian = voyage.parts(start)
        found = start
    return found, time_price(voyage, found, values, jacobian)


def time_price(voyage: _Voyage, speeds, values, jacobian) -> float:
    """``-dS/dT`` along a uniform change of all speeds, when the arrival time binds (0 when it has time to spare)."""
    if not np.isfinite(voyage.arrival) or voyage.arrival - values[1] > 1e-3 * max(voyage.arrival, 1.0):
        return 0.0
    along_S, along_T = float(jacobian[0] @ speeds), float(jacobian[1] @ speeds)
    return max(0.0, -along_S / along_T) if along_T < 0 else 0.0


def meet_arrival(voyage: _Voyage, speeds) -> np.ndarray:
    """``speeds`` raised by one common factor (within the range) until the route arrives in time, if it must."""
    if voyage.values(speeds)[1] <= voyage.arrival - ARRIVAL_SLACK_HOURS / 2:
        return speeds
    low, high = voyage.problem.speed_range
    lo, hi = 1.0, max(high / max(float(np.min(speeds)), 1e-9), 1.0)
    for _ in range(60):
        middle = 0.5 * (lo + hi)
        if voyage.values(np.clip(speeds * middle, low, high))[1] <= voyage.arrival - ARRIVAL_SLACK_HOURS / 2:
            hi = middle
        else:
            lo = middle
    return np.clip(speeds * hi, low, high)
