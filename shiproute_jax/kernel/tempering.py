"""Parallel tempering of many annealing chains in one compiled kernel.

The batch is ``G`` groups of ``K`` temperature levels: a group is one
*problem* (an initial route with its cost parameters: a bypass family, an
alpha, a departure, ...) times one independent replica. Each round scans
``steps_per_round`` steps of local exploration (waypoint sweeps or the
paper's single moves, plus smooth bumps) followed by a non-reversible
deterministic even/odd (DEO) swap between neighbouring temperatures.
Swaps exchange temperature *indices*, not routes (as in Pigeons.jl).

Between rounds, on the host, ``ladder.adapt`` re-spaces the ladder and tunes
the step sizes (``kernel/ladder.py``). Every number that changes between
rounds is an array: nothing recompiles.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .cost import CostModel
from .moves import Chain, Context, Shift, SpeedStep, bump_move, make_chain, single_move, speed_move, sweep_move
from .route import adapt_waypoints


@dataclass(frozen=True)
class TemperingConfig:
    """Static loop-length and move choices of the compiled round (hashable).

    Derived from the optimiser's settings by ``annealing.tempering_config``; shapes (problems, levels,
    waypoints) come from the arrays.
    """

    steps_per_round: int = 40
    move: str = "sweep"
    single_moves_per_step: int = 8
    bumps_per_step: int = 1
    speed_moves_per_step: int = 0  # speed bumps per step (free speeds only) ...
    speed_every: int = 2  # ... on every second step: a speed move prices a whole route, as a bump does


class Schedule(NamedTuple):
    """Per-round dynamic knobs, indexed ``[group, level]`` (level 0 is coldest)."""

    temperature: jax.Array  # (G, K)
    step_nm: jax.Array  # (G, K)
    bump_nm: jax.Array  # (G, K)
    guided_fraction: jax.Array  # ()
    bump_fraction: jax.Array  # ()
    max_leg_nm: jax.Array  # () the paper's split limit 2 L_d; longer legs are refused
    min_leg_nm: jax.Array = 0.0  # () the merge limit L_d / 2 in the refinement: sweeps never shorten a leg below it
    active: jax.Array | None = None  # (G,) bool: groups still drawing work (None: all; a frozen group stands still)
    speed_step: jax.Array | None = None  # (G, K) log-speed scale of the speed move (free speeds only)
    speed_fraction: jax.Array | float = 1.0  # () probability that a step tries its speed moves


class TemperingState(NamedTuple):
    chains: Chain  # leading (G, K)
    chain_keys: jax.Array  # (G, K) PRNG keys, one stream per chain slot
    group_keys: jax.Array  # (G,) PRNG keys for the swaps of each group
    level: jax.Array  # (G, K) temperature level held by each chain slot
    best_points: jax.Array  # (G, K, n, 2)
    best_count: jax.Array  # (G, K)
    best_speeds: jax.Array  # (G, K, n) the legs' speeds of the best route
    best_energy: jax.Array  # (G, K)
    best_S: jax.Array  # (G, K) the cost S of the best route (without the land penalty)
    best_clear: jax.Array  # (G, K) bool: that route is provably clear of land
    last_extreme: jax.Array  # (G, K) -1 none, 0 coldest, 1 hottest last visited
    round_trips: jax.Array  # (G, K)


class RoundStats(NamedTuple):
    """Counts accumulated over one round, per level ``(G, K)`` or level pair ``(G, K-1)``."""

    move_accepted: jax.Array
    move_proposed: jax.Array
    bump_accepted: jax.Array
    bump_proposed: jax.Array
    swap_rejection: jax.Array
    swap_attempts: jax.Array
    proposals: jax.Array  # () waypoint proposals made (all chains)
    evaluations: jax.Array  # () exact route evaluations made (all chains)
    speed_accepted: jax.Array | float = 0.0  # (G, K) speed moves (zero without free speeds)
    speed_proposed: jax.Array | float = 0.0


def _zeros_stats(G, K):
    f = jnp.zeros((G, K), jnp.float32)
    p = jnp.zeros((G, K - 1), jnp.float32)
    return RoundStats(f, f, f, f, p, p, jnp.zeros((), jnp.float32), jnp.zeros((), jnp.float32), f, f)


def _per_level(level, values, K):
    return jax.vmap(lambda lv, v: jnp.zeros((K,), jnp.float32).at[lv].add(v.astype(jnp.float32)))(level, values)


CONTEXT_AXES = (Context(params=0, field=None, land=None), Context(params=None, field=None, land=None))


def _over_chains(fn):
    """vmap ``fn(key, chain, temperature, knob, context)`` over groups, then levels."""
    inner = jax.vmap(fn, in_axes=(0, 0, 0, 0, CONTEXT_AXES[1]))
    return jax.vmap(inner, in_axes=(0, 0, 0, 0, CONTEXT_AXES[0]))


def swap_group(key, energy, level, temperature, parity):
    """One DEO swap round for one group: levels ``l, l+1`` with ``l % 2 == parity``.

    Returns the new level of each chain slot, the rejection probability of
    each attempted pair (0 where not attempted) and the attempt mask.
    """
    K = energy.shape[0]
    chain_at = jnp.zeros((K,), jnp.int32).at[level].set(jnp.arange(K, dtype=jnp.int32))
    energy_at = energy[chain_at]
    beta = 1.0 / temperature
    log_ratio = (beta[:-1] - beta[1:]) * (energy_at[:-1] - energy_at[1:])
    log_ratio = jnp.nan_to_num(log_ratio, nan=-jnp.inf, posinf=jnp.inf, neginf=-jnp.inf)
    attempt = (jnp.arange(K - 1) % 2) == parity
    log_u = jnp.log(jnp.maximum(jax.random.uniform(key, (K - 1,)), 1e-38))
    accept = attempt & (log_u < log_ratio)
    rejection = jnp.where(attempt, 1.0 - jnp.exp(jnp.minimum(log_ratio, 0.0)), 0.0)
    up = jnp.concatenate([accept, jnp.zeros((1,), bool)])
    down = jnp.concatenate([jnp.zeros((1,), bool), accept])
    source = jnp.arange(K) + up.astype(jnp.int32) - down.astype(jnp.int32)
    new_chain_at = chain_at[source]
    new_level = jnp.zeros((K,), jnp.int32).at[new_chain_at].set(jnp.arange(K, dtype=jnp.int32))
    return new_level, rejection, attempt.astype(jnp.float32)


def _update_trips(level, last_extreme, trips, K):
    at_cold = level == 0
    at_hot = level == K - 1
    trips = trips + (at_cold & (last_extreme == 1)).astype(jnp.int32)
    last_extreme = jnp.where(at_cold, 0, jnp.where(at_hot & (last_extreme == 0), 1, last_extreme))
    return last_extreme, trips


def _sweep(key, chain, temperature, step_nm, context, index, guided, max_leg, min_leg, model, has_land):
    return sweep_move(
        key, chain, index % 2, Shift(temperature, step_nm, guided), context, model, has_land, max_leg, min_leg
    )


def _single(key, chain, temperature, step_nm, context, index, guided, max_leg, model, has_land):
    del index
    return single_move(key, chain, Shift(temperature, step_nm, guided), context, model, has_land, max_leg)


def _bump(key, chain, temperature, bump_nm, context, index, probability, max_leg, model, has_land):
    del index
    return bump_move(key, chain, temperature, bump_nm, probability, context, model, has_land, max_leg)


def _speed(key, chain, temperature, log_step, context, index, probability, max_leg, model, has_land):
    del index
    return speed_move(key, chain, SpeedStep(temperature, log_step, probability), context, model, has_land, max_leg)


def _take_level(table, level):
    return jnp.take_along_axis(table, level, axis=1)


def _step(
    carry, inputs, schedule: Schedule, context: Context, config: TemperingConfig, model: CostModel, has_land: bool
):
    state, stats = carry
    step_index = inputs
    G, K = state.level.shape
    # Each chain and each group draws from its own stream, so a problem's
    # result does not depend on what else shares the batch.
    n_local = 2 if config.move == "sweep" else config.single_moves_per_step
    n_keys = 1 + n_local + config.bumps_per_step + config.speed_moves_per_step
    chain_keys = jax.vmap(jax.vmap(lambda k: jax.random.split(k, n_keys)))(state.chain_keys)
    group_keys = jax.vmap(lambda k: jax.random.split(k, 2))(state.group_keys)
    chains, counts = _explore(chain_keys, state, schedule, context, config, model, has_land, step_index)
    level, rejection, attempts = jax.vmap(swap_group, in_axes=(0, 0, 0, 0, None))(
        group_keys[:, 1], chains.energy, state.level, schedule.temperature, step_index % 2
    )
    active = schedule.active
    if active is not None:
        # A frozen problem keeps its chains and levels, and its proposals do not count.
        chains = jax.tree_util.tree_map(lambda new, old: _where_groups(active, new, old), chains, state.chains)
        level = jnp.where(active[:, None], level, state.level)
        counts = [c * active[:, None] for c in counts]
        rejection, attempts = rejection * active[:, None], attempts * active[:, None]
    last_extreme, trips = _update_trips(level, state.last_extreme, state.round_trips, K)
    state = _record_best(
        state._replace(
            chain_keys=chain_keys[:, :, 0],
            group_keys=group_keys[:, 0],
            level=level,
            last_extreme=last_extreme,
            round_trips=trips,
        ),
        chains,
    )
    groups = G if active is None else jnp.sum(active)
    speed_moves = jnp.where(step_index % config.speed_every == 0, config.speed_moves_per_step, 0)
    evaluations = groups * K * (n_local + config.bumps_per_step + speed_moves)
    return (state, _accumulate(stats, state.level, counts, rejection, attempts, evaluations, K)), None


def _where_groups(active, new, old):
    """``new`` in the groups that are ``active[(G,)]``, ``old`` elsewhere (any trailing shape)."""
    return jnp.where(active.reshape(active.shape + (1,) * (new.ndim - 1)), new, old)


def _explore(chain_keys, state: TemperingState, schedule: Schedule, context, config, model, has_land, step_index):
    """The step's local moves on every chain: ``(chains, [accepted, proposed, bump ..., speed ...])``."""
    chains = state.chains
    temperature = _take_level(schedule.temperature, state.level)
    step_nm = _take_level(schedule.step_nm, state.level)
    bump_nm = _take_level(schedule.bump_nm, state.level)
    G, K = state.level.shape
    n_local = 2 if config.move == "sweep" else config.single_moves_per_step

    def repeat(move, knob, first_key, times, chains):
        """Apply ``move`` ``times`` times (a loop, so it compiles once)."""

        def body(i, carry):
            chains, acc, prop = carry
            chains, a, p = _over_chains(functools.partial(move, index=i))(
                chain_keys[:, :, first_key + i], chains, temperature, knob, context
            )
            return chains, acc + a, prop + p

        zeros = jnp.zeros((G, K), jnp.int32)
        return jax.lax.fori_loop(0, times, body, (chains, zeros, zeros))

    common = dict(max_leg=schedule.max_leg_nm, model=model, has_land=has_land)
    if config.move == "sweep":
        local = functools.partial(_sweep, guided=schedule.guided_fraction, min_leg=schedule.min_leg_nm, **common)
    else:
        local = functools.partial(_single, guided=schedule.guided_fraction, **common)
    chains, accepted, proposed = repeat(local, step_nm, 1, n_local, chains)
    bump = functools.partial(_bump, probability=schedule.bump_fraction, **common)
    chains, bump_acc, bump_prop = repeat(bump, bump_nm, 1 + n_local, config.bumps_per_step, chains)
    counts = [accepted, proposed, bump_acc, bump_prop]
    if config.speed_moves_per_step:
        speed = functools.partial(_speed, probability=schedule.speed_fraction, **common)
        log_step = _take_level(schedule.speed_step, state.level)
        first = 1 + n_local + config.bumps_per_step

        def speeds(chains):
            return repeat(speed, log_step, first, config.speed_moves_per_step, chains)

        def rest(chains):
            zeros = jnp.zeros((G, K), jnp.int32)
            return chains, zeros, zeros

        # The step index is one for the whole batch, so only the branch taken runs.
        chains, speed_acc, speed_prop = jax.lax.cond(step_index % config.speed_every == 0, speeds, rest, chains)
        counts += [speed_acc, speed_prop]
    return chains, counts


def _accumulate(stats: RoundStats, level, counts, rejection, attempts, evaluations, K) -> RoundStats:
    """``stats`` plus one step's counts, per level held after the swap."""
    accepted, proposed, bump_acc, bump_prop = counts[:4]
    speed_acc, speed_prop = counts[4:] if len(counts) > 4 else (None, None)
    return RoundStats(
        move_accepted=stats.move_accepted + _per_level(level, accepted, K),
        move_proposed=stats.move_proposed + _per_level(level, proposed, K),
        bump_accepted=stats.bump_accepted + _per_level(level, bump_acc, K),
        bump_proposed=stats.bump_proposed + _per_level(level, bump_prop, K),
        swap_rejection=stats.swap_rejection + rejection,
        swap_attempts=stats.swap_attempts + attempts,
        proposals=stats.proposals + jnp.sum(proposed).astype(jnp.float32),
        evaluations=stats.evaluations + jnp.asarray(evaluations, jnp.float32),
        speed_accepted=stats.speed_accepted + (0.0 if speed_acc is None else _per_level(level, speed_acc, K)),
        speed_proposed=stats.speed_proposed + (0.0 if speed_prop is None else _per_level(level, speed_prop, K)),
    )


def _record_best(state: TemperingState, chains: Chain) -> TemperingState:
    """``state`` holding ``chains``, each slot's best route updated where a chain beats it."""
    better = chains.feasible & (chains.energy < state.best_energy)
    clear = jnp.sum(chains.leg_shortfall, axis=-1) == 0
    return state._replace(
        chains=chains,
        best_points=jnp.where(better[..., None, None], chains.points, state.best_points),
        best_count=jnp.where(better, chains.count, state.best_count),
        best_speeds=jnp.where(better[..., None], chains.speeds, state.best_speeds),
        best_energy=jnp.where(better, chains.energy, state.best_energy),
        best_S=jnp.where(better, chains.evaluation.S, state.best_S),
        best_clear=jnp.where(better, clear, state.best_clear),
    )


@functools.partial(jax.jit, static_argnames=("config", "model", "has_land"))
def tempering_round(
    state: TemperingState,
    schedule: Schedule,
    context: Context,
    config: TemperingConfig,
    model: CostModel,
    has_land: bool,
):
    """One round: ``steps_per_round`` exploration steps, each followed by a DEO swap.

    Args:
      state: batch state with leading ``(G, K)``.
      schedule: temperatures, step sizes (indexed by level) and move knobs.
      context: ``params`` with leading ``(G,)``; shared field and land raster.

    Returns:
      ``(state, stats)``.
    """
    G, K = state.level.shape
    steps = jnp.arange(config.steps_per_round)
    body = functools.partial(_step, schedule=schedule, context=context, config=config, model=model, has_land=has_land)
    (state, stats), _ = jax.lax.scan(body, (state, _zeros_stats(G, K)), steps)
    return state, stats


@functools.partial(jax.jit, static_argnames=("model", "has_land"))
def build_chains(points, count, spacing, context: Context, model: CostModel, has_land: bool, speeds=None) -> Chain:
    """Chains for ``points[(G, K, n, 2)]`` after the paper's split/merge rule, evaluated exactly.

    ``speeds[(G, K, n)]``: each leg's speed through the water, following its
    waypoints through the rule (None: every leg at its group's ``params.speed``).
    One compiled function serves both the initial routes (already at spacing,
    so the rule leaves them be) and the periodic re-adaptation.
    """

    def one(points, count, speeds, ctx):
        if speeds is None:
            speeds = jnp.broadcast_to(jnp.asarray(ctx.params.speed, points.dtype), points.shape[:1])
        points, count, speeds = adapt_waypoints(points, count, spacing, model.geometry, speeds)
        return make_chain(points, count, ctx, model, has_land, speeds=speeds)

    speed_axis = None if speeds is None else 0
    make = jax.vmap(
        jax.vmap(one, in_axes=(0, 0, speed_axis, CONTEXT_AXES[1])), in_axes=(0, 0, speed_axis, CONTEXT_AXES[0])
    )
    return make(points, count, speeds, context)


@jax.jit
def init_state(group_keys, chains: Chain) -> TemperingState:
    """The batch state for ``chains`` (leading ``(G, K)``), chain ``k`` at level ``k``.

    ``group_keys[(G,)]`` seeds each group; its chains' streams derive from it.
    """
    G, K = chains.count.shape
    level = jnp.broadcast_to(jnp.arange(K, dtype=jnp.int32), (G, K))
    split = jax.vmap(lambda k: jax.random.split(k, K + 1))(group_keys)
    state = TemperingState(
        chains=chains,
        chain_keys=split[:, 1:],
        group_keys=split[:, 0],
        level=level,
        best_points=chains.points,
        best_count=chains.count,
        best_speeds=chains.speeds,
        best_energy=jnp.full((G, K), jnp.inf, chains.energy.dtype),
        best_S=jnp.full((G, K), jnp.inf, chains.energy.dtype),
        best_clear=jnp.zeros((G, K), bool),
        last_extreme=jnp.where(level == 0, 0, -1),
        round_trips=jnp.zeros((G, K), jnp.int32),
    )
    return _record_best(state, chains)


@jax.jit
def replace_chains(state: TemperingState, chains: Chain) -> TemperingState:
    """Swap in re-adapted chains, keeping each slot's best route so far."""
    return _record_best(state, chains)
