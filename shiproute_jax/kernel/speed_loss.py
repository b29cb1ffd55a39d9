"""Involuntary speed loss in wind and waves: Kwon's semi-empirical model (docs/model.md, Speed loss).

Kwon, Y.J. (2008), "Speed loss due to added resistance in wind and waves",
The Naval Architect, RINA, March 2008, pp. 14-16 (the Townsin-Kwon form; the
same tables are quoted by Lu, Turan & Boulougouris 2013 and by the ITTC).
The percentage speed loss is

    100 dV / V = C_beta * C_U * C_Form

* ``C_Form`` (ship form), with ``BN`` the Beaufort number and ``D`` the
  displacement volume (m^3): all ships but container ships,
  laden ``0.5 BN + BN^6.5 / (2.7 D^(2/3))``, ballast
  ``0.7 BN + BN^6.5 / (2.7 D^(2/3))``; container ships (normal loading)
  ``0.7 BN + BN^6.5 / (22 D^(2/3))``.
* ``C_beta`` (direction), by the encounter angle ``theta`` between the heading
  and the direction the weather comes FROM (0 = head): ``2 C_beta`` is 2.0
  (head, 0-30 deg), ``1.7 - 0.03 (BN - 4)^2`` (bow, 30-60),
  ``0.9 - 0.06 (BN - 6)^2`` (beam, 60-150), ``0.4 - 0.03 (BN - 8)^2``
  (following, 150-180). A boundary angle belongs to the sector before it.
* ``C_U`` (speed), a quadratic in the Froude number ``Fn = V / sqrt(g L)``,
  one row per block coefficient (``_CU_ROWS``); rows 0.55-0.70 are "normal",
  rows 0.75-0.85 exist for "laden or normal" and for "ballast".

Choices this module makes where the publication is silent:

* ``C_U`` is interpolated linearly in ``Cb`` between the tabulated rows, with
  ``Cb`` clamped to [0.55, 0.85]. A ship in ballast below Cb 0.75 uses the
  normal rows (the table has no ballast row there).
* The published sector polynomials and ``C_U`` rows go negative outside the
  ranges they were fitted to (following sea at low BN, full hulls at high Fn);
  each is clamped at 0, so weather never speeds the ship up, and the loss
  fraction is clamped to [0, ``MAX_LOSS_FRACTION``].
* ``BN = (U / 0.836)^(2/3)`` from the 10 m wind speed ``U`` (m/s), the WMO
  relation ``U = 0.836 BN^(3/2)``, continuous and clipped to [0, 12]. Without
  wind, ``U`` is taken from the significant wave height of a fully developed
  (Pierson-Moskowitz) sea, ``Hs = 0.0246 U^2``, and the wave direction gives
  ``theta``.
* ``smooth=True`` replaces each sector step by a quintic smoothstep over
  +-``SMOOTH_HALF_WIDTH_DEG``, so ``C_beta`` has a continuous derivative in
  ``theta`` and equals the published step exactly farther from a boundary.

Everything is pure ``jax.numpy`` and broadcasts; the string and bool options
are static Python arguments, the ship's numbers are arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

KNOT_MS = 1852.0 / 3600.0  # m/s per knot
STANDARD_GRAVITY = 9.80665  # m/s^2
BEAUFORT_WIND_MS = 0.836  # WMO: U = 0.836 BN^(3/2), U in m/s at 10 m
BEAUFORT_MAX = 12.0
PM_HS_PER_WIND2 = 0.0246  # fully developed sea: Hs (m) = 0.0246 U10^2 (m/s)
SECTOR_BOUNDS_DEG = (30.0, 60.0, 150.0)
SMOOTH_HALF_WIDTH_DEG = 3.0
MAX_LOSS_FRACTION = 0.99
LOADINGS = ("laden", "normal", "ballast")  # "normal" is Kwon's name for laden rows of C_U
HULLS = ("general", "container")

CB_NODES = (0.55, 0.60, 0.65, 0.70, 0.75, 0.80, 0.85)
# C_U = c0 + c1 Fn + c2 Fn^2, Kwon (2008) table, one row per CB_NODES entry.
_CU_ROWS_NORMAL = (
    (1.7, -1.4, -7.4),
    (2.2, -2.5, -9.7),
    (2.6, -3.7, -11.6),
    (3.1, -5.3, -12.4),
    (2.4, -10.6, -9.5),
    (2.6, -13.1, -15.1),
    (3.1, -18.7, 28.0),
)
_CU_ROWS_BALLAST = _CU_ROWS_NORMAL[:4] + (
    (2.6, -12.5, -13.5),
    (3.0, -16.3, -21.6),
    (3.4, -20.9, 31.8),
)
_CU_ROWS = {"laden": _CU_ROWS_NORMAL, "normal": _CU_ROWS_NORMAL, "ballast": _CU_ROWS_BALLAST}

__all__ = [
    "KwonSpeedLoss",
    "ShipParticulars",
    "beaufort_from_wave_height",
    "beaufort_from_wind",
    "direction_coefficient",
    "encounter_angle",
    "encounter_window",
    "form_coefficient",
    "froude_number",
    "kwon_speed_change",
    "sector_coefficients",
    "speed_coefficient",
]


def _check(loading: str, hull: str = "general") -> None:
    if loading not in LOADINGS:
        raise ValueError(f"loading must be one of {LOADINGS}, got {loading!r}")
    if hull not in HULLS:
        raise ValueError(f"hull must be one of {HULLS}, got {hull!r}")


def _safe_power(x, exponent):
    """``x^exponent`` for ``x >= 0`` with a finite (zero) gradient at ``x = 0``."""
    positive = x > 0
    # exp(e log x) rather than x**e: the same value, and its derivative reuses
    # the value (jnp.power's computes a second power), which matters because
    # every piece of every proposal differentiates Kwon's model in time.
    return jnp.where(positive, jnp.exp(exponent * jnp.log(jnp.where(positive, x, 1.0))), 0.0)


def _squared_norm(vector):
    """Squared Euclidean norm over a last axis of 2, from components (no reduction)."""
    return vector[..., 0] * vector[..., 0] + vector[..., 1] * vector[..., 1]


def _norm(vector):
    """Euclidean norm over the last axis (of 2), with a zero (not NaN) gradient at 0."""
    squared = _squared_norm(vector)
    positive = squared > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, squared, 1.0)), 0.0)


def beaufort_from_wind(wind_speed_ms):
    """Beaufort number from the 10 m wind speed (m/s): ``(U / 0.836)^(2/3)`` in [0, 12]."""
    bn = _safe_power(jnp.maximum(wind_speed_ms, 0.0) / BEAUFORT_WIND_MS, 2.0 / 3.0)
    return jnp.clip(bn, 0.0, BEAUFORT_MAX)


def beaufort_from_wave_height(hs_m):
    """Beaufort number of the wind that raises a fully developed sea of height ``hs_m`` (m).

    Pierson-Moskowitz ``Hs = 0.0246 U^2`` gives ``U = sqrt(Hs / 0.0246)``, then
    :func:`beaufort_from_wind`; so ``BN = (Hs / 0.0246)^(1/3) / 0.836^(2/3)``.
    """
    wind = _safe_power(jnp.maximum(hs_m, 0.0) / PM_HS_PER_WIND2, 0.5)
    return beaufort_from_wind(wind)


def encounter_angle(heading_unit, weather_vector):
    """Angle (degrees, [0, 180]) between the heading and where the weather comes FROM.

    ``weather_vector`` points where the weather goes (wind: where the air moves;
    waves: where they propagate), so the weather comes from ``-weather_vector``;
    a ship heading against it has 0 (head sea), one running with it 180. Both
    arguments are ``(..., 2)`` (east, north); neither needs unit length. A zero
    weather vector gives 0 (with a zero gradient), where the loss vanishes anyway.
    """
    cross, dot = _encounter_components(heading_unit, weather_vector)
    return jnp.degrees(jnp.arctan2(jnp.abs(cross), dot))


def _encounter_components(heading_unit, weather_vector):
    """``h x s`` and ``h . s`` with ``s = -weather`` the direction the weather comes from (calm: 0 and 1)."""
    # Components, not reductions over a last axis of 2: this runs at every piece of every proposal.
    hx, hy = heading_unit[..., 0], heading_unit[..., 1]
    sx, sy = -weather_vector[..., 0], -weather_vector[..., 1]
    calm = (sx == 0) & (sy == 0)
    return jnp.where(calm, 0.0, hx * sy - hy * sx), jnp.where(calm, 1.0, hx * sx + hy * sy)


def _sector_values(bn):
    """``C_beta`` of the head, bow, beam and following sectors at ``bn``: a tuple of four arrays."""
    # Four arrays rather than one stacked on a last axis of 4: elementwise work
    # on such a short last axis is several times slower on a CPU, and this runs
    # at every piece of every proposal.
    bow = 1.7 - 0.03 * (bn - 4.0) ** 2
    beam = 0.9 - 0.06 * (bn - 6.0) ** 2
    following = 0.4 - 0.03 * (bn - 8.0) ** 2
    return (jnp.ones_like(bn),) + tuple(jnp.maximum(sector, 0.0) / 2.0 for sector in (bow, beam, following))


def sector_coefficients(bn):
    """``C_beta`` of the head, bow, beam and following sectors at ``bn``, stacked on a last axis of 4.

    The published ``2 C_beta`` polynomials, halved and clamped at 0.
    """
    return jnp.stack(_sector_values(bn), axis=-1)


def _smoothstep(t):
    """Quintic ``0 -> 1`` on ``t`` in [0, 1], flat (C^2) at both ends, constant outside."""
    t = jnp.clip(t, 0.0, 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def direction_coefficient(theta_deg, bn, smooth: bool = True):
    """Kwon's direction reduction coefficient ``C_beta`` (not ``2 C_beta``).

    ``smooth=False``: the published step function of ``theta_deg``;
    ``smooth=True``: each step blended over +-``SMOOTH_HALF_WIDTH_DEG`` around
    30, 60 and 150 deg, identical to the step farther away.
    """
    theta_deg, bn = jnp.broadcast_arrays(theta_deg, bn)
    sectors = _sector_values(bn)
    if not smooth:
        index = sum((theta_deg > bound).astype(jnp.int32) for bound in SECTOR_BOUNDS_DEG)
        return jnp.take_along_axis(jnp.stack(sectors, axis=-1), index[..., None], axis=-1)[..., 0]
    value = sectors[0]
    for i, bound in enumerate(SECTOR_BOUNDS_DEG):
        t = (theta_deg - bound + SMOOTH_HALF_WIDTH_DEG) / (2.0 * SMOOTH_HALF_WIDTH_DEG)
        value = value + (sectors[i + 1] - sectors[i]) * _smoothstep(t)
    return value


_BLEND_TAN_LIMIT = 0.06  # beyond tan(3.4 deg): outside every blend window of +-SMOOTH_HALF_WIDTH_DEG


# The windows of the three bounds (30, 60, 150 deg, +-3 deg) are disjoint, so
# an encounter angle can lie in one at most: below 45 deg only the first's,
# from 45 to 105 deg only the second's, beyond only the third's.
_REGION_SPLITS_DEG = (45.0, 105.0)


def _beyond(cross, dot, angle_deg: float):
    """``theta > angle`` for ``theta = atan2(cross, dot)``, ``cross >= 0``: the sign of ``sin(theta - angle)``."""
    return cross * math.cos(math.radians(angle_deg)) - dot * math.sin(math.radians(angle_deg)) > 0


def _blend_window(cross, dot):
    """The one blend ``theta`` can be in: ``(region, t)``, ``t = (theta - bound + 3 deg) / 6 deg``.

    ``region`` (0., 1. or 2.: ``theta`` below 45, from 45 to 105, beyond 105
    deg) picks the bound (30, 60 or 150 deg); ``t`` is clipped to [0, 1] by
    the smoothstep, and the blend is exactly 0 or 1 outside the window.
    """
    past_first, past_second = (_beyond(cross, dot, split) for split in _REGION_SPLITS_DEG)
    region = past_first.astype(cross.dtype) + past_second.astype(cross.dtype)
    trig = [(math.cos(math.radians(b)), math.sin(math.radians(b))) for b in SECTOR_BOUNDS_DEG]
    cos_b = _pick(region, *(c for c, _ in trig))
    sin_b = _pick(region, *(s for _, s in trig))
    across = cross * cos_b - dot * sin_b  # |v| sin(theta - bound)
    along = dot * cos_b + cross * sin_b  # |v| cos(theta - bound): positive within 45 deg of the bound
    ahead = along > 0
    ratio = across / jnp.where(ahead, along, 1.0)
    x = jnp.where(ahead, jnp.clip(ratio, -_BLEND_TAN_LIMIT, _BLEND_TAN_LIMIT), jnp.sign(across) * _BLEND_TAN_LIMIT)
    x2 = x * x
    angle = x * (1.0 + x2 * (-1.0 / 3.0 + x2 * (1.0 / 5.0 + x2 * (-1.0 / 7.0 + x2 / 9.0))))
    return region, (jnp.degrees(angle) + SMOOTH_HALF_WIDTH_DEG) / (2.0 * SMOOTH_HALF_WIDTH_DEG)


def _pick(region, first, second, third):
    """Per sample, the value of the region ``theta`` is in (``region`` 0: below 45, 1: 45 to 105, 2: beyond 105 deg)."""
    return jnp.where(region > 1.5, third, jnp.where(region > 0.5, second, first))


def encounter_window(heading_unit, weather_vector):
    """The blend window of the smoothed sectors the encounter angle lies in: ``(region, t)`` (:func:`_blend_window`).

    Depends only on the heading and the weather's direction; computed once,
    it can be passed to :func:`kwon_speed_change` (``window=``) where the
    model is evaluated again at the same sample (the kernel's time rates).
    """
    cross, dot = _encounter_components(heading_unit, weather_vector)
    return _blend_window(jnp.abs(cross), dot)


def _smooth_direction_from_components(cross, dot, bn, window=None):
    """``direction_coefficient(theta, bn, smooth=True)`` from ``|h x s|`` and ``h . s`` (``theta = atan2``), without it.

    Only one blend can be between 0 and 1 (:func:`_blend_window`), and it
    needs ``theta - bound`` only inside its window of +-3 deg: there
    ``tan(theta - bound) = (|x| cos b - d sin b) / (d cos b + |x| sin b)`` (no
    normalising), and ``atan`` of a number below 0.06 is its series to
    ``x^9`` (error below 1e-14). Outside the window the tangent is clamped, so
    the blend is exactly 0 or 1, as the step's. The arctangent is the costliest
    operation of the model, and it runs at every piece. ``window``: the
    ``(region, t)`` of these ``cross`` and ``dot`` if known already
    (:func:`encounter_window`). Differentiated, it uses
    :func:`_smooth_direction_jvp`'s closed-form derivative, which needs no
    derivative of the window.
    """
    region, t = jax.lax.stop_gradient(_blend_window(cross, dot) if window is None else window)
    return _direction_in_window(cross, dot, bn, region, t)


@jax.custom_jvp
def _direction_in_window(cross, dot, bn, region, t):
    """The smoothed ``C_beta`` in blend window ``(region, t)`` of ``cross``, ``dot``."""
    sectors = _sector_values(bn)
    low = _pick(region, *sectors[:3])
    high = _pick(region, *sectors[1:])
    return low + (high - low) * _smoothstep(t)


def _sector_slopes(bn):
    """``d C_beta / d BN`` of each sector (zero where the clamp at 0 holds), matching :func:`_sector_values`."""
    bow, beam, following = 1.7 - 0.03 * (bn - 4.0) ** 2, 0.9 - 0.06 * (bn - 6.0) ** 2, 0.4 - 0.03 * (bn - 8.0) ** 2
    return (
        jnp.zeros_like(bn),
        jnp.where(bow > 0, -0.03 * (bn - 4.0), 0.0),
        jnp.where(beam > 0, -0.06 * (bn - 6.0), 0.0),
        jnp.where(following > 0, -0.03 * (bn - 8.0), 0.0),
    )


@_direction_in_window.defjvp
def _smooth_direction_jvp(primals, tangents):
    """The blend's derivative in closed form: ``d theta = (d dx - x dd) / (x^2 + d^2)``, ``d t = d theta / 6 deg``.

    Inside the blend window the series is the angle itself (slope 1); outside,
    the clamped position gives a flat smoothstep. So the tangent needs no
    derivative of the series, the clamps or the divisions: one quotient for
    the turn of the encounter angle (the window's own tangents are not used).
    """
    cross, dot, bn, region, t = primals
    d_cross, d_dot, d_bn = tangents[:3]
    sectors, slopes = _sector_values(bn), _sector_slopes(bn)
    size = cross * cross + dot * dot
    turn = jnp.where(size > 0, (dot * d_cross - cross * d_dot) / jnp.where(size > 0, size, 1.0), 0.0)
    turn = turn * (180.0 / math.pi) / (2.0 * SMOOTH_HALF_WIDTH_DEG)  # d t per unit change of the inputs
    low, high = _pick(region, *sectors[:3]), _pick(region, *sectors[1:])
    low_slope, high_slope = _pick(region, *slopes[:3]), _pick(region, *slopes[1:])
    u = jnp.clip(t, 0.0, 1.0)
    blend, blend_slope = _smoothstep(t), 30.0 * u * u * (1.0 - u) * (1.0 - u)
    value = low + (high - low) * blend
    tangent = (low_slope + (high_slope - low_slope) * blend) * d_bn + (high - low) * blend_slope * turn
    return value, tangent


def froude_number(speed_kn, length_m):
    """``Fn = V / sqrt(g L)`` with ``V`` in m/s from knots and ``L`` in m."""
    return speed_kn * KNOT_MS / jnp.sqrt(STANDARD_GRAVITY * length_m)


def speed_coefficient(froude, block_coefficient, loading: str = "laden"):
    """Kwon's speed reduction coefficient ``C_U(Fn, Cb)``, clamped at 0.

    Each tabulated row is evaluated at ``froude``; between rows ``C_U`` is
    linear in ``Cb``, and ``Cb`` is clamped to [0.55, 0.85].
    """
    _check(loading)
    froude, block_coefficient = jnp.broadcast_arrays(froude, block_coefficient)
    dtype = jnp.result_type(froude, block_coefficient)
    rows = jnp.asarray(_CU_ROWS[loading], dtype=dtype)  # (7, 3)
    f = froude[..., None]
    row_values = rows[:, 0] + f * (rows[:, 1] + f * rows[:, 2])  # (..., 7)
    step = CB_NODES[1] - CB_NODES[0]
    position = (jnp.clip(block_coefficient, CB_NODES[0], CB_NODES[-1]) - CB_NODES[0]) / step
    lower = jnp.clip(jnp.floor(position), 0, len(CB_NODES) - 2).astype(jnp.int32)
    weight = position - lower
    below = jnp.take_along_axis(row_values, lower[..., None], axis=-1)[..., 0]
    above = jnp.take_along_axis(row_values, lower[..., None] + 1, axis=-1)[..., 0]
    return jnp.maximum(below + weight * (above - below), 0.0)


def form_coefficient(bn, displacement_m3, loading: str = "laden", hull: str = "general", bn_power=None):
    """Kwon's ship form coefficient ``C_Form(BN, displacement)``.

    ``hull="container"`` uses the container-ship row (published for normal
    loading only) whatever ``loading`` is. ``bn_power``: ``BN^6.5`` if the
    caller has it already.
    """
    _check(loading, hull)
    if hull == "container":
        linear, divisor = 0.7, 22.0
    else:
        linear, divisor = (0.7 if loading == "ballast" else 0.5), 2.7
    bn_power = _safe_power(bn, 6.5) if bn_power is None else bn_power
    return linear * bn + bn_power / (divisor * jnp.power(displacement_m3, 2.0 / 3.0))


def _beaufort_and_power(squared):
    """``BN = min(squared^(1/3), 12)`` and ``BN^6.5`` from one logarithm (``squared = (U / 0.836)^2``)."""
    positive = squared > 0
    log_squared = jnp.log(jnp.where(positive, squared, 1.0))
    capped = log_squared >= 3.0 * math.log(BEAUFORT_MAX)
    live = positive & ~capped
    bn = jnp.where(capped, BEAUFORT_MAX, jnp.where(live, jnp.exp(log_squared / 3.0), 0.0))
    power = jnp.where(capped, BEAUFORT_MAX**6.5, jnp.where(live, jnp.exp(log_squared * (6.5 / 3.0)), 0.0))
    return bn, power


def kwon_speed_change(
    speed_kn,
    wind_vector_ms,
    wave_vector_m,
    heading_unit,
    length_m,
    block_coefficient,
    displacement_m3,
    loading: str = "laden",
    hull: str = "general",
    has_wind: bool = True,
    smooth: bool = True,
    arctangent: bool = True,
    window=None,
):
    """Speed change ``F = -dV`` (knots, <= 0) by Kwon (2008); see docs/model.md, Speed loss.

    Args:
      speed_kn: calm-water speed through the water, knots.
      wind_vector_ms: ``(..., 2)`` 10 m wind, where the air moves TO (east,
        north), m/s; ignored (may be None) when ``has_wind`` is False.
      wave_vector_m: ``(..., 2)`` wave propagation vector of length Hs, m; used
        only when ``has_wind`` is False (BN from Hs, theta from the waves).
      heading_unit: ``(..., 2)`` unit vector of the ship's heading (east, north).
      length_m, block_coefficient, displacement_m3: ship particulars (m, -, m^3).
      loading: "laden" (or "normal") or "ballast"; hull: "general" or
        "container"; smooth: smoothed direction sectors (default, for
        gradients) or the published steps. All four are static.
      arctangent (static, smoothed sectors only): the encounter angle by its
        arctangent (the reference form) or, False, the blends from the
        angle's tangent near each bound, with a closed-form derivative (the
        kernel's form: cheaper to evaluate and to differentiate; the same
        values to 1e-14 and derivatives to 1e-9,
        :func:`_smooth_direction_from_components`).
      window: with ``arctangent=False``, the encounter's blend window if
        known (:func:`encounter_window` of ``heading_unit`` and the weather).
    """
    _check(loading, hull)
    if has_wind:
        weather = wind_vector_ms
        # (U / 0.836)^(2/3) as (U^2 / 0.836^2)^(1/3): no square root to differentiate.
        bn, bn_power = _beaufort_and_power(_squared_norm(wind_vector_ms) / BEAUFORT_WIND_MS**2)
    else:
        weather = wave_vector_m
        bn, bn_power = beaufort_from_wave_height(_norm(wave_vector_m)), None
    if smooth and not arctangent:
        cross, dot = _encounter_components(heading_unit, weather)
        c_beta = _smooth_direction_from_components(jnp.abs(cross), dot, bn, window)
    else:
        c_beta = direction_coefficient(encounter_angle(heading_unit, weather), bn, smooth=smooth)
    c_u = speed_coefficient(froude_number(speed_kn, length_m), block_coefficient, loading)
    c_form = form_coefficient(bn, displacement_m3, loading, hull, bn_power)
    fraction = jnp.clip(c_beta * c_u * c_form / 100.0, 0.0, MAX_LOSS_FRACTION)  # dV / V
    return -speed_kn * fraction


class ShipParticulars(NamedTuple):
    """The ship's numbers Kwon's model needs (arrays, so a new ship does not recompile)."""

    length_m: jax.Array  # length between perpendiculars, m
    block_coefficient: jax.Array
    displacement_m3: jax.Array  # displacement volume, m^3


@dataclass(frozen=True)
class KwonSpeedLoss:
    """Kwon (2008) speed loss as a static, hashable model choice.

    ``has_wind`` must match the field: channels ``[wave_e, wave_n, wind_e,
    wind_n]`` when True, ``[wave_e, wave_n]`` when False (BN from Hs).
    """

    loading: str = "laden"
    hull: str = "general"
    smooth: bool = True
    has_wind: bool = True

    def __post_init__(self):
        _check(self.loading, self.hull)

    def window(self, sampled_channels, heading_unit):
        """The blend window (:func:`encounter_window`) of the weather that sets the direction; None with steps."""
        if not self.smooth:
            return None
        return encounter_window(
            heading_unit, sampled_channels[..., 2:4] if self.has_wind else sampled_channels[..., :2]
        )

    def speed_change(
        self, speed_kn, sampled_channels, heading_unit, particulars: ShipParticulars, arctangent=True, window=None
    ):
        """``F`` in knots (<= 0) at each sample; ``sampled_channels`` is ``(..., 2 or 4)``; ``window``: see ``window``."""
        wind = sampled_channels[..., 2:4] if self.has_wind else None
        return kwon_speed_change(
            speed_kn,
            wind,
            sampled_channels[..., 0:2],
            heading_unit,
            particulars.length_m,
            particulars.block_coefficient,
            particulars.displacement_m3,
            loading=self.loading,
            hull=self.hull,
            has_wind=self.has_wind,
            smooth=self.smooth,
            arctangent=arctangent,
            window=window,
        )
