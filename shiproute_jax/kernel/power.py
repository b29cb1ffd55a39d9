"""The ship's power through the water: the SWOPP3 benchmark ship's closed form (docs/model.md, Power).

The open weather-routing benchmark SWOPP3 describes its 88 m general cargo
ship (no sails) by a closed form fitted to its resistance in calm water, in
wind and in waves:

``P = max(0, K_h v^3 + K_a v (V_R u_x - v^2) + A_w H^2 v^1.5 exp(-K_w theta^3))`` kW,

with ``v`` the speed through the water (m/s), ``u_x = v - wind . h`` and
``u_y = |wind x h|`` the apparent wind along and across the heading ``h``,
``V_R = sqrt(u_x^2 + u_y^2)``, ``H`` the significant wave height (m) and
``theta`` in [0, pi] the angle between the heading and the direction the
waves come from (0: head seas, pi: following seas). The first term is the
calm-water resistance, the second the wind's added resistance over calm air,
the third the waves' added resistance.

Everything here is a pure function of arrays (any leading shape), smooth
where the physics is (the angle comes from an ``atan2``, whose derivative is
finite wherever there are waves), so the optimiser can differentiate it.
The optimiser's float32 kernel takes the angle from a polynomial
(:func:`fast_angle`, within 6e-9 rad of ``atan2``, below float32's
resolution): XLA's ``atan2`` runs one element at a time on a CPU, some forty
times slower, and made the power twice the cost of the whole route's pricing.
The reported cost (``exact``) uses ``atan2``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

MS_PER_KNOT = 0.514444  # the project's conversion, as written in docs/model.md
DEFAULT_COEFFICIENTS = {"K_h": 969.0 / 226.0, "K_a": 0.153125, "A_w": 11.1395, "K_w": 125.0 / 432.0}


class PowerCoefficients(NamedTuple):
    """The four numbers of the closed form (arrays; a study may give each problem its own)."""

    K_h: object
    K_a: object
    A_w: object
    K_w: object


def power_kw(water_knots, heading, wave, wind, coefficients: PowerCoefficients, exact: bool = True):
    """Power (kW) through the water at ``water_knots`` on ``heading`` in ``wave`` (m) and ``wind`` (m/s).

    ``heading`` is a unit vector ``(..., 2)``; ``wave`` the propagation
    vector (``|wave| = Hs``, pointing where the waves go) and ``wind`` the
    wind vector (where the air goes), each ``(..., 2)``, or ``wind`` None for
    calm air. Never negative. ``exact=False`` (static): the encounter angle
    from :func:`fast_angle`.
    """
    v = water_knots * MS_PER_KNOT
    hx, hy = heading[..., 0], heading[..., 1]
    calm = coefficients.K_h * v * v * v
    if wind is None:
        air = 0.0
    else:
        wx, wy = wind[..., 0], wind[..., 1]
        along = v - (wx * hx + wy * hy)
        across = wx * hy - wy * hx
        apparent = jnp.sqrt(jnp.maximum(along * along + across * across, 1e-30))
        air = coefficients.K_a * v * (apparent * along - v * v)
    return jnp.maximum(calm + air + _wave_term(v, hx, hy, wave, coefficients, exact), 0.0)


def _wave_term(v, hx, hy, wave, coefficients: PowerCoefficients, exact: bool):
    """``A_w H^2 v^1.5 exp(-K_w theta^3)``; zero in a calm sea (where theta is undefined)."""
    ex, ey = wave[..., 0], wave[..., 1]
    height_squared = ex * ex + ey * ey
    waves = height_squared > 0
    # The waves come from -wave: theta = angle(h, -wave), from the cross and dot products.
    # A calm sample gets a stand-in direction, so that neither value nor derivative is NaN there.
    ex, ey = jnp.where(waves, ex, 1.0), jnp.where(waves, ey, 0.0)
    across, along = jnp.abs(hx * ey - hy * ex), -(hx * ex + hy * ey)
    theta = jnp.arctan2(across, along) if exact else fast_angle(across, along)
    added = coefficients.A_w * height_squared * v * jnp.sqrt(v) * jnp.exp(-coefficients.K_w * theta * theta * theta)
    return jnp.where(waves, added, 0.0)


# atan(z) = z p(z^2) on [0, 1]: a minimax fit (Lawson's iteration) of degree 9 in z^2, error 5.8e-9.
_ATAN = (
    0.9999998863827456,
    -0.33332597027231675,
    0.1998590675605692,
    -0.14161229137140485,
    0.10498945898216315,
    -0.07234857029924964,
    0.03978121979291725,
    -0.01440135562572814,
    0.0024567240037552257,
)


def fast_angle(y, x):
    """``atan2(y, x)`` for ``y >= 0``, in [0, pi], by a polynomial: vectorised, within 6e-9 rad."""
    ax = jnp.abs(x)
    low, high = jnp.minimum(y, ax), jnp.maximum(y, ax)
    z = low / jnp.where(high > 0, high, 1.0)
    s = z * z
    series = _ATAN[-1]
    for c in reversed(_ATAN[:-1]):
        series = c + s * series
    angle = z * series
    angle = jnp.where(y > ax, 0.5 * jnp.pi - angle, angle)
    return jnp.where(x < 0, jnp.pi - angle, angle)


def magnitude(vector):
    """``|vector|`` of ``(..., 2)`` vectors (a wave's Hs in m, a wind's speed in m/s); its derivative is 0, not NaN, at 0."""
    squared = vector[..., 0] * vector[..., 0] + vector[..., 1] * vector[..., 1]
    return jnp.where(squared > 0, jnp.sqrt(jnp.where(squared > 0, squared, 1.0)), 0.0)
