"""Pricing legs: the one entry to ``pieces`` (times known before sampling) and ``sailing`` (pieces in turn)."""

from __future__ import annotations

from .cost_model import CostModel, CostParams
from .field import Field
from .pieces import LegCosts, LegGeometry, leg_geometry, price_timed_pieces
from .sailing import price_pieces_in_turn


def price_legs(
    a, b, start_hours, params: CostParams, field: Field, model: CostModel, with_rates: bool = True
) -> LegCosts:
    """Price legs ``a -> b`` (any leading shape) departing at ``start_hours`` (hours since departure).

    Each leg is cut into ``Q`` equal pieces; each piece is sampled at its own
    first point at its own arrival time and charged with its own tangent.
    ``params.speed`` is a scalar or has the legs' leading shape (one water
    speed per leg). ``with_rates=False`` (static) leaves the time rates zero
    for callers that need only hours, comfort and energy: it saves
    differentiating every piece in time.
    """
    return price_pieces(leg_geometry(a, b, model), start_hours, params, field, model, with_rates)


def price_pieces(
    legs: LegGeometry, start_hours, params: CostParams, field: Field, model: CostModel, with_rates: bool = True
) -> LegCosts:
    """Price legs of known geometry departing at ``start_hours`` (``with_rates``: see :func:`price_legs`)."""
    if not model.constant_speed:
        return price_pieces_in_turn(legs, start_hours, params, field, model, with_rates)
    return price_timed_pieces(legs, start_hours, params, field, model)
