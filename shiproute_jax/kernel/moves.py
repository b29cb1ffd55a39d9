"""Annealing moves for one chain: pure functions of ``(key, chain, ...)``.

Three kinds, each returning the new chain and how many proposals it accepted:

- ``sweep_move``: the paper's waypoint shift, proposed for every interior
  waypoint of one parity at once (red-black). Each shift is judged on its own
  with arrival times frozen plus a first-order time correction, accepted
  independently, and the route is then re-evaluated exactly. Directions are
  random, or along +-z (the paper's theorem) with probability
  ``guided_fraction``.
- ``single_move``: the paper's move verbatim: one random waypoint, exact cost.
- ``bump_move``: a smooth Gaussian bump of many waypoints, for large-scale
  changes that single shifts reach only slowly.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .cost import CostModel, CostParams, RouteEvaluation, arrival_times, combine_members, evaluate_route, price_legs
from .field import Field
from .land import LandRaster, legs_shortfall, route_leg_shortfall


class Chain(NamedTuple):
    """One annealing chain: a padded route, its exact evaluation and energy."""

    points: jax.Array  # (n, 2)
    count: jax.Array  # () int
    evaluation: RouteEvaluation
    leg_shortfall: jax.Array  # (n-1,) nm of missing provable clearance from land per leg
    energy: jax.Array  # () exact S plus the land penalty, +inf outside the field or with a leg too long
    feasible: jax.Array  # () bool: finite energy (land is penalised, not excluded)


class Context(NamedTuple):
    """What every move needs besides the chain (per-group parameters, shared field and land)."""

    params: CostParams
    field: Field
    land: LandRaster


def _sphere(model: CostModel) -> bool:
    return model.geometry.name == "sphere"


def make_chain(
    points,
    count,
    context: Context,
    model: CostModel,
    has_land: bool,
    max_leg=None,
    leg_shortfall=None,
    guess_arrival=None,
    guess_sweeps: int = 0,
) -> Chain:
    """Evaluate a route exactly (``leg_shortfall`` may be given when already known).

    ``guess_arrival``, ``guess_sweeps``: guessed arrival times (those of the
    chain a move starts from, or a prediction of the move's), which let a
    sea-dependent speed be priced in one pass (``evaluate_route``).

    Legs longer than ``max_leg`` nm (the paper's split limit) make it
    infeasible. Best routes are tracked by this penalised energy: a coast the
    raster cannot resolve (a port in a narrow gulf) must not freeze the
    record; land is validated exactly with shapely before anything is reported.
    """
    evaluation = evaluate_route(points, count, context.params, context.field, model, guess_arrival, guess_sweeps)
    if leg_shortfall is None:
        if has_land:
            leg_shortfall = route_leg_shortfall(points, count, context.land, _sphere(model))
        else:
            leg_shortfall = jnp.zeros_like(evaluation.lengths)
    penalty = context.params.land_weight * jnp.sum(leg_shortfall) if has_land else 0.0
    energy = jnp.where(evaluation.inside & evaluation.headway, evaluation.S + penalty, jnp.inf)
    if max_leg is not None:
        energy = jnp.where(jnp.max(evaluation.lengths) <= max_leg, energy, jnp.inf)
    return Chain(points, count, evaluation, leg_shortfall, energy, jnp.isfinite(energy))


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


def _delta(new_energy, old_energy):
    # An infeasible chain accepts any feasible proposal.
    return jnp.where(
        jnp.isfinite(old_energy), new_energy - old_energy, jnp.where(jnp.isfinite(new_energy), -jnp.inf, jnp.inf)
    )


def _interior(count, capacity):
    index = jnp.arange(capacity)
    return (index > 0) & (index < count - 1)


def _directions(u_phi, u_guided, u_sign, z, guided_fraction):
    """Random directions, or +-z with probability ``guided_fraction``, from uniform draws.

    ``z[(..., 2)]`` is the response vector where each direction is drawn.
    """
    random_phi = 2 * jnp.pi * u_phi
    guided_phi = jnp.arctan2(z[..., 1], z[..., 0]) + jnp.where(u_sign < 0.5, 0.0, jnp.pi)
    return jnp.where(u_guided < guided_fraction, guided_phi, random_phi)


def _waypoint_z(evaluation):
    """``(n, 2)`` response vector at every waypoint (the last repeats; an ensemble: the members' mean)."""
    z = evaluation.z[:, 0]  # each leg's first piece starts at its waypoint
    z = z if z.ndim == 2 else z.mean(axis=1)
    return jnp.concatenate([z, z[-1:]], axis=0)


def _around(values, capacity):
    """Per waypoint ``k``: the value of leg ``k - 1`` and of leg ``k`` (zero beyond the route's ends)."""
    zero = jnp.zeros_like(values[:1])
    return jnp.concatenate([zero, values]), jnp.concatenate([values, zero])


class ShiftDeltas(NamedTuple):
    """Per waypoint ``k`` (``(n,)``), what moving it alone to its proposal would do."""

    delta: jax.Array  # energy change; inf where the move leaves the field or stretches a leg too far
    shortfall_in: jax.Array  # land shortfall of the new leg k-1
    shortfall_out: jax.Array  # land shortfall of the new leg k
    hours_in: jax.Array  # hours of the new leg k-1 (from its unchanged departure)
    hours_out: jax.Array  # hours of the new leg k (from the new leg k-1's arrival)


def _later_sensitivity(rate, carry):
    """``G[j] = d(cost of legs >= j)/d(departure of leg j)``, by ``G[j] = rate[j] + carry[j] G[j + 1]``.

    ``carry[j] = 1 + d(hours of leg j)/d(its departure)``: a leg that departs
    later may also arrive later by more (or less) than the delay, and every
    leg after it inherits that. Where speed does not depend on time,
    ``carry = 1`` and ``G`` is the plain sum of the later rates. An
    associative scan, so the depth is logarithmic in the legs.
    """

    def compose(after, here):
        # ``here`` = (a, b) of leg j, ``after`` = the composed map of legs > j
        return here[0] + here[1] * after[0], here[1] * after[1]

    later, _ = jax.lax.associative_scan(compose, (rate, jnp.broadcast_to(carry, rate.shape)), reverse=True, axis=0)
    return later


def shift_deltas(
    chain: Chain, proposal, context: Context, model: CostModel, has_land: bool, max_leg=None, min_leg=None
) -> ShiftDeltas:
    """Energy change of moving each waypoint ``k`` alone to ``proposal[k]``.

    The two legs at ``k`` are priced anew (every piece), leg ``k - 1`` from
    its unchanged departure time and leg ``k`` from its new one; later legs
    keep their samples but depart at shifted times, which a first-order
    correction accounts for in a time-varying field. For an ensemble the
    members' changes combine as the cost does (mean or worst), so in a steady
    field the change is exact.
    """
    points, ev = chain.points, chain.evaluation
    capacity = points.shape[0]
    params = context.params
    index = jnp.arange(capacity)
    before = points[jnp.maximum(index - 1, 0)]
    after = points[jnp.minimum(index + 1, capacity - 1)]
    # No time rates: the later legs' sensitivity comes from the chain's own.
    departure_in = ev.arrival_hours[jnp.maximum(index - 1, 0)]
    leg_in = price_legs(before, proposal, departure_in, params, context.field, model, with_rates=False)
    leg_out = price_legs(proposal, after, departure_in + leg_in.hours, params, context.field, model, with_rates=False)
    alpha = params.alpha
    ensemble = model.layout.members > 1
    member = (lambda a: a[:, None]) if ensemble else (lambda a: a)
    old_hours_in, old_hours_out = _around(ev.leg_hours, capacity)
    old_comfort_in, old_comfort_out = _around(ev.member_leg_comfort if ensemble else ev.leg_comfort, capacity)
    new_cost = member(alpha * (leg_in.hours + leg_out.hours)) + (1 - alpha) * (leg_in.comfort + leg_out.comfort)
    old_cost = member(alpha * (old_hours_in + old_hours_out)) + (1 - alpha) * (old_comfort_in + old_comfort_out)
    shift = leg_in.hours + leg_out.hours - old_hours_in - old_hours_out
    if model.layout.steady and model.time_independent_speed:
        time_correction = 0.0
    else:
        # d(later legs' cost)/d(their departure): comfort, and hours where speed depends on the sea.
        rate = (1 - alpha) * ev.leg_time_rate + member(alpha * ev.leg_hours_rate)
        later = _later_sensitivity(rate, member(1.0 + ev.leg_hours_rate))  # later[j]: legs >= j
        after_k = jnp.concatenate([later[1:], jnp.zeros((2,) + later.shape[1:], later.dtype)])  # legs > k
        time_correction = member(shift) * after_k
    delta = new_cost - old_cost + time_correction
    if ensemble:
        weights = params.member_weights
        delta = combine_members(ev.member_S + delta, weights, model.ensemble) - combine_members(
            ev.member_S, weights, model.ensemble
        )
    inside = leg_in.inside & leg_out.inside & leg_in.headway & leg_out.headway
    if max_leg is not None:
        inside = inside & (leg_in.length <= max_leg) & (leg_out.length <= max_leg)
    if min_leg is not None:
        old_length_in, old_length_out = _around(ev.lengths, capacity)
        inside = inside & ((leg_in.length >= min_leg) | (leg_in.length >= old_length_in))
        inside = inside & ((leg_out.length >= min_leg) | (leg_out.length >= old_length_out))
    zero = jnp.zeros_like(delta)
    short_in = short_out = zero
    if has_land:
        sphere = _sphere(model)
        short_in = legs_shortfall(before, proposal, context.land, sphere)
        short_out = legs_shortfall(proposal, after, context.land, sphere)
        old_in, old_out = _around(chain.leg_shortfall, capacity)
        delta = delta + params.land_weight * (short_in + short_out - old_in - old_out)
    return ShiftDeltas(jnp.where(inside, delta, jnp.inf), short_in, short_out, leg_in.hours, leg_out.hours)


def _owned_legs(accept, old, new_in, new_out):
    """Per leg ``(n-1,)``: ``new_in``/``new_out`` of the accepted waypoint at its end/start, else ``old``."""
    return jnp.where(accept[:-1], new_out[:-1], jnp.where(accept[1:], new_in[1:], old))


def _select(keep, new: Chain, old: Chain) -> Chain:
    return jax.tree_util.tree_map(lambda a, b: jnp.where(keep, a, b), new, old)


def predict_arrivals(old: RouteEvaluation, proposal_points, model: CostModel):
    """Arrival times of a whole-route proposal if every leg kept its speed: its hours scaled by its new length.

    A move shifts waypoints by a fraction of a leg, so each leg's speed barely
    changes; the prediction's error is of the order of the change of speed
    times the change of length, and the Newton step of ``evaluate_route``
    leaves an error of second order in that.
    """
    new_length, _ = model.geometry.segment(proposal_points[:-1], proposal_points[1:])
    scale = jnp.where(old.lengths > 0, new_length / jnp.where(old.lengths > 0, old.lengths, 1.0), 1.0)
    return arrival_times(old.leg_hours * scale)


def _route_test(u, proposal_points, movable, chain: Chain, temperature, context, model, has_land, max_leg):
    """Metropolis on the exact energy of a whole-route proposal: the chain after, accepted, proposed (0 or 1).

    The proposal is priced once, at the timetable :func:`predict_arrivals`
    predicts, then corrected by a Newton step (``evaluate_route``).
    """
    proposal = make_chain(
        proposal_points,
        chain.count,
        context,
        model,
        has_land,
        max_leg,
        guess_arrival=predict_arrivals(chain.evaluation, proposal_points, model),
    )
    accept = movable & metropolis(u, _delta(proposal.energy, chain.energy), temperature)
    return _select(accept, proposal, chain), accept.astype(jnp.int32), movable.astype(jnp.int32)


class Shift(NamedTuple):
    """The numbers of a waypoint shift at one chain's level: Metropolis temperature, step (nm), share along +-z."""

    temperature: jax.Array
    step_nm: jax.Array
    guided_fraction: jax.Array


def sweep_move(
    key,
    chain: Chain,
    parity,
    shift: Shift,
    context: Context,
    model: CostModel,
    has_land: bool,
    max_leg=None,
    min_leg=None,
):
    """Red-black waypoint shifts for all interior waypoints ``k % 2 == parity``."""
    temperature, step_nm, guided_fraction = shift
    points, ev = chain.points, chain.evaluation
    capacity = points.shape[0]
    joint_test = model.layout.members > 1 and model.ensemble == "worst"
    u = uniform_draws(key, (6 if joint_test else 5, capacity))
    phi = _directions(u[0], u[1], u[2], _waypoint_z(ev), guided_fraction)
    distance = step_nm * normal_from_uniform(u[3])
    proposal = model.geometry.displace(points, distance, phi)

    movable = _interior(chain.count, capacity) & (jnp.arange(capacity) % 2 == parity)
    deltas = shift_deltas(chain, proposal, context, model, has_land, max_leg, min_leg)
    delta = deltas.delta
    accept = movable & metropolis(u[4], delta, temperature)
    new_points = jnp.where(accept[:, None], proposal, points)
    # Waypoints of one parity share no leg, so each accepted shift owns the
    # two legs around it: their land shortfalls are known exactly, and their
    # hours (at frozen departures) predict the new timetable.
    shortfall = _owned_legs(accept, chain.leg_shortfall, deltas.shortfall_in, deltas.shortfall_out)
    predicted = arrival_times(_owned_legs(accept, ev.leg_hours, deltas.hours_in, deltas.hours_out))
    new_chain = make_chain(new_points, chain.count, context, model, has_land, max_leg, shortfall, predicted)
    if joint_test:
        # The worst case is not a sum over legs: shifts judged one by one can
        # together raise another member above the current worst. A second,
        # delayed-acceptance stage (Christen & Fox 2005) tests the joint move
        # on the exact change less the sum of the accepted one-by-one changes
        # (which is zero for an additive cost, so it never fires there).
        surrogate = jnp.sum(jnp.where(accept, delta, 0.0))
        joint = _delta(new_chain.energy, chain.energy) - surrogate
        keep = (joint == -jnp.inf) | metropolis(u[5, 0], joint, temperature)
        new_chain = _select(keep, new_chain, chain)
        accept = accept & keep
    return new_chain, jnp.sum(accept), jnp.sum(movable)


def single_move(key, chain: Chain, shift: Shift, context: Context, model: CostModel, has_land: bool, max_leg=None):
    """The paper's move: one random interior waypoint, shifted, exact Metropolis test."""
    temperature, step_nm, guided_fraction = shift
    u = uniform_draws(key, (6,))
    interior_count = jnp.maximum(chain.count - 2, 1)
    k = jnp.minimum(1 + jnp.floor(u[0] * interior_count).astype(jnp.int32), interior_count)
    phi = _directions(u[1], u[2], u[3], _waypoint_z(chain.evaluation)[k], guided_fraction)
    distance = step_nm * normal_from_uniform(u[4])
    moved = model.geometry.displace(chain.points[k], distance, phi)
    proposal_points = chain.points.at[k].set(moved)
    return _route_test(u[5], proposal_points, chain.count > 2, chain, temperature, context, model, has_land, max_leg)


def bump_move(
    key,
    chain: Chain,
    temperature,
    bump_nm,
    probability,
    context: Context,
    model: CostModel,
    has_land: bool,
    max_leg=None,
):
    """Shift a Gaussian-shaped run of waypoints together (width 1 .. count/2 waypoints).

    The move is tried with ``probability`` (the optimiser's ``bump_fraction``).
    """
    capacity = chain.points.shape[0]
    u = uniform_draws(key, (6,))
    interior_count = jnp.maximum(chain.count - 2, 1).astype(jnp.float32)
    centre = 1.0 + u[0] * interior_count
    width = jnp.exp(u[1] * jnp.log(jnp.maximum(interior_count / 2, 1.0)))
    amplitude = bump_nm * normal_from_uniform(u[2])
    phi = 2 * jnp.pi * u[3]
    index = jnp.arange(capacity)
    profile = jnp.exp(-0.5 * ((index - centre) / width) ** 2) * _interior(chain.count, capacity)
    proposal_points = model.geometry.displace(chain.points, amplitude * profile, jnp.full((capacity,), phi))
    proposal_points = jnp.where(_interior(chain.count, capacity)[:, None], proposal_points, chain.points)
    movable = (chain.count > 2) & (u[5] < probability)
    return _route_test(u[4], proposal_points, movable, chain, temperature, context, model, has_land, max_leg)
