"""What a route's cost depends on: the static model (code paths) and the dynamic numbers (arrays).

``S = w_T T + w_C C + w_E E``: the voyage time ``T`` (hours), a comfort line
integral ``C`` of ``z = Zv^T v + Zw^T w`` (wind ``v``, waves ``w``) and the
energy ``E`` (MWh) the ship's power takes. The paper's objective is
``w_T = alpha``, ``w_C = 1 - alpha``, ``w_E = 0``.

Everything that fixes a code path (geometry, comfort model, field layout,
``Q``, ensemble combination, speed loss, power, limits, a deadline) is in the
static :class:`CostModel`; every number is an array in :class:`CostParams`,
so a new alpha, speed, departure, arrival or field of the same shape never
recompiles. Where to extend: a comfort model is one function in ``COMFORT``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .field import FieldLayout
from .geometry import Plane, Sphere
from .power import PowerCoefficients

ENSEMBLE_MODES = ("mean", "worst")
DEFAULT_SAMPLES_PER_LEG = 4


class VoyageParams(NamedTuple):
    """The numbers of a voyage planned by energy, arrival time and weather limits (arrays; vmappable).

    energy_weight: ``w_E``, per MWh. power: the power model's coefficients.
    arrival_hours: the latest arrival, hours after departure; the kernel
      charges ``late_weight`` per hour later (the reported cost calls a late
      route infeasible).
    max_wave_height (m), max_wind (m/s): the limits (inf: none); the kernel
      charges ``limit_weight`` per nm sailed times the relative excess over a
      limit (the reported cost calls such a route infeasible).
    min_speed, max_speed: the range of a leg's speed through the water (kn)
      when the speeds are free (the speed moves keep to it).
    """

    energy_weight: jax.Array
    power: PowerCoefficients
    arrival_hours: jax.Array
    late_weight: jax.Array
    max_wave_height: jax.Array
    max_wind: jax.Array
    limit_weight: jax.Array
    min_speed: jax.Array
    max_speed: jax.Array


class CostParams(NamedTuple):
    """Dynamic numbers of the cost (arrays; vmappable).

    time_weight, comfort_weight: ``w_T`` per hour and ``w_C`` per unit of C
      (the paper: ``alpha`` and ``1 - alpha``). speed: knots, the water speed
      of every leg whose route carries no speeds of its own. Zw, Zv: (2, 2)
      response tensors. departure_offset: hours from the field's time origin
      to departure.
    member_weights: ``(M,)`` for an ensemble field, the probability of each
      member (they sum to 1; a one-hot vector selects one member); None for a
      deterministic field.
    land_weight: energy per nm of missing provable clearance from land (the
      kernel's penalty, set per problem from its own cost scale).
    ship: the speed-loss model's particulars (``speed_loss.ShipParticulars``) when it has one.
    voyage: :class:`VoyageParams` when the model prices power, limits or a deadline; else None.
    """

    time_weight: jax.Array
    comfort_weight: jax.Array
    speed: jax.Array
    Zw: jax.Array
    Zv: jax.Array
    departure_offset: jax.Array
    member_weights: jax.Array | None = None
    land_weight: jax.Array | float = 0.0
    ship: object = None
    voyage: VoyageParams | None = None


def paper_weights(alpha, dtype):
    """``(w_T, w_C) = (alpha, 1 - alpha)`` in ``dtype``, rounded as the kernel's ``1 - alpha`` would be."""
    alpha = jnp.asarray(alpha, dtype)
    return alpha, jnp.asarray(1.0, dtype) - alpha


def make_params(alpha, speed, Zw=None, Zv=None, departure_offset=0.0, dtype=jnp.float32) -> CostParams:
    """The paper's cost parameters: weights from ``alpha``, one speed, the response tensors."""
    eye = jnp.eye(2) if Zw is None else Zw
    zero = jnp.zeros((2, 2)) if Zv is None else Zv
    time_weight, comfort_weight = paper_weights(alpha, dtype)
    return CostParams(
        time_weight=time_weight,
        comfort_weight=comfort_weight,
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
    """Static choices of the cost: geometry, comfort model, field layout, quadrature, and what is priced.

    samples_per_leg: ``Q``, the pieces each leg is priced as.
    ensemble: for a field with ensemble members (``layout.members > 1``), how
      the members' costs combine into the one cost that is optimised:
      ``"mean"``, the expected cost under ``CostParams.member_weights``, or
      ``"worst"``, the largest cost over the members of non-zero weight.
    power: price the power each piece takes and the energy ``E`` (``CostParams.voyage.power``).
    limits: measure each piece's sea and wind against ``CostParams.voyage``'s limits.
    deadline: arrival after ``CostParams.voyage.arrival_hours`` is late.
    free_speed: the legs' speeds are read from the route; else every leg
      sails at ``params.speed`` (one scalar: the paper's program, bit for bit).
    """

    geometry: Plane | Sphere
    comfort: str
    layout: FieldLayout
    samples_per_leg: int = DEFAULT_SAMPLES_PER_LEG
    ensemble: str = "mean"
    speed_loss: object = None  # a static speed-loss model (e.g. speed_loss.KwonSpeedLoss), None for F = 0
    exact_arrivals: bool = False  # arrival times by a sequential scan over legs (else fixed-point sweeps)
    power: bool = False
    limits: bool = False
    deadline: bool = False
    free_speed: bool = False  # each leg sails at its own speed (the route's ``speeds``), not at ``params.speed``

    @property
    def constant_speed(self) -> bool:
        """Each leg's speed over ground is its speed through the water: no speed loss, no currents."""
        return self.speed_loss is None and self.layout.current is None

    @property
    def time_independent_speed(self) -> bool:
        """Pieces take the same time whenever they are sailed (steady sea and currents, or constant speed)."""
        current = self.layout.current
        sea_matters = self.speed_loss is not None and not self.layout.steady
        return not sea_matters and (current is None or current.steady)

    @property
    def voyage(self) -> bool:
        """The cost reads ``CostParams.voyage`` (power, limits or a deadline)."""
        return self.power or self.limits or self.deadline

    @property
    def weather_terms(self) -> bool:
        """Pieces need the raw wave and wind samples, not only the response vector: for power or limits."""
        return self.power or self.limits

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
