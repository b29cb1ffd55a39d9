"""The route cost (docs/model.md), as pure JAX functions of padded routes.

``S = alpha * T + (1 - alpha) * C`` with ``T`` the voyage time (hours) and
``C`` a comfort line integral of ``z = Zv^T v + Zw^T w`` (wind ``v``, waves
``w``). Every leg is priced as ``Q = samples_per_leg`` equal pieces, each at
its own first point, its own arrival time and its own tangent, so a long leg
that runs into a storm is charged for it (``Q = 1`` is the paper's rule).

Everything that fixes a code path (geometry, comfort model, field layout,
``Q``, ensemble combination) is in the static :class:`CostModel`; every number
is an array in :class:`CostParams`, so a new alpha, speed, departure or field
of the same shape never recompiles.

Where to extend: a comfort model is one function in ``COMFORT``; the ship's
speed through the water enters only through :func:`piece_hours`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .field import Field, FieldLayout, sample
from .geometry import Plane, Sphere

ENSEMBLE_MODES = ("mean", "worst")
DEFAULT_SAMPLES_PER_LEG = 4


class CostParams(NamedTuple):
    """Dynamic numbers of the cost (arrays; vmappable).

    alpha: weight of time, in [0, 1]. speed: knots. Zw, Zv: (2, 2) response
    tensors. departure_offset: hours from the field's time origin to departure.
    member_weights: ``(M,)`` for an ensemble field, the probability of each
      member (they sum to 1; a one-hot vector selects one member); None for a
      deterministic field.
    land_weight: energy per nm of missing provable clearance from land (the
      kernel's penalty, set per problem from its own cost scale).
    """

    alpha: jax.Array
    speed: jax.Array
    Zw: jax.Array
    Zv: jax.Array
    departure_offset: jax.Array
    member_weights: jax.Array | None = None
    land_weight: jax.Array | float = 0.0
    ship: object = None  # speed_loss.ShipParticulars (arrays) when the model has a speed loss


def make_params(alpha, speed, Zw=None, Zv=None, departure_offset=0.0, dtype=jnp.float32) -> CostParams:
    eye = jnp.eye(2) if Zw is None else Zw
    zero = jnp.zeros((2, 2)) if Zv is None else Zv
    return CostParams(
        alpha=jnp.asarray(alpha, dtype),
        speed=jnp.asarray(speed, dtype),
        Zw=jnp.asarray(eye, dtype),
        Zv=jnp.asarray(zero, dtype),
        departure_offset=jnp.asarray(departure_offset, dtype),
    )


def comfort_linear(z, heading, length):
    """The paper's eq. 3 discretised: ``(z . t) d``."""
    return jnp.sum(z * heading, axis=-1) * length


def comfort_beam(z, heading, length):
    """Sea on the beam hurts most: ``|z x t|^2 d``, never negative."""
    cross = z[..., 0] * heading[..., 1] - z[..., 1] * heading[..., 0]
    return cross * cross * length


COMFORT = {"linear": comfort_linear, "beam": comfort_beam}
COMFORT_MODELS = tuple(COMFORT)


@dataclass(frozen=True)
class CostModel:
    """Static choices of the cost: geometry, comfort model, field layout, quadrature.

    samples_per_leg: ``Q``, the pieces each leg is priced as.
    ensemble: for a field with ensemble members (``layout.members > 1``), how
      the members' costs combine into the one cost that is optimised:
      ``"mean"``, the expected cost under ``CostParams.member_weights``, or
      ``"worst"``, the largest cost over the members of non-zero weight.
    """

    geometry: Plane | Sphere
    comfort: str
    layout: FieldLayout
    samples_per_leg: int = DEFAULT_SAMPLES_PER_LEG
    ensemble: str = "mean"
    speed_loss: object = None  # a static speed-loss model (e.g. speed_loss.KwonSpeedLoss), None for F = 0
    exact_arrivals: bool = False  # arrival times by a sequential scan over legs (else fixed-point sweeps)

    @property
    def constant_speed(self) -> bool:
        """Speed over ground is the scenario's speed everywhere: no speed loss, no currents."""
        return self.speed_loss is None and self.layout.current is None

    @property
    def time_independent_speed(self) -> bool:
        """Pieces take the same time whenever they are sailed (steady sea and currents, or constant speed)."""
        current = self.layout.current
        sea_matters = self.speed_loss is not None and not self.layout.steady
        return not sea_matters and (current is None or current.steady)

    @property
    def ensemble_members(self) -> int:
        return self.layout.members

    def piece_comfort(self, z, heading, length):
        """Comfort of pieces; ``z`` may carry a member axis before its last (``(..., M, 2)``)."""
        if z.ndim == heading.ndim + 1:
            heading, length = heading[..., None, :], length[..., None]
        return COMFORT[self.comfort](z, heading, length)


def combine_members(member_values, weights, mode: str):
    """One number from per-member values ``(..., M)``: weighted mean, or max over weighted members."""
    if mode == "worst":
        return jnp.max(jnp.where(weights > 0, member_values, -jnp.inf), axis=-1)
    return jnp.sum(member_values * weights, axis=-1)


def response_vector(values, params: CostParams, has_wind: bool):
    """``z = Zw^T w + Zv^T v`` from sampled channels ``[w_e, w_n, (v_e, v_n)]``."""
    z = values[..., 0:2] @ params.Zw
    if has_wind:
        z = z + values[..., 2:4] @ params.Zv
    return z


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


def piece_hours(lengths, params: CostParams):
    """Hours to sail pieces of ``lengths`` nm: the constant speed through the water."""
    return lengths / params.speed


class LegCosts(NamedTuple):
    """Facts of legs priced as ``Q`` pieces each (leading shape ``L`` = the legs).

    For an ensemble field, comfort arrays carry a trailing member axis ``M``.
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


def price_legs(
    a, b, start_hours, params: CostParams, field: Field, model: CostModel, with_rates: bool = True
) -> LegCosts:
    """Price legs ``a -> b`` (any leading shape) departing at ``start_hours`` (hours since departure).

    Each leg is cut into ``Q`` equal pieces; each piece is sampled at its own
    first point at its own arrival time and charged with its own tangent.
    ``with_rates=False`` (static) leaves the time rates zero for callers that
    need only hours and comfort: it saves differentiating every piece in time.
    """
    return price_pieces(leg_geometry(a, b, model), start_hours, params, field, model, with_rates)


def price_pieces(
    legs: LegGeometry, start_hours, params: CostParams, field: Field, model: CostModel, with_rates: bool = True
) -> LegCosts:
    """Price legs of known geometry departing at ``start_hours`` (``with_rates``: see :func:`price_legs`)."""
    if not model.constant_speed:
        return _price_pieces_in_turn(legs, start_hours, params, field, model, with_rates)
    Q = model.samples_per_leg
    piece_length = legs.length / Q
    hours_each = piece_hours(piece_length, params)
    starts = start_hours[..., None] + hours_each[..., None] * jnp.arange(Q, dtype=piece_length.dtype)
    z, z_rate, inside = sample_response(field, model, params, legs.piece_points, starts)
    pieces = jnp.broadcast_to(piece_length[..., None], starts.shape)

    def comfort_of(z):
        return jnp.sum(model.piece_comfort(z, legs.piece_tangents, pieces), axis=len(starts.shape) - 1)

    comfort, rate = jax.jvp(comfort_of, (z,), (z_rate,))
    return LegCosts(
        length=legs.length,
        tangent=legs.tangent,
        hours=hours_each * Q,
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
    )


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
    """:func:`response_vector` for deterministic channels, written out by components (see :func:`over_ground`)."""

    def times(tensor, e, n):
        return e * tensor[..., 0, 0] + n * tensor[..., 1, 0], e * tensor[..., 0, 1] + n * tensor[..., 1, 1]

    east, north = times(params.Zw, channels[..., 0], channels[..., 1])
    if has_wind:
        wind_east, wind_north = times(params.Zv, channels[..., 2], channels[..., 3])
        east, north = east + wind_east, north + wind_north
    return jnp.stack([east, north], axis=-1)


def _sample_with_rates(field: Field, layout: FieldLayout, params: CostParams, points, hours):
    """Channels, their time rates (per hour) and inside flags at (point, time) pairs of any leading shape."""
    shape = points.shape[:-1]
    values, rates, inside = _sample_flat(field, layout, params, points, hours)
    tail = values.shape[1:]
    return values.reshape(shape + tail), rates.reshape(shape + tail), inside.reshape(shape)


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
    """Hours and comfort of pieces (any leading shape) from what is sampled at their first points.

    The speed through the water (``water``, else :func:`_water_speed_at`
    with ``window``) follows from the speed-loss model at the heading the ship
    would hold at its calm-water speed; the current then sets the speed over
    ground, the time and the heading the comfort model sees. Returns
    ``(hours, comfort), (headway, z)``.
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
    return (piece_length / ground, model.piece_comfort(z, heading, piece_length)), (headway, z)


PIECES_UNROLLED = 4  # pieces per trip of the scan: fused together, and a compiled size that stays bounded


def _price_pieces_in_turn(
    legs: LegGeometry, start_hours, params: CostParams, field: Field, model: CostModel, with_rates: bool = True
) -> LegCosts:
    """Pieces whose speed depends on what they meet (speed loss, currents): sailed one after another.

    Each piece's sample is taken when the ship gets there: a ``lax.scan`` over
    the pieces carries the clock (``PIECES_UNROLLED`` per trip, so the compiled
    program does not grow with ``Q``). Comfort, headings and time rates then
    follow for all pieces at once from the samples the scan took.

    Time rates (``with_rates``) by the chain rule rather than by
    differentiating the scan: with ``a_q``, ``b_q`` the rates of piece q's
    hours and comfort at its own start (from the sampler's time rates of the
    sea and the current), its start moves by ``D_q = prod_{j<q} (1 + a_j)``
    per hour of the leg's departure, so the leg's rates are ``sum a_q D_q``
    and ``sum b_q D_q``: the derivative forward mode through the scan gives,
    at a fraction of its cost (benchmarks/bench_physics.py).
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

        (_, comfort), (hours_change, comfort_change), (headway, zs) = jax.jvp(
            terms, (channels, current), (channel_rates, current_rates), has_aux=True
        )
        hours_rate, comfort_rate = _chained_rates(hours_change, comfort_change)
    else:  # the scan's speeds through the water: the speed-loss model is not run again
        (_, comfort), (headway, zs) = _piece_terms(channels, current, tangents, piece_length, params, model, water)
        hours_rate, comfort_rate = jnp.zeros_like(hours[0]), jnp.zeros_like(comfort[0])
    piece_inside, piece_headway = jnp.moveaxis(inside, 0, -1), jnp.moveaxis(headway, 0, -1)
    return LegCosts(
        length=legs.length,
        tangent=legs.tangent,
        hours=jnp.sum(hours, axis=0),
        comfort=jnp.sum(comfort, axis=0),
        time_rate=comfort_rate,
        inside=jnp.all(piece_inside, axis=-1),
        piece_points=legs.piece_points,
        piece_start_hours=jnp.moveaxis(starts, 0, -1),
        z=jnp.moveaxis(zs, 0, leg_axes),
        hours_rate=hours_rate,
        headway=jnp.all(piece_headway, axis=-1),
        piece_inside=piece_inside,
        piece_headway=piece_headway,
    )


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
        sea = _sample_with_rates(field, model.layout, params, point, time)
        flow = (None, None, None)
        if current_layout is not None:
            flow = _sample_with_rates(field.current, current_layout, params, point, time)
        water, window = _water_speed_at(sea[0], flow[0], tangent, params, model)
        (hours, _), _ = _piece_terms(sea[0], flow[0], tangent, piece_length, params, model, water)
        return time + hours, (hours, time, water, window, sea, flow)

    _, sailed = jax.lax.scan(piece, start_hours, (points, tangents), unroll=min(Q, PIECES_UNROLLED))
    return sailed


def _chained_rates(hours_change, comfort_change):
    """A leg's rates from its pieces' own (``(Q, ...)``): ``sum_q a_q D_q``, ``D_0 = 1``, ``D_{q+1} = D_q (1 + a_q)``.

    ``comfort_change`` may carry a trailing member axis.
    """
    moved = jnp.ones_like(hours_change[0])
    hours_rate, comfort_rate = jnp.zeros_like(hours_change[0]), jnp.zeros_like(comfort_change[0])
    members = comfort_change.ndim > hours_change.ndim
    for a, b in zip(hours_change, comfort_change):  # Q is static and small: elementwise, fused
        hours_rate = hours_rate + a * moved
        comfort_rate = comfort_rate + b * (moved[..., None] if members else moved)
        moved = moved * (1.0 + a)
    return hours_rate, comfort_rate


class RouteEvaluation(NamedTuple):
    """Per-leg facts of one padded route (capacity ``n``, ``n - 1`` legs).

    Legs at or beyond ``count - 1`` are padding: zero length, zero cost.
    """

    lengths: jax.Array  # (n-1,) nm
    tangents: jax.Array  # (n-1, 2)
    arrival_hours: jax.Array  # (n,) hours since departure at each waypoint
    z: jax.Array  # (n-1, Q, 2) response vector at each piece's first point; (n-1, Q, M, 2) for an ensemble
    leg_time_rate: jax.Array  # (n-1,) (or (n-1, M)) d(leg comfort)/d(its departure time), per hour
    leg_hours: jax.Array  # (n-1,)
    leg_comfort: jax.Array  # (n-1,) (ensemble: weighted mean over members, or the worst member's)
    leg_cost: jax.Array  # (n-1,) alpha * hours + (1 - alpha) * comfort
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


def segment_mask(capacity: int, count):
    """``(capacity - 1,)`` True for the route's real legs."""
    return jnp.arange(capacity - 1) < count - 1


def evaluate_route(
    points, count, params: CostParams, field: Field, model: CostModel, guess_arrival=None, guess_sweeps: int = 0
) -> RouteEvaluation:
    """Exact cost of one padded route ``points[(n, 2)]`` with ``count`` real waypoints.

    ``guess_arrival``: ``(n,)`` guessed arrival times, e.g. those of the chain
    a move starts from, improved by ``guess_sweeps`` (static) fixed-point
    sweeps. Where speed depends on a changing sea, the legs are then priced
    once at the guessed times and a Newton step on the timetable (each leg's
    time and comfort corrected to first order in the shift of its departure)
    gives the arrival times: its error is of second order in the guess's. A
    move's guess is within a few thousandths of an hour, which leaves errors
    far below the kernel's float32 resolution (and far below those of the
    fixed-point sweeps used without a guess; ``model.exact_arrivals`` scans
    the legs in turn instead).
    """
    capacity = points.shape[0]
    mask = segment_mask(capacity, count)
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
    return arrival_times(jnp.where(mask, legs.hours, 0.0)), legs


def _sail_legs_in_turn(geometry: LegGeometry, params, field, model, mask):
    """Exact arrival times: a scan over the legs, each departing when the last one arrives."""

    def leg(time, item):
        one, real = item
        priced = price_pieces(one, time, params, field, model)
        return time + jnp.where(real, priced.hours, 0.0), priced

    start = jnp.zeros((), geometry.length.dtype)
    _, legs = jax.lax.scan(leg, start, (geometry, mask))
    return arrival_times(jnp.where(mask, legs.hours, 0.0)), legs


def _assemble(legs: LegCosts, arrival, mask, params: CostParams, model: CostModel) -> RouteEvaluation:
    """Totals of priced legs, padding masked, ensemble members combined."""
    alpha = params.alpha
    leg_hours = jnp.where(mask, legs.hours, 0.0)
    T = jnp.sum(leg_hours)
    ensemble = model.layout.members > 1
    member_mask = mask[:, None] if ensemble else mask
    member_leg_comfort = jnp.where(member_mask, legs.comfort, 0.0)
    rate = jnp.where(member_mask, legs.time_rate, 0.0)
    if ensemble:
        member_S = alpha * T + (1.0 - alpha) * jnp.sum(member_leg_comfort, axis=0)
        weights = params.member_weights
        if model.ensemble == "worst":
            leg_comfort = member_leg_comfort[:, jnp.argmax(jnp.where(weights > 0, member_S, -jnp.inf))]
        else:
            leg_comfort = member_leg_comfort @ weights
        S = combine_members(member_S, weights, model.ensemble)
    else:
        leg_comfort = member_leg_comfort
        S = alpha * T + (1.0 - alpha) * jnp.sum(leg_comfort)
        member_leg_comfort, member_S = leg_comfort[:, None], S[None]
    return RouteEvaluation(
        lengths=jnp.where(mask, legs.length, 0.0),
        tangents=legs.tangent,
        arrival_hours=arrival,
        z=legs.z,
        leg_time_rate=rate,
        leg_hours=leg_hours,
        leg_comfort=leg_comfort,
        leg_cost=alpha * leg_hours + (1.0 - alpha) * leg_comfort,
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
    )


def route_cost(points, count, params, field, model):
    """Total cost ``S`` of one padded route (differentiable in ``points``)."""
    return evaluate_route(points, count, params, field, model).S
