"""Pieces sailed one after another: where the speed depends on what they meet (speed loss, currents; docs/model.md).

The speed through the water is ``u_k = max(u + F, 0.1 u)`` with the
speed-loss model's ``F`` at the heading the ship would hold at its calm-water
speed ``u`` (the leg's); a current then sets the speed over ground
``g = c . t + sqrt(u_k^2 - (c x t)^2)``, the piece's time ``length / g`` and
the heading ``g t - c`` that the comfort model and the power see. Each piece
is sampled when the ship gets there, so the pieces of a leg are a
``lax.scan`` that carries the clock.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .cost_model import CostModel, CostParams, response_vector
from .field import Field
from .pieces import LegCosts, LegGeometry, sample_with_rates, weather_facts, weather_terms


def water_speed(channels, heading, params: CostParams, model: CostModel, window=None):
    """``u_k = max(u + F, 0.1 u)``: the speed through the water (kn) with the model's speed loss ``F``.

    ``window``: the speed-loss model's blend window at these samples, if known (:func:`loss_window`).
    """
    speed = jnp.broadcast_to(params.speed, channels.shape[:-1] if model.layout.members == 1 else channels.shape[:-2])
    if model.speed_loss is None:
        return speed
    # The arctangent-free form: cheaper to evaluate, and to differentiate by its closed-form rule.
    change = model.speed_loss.speed_change(
        params.speed, _loss_channels(channels, params, model), heading, params.ship, arctangent=False, window=window
    )
    return jnp.maximum(params.speed + change, 0.1 * params.speed)


def _loss_channels(channels, params: CostParams, model: CostModel):
    """The sea the speed-loss model sees: one timetable for all members, so the members' expected sea."""
    if model.layout.members > 1:
        return jnp.einsum("...mc,m->...c", channels, params.member_weights)
    return channels


def loss_window(channels, heading, params: CostParams, model: CostModel):
    """The speed-loss model's blend window at these samples (None without one): see ``KwonSpeedLoss.window``."""
    if model.speed_loss is None:
        return None
    return model.speed_loss.window(_loss_channels(channels, params, model), heading)


def over_ground(water, current, tangent):
    """Holding the track ``tangent`` through ``current``: speed over ground, heading, and whether it makes headway.

    ``g = c . t + sqrt(u^2 - (c x t)^2)``; the heading is the unit vector of
    ``g t - c``; no headway where ``u <= |c x t|`` or ``g <= 0``.
    """
    # Component arithmetic, stacked only at the end: on a CPU, elementwise
    # work on arrays whose last axis is 2 runs several times slower (it
    # vectorises over that axis), and this runs at every piece.
    cx, cy, tx, ty = current[..., 0], current[..., 1], tangent[..., 0], tangent[..., 1]
    along = cx * tx + cy * ty
    cross = cx * ty - cy * tx
    room = water * water - cross * cross
    ground = along + jnp.sqrt(jnp.where(room > 0, room, 1.0))
    headway = (room > 0) & (ground > 0)
    ground = jnp.where(headway, ground, water)
    east, north = ground * tx - cx, ground * ty - cy
    size = jnp.sqrt(jnp.maximum(east * east + north * north, 1e-30))
    return ground, jnp.stack([east / size, north / size], axis=-1), headway


def _response_by_components(channels, params: CostParams, has_wind: bool):
    """``response_vector`` for deterministic channels, written out by components (see :func:`over_ground`)."""

    def times(tensor, e, n):
        return e * tensor[..., 0, 0] + n * tensor[..., 1, 0], e * tensor[..., 0, 1] + n * tensor[..., 1, 1]

    east, north = times(params.Zw, channels[..., 0], channels[..., 1])
    if has_wind:
        wind_east, wind_north = times(params.Zv, channels[..., 2], channels[..., 3])
        east, north = east + wind_east, north + wind_north
    return jnp.stack([east, north], axis=-1)


def _water_speed_at(channels, current, tangent, params: CostParams, model: CostModel, window=None):
    """The speed through the water of pieces, and the speed-loss model's blend window there.

    The model is evaluated at the heading held at the calm-water speed;
    ``window`` (its blend window, if known) is returned as given, else computed.
    """
    calm_heading = tangent
    if current is not None:
        _, calm_heading, _ = over_ground(params.speed, current, tangent)
    if window is None:
        window = loss_window(channels, calm_heading, params, model)
    return water_speed(channels, calm_heading, params, model, window), window


def _piece_terms(
    channels, current, tangent, piece_length, params: CostParams, model: CostModel, water=None, window=None
):
    """Hours, comfort (and energy) of pieces (any leading shape) from what is sampled at their first points.

    The speed through the water (``water``, else :func:`_water_speed_at`
    with ``window``) follows from the speed-loss model at the heading the ship
    would hold at its calm-water speed; the current then sets the speed over
    ground, the time and the heading the comfort model and the power see.
    Returns ``(hours, comfort), (headway, z)``; with power or limits
    ``(hours, comfort, energy), (headway, z, weather)``.
    """
    if water is None:
        water, _ = _water_speed_at(channels, current, tangent, params, model, window)
    if current is not None:
        ground, heading, headway = over_ground(water, current, tangent)
    else:  # water speed is at least a tenth of the calm-water speed: always headway
        ground, heading, headway = water, tangent, jnp.ones(water.shape, bool)
    if model.layout.members > 1:
        z = response_vector(channels, params, model.layout.has_wind)
    else:
        z = _response_by_components(channels, params, model.layout.has_wind)
    hours, comfort = piece_length / ground, model.piece_comfort(z, heading, piece_length)
    if not model.weather_terms:
        return (hours, comfort), (headway, z)
    weather = weather_terms(channels, water, heading, hours, piece_length, params, model)
    return (hours, comfort, weather.energy), (headway, z, weather)


PIECES_UNROLLED = 4  # pieces per trip of the scan: fused together, and a compiled size that stays bounded


def price_pieces_in_turn(
    legs: LegGeometry, start_hours, params: CostParams, field: Field, model: CostModel, with_rates: bool = True
) -> LegCosts:
    """Pieces whose speed depends on what they meet (speed loss, currents): sailed one after another.

    Each piece's sample is taken when the ship gets there: a ``lax.scan`` over
    the pieces carries the clock (``PIECES_UNROLLED`` per trip, so the compiled
    program does not grow with ``Q``). Comfort, energy, headings and time
    rates then follow for all pieces at once from the samples the scan took.

    Time rates (``with_rates``) by the chain rule rather than by
    differentiating the scan: with ``a_q``, ``b_q`` the rates of piece q's
    hours and comfort at its own start (from the sampler's time rates of the
    sea and the current), its start moves by ``D_q = prod_{j<q} (1 + a_j)``
    per hour of the leg's departure, so the leg's rates are ``sum a_q D_q``
    and ``sum b_q D_q`` (and likewise for the energy): the derivative forward
    mode through the scan gives, at a fraction of its cost (benchmarks/bench_physics.py).
    """
    piece_length = legs.length / model.samples_per_leg
    leg_axes = len(start_hours.shape)
    points = jnp.moveaxis(legs.piece_points, leg_axes, 0)  # (Q, L..., 2)
    tangents = jnp.moveaxis(legs.piece_tangents, leg_axes, 0)
    sailed = _sail_pieces(points, tangents, start_hours, piece_length, params, field, model)
    hours, starts, water, window, sea, flow = sailed
    (channels, channel_rates, inside), (current, current_rates, inside_current) = sea, flow
    if model.layout.current is not None:
        inside = inside & inside_current

    if with_rates:

        def terms(channels, current):  # the scan's blend windows: the model's costliest part is not repeated
            return _piece_terms(channels, current, tangents, piece_length, params, model, window=window)

        values, changes, facts = jax.jvp(terms, (channels, current), (channel_rates, current_rates), has_aux=True)
        hours_rate, *rates = _chained_rates(changes[0], *changes[1:])
    else:  # the scan's speeds through the water: the speed-loss model is not run again
        values, facts = _piece_terms(channels, current, tangents, piece_length, params, model, water)
        hours_rate, rates = jnp.zeros_like(hours[0]), [jnp.zeros_like(v[0]) for v in values[1:]]
    headway, zs = facts[0], facts[1]
    piece_inside, piece_headway = jnp.moveaxis(inside, 0, -1), jnp.moveaxis(headway, 0, -1)
    priced = LegCosts(
        length=legs.length,
        tangent=legs.tangent,
        hours=jnp.sum(hours, axis=0),
        comfort=jnp.sum(values[1], axis=0),
        time_rate=rates[0],
        inside=jnp.all(piece_inside, axis=-1),
        piece_points=legs.piece_points,
        piece_start_hours=jnp.moveaxis(starts, 0, -1),
        z=jnp.moveaxis(zs, 0, leg_axes),
        hours_rate=hours_rate,
        headway=jnp.all(piece_headway, axis=-1),
        piece_inside=piece_inside,
        piece_headway=piece_headway,
    )
    if not model.weather_terms:
        return priced
    return priced._replace(**_sailed_weather(facts[2], values[2], rates[1], hours, water, leg_axes))


def _sailed_weather(weather, energy, energy_rate, hours, water, leg_axes: int) -> dict:
    """The weather fields of ``LegCosts`` from the pieces' terms, which come pieces first (``(Q, L...)``)."""
    weather = jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, leg_axes), weather)
    durations, speeds = jnp.moveaxis(hours, 0, -1), jnp.moveaxis(water, 0, -1)
    return weather_facts(weather, jnp.sum(energy, axis=0), energy_rate, durations, speeds, leg_axes)


def _sail_pieces(points, tangents, start_hours, piece_length, params: CostParams, field: Field, model: CostModel):
    """The clock over the pieces ``points``, ``tangents`` (``(Q, L..., 2)``, pieces first) of legs.

    Returns ``(hours, starts, water, window)`` (``water``: the speeds
    through the water, ``window``: the speed-loss model's blend windows, None
    without) and the sea and current samples, each ``(Q, L...)`` first, with
    their time rates and inside flags (the current's are None without
    currents).
    """
    Q, current_layout = model.samples_per_leg, model.layout.current

    def piece(time, item):
        point, tangent = item
        sea = sample_with_rates(field, model.layout, params, point, time)
        flow = (None, None, None)
        if current_layout is not None:
            flow = sample_with_rates(field.current, current_layout, params, point, time)
        water, window = _water_speed_at(sea[0], flow[0], tangent, params, model)
        values, _ = _piece_terms(sea[0], flow[0], tangent, piece_length, params, model, water)
        return time + values[0], (values[0], time, water, window, sea, flow)

    _, sailed = jax.lax.scan(piece, start_hours, (points, tangents), unroll=min(Q, PIECES_UNROLLED))
    return sailed


def _chained_rates(hours_change, *changes):
    """A leg's rates from its pieces' own (``(Q, ...)``): ``sum_q a_q D_q``, ``D_0 = 1``, ``D_{q+1} = D_q (1 + a_q)``.

    ``hours_change`` gives the ``a_q``; each of ``changes`` (comfort, energy)
    is summed the same way, and may carry a trailing member axis. Returns the
    hours' rate, then one rate per change.
    """
    moved = jnp.ones_like(hours_change[0])
    hours_rate = jnp.zeros_like(hours_change[0])
    rates = [jnp.zeros_like(change[0]) for change in changes]
    for q, a in enumerate(hours_change):  # Q is static and small: elementwise, fused
        hours_rate = hours_rate + a * moved
        for i, change in enumerate(changes):
            members = change.ndim > hours_change.ndim
            rates[i] = rates[i] + change[q] * (moved[..., None] if members else moved)
        moved = moved * (1.0 + a)
    return hours_rate, *rates
