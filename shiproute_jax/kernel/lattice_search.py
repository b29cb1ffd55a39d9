"""Time-dependent shortest paths on a lattice of open-water nodes, in pure JAX.

The global search that seeds the annealer (docs/algorithm.md, seeding): a
Dijkstra search over a padded adjacency table whose edge costs are the route
cost itself, priced as ``Q`` pieces (``cost.price_legs``) at the time the
ship reaches the edge's first node. Each node keeps one label (cost, arrival
time), as in VISIR-2 and the usual time-dependent label-setting searches.

The loop is a ``lax.while_loop`` that settles one node per iteration (an
``argmin`` over the unsettled labels), so one compiled program serves every
lattice of the same size and runs unchanged on a GPU.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .cost import CostModel, CostParams, LegGeometry, combine_members, leg_geometry, price_pieces
from .field import Field


class SearchLabels(NamedTuple):
    """Per node: the best cost found from the source, the arrival time there, and the previous node."""

    cost: jax.Array  # (N,) inf where unreachable
    hours: jax.Array  # (N,) hours since departure
    parent: jax.Array  # (N,) int32, -1 at the source and where unreachable


@functools.partial(jax.jit, static_argnames=("model",))
def edge_geometry(points, neighbours, model: CostModel) -> LegGeometry:
    """The pieces of every edge ``(N, E)``: fixed by the lattice, so computed once."""
    tails = jnp.broadcast_to(points[:, None, :], neighbours.shape + (2,))
    heads = points[jnp.maximum(neighbours, 0)]
    return leg_geometry(tails, heads, model)


def edge_costs(edges: LegGeometry, neighbours, node, hours, params: CostParams, field: Field, model: CostModel):
    """Cost and hours of every edge out of ``node``, departing at ``hours`` (inf where there is no edge)."""
    heads = neighbours[node]
    legs = price_pieces(
        jax.tree_util.tree_map(lambda a: a[node], edges), jnp.broadcast_to(hours, heads.shape), params, field, model
    )
    comfort, energy = legs.comfort, legs.energy
    if model.layout.members > 1:
        # "worst" is not additive along a path; the search ranks by the expected cost.
        comfort = combine_members(comfort, params.member_weights, "mean")
        energy = None if energy is None else combine_members(energy, params.member_weights, "mean")
    cost = params.time_weight * legs.hours + params.comfort_weight * comfort
    if model.power:
        cost = cost + params.voyage.energy_weight * energy
    if model.limits:  # an edge into weather above a limit costs as the kernel charges it
        cost = cost + params.voyage.limit_weight * legs.limit_excess
    # Dijkstra needs non-negative edges; a negative leg (linear model) counts as free.
    cost = jnp.maximum(cost, 0.0)
    return jnp.where((heads >= 0) & legs.inside & legs.headway, cost, jnp.inf), legs.hours


def edge_costs_many(edges: LegGeometry, neighbours, nodes, hours, params: CostParams, field: Field, model: CostModel):
    """``edge_costs`` for several tail ``nodes[(B,)]`` at once: ``(B, E)`` costs and hours."""
    return jax.vmap(lambda node, h: edge_costs(edges, neighbours, node, h, params, field, model))(nodes, hours)


@functools.partial(jax.jit, static_argnames=("model", "batch"))
def lattice_search(
    edges: LegGeometry,
    neighbours,
    source,
    target,
    node_penalty,
    min_edge_cost,
    params: CostParams,
    field: Field,
    model: CostModel,
    batch: int = 32,
) -> SearchLabels:
    """Time-dependent Dijkstra from ``source`` until ``target`` is settled (or nothing is left).

    Each iteration settles up to ``batch`` nodes at once: every open node
    whose cost is within ``min_edge_cost`` (a lower bound of any edge's cost)
    of the cheapest open one. No edge can improve such a node any more, so
    this is Dijkstra's result in far fewer (and wider) iterations.

    Args:
      edges: the pieces of every edge (``edge_geometry``), leading ``(N, E)``.
      neighbours: ``(N, E)`` int32 head node of each edge, -1 for none.
      source, target: node indices.
      node_penalty: ``(N,)`` factor >= 0; edges out of node ``u`` cost
        ``1 + node_penalty[u]`` times more (to find diverse corridors).
      min_edge_cost: a lower bound of every edge's cost (0 is always safe).
      params, field, model: the route cost.
    """
    N = neighbours.shape[0]
    dtype = edges.length.dtype
    cost = jnp.full((N,), jnp.inf, dtype).at[source].set(0.0)
    hours = jnp.zeros((N,), dtype)
    parent = jnp.full((N,), -1, jnp.int32)
    settled = jnp.zeros((N,), bool)

    def keep_going(state):
        cost, _, _, settled = state
        return jnp.isfinite(jnp.min(_open_cost(cost, settled))) & ~settled[target]

    def settle(state):
        return _settle_batch(state, edges, neighbours, node_penalty, min_edge_cost, params, field, model, batch)

    cost, hours, parent, _ = jax.lax.while_loop(keep_going, settle, (cost, hours, parent, settled))
    return SearchLabels(cost, hours, parent)


def _open_cost(cost, settled):
    return jnp.where(settled, jnp.inf, cost)


def _settle_batch(state, edges, neighbours, node_penalty, min_edge_cost, params, field, model, batch: int):
    """One iteration of :func:`lattice_search`: settle up to ``batch`` nodes and relax the edges out of them.

    ``state`` is ``(cost, hours, parent, settled)``, each ``(N,)``.
    """
    cost, hours, parent, settled = state
    N = neighbours.shape[0]
    negative, nodes = jax.lax.top_k(-_open_cost(cost, settled), batch)
    take = jnp.isfinite(negative) & (-negative <= -negative[0] + min_edge_cost)
    settled = settled.at[jnp.where(take, nodes, N)].set(True, mode="drop")
    edge, edge_hours = edge_costs_many(edges, neighbours, nodes, hours[nodes], params, field, model)
    heads = neighbours[nodes]  # (B, E)
    head = jnp.maximum(heads, 0)
    candidate = cost[nodes][:, None] + edge * (1.0 + node_penalty[nodes])[:, None]
    usable = take[:, None] & (heads >= 0) & ~settled[head] & jnp.isfinite(candidate)
    slot = jnp.where(usable, heads, N).ravel()
    candidate = jnp.where(usable, candidate, jnp.inf).ravel()
    best = cost.at[slot].min(candidate, mode="drop")
    wins = usable.ravel() & (candidate < cost[head.ravel()]) & (candidate == best[jnp.minimum(slot, N - 1)])
    slot = jnp.where(wins, slot, N)
    hours = hours.at[slot].set((hours[nodes][:, None] + edge_hours).ravel(), mode="drop")
    parent = parent.at[slot].set(jnp.repeat(nodes, heads.shape[1]), mode="drop")
    return best, hours, parent, settled
