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
- ``speed_move``: when each leg's speed is free, a smooth bump of the speeds
  of a run of legs (in log speed), alone or paired with an opposite bump
  elsewhere that keeps the voyage's time (so a ship due at a fixed hour can
  slow down in a seaway and make it up after).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .acceptance import metropolis, normal_from_uniform, uniform_draws, voyage_penalty
from .cost import CostModel, CostParams, RouteEvaluation, arrival_times, combine_members, evaluate_route, price_legs
from .field import Field
from .land import LandRaster, legs_shortfall, route_leg_shortfall


class Chain(NamedTuple):
    """One annealing chain: a padded route, its legs' speeds, its exact evaluation and energy."""

    points: jax.Array  # (n, 2)
    count: jax.Array  # () int
    speeds: jax.Array  # (n,) kn through the water of leg k in slot k (the last slot unused)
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
    speeds=None,
) -> Chain:
    """Evaluate a route exactly (``leg_shortfall`` may be given when already known).

    ``speeds[(n,)]``: each leg's speed through the water (None: ``params.speed`` for all).
    ``guess_arrival``, ``guess_sweeps``: guessed arrival times (those of the
    chain a move starts from, or a prediction of the move's), which let a
    sea-dependent speed be priced in one pass (``evaluate_route``).

    Legs longer than ``max_leg`` nm (the paper's split limit) make it
    infeasible. Best routes are tracked by this penalised energy: a coast the
    raster cannot resolve (a port in a narrow gulf) must not freeze the
    record; land is validated exactly with shapely before anything is reported.
    """
    if speeds is None:
        speeds = jnp.broadcast_to(jnp.asarray(context.params.speed, points.dtype), points.shape[:1])
    params = context.params
    evaluation = evaluate_route(points, count, params, context.field, model, guess_arrival, guess_sweeps, speeds)
    # The pieces' weather facts are for reports: a chain, carried through every step, does not keep them.
    evaluation = evaluation._replace(
        piece_power=None, piece_hours=None, piece_water=None, piece_wave_height=None, piece_wind=None
    )
    if leg_shortfall is None:
        if has_land:
            leg_shortfall = route_leg_shortfall(points, count, context.land, _sphere(model))
        else:
            leg_shortfall = jnp.zeros_like(evaluation.lengths)
    penalty = params.land_weight * jnp.sum(leg_shortfall) if has_land else 0.0
    penalty = penalty + voyage_penalty(evaluation.late_hours, evaluation.limit_excess, params, model)
    energy = jnp.where(evaluation.inside & evaluation.headway, evaluation.S + penalty, jnp.inf)
    if max_leg is not None:
        energy = jnp.where(jnp.max(evaluation.lengths) <= max_leg, energy, jnp.inf)
    return Chain(points, count, speeds, evaluation, leg_shortfall, energy, jnp.isfinite(energy))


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

    The two legs at ``k`` are priced anew (every piece, each at its own
    speed), leg ``k - 1`` from its unchanged departure time and leg ``k``
    from its new one; later legs keep their samples but depart at shifted
    times, which a first-order correction accounts for in a time-varying
    field. For an ensemble the members' changes combine as the cost does
    (mean or worst), so in a steady field the change is exact.
    """
    points, ev = chain.points, chain.evaluation
    capacity = points.shape[0]
    params = context.params
    index = jnp.arange(capacity)
    before = points[jnp.maximum(index - 1, 0)]
    after = points[jnp.minimum(index + 1, capacity - 1)]
    # No time rates: the later legs' sensitivity comes from the chain's own.
    departure_in = ev.arrival_hours[jnp.maximum(index - 1, 0)]
    params_in = params_out = params
    if model.free_speed:  # each leg at its own speed
        params_in = params._replace(speed=chain.speeds[jnp.maximum(index - 1, 0)])
        params_out = params._replace(speed=chain.speeds)
    leg_in = price_legs(before, proposal, departure_in, params_in, context.field, model, with_rates=False)
    leg_out = price_legs(
        proposal, after, departure_in + leg_in.hours, params_out, context.field, model, with_rates=False
    )
    time_weight, comfort_weight = params.time_weight, params.comfort_weight
    ensemble = model.layout.members > 1
    member = (lambda a: a[:, None]) if ensemble else (lambda a: a)
    old_hours_in, old_hours_out = _around(ev.leg_hours, capacity)
    old_comfort_in, old_comfort_out = _around(ev.member_leg_comfort if ensemble else ev.leg_comfort, capacity)
    new_cost = member(time_weight * (leg_in.hours + leg_out.hours)) + comfort_weight * (
        leg_in.comfort + leg_out.comfort
    )
    old_cost = member(time_weight * (old_hours_in + old_hours_out)) + comfort_weight * (
        old_comfort_in + old_comfort_out
    )
    if model.power:
        new_cost, old_cost = _with_energy(ev, leg_in, leg_out, new_cost, old_cost, params, ensemble, capacity)
    shift = leg_in.hours + leg_out.hours - old_hours_in - old_hours_out
    delta = new_cost - old_cost + _time_correction(ev, shift, params, model)
    if ensemble:
        weights = params.member_weights
        delta = combine_members(ev.member_S + delta, weights, model.ensemble) - combine_members(
            ev.member_S, weights, model.ensemble
        )
    if model.deadline or model.limits:
        delta = delta + _penalty_change(ev, leg_in, leg_out, shift, params, model, capacity)
    inside = leg_in.inside & leg_out.inside & leg_in.headway & leg_out.headway
    if max_leg is not None:
        inside = inside & (leg_in.length <= max_leg) & (leg_out.length <= max_leg)
    if min_leg is not None:
        old_length_in, old_length_out = _around(ev.lengths, capacity)
        inside = inside & ((leg_in.length >= min_leg) | (leg_in.length >= old_length_in))
        inside = inside & ((leg_out.length >= min_leg) | (leg_out.length >= old_length_out))
    delta, short_in, short_out = _with_land(delta, chain, before, proposal, after, context, model, has_land)
    return ShiftDeltas(jnp.where(inside, delta, jnp.inf), short_in, short_out, leg_in.hours, leg_out.hours)


def _with_land(delta, chain: Chain, before, proposal, after, context: Context, model: CostModel, has_land: bool):
    """``delta`` with the change of the land penalty of the two new legs, and their shortfalls (zero in open water)."""
    zero = jnp.zeros_like(delta)
    short_in = short_out = zero
    if has_land:
        sphere = _sphere(model)
        short_in = legs_shortfall(before, proposal, context.land, sphere)
        short_out = legs_shortfall(proposal, after, context.land, sphere)
        old_in, old_out = _around(chain.leg_shortfall, proposal.shape[0])
        delta = delta + context.params.land_weight * (short_in + short_out - old_in - old_out)
    return delta, short_in, short_out


def _with_energy(ev: RouteEvaluation, leg_in, leg_out, new_cost, old_cost, params, ensemble: bool, capacity: int):
    """``new_cost`` and ``old_cost`` of the two legs at each waypoint, with their energy's cost added."""
    old_energy_in, old_energy_out = _around(ev.member_leg_energy if ensemble else ev.leg_energy, capacity)
    energy_weight = params.voyage.energy_weight
    new_cost = new_cost + energy_weight * (leg_in.energy + leg_out.energy)
    return new_cost, old_cost + energy_weight * (old_energy_in + old_energy_out)


def _time_correction(ev: RouteEvaluation, shift, params: CostParams, model: CostModel):
    """First order: the later legs' change of cost when they depart ``shift`` hours later (0 where time does not matter)."""
    if model.layout.steady and model.time_independent_speed:
        return 0.0
    member = (lambda a: a[:, None]) if model.layout.members > 1 else (lambda a: a)
    # d(later legs' cost)/d(their departure): comfort (and energy), and hours where speed depends on the sea.
    rate = params.comfort_weight * ev.leg_time_rate + member(params.time_weight * ev.leg_hours_rate)
    if model.power:
        rate = rate + params.voyage.energy_weight * ev.leg_energy_rate
    later = _later_sensitivity(rate, member(1.0 + ev.leg_hours_rate))  # later[j]: legs >= j
    after_k = jnp.concatenate([later[1:], jnp.zeros((2,) + later.shape[1:], later.dtype)])  # legs > k
    return member(shift) * after_k


def _penalty_change(ev: RouteEvaluation, leg_in, leg_out, shift, params: CostParams, model: CostModel, capacity):
    """The change of the kernel's lateness and weather-limit charges (0 without them); the voyage's time moves by ``shift``."""
    change = jnp.zeros_like(shift)
    if model.deadline:
        voyage = params.voyage
        late = jnp.maximum(ev.T + shift - voyage.arrival_hours, 0.0)
        change = change + voyage.late_weight * (late - ev.late_hours)
    if model.limits:
        old_in, old_out = _around(ev.leg_excess, capacity)
        excess = leg_in.limit_excess + leg_out.limit_excess - old_in - old_out
        change = change + params.voyage.limit_weight * excess
    return change


def _owned_legs(accept, old, new_in, new_out):
    """Per leg ``(n-1,)``: ``new_in``/``new_out`` of the accepted waypoint at its end/start, else ``old``."""
    return jnp.where(accept[:-1], new_out[:-1], jnp.where(accept[1:], new_in[1:], old))


def _select(keep, new: Chain, old: Chain) -> Chain:
    return jax.tree_util.tree_map(lambda a, b: jnp.where(keep, a, b), new, old)


def predict_arrivals(old: RouteEvaluation, proposal_points, model: CostModel, old_speeds=None, new_speeds=None):
    """Arrival times of a whole-route proposal: each leg's hours scaled by its new length (and its speed's change).

    A move shifts waypoints by a fraction of a leg, so each leg's speed over
    ground barely changes; the prediction's error is of the order of the
    change of speed times the change of length, and the Newton step of
    ``evaluate_route`` leaves an error of second order in that. A change of
    the speed through the water scales a leg's hours by ``old / new`` (exact
    without speed loss and currents).
    """
    new_length, _ = model.geometry.segment(proposal_points[:-1], proposal_points[1:])
    scale = jnp.where(old.lengths > 0, new_length / jnp.where(old.lengths > 0, old.lengths, 1.0), 1.0)
    if model.free_speed:
        scale = scale * old_speeds[:-1] / new_speeds[:-1]
    return arrival_times(old.leg_hours * scale)


def _route_test(u, proposal_points, movable, chain: Chain, temperature, context, model, has_land, max_leg, speeds=None):
    """Metropolis on the exact energy of a whole-route proposal: the chain after, accepted, proposed (0 or 1).

    The proposal (its waypoints, and its speeds when given) is priced once,
    at the timetable :func:`predict_arrivals` predicts, then corrected by a
    Newton step (``evaluate_route``).
    """
    new_speeds = chain.speeds if speeds is None else speeds
    proposal = make_chain(
        proposal_points,
        chain.count,
        context,
        model,
        has_land,
        max_leg,
        guess_arrival=predict_arrivals(chain.evaluation, proposal_points, model, chain.speeds, new_speeds),
        speeds=new_speeds,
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
    # A deadline and weather limits charge the route as a whole, not leg by leg; the energy's
    # time rate is left out of the shifts' judgement where times are known (pieces.price_timed_pieces).
    joint_test = (model.layout.members > 1 and model.ensemble == "worst") or model.deadline or model.limits
    joint_test = joint_test or (model.power and not model.layout.steady)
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
    new_chain = make_chain(
        new_points, chain.count, context, model, has_land, max_leg, shortfall, predicted, speeds=chain.speeds
    )
    if joint_test:
        # The worst case is not a sum over legs: shifts judged one by one can
        # together raise another member above the current worst (or together
        # make the ship late, carry it into a storm, or meet a sea that costs
        # more power than the judgement of each knew). A second,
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


class SpeedStep(NamedTuple):
    """The numbers of a speed move at one chain's level: Metropolis temperature, step (log speed), probability."""

    temperature: jax.Array
    log_step: jax.Array
    probability: jax.Array


def speed_move(key, chain: Chain, step: SpeedStep, context: Context, model: CostModel, has_land: bool, max_leg=None):
    """A smooth bump of the speeds of a run of legs, in log speed, within the voyage's speed range.

    Half of the proposals pair it with an opposite bump elsewhere, scaled so
    that the voyage's time stays the same to first order: a ship due at a
    fixed hour slows down where the sea is heavy and makes it up where it is
    calm without arriving later. The arrival times downstream follow
    (the proposal is priced exactly). Tried with ``step.probability``.
    """
    temperature, log_step, probability = step
    capacity = chain.points.shape[0]
    u = uniform_draws(key, (8,))
    legs = jnp.maximum(chain.count - 1, 1).astype(chain.speeds.dtype)
    index = jnp.arange(capacity)
    real = index < chain.count - 1

    def bump(u_centre, u_width):
        centre = u_centre * legs - 0.5
        width = jnp.exp(u_width * jnp.log(jnp.maximum(legs / 2, 1.0)))
        return jnp.exp(-0.5 * ((index - centre) / width) ** 2) * real

    first, second = bump(u[0], u[1]), bump(u[2], u[3])
    hours = jnp.concatenate([chain.evaluation.leg_hours, jnp.zeros((1,), chain.speeds.dtype)])
    # d(time) = -sum(hours * log change): the second bump undoes the first's change of time.
    ratio = jnp.sum(hours * first) / jnp.maximum(jnp.sum(hours * second), 1e-30)
    paired = jnp.where(u[5] < 0.5, ratio, 0.0)
    log_change = log_step * normal_from_uniform(u[4]) * (first - paired * second)
    voyage = context.params.voyage
    speeds = jnp.clip(chain.speeds * jnp.exp(log_change), voyage.min_speed, voyage.max_speed)
    speeds = jnp.where(real, speeds, chain.speeds)
    movable = (chain.count > 1) & (u[6] < probability)
    return _route_test(u[7], chain.points, movable, chain, temperature, context, model, has_land, max_leg, speeds)
