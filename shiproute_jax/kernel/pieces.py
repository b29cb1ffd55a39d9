"""Legs cut into ``Q`` pieces, and the pieces priced when their times are known before sampling (docs/model.md).

A piece is sampled at its own first point and its own arrival time and
charged with its own tangent, so a long leg that runs into a storm is
charged for it (``Q = 1`` is the paper's rule). A leg's speed through the
water is ``CostParams.speed`` (one per leg when the route carries speeds);
without speed loss and currents it is also the speed over ground, so every
piece's time is known before anything is sampled (:func:`price_timed_pieces`;
``sailing`` sails the pieces one after another otherwise). The power each
piece takes and its sea and wind against the voyage's limits are priced from
the same samples (:func:`weather_terms`; ``CostModel.power``, ``CostModel.limits``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .cost_model import CostModel, CostParams, response_vector
from .field import Field, FieldLayout, sample
from .power import magnitude, power_kw


class LegCosts(NamedTuple):
    """Facts of legs priced as ``Q`` pieces each (leading shape ``L`` = the legs).

    For an ensemble field, comfort and energy arrays carry a trailing member axis ``M``.
    The weather facts (energy to piece_wind) are None unless the model prices power or limits.
    """

    length: jax.Array  # L nm
    tangent: jax.Array  # L + (2,) unit tangent at the leg's first point
    hours: jax.Array  # L
    comfort: jax.Array  # L (+ (M,))
    time_rate: jax.Array  # L (+ (M,)) d(comfort)/d(departure time of the leg), per hour, route frozen
    inside: jax.Array  # L bool: every piece sample inside the field
    piece_points: jax.Array  # L + (Q, 2)
    piece_start_hours: jax.Array  # L + (Q,) arrival time at each piece's first point
    z: jax.Array  # L + (Q, (M,) 2)
    hours_rate: jax.Array | float = 0.0  # L d(hours)/d(departure time of the leg) (speed loss, currents)
    headway: jax.Array | bool = True  # L bool: the ship makes headway on every piece (currents)
    piece_inside: jax.Array | bool = True  # L + (Q,) each piece's sample inside the field
    piece_headway: jax.Array | bool = True  # L + (Q,) each piece makes headway
    energy: jax.Array | None = None  # L (+ (M,)) MWh
    energy_rate: jax.Array | None = None  # L (+ (M,)) d(energy)/d(departure time of the leg), MWh per hour
    limit_excess: jax.Array | None = None  # L: nm sailed times the relative excess over the limits
    piece_power: jax.Array | None = None  # L + (Q,) kW (an ensemble: the members' expected power)
    piece_hours: jax.Array | None = None  # L + (Q,) hours each piece lasts
    piece_water: jax.Array | None = None  # L + (Q,) kn through the water, after speed loss
    piece_wave_height: jax.Array | None = None  # L + (Q,) Hs sampled, m (an ensemble: the highest member's)
    piece_wind: jax.Array | None = None  # L + (Q,) wind speed sampled, m/s (an ensemble: the strongest member's)


class LegGeometry(NamedTuple):
    """Where the pieces of legs lie (leading shape ``L``): fixed by the waypoints alone."""

    length: jax.Array  # L nm
    tangent: jax.Array  # L + (2,) unit tangent at the leg's first point
    piece_points: jax.Array  # L + (Q, 2) first point of each piece
    piece_tangents: jax.Array  # L + (Q, 2) tangent of each piece at its first point


def leg_geometry(a, b, model: CostModel) -> LegGeometry:
    """Legs ``a -> b`` cut into ``Q`` equal pieces along their great circle (sphere) or line (plane)."""
    length, tangent = model.geometry.segment(a, b)
    points, tangents = model.geometry.pieces(a, b, model.samples_per_leg)
    return LegGeometry(length, tangent, points, tangents)


def price_timed_pieces(legs: LegGeometry, start_hours, params: CostParams, field: Field, model: CostModel) -> LegCosts:
    """Price legs departing at ``start_hours`` whose pieces take ``length / speed`` each (no speed loss, no current)."""
    if model.weather_terms:
        return _price_weather_pieces(legs, start_hours, params, field, model)
    Q = model.samples_per_leg
    piece_length = legs.length / Q
    hours_each = piece_hours(piece_length, params)
    starts = start_hours[..., None] + hours_each[..., None] * jnp.arange(Q, dtype=piece_length.dtype)
    z, z_rate, inside = sample_response(field, model, params, legs.piece_points, starts)
    pieces = jnp.broadcast_to(piece_length[..., None], starts.shape)

    def comfort_of(z):
        return jnp.sum(model.piece_comfort(z, legs.piece_tangents, pieces), axis=len(starts.shape) - 1)

    comfort, rate = jax.jvp(comfort_of, (z,), (z_rate,))
    return _still_water_costs(legs, hours_each * Q, comfort, rate, inside, starts, z)


def _still_water_costs(legs: LegGeometry, hours, comfort, rate, inside, starts, z, **weather) -> LegCosts:
    """:class:`LegCosts` of legs sailed with no speed loss and no current (so no time rate of the hours)."""
    return LegCosts(
        length=legs.length,
        tangent=legs.tangent,
        hours=hours,
        comfort=comfort,
        time_rate=rate,
        inside=jnp.all(inside, axis=-1),
        piece_points=legs.piece_points,
        piece_start_hours=starts,
        z=z,
        hours_rate=jnp.zeros_like(legs.length),
        headway=jnp.ones_like(legs.length, bool),
        piece_inside=inside,
        piece_headway=jnp.ones_like(inside),
        **weather,
    )


def _price_weather_pieces(legs: LegGeometry, start_hours, params: CostParams, field: Field, model: CostModel):
    """:func:`price_timed_pieces` with the power and the limits priced from the raw samples.

    The energy's time rate is left zero: forward mode through the power, in
    the program that samples the field, cost the kernel as much again as the
    rest of the route's pricing (bench_physics), and the rate serves only the
    sweep's first-order judgement of the later legs, whose exact change the
    sweep's delayed-acceptance test then weighs (``moves.sweep_move``).
    """
    Q = model.samples_per_leg
    piece_length = legs.length / Q
    hours_each = piece_hours(piece_length, params)
    starts = start_hours[..., None] + hours_each[..., None] * jnp.arange(Q, dtype=piece_length.dtype)
    channels, rates, inside = sample_with_rates(field, model.layout, params, legs.piece_points, starts)
    pieces = jnp.broadcast_to(piece_length[..., None], starts.shape)
    durations = jnp.broadcast_to(hours_each[..., None], starts.shape)
    water = jnp.broadcast_to(jnp.asarray(params.speed)[..., None], starts.shape)
    q_axis = len(starts.shape) - 1

    def comfort_of(channels):
        z = response_vector(channels, params, model.layout.has_wind)
        return jnp.sum(model.piece_comfort(z, legs.piece_tangents, pieces), axis=q_axis), z

    comfort, rate, z = jax.jvp(comfort_of, (channels,), (rates,), has_aux=True)
    weather = weather_terms(channels, water, legs.piece_tangents, durations, pieces, params, model)
    energy = jnp.sum(weather.energy, axis=q_axis)
    facts = weather_facts(weather, energy, jnp.zeros_like(energy), durations, water, q_axis)
    return _still_water_costs(legs, hours_each * Q, comfort, rate, inside, starts, z, **facts)


class WeatherTerms(NamedTuple):
    """What a piece's samples say beyond comfort: energy, the limits' excess, and the facts behind them."""

    energy: jax.Array  # (..., (M,)) MWh (zero without a power model)
    excess: jax.Array  # (...) nm times the relative excess over the limits (zero without limits)
    power: jax.Array  # (...) kW (an ensemble: the members' expected power)
    wave_height: jax.Array | None  # (...) m (an ensemble: the highest member's); None where not needed
    wind: jax.Array | None  # (...) m/s (an ensemble: the strongest member's)


def weather_terms(channels, water, heading, hours, piece_length, params: CostParams, model: CostModel) -> WeatherTerms:
    """Energy and limit excess of pieces sailed at ``water`` kn on ``heading`` for ``hours``, from their samples.

    ``channels`` are ``(..., C)`` (an ensemble: ``(..., M, C)``); ``water``,
    ``hours`` and ``piece_length`` are ``(...)``, ``heading`` ``(..., 2)``.
    The sampled sea and wind themselves come back only where they are needed:
    against the limits, or for the reported cost (``model.exact_arrivals``).
    """
    voyage = params.voyage
    ensemble = model.layout.members > 1
    wave = channels[..., 0:2]
    wind = channels[..., 2:4] if model.layout.has_wind else None
    member = (lambda a: a[..., None]) if ensemble else (lambda a: a)
    power = jnp.zeros(channels.shape[:-1], water.dtype)
    if model.power:
        heading_of = heading[..., None, :] if ensemble else heading
        power = power_kw(member(water), heading_of, wave, wind, voyage.power, exact=model.exact_arrivals)
    energy = power * member(hours) / 1000.0
    if ensemble:
        power = jnp.sum(power * params.member_weights, axis=-1)
    height = speed = None
    if model.limits or model.exact_arrivals:
        height = magnitude(wave)
        speed = magnitude(wind) if wind is not None else jnp.zeros_like(height)
        if ensemble:
            height, speed = jnp.max(height, axis=-1), jnp.max(speed, axis=-1)
    excess = jnp.zeros_like(water)
    if model.limits:
        over = jnp.maximum(height - voyage.max_wave_height, 0.0) / voyage.max_wave_height
        over = over + jnp.maximum(speed - voyage.max_wind, 0.0) / voyage.max_wind
        excess = piece_length * over
    return WeatherTerms(energy, excess, power, height, speed)


def weather_facts(weather: WeatherTerms, energy, energy_rate, durations, water, q_axis: int) -> dict:
    """The weather fields of :class:`LegCosts` from the pieces' terms (``q_axis``: the pieces' axis)."""
    return dict(
        energy=energy,
        energy_rate=energy_rate,
        limit_excess=jnp.sum(weather.excess, axis=q_axis),
        piece_power=weather.power,
        piece_hours=durations,
        piece_water=water,
        piece_wave_height=weather.wave_height,
        piece_wind=weather.wind,
    )


def _sample_flat(field: Field, layout: FieldLayout, params: CostParams, points, hours):
    """Channels, their time rates (per hour) and inside flags at (point, time) pairs, flattened to ``(N, ...)``."""
    sampler = jax.vmap(lambda p, t: sample(field, layout, p, t))
    return sampler(points.reshape(-1, 2), (hours + params.departure_offset).reshape(-1))


def sample_response(field: Field, model: CostModel, params: CostParams, points, hours):
    """Response vectors, their time rates and inside flags at (point, time) pairs of any leading shape."""
    shape = points.shape[:-1]
    values, rates, inside = _sample_flat(field, model.layout, params, points, hours)
    has_wind = model.layout.has_wind
    z = response_vector(values, params, has_wind)
    rate = response_vector(rates, params, has_wind)
    return z.reshape(shape + z.shape[1:]), rate.reshape(shape + rate.shape[1:]), inside.reshape(shape)


def sample_with_rates(field: Field, layout: FieldLayout, params: CostParams, points, hours):
    """Channels, their time rates (per hour) and inside flags at (point, time) pairs of any leading shape."""
    shape = points.shape[:-1]
    values, rates, inside = _sample_flat(field, layout, params, points, hours)
    tail = values.shape[1:]
    return values.reshape(shape + tail), rates.reshape(shape + tail), inside.reshape(shape)


def piece_hours(lengths, params: CostParams):
    """Hours to sail pieces of ``lengths`` nm at each leg's speed through the water (no speed loss, no current)."""
    return lengths / params.speed
