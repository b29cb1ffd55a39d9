"""The exact polish: the best routes polished against the exact coastline, on the host (docs/algorithm.md).

The kernel's land test is conservative: it keeps routes a few tenths of a nm
further from the coast than the exact test needs. Where the optimum hugs a
lee shore that margin costs. So the last stage works with the exact test
(``geography.exact``) and the exact float64 cost:

1. a projected L-BFGS: each step is cut back, waypoint by waypoint, until no
   leg meets an obstacle, then accepted only if it lowers the cost;
2. a greedy pattern search: every waypoint tries a shift down its gradient and
   at 45 and 90 degrees to either side, red-black, keeping what lowers the cost
   and stays clear; each waypoint's step grows on success and shrinks on
   failure. This slides waypoints along the coast where the gradient points
   into land.

Both keep the waypoint rule: no leg above ``2 L_d`` and none below ``L_d / 2``
(or below its own length, for a short leg the rule had to keep).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .evaluation import evaluate_exact
from .geography.exact import obstacle_index
from .kernel.acceptance import LATE_WEIGHT, LIMIT_WEIGHT, voyage_penalty
from .kernel.cost import evaluate_route
from .kernel.earth import nm_per_degree
from .kernel.land import empty_land
from .kernel.moves import Context, make_chain, shift_deltas
from .kernel.route import pad_route, padded_size
from .straightening import backtracking_mask

LBFGS_MEMORY = 8


TURNS = np.array([0.0, math.pi / 4, -math.pi / 4, math.pi / 2, -math.pi / 2, math.pi])


def _objective(points, count, params, field, model, min_leg, max_leg, speeds, time_price):
    """Exact S (float64) plus a penalty that keeps legs within [min_leg, max_leg]; and S.

    ``time_price`` (per hour) prices the voyage's time beside ``S``: the
    arrival time's multiplier when the speeds are chosen apart (``speed_polish``),
    so that moving waypoints trades distance against the time the deadline
    has left. A deadline or a weather limit adds the kernel's charges.
    """
    ev = evaluate_route(points, count, params, field, model, speeds=speeds)
    real = jnp.arange(points.shape[0] - 1) < count - 1
    over = jnp.where(real, jnp.maximum(ev.lengths - max_leg, 0.0) + jnp.maximum(min_leg - ev.lengths, 0.0), 0.0)
    value = ev.S + 1e3 * jnp.sum(over * over)
    if time_price is not None:  # None, not 0: the paper's objective keeps its program, bit for bit
        value = value + time_price * ev.T
    if model.deadline or model.limits:
        value = value + voyage_penalty(ev.late_hours, ev.limit_excess, params, model)
    return value, ev.S


_value_and_gradient = jax.jit(jax.value_and_grad(_objective, has_aux=True), static_argnames=("model",))


def _with_kernel_penalties(problem, params, route, speeds):
    """``params`` with the kernel's lateness and limit charges, scaled by the route's own cost (as ``batch`` does)."""
    if params.voyage is None:
        return params
    cost = evaluate_exact(problem, route, speeds=speeds)
    scale = max(abs(cost.S), 1e-6)
    return params._replace(
        voyage=params.voyage._replace(
            late_weight=jnp.asarray(LATE_WEIGHT * scale / max(cost.T, 1e-6), jnp.float64),
            limit_weight=jnp.asarray(LIMIT_WEIGHT * scale / max(cost.length_nm, 1e-6), jnp.float64),
        )
    )


@functools.partial(jax.jit, static_argnames=("model",))
def _shift_deltas(points, count, proposals, params, field, model, speeds):
    """``(T, n)`` exact change of S from moving each waypoint alone to ``proposals[t, k]`` (later times to first order)."""
    context = Context(params, field, jax.tree_util.tree_map(lambda a: jnp.asarray(a, points.dtype), empty_land()))
    chain = make_chain(points, count, context, model, False, speeds=speeds)
    return jax.vmap(lambda proposal: shift_deltas(chain, proposal, context, model, False).delta)(proposals)


class _Route:
    """A route being finished: waypoints, their nm frame, the exact cost and its gradient."""

    def __init__(self, problem, route, options, keep_loops: bool = True, speeds=None, time_price: float = 0.0):
        self.problem = problem
        self.model = problem.cost_model()
        self.index = obstacle_index(problem.obstacles) if problem.obstacles else None
        self.n = route.shape[0]
        self.capacity = padded_size(self.n)
        lengths = np.asarray(problem.geometry_object.distance_np(route[:-1], route[1:]))
        spacing = problem.spacing
        self.min_leg = np.minimum(0.5 * spacing, lengths * (1 - 1e-9))
        self.max_leg = max(2.0 * spacing, float(lengths.max(initial=0.0)))
        if problem.geometry == "sphere":
            east, north = nm_per_degree(route[:, 1])
            self.nm_per_unit = np.stack([east, np.full(self.n, north)], 1)
        else:
            self.nm_per_unit = np.ones((self.n, 2))
        with jax.enable_x64(True):
            self.params = jax.tree_util.tree_map(jnp.asarray, problem.cost_params(dtype=np.float64, **options))
            self.field = problem.kernel_arrays(jnp.float64)
            self.count = jnp.asarray(self.n, jnp.int64)
            self.leg_bounds = (
                jnp.asarray(np.concatenate([self.min_leg, np.zeros(self.capacity - self.n)])),
                jnp.asarray(self.max_leg, jnp.float64),
            )
            legs = np.full(self.n - 1, problem.speed) if speeds is None else np.asarray(speeds, np.float64)
            self.speeds = jnp.asarray(np.concatenate([legs, np.full(self.capacity - self.n + 1, legs[-1])]))
            self.time_price = None if not time_price else jnp.asarray(time_price, jnp.float64)
            self.params = _with_kernel_penalties(problem, self.params, route, legs)
        self.calls = 0
        # Without ``keep_loops`` a leg may not start to run against the local
        # course (``straightening``); those that already do are left free.
        self.loops_allowed = None if keep_loops else backtracking_mask(route, problem.geometry)

    def evaluate(self, route):
        """(objective, S, gradient per nm ``(n, 2)``) of ``route``."""
        padded, _ = pad_route(route, self.capacity)
        with jax.enable_x64(True):
            (value, S), grad = jax.device_get(
                _value_and_gradient(
                    padded,
                    self.count,
                    self.params,
                    self.field,
                    self.model,
                    *self.leg_bounds,
                    self.speeds,
                    self.time_price,
                )
            )
        self.calls += 1
        value, S = float(value), float(S)
        grad = np.asarray(grad)[: self.n] / self.nm_per_unit
        grad[0] = grad[-1] = 0.0
        return value, S, grad

    def blocked(self, route) -> np.ndarray:
        """``(n - 1,)`` legs that meet an obstacle or break the waypoint rule (``(T, n - 1)`` for routes ``(T, n, 2)``)."""
        a, b = route[..., :-1, :], route[..., 1:, :]
        lengths = np.asarray(self.problem.geometry_object.distance_np(a.reshape(-1, 2), b.reshape(-1, 2))).reshape(
            a.shape[:-1]
        )
        bad = (lengths > self.max_leg) | (lengths < self.min_leg)
        if self.loops_allowed is not None:
            bad |= backtracking_mask(route, self.problem.geometry) & ~self.loops_allowed
        if self.index is None:
            return bad
        return bad | self.index.legs_blocked(a.reshape(-1, 2), b.reshape(-1, 2)).reshape(a.shape[:-1])

    def deltas(self, route, proposals) -> np.ndarray:
        """``(T, n)`` exact change of S from moving each waypoint alone to ``proposals[t]`` (T = len(TURNS))."""
        padded, _ = pad_route(route, self.capacity)
        extra = np.broadcast_to(padded[None, self.n :], (proposals.shape[0], self.capacity - self.n, 2))
        with jax.enable_x64(True):
            delta = _shift_deltas(
                padded,
                self.count,
                np.concatenate([proposals, extra], axis=1),
                self.params,
                self.field,
                self.model,
                self.speeds,
            )
        self.calls += 1
        return np.asarray(delta)[:, : self.n]

    def move(self, route, shift_nm):
        return route + shift_nm / self.nm_per_unit


def _projected(state: _Route, route, shift_nm):
    """``route`` moved by ``shift_nm``, each waypoint's shift halved until none of its legs meets land."""
    scale = np.ones(state.n)
    for _ in range(8):
        trial = state.move(route, shift_nm * scale[:, None])
        bad_leg = state.blocked(trial)
        if not bad_leg.any():
            return trial
        bad = np.zeros(state.n, bool)
        bad[:-1] |= bad_leg
        bad[1:] |= bad_leg
        scale[bad] *= 0.5
    scale[bad] = 0.0
    trial = state.move(route, shift_nm * scale[:, None])
    return trial if not state.blocked(trial).any() else route


def _lbfgs(state: _Route, route, iterations: int):
    value, S, grad = state.evaluate(route)
    memory = []
    for _ in range(iterations):
        direction = _two_loop(grad, memory)
        if np.sum(direction * grad) >= 0:
            memory, direction = [], -grad
        step, accepted = 1.0, False
        for _ in range(12):
            trial = _projected(state, route, step * direction)
            new_value, new_S, new_grad = state.evaluate(trial)
            if new_value < value - 1e-4 * abs(np.sum(grad * (trial - route) * state.nm_per_unit)):
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
        s = ((trial - route) * state.nm_per_unit).ravel()
        y = (new_grad - grad).ravel()
        if np.dot(s, y) > 1e-12:
            memory = (memory + [(s, y)])[-LBFGS_MEMORY:]
        route, value, S, grad = trial, new_value, new_S, new_grad
        if np.max(np.abs(s)) < 1e-5:
            break
    return route, value, S


def _two_loop(grad, memory):
    q = grad.ravel().copy()
    alphas = []
    for s, y in reversed(memory):
        a = np.dot(s, q) / np.dot(y, s)
        alphas.append(a)
        q -= a * y
    if memory:
        s, y = memory[-1]
        q *= np.dot(s, y) / np.dot(y, y)
    else:
        q *= 1.0 / max(np.max(np.abs(q)), 1e-12)  # a first step of about 1 nm
    for (s, y), a in zip(memory, reversed(alphas)):
        b = np.dot(y, q) / np.dot(y, s)
        q += (a - b) * s
    return -q.reshape(grad.shape)


def _pattern_search(state: _Route, route, passes: int, spacing: float):
    """Red-black pattern moves judged waypoint by waypoint with the exact change, each clear of land."""
    value, S, grad = state.evaluate(route)
    step = np.full(state.n, 0.05 * spacing)
    turns = TURNS
    interior = np.zeros(state.n, bool)
    interior[1:-1] = True
    for _ in range(passes):
        for parity in (0, 1):
            movers = interior & (np.arange(state.n) % 2 == parity)
            heading = np.arctan2(-grad[:, 1], -grad[:, 0])[None, :] + turns[:, None]
            shift = step[None, :, None] * np.stack([np.cos(heading), np.sin(heading)], -1)  # (T, n, 2)
            proposals = route[None] + shift / state.nm_per_unit[None]
            delta = state.deltas(route, proposals)
            trials = np.where(movers[None, :, None], proposals, route[None])
            bad_leg = state.blocked(trials)  # (T, n - 1)
            bad = np.zeros(delta.shape, bool)
            bad[:, :-1] |= bad_leg
            bad[:, 1:] |= bad_leg
            ok = movers[None] & ~bad & (delta < 0)
            best = np.argmin(np.where(ok, delta, np.inf), axis=0)
            moved = ok[best, np.arange(state.n)]
            if not moved.any():
                step[movers] *= 0.5
                continue
            trial = route.copy()
            trial[moved] = proposals[best[moved], np.flatnonzero(moved)]
            new_value, new_S, new_grad = state.evaluate(trial)
            if new_value < value and not state.blocked(trial).any():
                route, value, S, grad = trial, new_value, new_S, new_grad
                step[moved] *= 1.5
                step[movers & ~moved] *= 0.5
            else:
                step[movers] *= 0.5
        if np.max(step[interior]) < 1e-4:
            break
    return route, value, S


def tighten(
    problem,
    route,
    lbfgs_iterations: int = 10,
    pattern_passes: int = 20,
    rounds: int = 3,
    keep_loops: bool = True,
    speeds=None,
    time_price: float = 0.0,
    **options,
) -> np.ndarray:
    """``route`` polished against the exact coast (a feasible route stays feasible; start and end fixed).

    With ``keep_loops=False`` no leg may come to run against the local course
    (``straightening.backtracking_mask``) that did not at the start.
    ``speeds[(n - 1,)]``: each leg's speed, kept (the waypoints move, the
    legs keep their count); ``time_price``: see :func:`_objective`.
    ``options`` are ``alpha``, ``departure_offset``, ``member_weights``,
    ``arrival_hours`` as in ``Problem.cost_params``.
    """
    route = np.asarray(route, dtype=np.float64)
    if route.shape[0] < 3:
        return route
    state = _Route(problem, route, options, keep_loops, speeds, time_price)
    if state.blocked(route).any():
        return route
    previous = math.inf
    for _ in range(rounds):
        route, _, _ = _lbfgs(state, route, lbfgs_iterations)
        route, value, _ = _pattern_search(state, route, pattern_passes, problem.spacing)
        if previous - value <= 1e-6 * abs(value):
            break
        previous = value
    return route
