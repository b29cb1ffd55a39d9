"""The legs' speeds of a route, optimised in float64 on the host (docs/algorithm.md, Speeds).

With ``ship.speed_range`` each leg's speed through the water is a choice.
The annealing moves speeds with the waypoints; the finish then settles them
exactly for a route whose waypoints are fixed: sequential least squares
(scipy's SLSQP) on the exact cost ``S`` over the ``n - 1`` speeds, within the
speed range, under the arrival time (``T <= arrival``) and with a charge on
sailing above a weather limit, from the exact float64 cost and its
derivatives (``jax``). The arrival's multiplier, the price of an hour, comes
back with the speeds: moving the waypoints is then judged on ``S`` plus
that price times ``T`` (``exact_polish``), and the two alternate.

scipy's SLSQP and L-BFGS-B are used rather than optax: the problem is small
(tens of speeds), bounded and constrained, and runs once per route on the
host, where a well-tested active-set method serves better than a
first-order loop.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .kernel.acceptance import LIMIT_WEIGHT
from .kernel.cost import evaluate_route
from .kernel.route import pad_route, padded_size
from .problem import Problem

ARRIVAL_SLACK_HOURS = 1e-6  # the speeds aim this far inside the arrival time, so rounding never makes them late
MAX_ITERATIONS = 200


@functools.partial(jax.jit, static_argnames=("model",))
def _parts(points, count, slots, params, field, model):
    """``(S, T, limit excess)`` of a padded route at the legs' ``slots`` speeds, and their derivatives in the speeds."""

    def parts(slots):
        ev = evaluate_route(points, count, params, field, model, speeds=slots)
        return jnp.stack([ev.S, ev.T, ev.limit_excess])

    return parts(slots), jax.jacrev(parts)(slots)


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
        self.calls = 0

    def slots(self, speeds):
        return np.concatenate([speeds, np.full(self.size - self.n + 1, speeds[-1])])

    def parts(self, speeds):
        """``(S, T, excess)`` and their ``(3, n - 1)`` derivatives at ``speeds``."""
        with jax.enable_x64(True):
            values, jacobian = _parts(
                self.points, self.count, jnp.asarray(self.slots(speeds)), self.params, self.field, self.model
            )
        self.calls += 1
        return np.asarray(values), np.asarray(jacobian)[:, : self.n - 1]


def polish_speeds(problem: Problem, route, speeds, **options) -> tuple[np.ndarray, float]:
    """The legs' speeds of ``route`` that minimise ``S`` within the speed range and the arrival time.

    Returns ``(speeds, time_price)``: ``time_price`` is ``-dS/dT`` at the
    result when the arrival time binds (0 otherwise). Where the result would
    be late or break a weather limit that the starting speeds kept, the
    starting speeds come back. ``options`` as in ``Problem.cost_params``.
    """
    from scipy.optimize import minimize

    route = np.asarray(route, np.float64)
    start = np.clip(np.asarray(speeds, np.float64), *problem.speed_range)
    voyage = _Voyage(problem, route, options)
    values, _ = voyage.parts(start)
    scale = max(abs(values[0]), 1e-9)
    limit_weight = LIMIT_WEIGHT * scale / max(float(problem.straight_length_nm), 1e-6)
    cache = {}

    def at(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = voyage.parts(x)
        return cache[key]

    def objective(x):
        (S, _, excess), jacobian = at(x)
        return (S + limit_weight * excess) / scale, (jacobian[0] + limit_weight * jacobian[2]) / scale

    constraints = []
    if np.isfinite(voyage.arrival):
        target = voyage.arrival - ARRIVAL_SLACK_HOURS
        constraints.append({"type": "ineq", "fun": lambda x: target - at(x)[0][1], "jac": lambda x: -at(x)[1][1]})
    result = minimize(
        objective, start, jac=True, method="SLSQP", bounds=[problem.speed_range] * start.size,
        constraints=constraints, options={"maxiter": MAX_ITERATIONS, "ftol": 1e-12},
    )  # fmt: skip
    found = meet_arrival(voyage, np.clip(result.x, *problem.speed_range))
    return _kept(voyage, start, found, values)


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
    if voyage.parts(speeds)[0][1] <= voyage.arrival - ARRIVAL_SLACK_HOURS / 2:
        return speeds
    low, high = voyage.problem.speed_range
    lo, hi = 1.0, max(high / max(float(np.min(speeds)), 1e-9), 1.0)
    for _ in range(60):
        middle = 0.5 * (lo + hi)
        if voyage.parts(np.clip(speeds * middle, low, high))[0][1] <= voyage.arrival - ARRIVAL_SLACK_HOURS / 2:
            hi = middle
        else:
            lo = middle
    return np.clip(speeds * hi, low, high)
