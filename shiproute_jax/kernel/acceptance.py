"""Acceptance: the random numbers, the Metropolis test and the penalty charges every move shares.

The weights of the charges for land, lateness and weather limits are in
each problem's own cost scale; ``batch.start_state`` sets them per problem.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .cost_model import CostModel, CostParams

# The penalty weights, in each problem's own cost scale (set per problem on the host, batch.start_state):
LAND_WEIGHT = 10.0  # per nm of missing provable clearance from land, in cost scales per waypoint spacing
LATE_WEIGHT = 10.0  # per hour late, in cost scales per hour of the route
LIMIT_WEIGHT = 100.0  # per nm above a weather limit (times the relative excess), in cost scales per nm of the route


def voyage_penalty(late_hours, limit_excess, params: CostParams, model: CostModel):
    """The kernel's charge for arriving late and for sailing above a weather limit (0 without them).

    Both are penalised, not excluded, so that chains can cross a late or
    stormy stretch on their way to a better basin; the reported cost calls
    such a route infeasible. The weights are set per problem from its own
    cost scale, large enough that a feasible route always wins.
    """
    penalty = 0.0
    if model.deadline:
        penalty = penalty + params.voyage.late_weight * late_hours
    if model.limits:
        penalty = penalty + params.voyage.limit_weight * limit_excess
    return penalty


def uniform_draws(key, shape):
    """All the uniform numbers in [0, 1) a move needs, from one PRNG call.

    Each ``jax.random`` call site inlines its own copy of the threefry hash
    into the compiled program; drawing once and slicing keeps the kernel
    small, which is most of its compile time.
    """
    return jax.random.uniform(key, shape)


def normal_from_uniform(u):
    """Standard normal deviates from uniforms in [0, 1) (the inverse CDF, as ``jax.random.normal``)."""
    low = jnp.nextafter(jnp.asarray(-1.0, u.dtype), jnp.asarray(0.0, u.dtype))
    return jnp.sqrt(jnp.asarray(2.0, u.dtype)) * jax.lax.erf_inv(low + u * (1.0 - low))


def metropolis(u, delta, temperature):
    """Accept with probability ``min(1, exp(-delta / temperature))``; never a non-finite delta.

    ``u`` is a uniform draw in [0, 1) of the shape of ``delta``.
    """
    log_u = jnp.log(jnp.maximum(u, 1e-38))
    return jnp.isfinite(delta) & (log_u * temperature < -delta)
