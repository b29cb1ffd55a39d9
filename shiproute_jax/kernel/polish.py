"""Gradient polish of annealed routes with optax L-BFGS.

Raw waypoint coordinates are ill-conditioned: sliding a waypoint along the
route changes almost nothing. The polish therefore moves each interior
waypoint only along its local normal (the perpendicular to the chord of its
two neighbours), starting from the annealed route, and minimises the exact
cost ``S``. A land penalty from the signed-distance raster keeps the polish
off the coast; the result is kept only if it is feasible and better.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import optax

from .acceptance import voyage_penalty
from .cost import CostModel, evaluate_route
from .land import legs_shortfall
from .moves import Context, make_chain


def normal_angles(points, count, geometry):
    """Angle (from east) of the local normal at each waypoint of a padded route."""
    capacity = points.shape[0]
    index = jnp.arange(capacity)
    before = points[jnp.maximum(index - 1, 0)]
    after = points[jnp.minimum(index + 1, capacity - 1)]
    _, tangent = geometry.segment(before, after)
    return jnp.arctan2(tangent[:, 0], -tangent[:, 1])


def _land_penalty(points, count, context: Context, scale, sphere: bool):
    """``scale`` times the summed squares of each leg's missing provable clearance (nm)."""
    shortfall = legs_shortfall(points[:-1], points[1:], context.land, sphere)
    real = jnp.arange(points.shape[0] - 1) < count - 1
    return scale * jnp.sum(jnp.where(real, jnp.square(shortfall), 0.0))


def polish_route(points, count, speeds, context: Context, model: CostModel, has_land: bool, steps: int, max_leg):
    """Minimise ``S`` over normal offsets of the interior waypoints of one route (its legs' ``speeds`` kept).

    Returns ``(points, chain)``: the polished route and its exact evaluation,
    or the original route if the polish did not improve a feasible cost.
    """
    capacity = points.shape[0]
    index = jnp.arange(capacity)
    interior = (index > 0) & (index < count - 1)
    phi = normal_angles(points, count, model.geometry)
    start = make_chain(points, count, context, model, has_land, max_leg, speeds=speeds)
    scale = jnp.abs(start.evaluation.S) + 1.0

    def route_of(offsets):
        moved = model.geometry.displace(points, offsets * interior, phi)
        return jnp.where(interior[:, None], moved, points)

    def objective(offsets):
        candidate = route_of(offsets)
        evaluation = evaluate_route(candidate, count, context.params, context.field, model, speeds=speeds)
        value = evaluation.S + scale * jnp.sum(jnp.square(jnp.maximum(evaluation.lengths - 0.98 * max_leg, 0.0)))
        if model.deadline or model.limits:
            value = value + voyage_penalty(evaluation.late_hours, evaluation.limit_excess, context.params, model)
        if has_land:
            value = value + _land_penalty(candidate, count, context, scale, model.geometry.name == "sphere")
        return value

    # Backtracking compiles in about two thirds of the time of the default
    # zoom line search and polished the test routes to the same cost. Its
    # trials evaluate the value only (store_grad=False): one backward pass
    # fewer in the program, about 0.8 s less to trace and compile, for one
    # extra forward evaluation per step.
    optimiser = optax.lbfgs(
        linesearch=optax.scale_by_backtracking_linesearch(max_backtracking_steps=12, store_grad=False)
    )
    value_and_grad = jax.value_and_grad(objective)

    def step(carry, _):
        offsets, opt_state = carry
        value, grad = value_and_grad(offsets)
        grad = jnp.where(jnp.isfinite(grad), grad, 0.0)
        updates, opt_state = optimiser.update(grad, opt_state, offsets, value=value, grad=grad, value_fn=objective)
        return (optax.apply_updates(offsets, updates), opt_state), value

    offsets = jnp.zeros((capacity,), points.dtype)
    (offsets, _), _ = jax.lax.scan(step, (offsets, optimiser.init(offsets)), None, length=steps)
    offsets = jnp.where(jnp.isfinite(offsets), offsets, 0.0)
    polished = make_chain(route_of(offsets), count, context, model, has_land, max_leg, speeds=speeds)
    improved = polished.feasible & (polished.energy < jnp.where(start.feasible, start.energy, jnp.inf))
    chain = jax.tree_util.tree_map(lambda new, old: jnp.where(improved, new, old), polished, start)
    return chain.points, chain


@functools.partial(jax.jit, static_argnames=("model", "has_land", "steps"))
def polish_routes(points, count, speeds, context: Context, model: CostModel, has_land: bool, steps: int, max_leg):
    """``polish_route`` for a batch: ``points[(P, n, 2)]``, ``speeds[(P, n)]``, ``context.params`` leading ``(P,)``."""
    batch_context = Context(params=0, field=None, land=None)
    polish = jax.vmap(
        lambda p, c, s, ctx: polish_route(p, c, s, ctx, model, has_land, steps, max_leg),
        in_axes=(0, 0, 0, batch_context),
    )
    return polish(points, count, speeds, context)
