"""The cost of a route (docs/model.md): its legs priced at the times the ship reaches them, summed.

``S = w_T T + w_C C + w_E E`` (``cost_model``); every leg is priced as
``Q = samples_per_leg`` pieces (``pricing``). A route is a padded array of
waypoints with a count of real ones (``route``), and may carry one speed
through the water per leg (``speeds``; else every leg sails at
``CostParams.speed``). This module lays the legs end to end: the arrival
times, exact or by a Newton step from a guessed timetable, and the totals,
with an ensemble's members combined. The model's ``CostModel`` and
``CostParams`` are re-exported here, where most callers look for them.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .cost_model import (
    COMFORT,
    COMFORT_MODELS,
    DEFAULT_SAMPLES_PER_LEG,
    ENSEMBLE_MODES,
    CostModel,
    CostParams,
    VoyageParams,
    combine_members,
    comfort_beam,
    comfort_linear,
    make_params,
    response_vector,
)
from .field import Field
from .pieces import LegCosts, LegGeometry, leg_geometry, piece_hours
from .pricing import price_legs, price_pieces

__all__ = [
    "COMFORT",
    "COMFORT_MODELS",
    "DEFAULT_SAMPLES_PER_LEG",
    "ENSEMBLE_MODES",
    "CostModel",
    "CostParams",
    "VoyageParams",
    "LegCosts",
    "LegGeometry",
    "RouteEvaluation",
    "arrival_times",
    "combine_members",
    "comfort_beam",
    "comfort_linear",
    "evaluate_route",
    "leg_geometry",
    "make_params",
    "price_legs",
    "price_pieces",
    "response_vector",
    "route_cost",
    "segment_mask",
]


class RouteEvaluation(NamedTuple):
    """Per-leg facts of one padded route (capacity ``n``, ``n - 1`` legs).

    Legs at or beyond ``count - 1`` are padding: zero length, zero cost.
    Without a power model the energies are zero; the piece-level weather facts
    (``piece_power`` .. ``piece_wind``) are None unless the model prices power or limits.
    """

    lengths: jax.Array  # (n-1,) nm
    tangents: jax.Array  # (n-1, 2)
    arrival_hours: jax.Array  # (n,) hours since departure at each waypoint
    z: jax.Array  # (n-1, Q, 2) response vector at each piece's first point; (n-1, Q, M, 2) for an ensemble
    leg_time_rate: jax.Array  # (n-1,) (or (n-1, M)) d(leg comfort)/d(its departure time), per hour
    leg_hours: jax.Array  # (n-1,)
    leg_comfort: jax.Array  # (n-1,) (ensemble: weighted mean over members, or the worst member's)
    leg_cost: jax.Array  # (n-1,) w_T hours + w_C comfort + w_E energy
    inside: jax.Array  # () bool: every used sample inside the field
    T: jax.Array
    C: jax.Array
    S: jax.Array
    length: jax.Array
    member_leg_comfort: jax.Array  # (n-1, M) comfort of each leg in each member (M = 1 if deterministic)
    member_S: jax.Array  # (M,) the cost of the route in each member
    piece_points: jax.Array  # (n-1, Q, 2)
    leg_hours_rate: jax.Array  # (n-1,) d(leg hours)/d(its departure time) (speed loss, currents)
    headway: jax.Array  # () bool: the ship makes headway on every piece
    piece_start_hours: jax.Array  # (n-1, Q) hours since departure at each piece's first point
    piece_inside: jax.Array  # (n-1, Q) each piece's sample inside the field (space and time)
    piece_headway: jax.Array  # (n-1, Q)
    leg_speed: jax.Array  # (n-1,) kn through the water before any speed loss
    E: jax.Array  # () MWh (ensemble: combined as the cost is)
    leg_energy: jax.Array  # (n-1,) MWh (ensemble: as leg_comfort)
    member_leg_energy: jax.Array  # (n-1, M)
    leg_energy_rate: jax.Array  # (n-1,) (or (n-1, M)) d(leg energy)/d(its departure time), MWh per hour
    late_hours: jax.Array  # () hours of arrival after the deadline (0 without one, or on time)
    limit_excess: jax.Array  # () nm sailed times the relative excess over the limits (0 within them)
    leg_excess: jax.Array  # (n-1,) each leg's share of limit_excess
    piece_power: jax.Array | None = None  # (n-1, Q) kW
    piece_hours: jax.Array | None = None  # (n-1, Q) hours each piece lasts
    piece_water: jax.Array | None = None  # (n-1, Q) kn through the water after speed loss
    piece_wave_height: jax.Array | None = None  # (n-1, Q) m
    piece_wind: jax.Array | None = None  # (n-1, Q) m/s


def segment_mask(capacity: int, count):
    """``(capacity - 1,)`` True for the route's real legs."""
    return jnp.arange(capacity - 1) < count - 1


def evaluate_route(
    points,
    count,
    params: CostParams,
    field: Field,
    model: CostModel,
    guess_arrival=None,
    guess_sweeps: int = 0,
    speeds=None,
) -> RouteEvaluation:
    """Exact cost of one padded route ``points[(n, 2)]`` with ``count`` real waypoints.

    ``speeds[(n,)]``: leg k's speed through the water (kn, before any speed loss) in slot k (the
    last unused), read when ``model.free_speed``; else every leg at ``params.speed``.
    ``guess_arrival``: ``(n,)`` guessed arrival times, e.g. those of the chain
    a move starts from, improved by ``guess_sweeps`` (static) fixed-point
    sweeps. Where speed depends on a changing sea, the legs are then priced
    once at the guessed times and a Newton step on the timetable (each leg's
    time, comfort and energy corrected to first order in the shift of its
    departure) gives the arrival times: its error is of second order in the
    guess's. A move's guess is within a few thousandths of an hour, which
    leaves errors far below the kernel's float32 resolution (and far below
    those of the fixed-point sweeps used without a guess; ``model.exact_arrivals``
    scans the legs in turn instead).
    """
    capacity = points.shape[0]
    mask = segment_mask(capacity, count)
    if speeds is not None and model.free_speed:
        params = params._replace(speed=speeds[:-1])
    geometry = leg_geometry(points[:-1], points[1:], model)
    if model.constant_speed:
        arrival = arrival_times(jnp.where(mask, piece_hours(geometry.length, params), 0.0))
        legs = price_pieces(geometry, arrival[:-1], params, field, model)
    elif model.time_independent_speed and model.layout.steady:
        # Nothing depends on when a leg is sailed: price once, then lay the legs end to end.
        legs = price_pieces(geometry, jnp.zeros_like(geometry.length), params, field, model)
        arrival = arrival_times(jnp.where(mask, legs.hours, 0.0))
        legs = legs._replace(piece_start_hours=legs.piece_start_hours + arrival[:-1, None])
    elif guess_arrival is not None and not model.exact_arrivals:
        for _ in range(guess_sweeps):
            hours = price_pieces(geometry, guess_arrival[:-1], params, field, model, with_rates=False).hours
            guess_arrival = arrival_times(jnp.where(mask, hours, 0.0))
        arrival, legs = _newton_arrivals(geometry, guess_arrival, params, field, model, mask)
    elif model.time_independent_speed:
        # Each leg takes the same time whenever it is sailed: time first, then the samples.
        leg_hours = price_pieces(geometry, jnp.zeros_like(geometry.length), params, field, model).hours
        arrival = arrival_times(jnp.where(mask, leg_hours, 0.0))
        legs = price_pieces(geometry, arrival[:-1], params, field, model)
    elif model.exact_arrivals:
        arrival, legs = _sail_legs_in_turn(geometry, params, field, model, mask)
    else:
        # Fixed-point sweeps: times from the previous sweep's legs. Leg k's time
        # is exact after k sweeps; on the hourly forecast of bench_physics, two
        # sweeps leave the cost about 1e-6 (relative) from the exact one.
        arrival = arrival_times(jnp.where(mask, piece_hours(geometry.length, params), 0.0))
        for _ in range(ARRIVAL_SWEEPS):
            legs = price_pieces(geometry, arrival[:-1], params, field, model)
            arrival = arrival_times(jnp.where(mask, legs.hours, 0.0))
        legs = price_pieces(geometry, arrival[:-1], params, field, model)
    return _assemble(legs, arrival, mask, params, model)


ARRIVAL_SWEEPS = 2


def arrival_times(leg_hours):
    """``(n,)`` hours since departure at each waypoint from the ``(n-1,)`` hours of the legs."""
    return jnp.concatenate([jnp.zeros((1,), leg_hours.dtype), jnp.cumsum(leg_hours)])


def _newton_arrivals(geometry: LegGeometry, guess, params, field, model, mask):
    """Legs priced once at the guessed departures ``guess[:-1]``, then corrected to the timetable they imply.

    With ``e_k`` the shift of leg k's departure from its guess, ``h_k`` and
    ``r_k`` its hours and their rate at the guess, the timetable
    ``a_{k+1} = a_k + h_k + r_k e_k`` gives ``e_{k+1} = (1 + r_k) e_k + m_k``
    with the guess's mismatch ``m_k = g_k + h_k - g_{k+1}``: an affine
    recurrence, solved by an associative scan (logarithmic depth, no
    sequential loop over the legs).
    """
    legs = price_pieces(geometry, guess[:-1], params, field, model)
    rate = jnp.where(mask, legs.hours_rate, 0.0)
    mismatch = jnp.where(mask, guess[:-1] + legs.hours - guess[1:], 0.0)

    def compose(earlier, later):
        return later[0] * earlier[0], later[0] * earlier[1] + later[1]

    _, shifts = jax.lax.associative_scan(compose, (1.0 + rate, mismatch))
    shift = jnp.concatenate([jnp.zeros((1,), shifts.dtype), shifts[:-1]])  # e_k of each leg's departure
    comfort_shift = shift[:, None] if legs.time_rate.ndim > 1 else shift
    legs = legs._replace(
        hours=legs.hours + legs.hours_rate * shift,
        comfort=legs.comfort + legs.time_rate * comfort_shift,
        piece_start_hours=legs.piece_start_hours + shift[:, None],
    )
    if legs.energy is not None:
        legs = legs._replace(energy=legs.energy + legs.energy_rate * comfort_shift)
    return arrival_times(jnp.where(mask, legs.hours, 0.0)), legs


def _sail_legs_in_turn(geometry: LegGeometry, params, field, model, mask):
    """Exact arrival times: a scan over the legs, each departing when the last one arrives."""
    speeds = jnp.broadcast_to(params.speed, geometry.length.shape)

    def leg(time, item):
        one, real, speed = item
        priced = price_pieces(one, time, params._replace(speed=speed), field, model)
        return time + jnp.where(real, priced.hours, 0.0), priced

    start = jnp.zeros((), geometry.length.dtype)
    _, legs = jax.lax.scan(leg, start, (geometry, mask, speeds))
    return arrival_times(jnp.where(mask, legs.hours, 0.0)), legs


def _member_totals(legs: LegCosts, mask, params: CostParams, model: CostModel):
    """Per-leg comfort and energy of each member (padding zero), their time rates, and each member's ``S``."""
    ensemble = model.layout.members > 1
    member_mask = mask[:, None] if ensemble else mask
    comfort = jnp.where(member_mask, legs.comfort, 0.0)
    energy = jnp.where(member_mask, legs.energy, 0.0) if model.power else jnp.zeros_like(comfort)
    energy_rate = jnp.where(member_mask, legs.energy_rate, 0.0) if model.power else jnp.zeros_like(comfort)
    T = jnp.sum(jnp.where(mask, legs.hours, 0.0))
    member_axis = {"axis": 0} if ensemble else {}
    S = params.time_weight * T + params.comfort_weight * jnp.sum(comfort, **member_axis)
    if model.power:
        S = S + params.voyage.energy_weight * jnp.sum(energy, **member_axis)
    return comfort, energy, jnp.where(member_mask, legs.time_rate, 0.0), energy_rate, S


def _assemble(legs: LegCosts, arrival, mask, params: CostParams, model: CostModel) -> RouteEvaluation:
    """Totals of priced legs, padding masked, ensemble members combined."""
    leg_hours = jnp.where(mask, legs.hours, 0.0)
    T = jnp.sum(leg_hours)
    member_leg_comfort, member_leg_energy, rate, energy_rate, member_S = _member_totals(legs, mask, params, model)
    if model.layout.members > 1:
        weights = params.member_weights
        if model.ensemble == "worst":
            worst = jnp.argmax(jnp.where(weights > 0, member_S, -jnp.inf))
            leg_comfort, leg_energy = member_leg_comfort[:, worst], member_leg_energy[:, worst]
        else:
            leg_comfort, leg_energy = member_leg_comfort @ weights, member_leg_energy @ weights
        S = combine_members(member_S, weights, model.ensemble)
    else:
        leg_comfort, leg_energy, S = member_leg_comfort, member_leg_energy, member_S
        member_leg_comfort, member_leg_energy, member_S = leg_comfort[:, None], leg_energy[:, None], S[None]
    leg_cost = params.time_weight * leg_hours + params.comfort_weight * leg_comfort
    if model.power:
        leg_cost = leg_cost + params.voyage.energy_weight * leg_energy
    leg_excess = jnp.where(mask, legs.limit_excess, 0.0) if model.limits else jnp.zeros_like(leg_hours)
    weather = {}
    if model.weather_terms:
        weather = {
            name: getattr(legs, name) for name in ("piece_power", "piece_hours", "piece_water", "piece_wave_height")
        }
        weather["piece_wind"] = legs.piece_wind
    return RouteEvaluation(
        lengths=jnp.where(mask, legs.length, 0.0),
        tangents=legs.tangent,
        arrival_hours=arrival,
        z=legs.z,
        leg_time_rate=rate,
        leg_hours=leg_hours,
        leg_comfort=leg_comfort,
        leg_cost=leg_cost,
        inside=jnp.all(legs.inside | ~mask),
        T=T,
        C=jnp.sum(leg_comfort),
        S=S,
        length=jnp.sum(jnp.where(mask, legs.length, 0.0)),
        member_leg_comfort=member_leg_comfort,
        member_S=member_S,
        piece_points=legs.piece_points,
        leg_hours_rate=jnp.where(mask, legs.hours_rate, 0.0),
        headway=jnp.all(legs.headway | ~mask),
        piece_start_hours=legs.piece_start_hours,
        piece_inside=legs.piece_inside | ~mask[:, None],
        piece_headway=legs.piece_headway | ~mask[:, None],
        leg_speed=jnp.where(mask, jnp.broadcast_to(params.speed, mask.shape), 0.0),
        E=jnp.sum(leg_energy),
        leg_energy=leg_energy,
        member_leg_energy=member_leg_energy,
        leg_energy_rate=energy_rate,
        late_hours=_late_hours(T, params, model),
        limit_excess=jnp.sum(leg_excess),
        leg_excess=leg_excess,
        **weather,
    )


def _late_hours(T, params: CostParams, model: CostModel):
    """Hours of arrival after the voyage's deadline (0 without one)."""
    if not model.deadline:
        return jnp.zeros_like(T)
    return jnp.maximum(T - params.voyage.arrival_hours, 0.0)


def route_cost(points, count, params, field, model):
    """Total cost ``S`` of one padded route (differentiable in ``points``)."""
    return evaluate_route(points, count, params, field, model).S
