"""A routing problem as host-side arrays (built by ``loading`` from a scenario or from Python objects).

Data flows one way: scenario file (or Python objects) -> :class:`Problem`
(fields gridded, obstacles preprocessed once with shapely) -> pure JAX
kernels -> ``Result``. Nothing here runs inside ``jit``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np

from .config import OptimiserConfig
from .errors import ShiprouteError
from .io.longitudes import continuous, convention_low, is_periodic, nearest_turn, reported_longitudes, widen_periodic
from .io.scenario_types import LimitsSpec, PowerSpec
from .io.validate import show
from .kernel.cost import ENSEMBLE_MODES, CostModel, CostParams, VoyageParams
from .kernel.field import Field, field_layout
from .kernel.geometry import make_geometry
from .kernel.power import PowerCoefficients


@dataclass(frozen=True)
class Problem:
    """Everything the solver needs, as arrays and small host objects.

    Coordinates are nm on the plane and lon/lat degrees on the sphere. On the
    sphere the problem works on one continuous turn of longitude: ``start``
    lies in the field's convention and ``end`` within 180 degrees of it (a
    voyage from 179 E to 179 W ends at 181), and obstacles are moved to that
    turn; :meth:`reported_route` turns a route back into the convention the
    user wrote, and :meth:`route_on_turn` reads a user's route onto the turn.
    ``obstacles`` are shapely polygons already grown by the clearance.
    ``families`` are named initial polylines (at least the straight route).

    Ensembles: ``member_values[(M, nt, ny, nx, C)]`` holds every member of a
    field with a ``member``/``number`` dimension (``field`` is then the member
    the deterministic path uses, member 0 unless one was chosen). With
    ``ensemble`` "mean" the solver minimises the expected cost over the
    members (weighted by ``member_weights``, equal by default); with "worst",
    the largest cost over them; None uses ``field`` alone.

    The voyage (docs/model.md, Power; docs/scenario.md): ``objective`` holds
    the weights ``(time, comfort, energy)`` of ``[objective]`` (None: the
    paper's ``alpha``); ``ship.power`` prices energy, ``ship.speed_range``
    frees each leg's speed; ``arrival_hours`` is the latest arrival (hours
    after departure) and ``limits`` the weather limits.
    """

    geometry: str
    start: np.ndarray
    end: np.ndarray
    speed: float
    alpha: float
    comfort_model: str
    Zw: np.ndarray
    Zv: np.ndarray
    field: Field
    departure_offset_hours: float = 0.0
    departure: np.datetime64 | None = None
    obstacles: tuple = ()
    clearance: float = 0.0
    spacing: float = 5.0
    capacity: int = 256
    samples_per_leg: int = 4
    current: Field | None = None  # ocean currents (knots) on their own grid, hours on the field's time origin
    ship: object = None  # io.scenario.ShipSpec: the speed-loss model and the ship's particulars (None: no speed loss)
    optimiser: OptimiserConfig = OptimiserConfig()
    source: str = "<python>"
    snapped: tuple = ()
    member_values: np.ndarray | None = None
    families: tuple = dataclass_field(default=())
    land: object = None
    ensemble: str | None = None
    member_weights: np.ndarray | None = None
    # Sphere: the lower end (-180 or 0) of the longitudes the user wrote, and the ends as given,
    # so that reported routes read in the user's convention (see io.longitudes).
    reported_low: float | None = None
    given_ends: tuple = ()
    objective: tuple | None = None  # (w_T, w_C, w_E) of [objective]; None: (alpha, 1 - alpha, 0)
    arrival_hours: float | None = None  # the latest arrival, hours after departure
    limits: LimitsSpec = LimitsSpec()
    # The files the waves (and wind) and the currents came from, as reasons name them (None: inline or from Python).
    field_origin: str | None = None
    current_origin: str | None = None

    @property
    def power(self) -> PowerSpec | None:
        """The ship's power model, or None (no energy priced)."""
        return None if self.ship is None else self.ship.power

    @property
    def speed_range(self) -> tuple[float, float] | None:
        """``(v_min, v_max)`` kn when each leg's speed is a choice; None: every leg at ``speed``."""
        return None if self.ship is None else self.ship.speed_range

    @property
    def free_speed(self) -> bool:
        return self.speed_range is not None

    @property
    def plans_voyage(self) -> bool:
        """The cost prices power, weather limits or a deadline (``CostModel.voyage``)."""
        return self.power is not None or self.limits.any or self.arrival_hours is not None

    def objective_weights(self, alpha=None) -> tuple[float, float, float]:
        """``(w_T, w_C, w_E)``: ``[objective]``'s, or the paper's ``(alpha, 1 - alpha, 0)`` (``alpha`` overrides)."""
        if self.objective is not None and alpha is None:
            return tuple(float(w) for w in self.objective)
        alpha = self.alpha if alpha is None else float(alpha)
        return alpha, 1.0 - alpha, 0.0

    @property
    def members(self) -> int:
        """Ensemble members the optimised cost combines (1 when deterministic)."""
        if self.ensemble is None or self.member_values is None:
            return 1
        return int(self.member_values.shape[0])

    def kernel_field(self) -> Field:
        """The field the cost is computed on: every member stacked, for an ensemble objective."""
        values = self.field.values if self.members == 1 else self.member_values
        return Field(self.field.x, self.field.y, self.field.hours, values, current=self.current)

    def weights(self) -> np.ndarray | None:
        """``(M,)`` member probabilities (summing to 1), or None when deterministic."""
        if self.members == 1:
            return None
        if self.member_weights is None:
            return np.full((self.members,), 1.0 / self.members)
        return np.asarray(self.member_weights, dtype=np.float64)

    def with_ensemble(self, mode, weights=None) -> Problem:
        """The problem with another ensemble objective: "mean", "worst", None, or a member index.

        A member index optimises that one member alone (deterministically).
        """
        return with_ensemble(self, mode, weights)

    @property
    def geometry_object(self):
        return make_geometry(self.geometry)

    def replace(self, **changes) -> Problem:
        return dataclasses.replace(self, **changes)

    def reported_route(self, route) -> np.ndarray:
        """``route[(n, 2)]`` as it is reported: on the sphere, longitudes in the user's convention, ends as given."""
        route = np.array(route, dtype=np.float64)
        if self.geometry != "sphere" or self.reported_low is None:
            return route
        route[:, 0] = reported_longitudes(route[:, 0], self.reported_low, [end[0] for end in self.given_ends])
        return route

    def route_on_turn(self, route) -> np.ndarray:
        """A user's ``route[(n, 2)]`` in the solver's coordinates: on the sphere, longitudes on one turn from the start."""
        route = np.array(route, dtype=np.float64)
        if self.geometry == "sphere" and route.shape[0]:
            route[:, 0] = continuous(route[:, 0], float(self.start[0]))
        return route

    @property
    def straight_length_nm(self) -> float:
        return float(self.geometry_object.distance_np(self.start, self.end))

    def cost_model(self, exact: bool = False, free_speed: bool | None = None) -> CostModel:
        """The static part of the cost (geometry, comfort model, field layout, quadrature, speed model).

        ``exact``: the model of the reported cost: arrival times by a
        sequential scan, and a speed-loss model's published direction steps
        (the optimiser uses smoothed steps, so gradients exist).
        ``free_speed``: read each leg's speed from the route (default: when
        ``ship.speed_range`` frees them).
        """
        return CostModel(
            geometry=self.geometry_object,
            comfort=self.comfort_model,
            layout=field_layout(self.kernel_field()),
            samples_per_leg=self.samples_per_leg,
            ensemble=self.ensemble or "mean",
            speed_loss=self.speed_loss_model(smooth=not exact),
            exact_arrivals=exact,
            power=self.power is not None,
            limits=self.limits.any,
            deadline=self.arrival_hours is not None,
            free_speed=self.free_speed if free_speed is None else free_speed,
        )

    def speed_loss_model(self, smooth: bool = True):
        """The static speed-loss model the ship asks for (None for the paper's F = 0)."""
        if self.ship is None or self.ship.speed_loss == "none":
            return None
        from .kernel.speed_loss import KwonSpeedLoss

        return KwonSpeedLoss(
            loading=self.ship.loading, hull=self.ship.hull, smooth=smooth, has_wind=self.field.has_wind
        )

    def cost_params(
        self, alpha=None, departure_offset=None, dtype=np.float32, member_weights=None, arrival_hours=None
    ) -> CostParams:
        """The dynamic numbers of the cost as host arrays (override alpha, departure, member weights or arrival)."""
        weights = self.weights() if member_weights is None else member_weights
        time_weight, comfort_weight, _ = self.objective_weights(alpha)
        if self.objective is None or alpha is not None:
            # The kernel's own rounding of 1 - alpha, so that both agree to the last bit.
            comfort_weight = np.asarray(1.0, dtype) - np.asarray(time_weight, dtype)
        return CostParams(
            time_weight=np.asarray(time_weight, dtype),
            comfort_weight=np.asarray(comfort_weight, dtype),
            speed=np.asarray(self.speed, dtype),
            Zw=np.asarray(self.Zw, dtype),
            Zv=np.asarray(self.Zv, dtype),
            departure_offset=np.asarray(
                self.departure_offset_hours if departure_offset is None else departure_offset, dtype
            ),
            member_weights=None if weights is None else np.asarray(weights, dtype),
            land_weight=np.asarray(0.0, dtype),
            ship=self.ship_particulars(dtype),
            voyage=self.voyage_params(dtype, arrival_hours) if self.plans_voyage else None,
        )

    def voyage_params(self, dtype=np.float32, arrival_hours=None) -> VoyageParams:
        """Energy weight, power coefficients, arrival, limits and speed range as arrays (kernel weights zero)."""
        power = self.power or PowerSpec()
        low, high = self.speed_range or (self.speed, self.speed)
        arrival = self.arrival_hours if arrival_hours is None else arrival_hours
        limits = self.limits

        def value(x, missing=np.inf):
            return np.asarray(missing if x is None else x, dtype)

        return VoyageParams(
            energy_weight=value(self.objective_weights()[2]),
            power=PowerCoefficients(value(power.K_h), value(power.K_a), value(power.A_w), value(power.K_w)),
            arrival_hours=value(arrival),
            late_weight=value(0.0),
            max_wave_height=value(limits.max_wave_height),
            max_wind=value(limits.max_wind),
            limit_weight=value(0.0),
            min_speed=value(low),
            max_speed=value(high),
        )

    def ship_particulars(self, dtype=np.float32):
        """The ship's numbers for the speed-loss model (arrays), or None without one."""
        if self.speed_loss_model() is None:
            return None
        from .kernel.speed_loss import ShipParticulars

        return ShipParticulars(
            np.asarray(self.ship.length_m, dtype),
            np.asarray(self.ship.block_coefficient, dtype),
            np.asarray(self.ship.displacement_m3, dtype),
        )

    def kernel_arrays(self, dtype) -> Field:
        """The kernel's field as device arrays of ``dtype``."""

        return self.kernel_field().astype(dtype)


def on_one_turn(problem: Problem) -> Problem:
    """On the sphere, the problem's longitudes on one turn (see :mod:`shiproute_jax.io.longitudes`).

    The start moves into the field's convention, the end to within 180
    degrees of it (the short way round); a field that goes round the globe
    is widened past its seam so that the voyage lies inside it; reports keep
    the convention the user wrote.
    """
    if problem.geometry != "sphere":
        return problem
    from .io.field_loading import wrap_longitude

    given = (tuple(map(float, problem.start)), tuple(map(float, problem.end)))
    start_lon = wrap_longitude(float(problem.start[0]), problem.field)
    end_lon = nearest_turn(float(problem.end[0]), start_lon)
    start = np.array([start_lon, problem.start[1]])
    end = np.array([end_lon, problem.end[1]])
    span = max(abs(end_lon - start_lon), abs(float(end[1] - start[1])))
    low, high = min(start_lon, end_lon) - 0.6 * span - 5.0, max(start_lon, end_lon) + 0.6 * span + 5.0
    field, member_values = _widened(problem.field, problem.member_values, low, high)
    current = None if problem.current is None else _widened(problem.current, None, low, high)[0]
    return problem.replace(
        start=start,
        end=end,
        field=field,
        member_values=member_values,
        current=current,
        reported_low=convention_low(given[0][0], given[1][0]),
        given_ends=given,
    )


def _widened(field: Field, member_values, low: float, high: float):
    """``field`` (and its ensemble members) widened past the seam to cover longitudes [low, high].

    Only a field that goes round the globe is widened.
    """
    if not is_periodic(field.x):
        return field, member_values
    axis, columns = widen_periodic(field.x, low, high)
    if axis.size == field.x.size and np.array_equal(axis, field.x):
        return field, member_values
    values = np.ascontiguousarray(np.take(np.asarray(field.values), columns, axis=-2))
    members = None if member_values is None else np.ascontiguousarray(np.take(member_values, columns, axis=-2))
    return field._replace(x=axis, values=values), members


def with_ensemble(problem: Problem, mode, weights=None, origin: str | None = None, key="member_weights") -> Problem:
    """See :meth:`Problem.with_ensemble`; errors name ``origin`` (the scenario) when given, and the weights' ``key``."""
    where = f"{origin}: " if origin else ""
    members = None if problem.member_values is None else int(problem.member_values.shape[0])
    if mode is None:
        return problem.replace(ensemble=None, member_weights=None)
    if isinstance(mode, (int, np.integer)) and not isinstance(mode, bool):
        if members is None or not 0 <= int(mode) < members:
            raise ShiprouteError(
                f"{where}ensemble member {mode!r} does not exist (the field has {members or 1} member(s))"
            )
        field = Field(
            problem.field.x,
            problem.field.y,
            problem.field.hours,
            np.ascontiguousarray(problem.member_values[int(mode)]),
        )
        return problem.replace(field=field, ensemble=None, member_weights=None)
    if mode not in ENSEMBLE_MODES:
        raise ShiprouteError(f"{where}ensemble = {mode!r} is not one of {', '.join(ENSEMBLE_MODES)} or a member index")
    if members is None:
        raise ShiprouteError(f"{where}ensemble = {mode!r} needs a field with a member (or number) dimension")
    if weights is not None:
        shown = _shown(weights)
        weights = np.asarray(weights, dtype=np.float64).reshape(-1)
        if weights.shape != (members,) or not np.all(np.isfinite(weights)) or np.any(weights < 0) or weights.max() <= 0:
            raise ShiprouteError(
                f"{where}{key} = {shown} must be {members} non-negative numbers (one per member), not all zero"
            )
        weights = weights / weights.max()  # first: a sum of weights near the float maximum would overflow
        weights = weights / weights.sum()
    return problem.replace(ensemble=mode, member_weights=weights)


def _shown(weights) -> str:
    """Member weights as the user gave them (a tuple, as the scenario holds them, is shown as its list)."""
    return show(list(weights) if isinstance(weights, (list, tuple)) else weights)


def chosen_ensemble(problem: Problem, mode, weights, origin: str | None = None, key="member_weights") -> Problem:
    """The ensemble objective a user asked for; none asked for means the expected cost when the field has members.

    Weights for a field without members are refused (``key`` names them), not ignored.
    """
    if problem.member_values is None and mode is None:
        if weights is not None:
            where = f"{origin}: " if origin else ""
            field = f" ({problem.field_origin} has none)" if problem.field_origin else ""
            raise ShiprouteError(
                f"{where}{key} = {_shown(weights)} needs a field with a member (or number) dimension{field}"
            )
        return problem
    return with_ensemble(problem, "mean" if mode is None else mode, weights, origin=origin, key=key)
