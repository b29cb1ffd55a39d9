"""A routing problem as host-side arrays, built from a scenario or from Python objects.

Data flows one way: scenario file (or Python objects) -> :class:`Problem`
(fields gridded, obstacles preprocessed once with shapely) -> pure JAX
kernels -> ``Result``. Nothing here runs inside ``jit``.
"""

from __future__ import annotations

import dataclasses
import pathlib
import warnings
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np

from .config import OptimiserConfig
from .errors import IllPosedWarning, InfeasibleProblemError, ShiprouteError
from .kernel.cost import COMFORT_MODELS, ENSEMBLE_MODES, CostModel, CostParams
from .kernel.field import Field, field_layout, uniform_field
from .kernel.geometry import make_geometry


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
        from .io.longitudes import reported_longitudes

        route[:, 0] = reported_longitudes(route[:, 0], self.reported_low, [end[0] for end in self.given_ends])
        return route

    def route_on_turn(self, route) -> np.ndarray:
        """A user's ``route[(n, 2)]`` in the solver's coordinates: on the sphere, longitudes on one turn from the start."""
        route = np.array(route, dtype=np.float64)
        if self.geometry == "sphere" and route.shape[0]:
            from .io.longitudes import continuous

            route[:, 0] = continuous(route[:, 0], float(self.start[0]))
        return route

    @property
    def straight_length_nm(self) -> float:
        return float(self.geometry_object.distance_np(self.start, self.end))

    def cost_model(self, exact: bool = False) -> CostModel:
        """The static part of the cost (geometry, comfort model, field layout, quadrature, speed model).

        ``exact``: the model of the reported cost: arrival times by a
        sequential scan, and a speed-loss model's published direction steps
        (the optimiser uses smoothed steps, so gradients exist).
        """
        return CostModel(
            geometry=self.geometry_object,
            comfort=self.comfort_model,
            layout=field_layout(self.kernel_field()),
            samples_per_leg=self.samples_per_leg,
            ensemble=self.ensemble or "mean",
            speed_loss=self.speed_loss_model(smooth=not exact),
            exact_arrivals=exact,
        )

    def speed_loss_model(self, smooth: bool = True):
        """The static speed-loss model the ship asks for (None for the paper's F = 0)."""
        if self.ship is None or self.ship.speed_loss == "none":
            return None
        from .kernel.speed_loss import KwonSpeedLoss

        return KwonSpeedLoss(
            loading=self.ship.loading, hull=self.ship.hull, smooth=smooth, has_wind=self.field.has_wind
        )

    def cost_params(self, alpha=None, departure_offset=None, dtype=np.float32, member_weights=None) -> CostParams:
        """The dynamic numbers of the cost as host arrays (override alpha, departure or member weights)."""
        weights = self.weights() if member_weights is None else member_weights
        return CostParams(
            alpha=np.asarray(self.alpha if alpha is None else alpha, dtype),
            speed=np.asarray(self.speed, dtype),
            Zw=np.asarray(self.Zw, dtype),
            Zv=np.asarray(self.Zv, dtype),
            departure_offset=np.asarray(
                self.departure_offset_hours if departure_offset is None else departure_offset, dtype
            ),
            member_weights=None if weights is None else np.asarray(weights, dtype),
            land_weight=np.asarray(0.0, dtype),
            ship=self.ship_particulars(dtype),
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


def create_problem(
    start,
    end,
    *,
    field=None,
    wave=None,
    wind=None,
    geometry: str = "plane",
    speed: float = 10.0,
    alpha: float = 0.5,
    comfort_model: str = "beam",
    Zw=None,
    Zv=None,
    departure=None,
    obstacles=None,
    clearance: float = 0.0,
    snap: bool = False,
    spacing: float | None = None,
    capacity: int = 256,
    samples_per_leg: int = 4,
    optimiser: OptimiserConfig | dict | None = None,
    ensemble=None,
    member_weights=None,
) -> Problem:
    """Build a :class:`Problem` from Python objects (the notebook API).

    ``field`` may be an ``xarray.Dataset``, a NetCDF path or a
    :class:`~shiproute_jax.field.Field`; or give a uniform ``wave`` (and
    ``wind``) vector. ``obstacles`` is a list of shapely polygons or a
    GeoJSON path. For a field with ensemble members, ``ensemble`` chooses
    what is optimised: "mean" (the expected cost; the default), "worst", or a
    member index (see :meth:`Problem.with_ensemble`).

    Every argument is checked as the scenario file's key is: a bad value
    raises a :class:`~shiproute_jax.errors.ShiprouteError` (a ``ValueError``)
    whose one line names the argument.
    """
    from .io import scenario as rules

    where = "create_problem"
    checked, clearance, snap = _checked_arguments(
        where, geometry, start, end, speed, alpha, spacing, capacity, samples_per_leg, comfort_model, clearance, snap
    )
    departure = rules.to_datetime64(departure, where)
    grid, offset, member_values = _api_field(field, wave, wind, checked["geometry"], departure, where)
    problem = Problem(
        **checked,
        Zw=np.eye(2) if Zw is None else np.array(rules._matrix(Zw, where, "Zw")),
        Zv=np.zeros((2, 2)) if Zv is None else np.array(rules._matrix(Zv, where, "Zv")),
        field=grid,
        departure_offset_hours=float(offset),
        departure=departure,
        optimiser=_optimiser_config(optimiser, where),
        member_values=member_values,
    )
    problem = _chosen_ensemble(_on_one_turn(problem), ensemble, member_weights)
    problem = _with_obstacles(problem, obstacles, clearance, snap)
    check_memory(problem)
    return problem


def _with_obstacles(problem: Problem, obstacles, clearance: float, snap: bool) -> Problem:
    """The problem with ``obstacles`` (shapely polygons or a GeoJSON path) grown and attached; unchanged for None."""
    if obstacles is None:
        return problem
    from .geography.obstacles import attach_obstacles

    return attach_obstacles(problem, obstacles, clearance=clearance, snap=snap)


def _checked_arguments(
    where, geometry, start, end, speed, alpha, spacing, capacity, samples_per_leg, comfort_model, clearance, snap
):
    """``create_problem``'s plain arguments checked as the scenario's keys are, in the order of its signature.

    Returns the :class:`Problem` fields they give (a dict), the clearance and ``snap``.
    """
    from .io import scenario as rules

    geometry = rules._choice(geometry, rules.GEOMETRIES, where, "geometry")
    start = np.asarray(rules._point(start, geometry, where, "start"), dtype=np.float64)
    end = np.asarray(rules._point(end, geometry, where, "end"), dtype=np.float64)
    speed, alpha, spacing, capacity, samples_per_leg = _checked_numbers(
        start, end, geometry, speed, alpha, spacing, capacity, samples_per_leg, where
    )
    comfort_model = rules._choice(comfort_model, COMFORT_MODELS, where, "comfort_model")
    clearance = rules._number(
        clearance, where, "clearance", "a number of nm in [0, 1000]", low=0.0, high=rules.MAX_CLEARANCE_NM
    )
    snap = rules._boolean(snap, where, "snap")
    checked = {
        "geometry": geometry,
        "start": start,
        "end": end,
        "speed": speed,
        "alpha": alpha,
        "comfort_model": comfort_model,
        "spacing": float(spacing),
        "capacity": capacity,
        "samples_per_leg": samples_per_leg,
    }
    return checked, clearance, snap


def _checked_numbers(start, end, geometry, speed, alpha, spacing, capacity, samples_per_leg, where: str):
    """``create_problem``'s numbers checked as the scenario's keys are: speed, alpha, spacing, capacity, Q."""
    from .io import scenario as rules

    length = rules._distinct(tuple(start), tuple(end), geometry, where)
    speed = rules._speed(speed, where)
    alpha = rules._alpha(alpha, where)
    spacing = length / rules.DEFAULT_SPACING_DIVISIONS if spacing is None else rules._spacing(spacing, where, "spacing")
    capacity = rules._capacity(capacity, where, "capacity")
    samples_per_leg = rules._samples_per_leg(samples_per_leg, where, "samples_per_leg")
    rules._check_capacity(length, spacing, capacity, where, names=("capacity", "spacing"))
    return speed, alpha, spacing, capacity, samples_per_leg


def _api_field(field, wave, wind, geometry: str, departure, where: str):
    """``(Field, departure offset hours, member values)`` from a Dataset, a path, a Field or a uniform wave."""
    from .io import scenario as rules
    from .io.field_loading import load_field

    if field is None:
        if wave is None:
            raise ShiprouteError(f"{where}: give a field or a uniform wave vector")
        inline_wind = None if wind is None else rules._inline_wind(wind, where, "wind")
        return uniform_field(rules._inline_wave(wave, where, "wave"), inline_wind), 0.0, None
    if isinstance(field, Field):
        return field, 0.0, None
    loaded = load_field(field, geometry, departure=departure, origin=str(getattr(field, "name", "field")))
    return loaded.field, loaded.departure_offset_hours, loaded.member_values


def _optimiser_config(optimiser, where: str) -> OptimiserConfig:
    """The optimiser's settings from None, a dict of settings or an :class:`OptimiserConfig`."""
    if optimiser is None:
        return OptimiserConfig()
    if isinstance(optimiser, OptimiserConfig):
        return optimiser
    if isinstance(optimiser, dict):
        return OptimiserConfig.from_table(optimiser, where)
    raise ShiprouteError(
        f"{where}: optimiser must be an OptimiserConfig or a dict of settings, got {type(optimiser).__name__}"
    )


def _on_one_turn(problem: Problem) -> Problem:
    """On the sphere, the problem's longitudes on one turn (see :mod:`shiproute_jax.io.longitudes`).

    The start moves into the field's convention, the end to within 180
    degrees of it (the short way round); a field that goes round the globe
    is widened past its seam so that the voyage lies inside it; reports keep
    the convention the user wrote.
    """
    if problem.geometry != "sphere":
        return problem
    from .io.field_loading import wrap_longitude
    from .io.longitudes import convention_low, nearest_turn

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
    from .io.longitudes import is_periodic, widen_periodic

    if not is_periodic(field.x):
        return field, member_values
    axis, columns = widen_periodic(field.x, low, high)
    if axis.size == field.x.size and np.array_equal(axis, field.x):
        return field, member_values
    values = np.ascontiguousarray(np.take(np.asarray(field.values), columns, axis=-2))
    members = None if member_values is None else np.ascontiguousarray(np.take(member_values, columns, axis=-2))
    return field._replace(x=axis, values=values), members


def with_ensemble(problem: Problem, mode, weights=None, origin: str | None = None) -> Problem:
    """See :meth:`Problem.with_ensemble`; errors name ``origin`` (the scenario) when given."""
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
        weights = np.asarray(weights, dtype=np.float64).reshape(-1)
        if weights.shape != (members,) or not np.all(np.isfinite(weights)) or np.any(weights < 0) or weights.sum() <= 0:
            raise ShiprouteError(f"{where}member weights must be {members} non-negative numbers, not all zero")
        weights = weights / weights.sum()
    return problem.replace(ensemble=mode, member_weights=weights)


def _chosen_ensemble(problem: Problem, mode, weights, origin: str | None = None) -> Problem:
    """The ensemble objective a user asked for; none asked for means the expected cost when the field has members."""
    if problem.member_values is None and mode is None:
        return problem
    return with_ensemble(problem, "mean" if mode is None else mode, weights, origin=origin)


def problem_from_scenario(scenario) -> Problem:
    """Build a :class:`Problem` from a parsed ``scenario.Scenario``."""
    from .io.field_loading import field_from_spec

    loaded = field_from_spec(
        scenario.field, scenario.geometry, scenario.departure, scenario.start, scenario.end, scenario.source
    )
    optimiser = (
        scenario.optimiser
        if isinstance(scenario.optimiser, OptimiserConfig)
        else OptimiserConfig.from_table(dict(scenario.optimiser), scenario.source)
    )
    problem = Problem(
        geometry=scenario.geometry,
        start=np.asarray(scenario.start, dtype=np.float64),
        end=np.asarray(scenario.end, dtype=np.float64),
        speed=float(scenario.speed),
        alpha=float(scenario.alpha),
        comfort_model=scenario.comfort_model,
        Zw=np.asarray(scenario.Zw, dtype=np.float64),
        Zv=np.asarray(scenario.Zv, dtype=np.float64),
        field=loaded.field,
        departure_offset_hours=float(loaded.departure_offset_hours),
        departure=scenario.departure,
        spacing=float(scenario.spacing),
        capacity=int(scenario.capacity),
        samples_per_leg=int(scenario.samples_per_leg),
        current=loaded.current,
        ship=scenario.ship,
        optimiser=optimiser,
        source=scenario.source,
        member_values=loaded.member_values,
    )
    problem = _chosen_ensemble(
        _on_one_turn(problem), scenario.field.ensemble, scenario.field.member_weights, origin=scenario.source
    )
    if scenario.obstacles is not None:
        from .geography.obstacles import attach_obstacles, obstacles_from_spec

        spec = scenario.obstacles
        polygons = obstacles_from_spec(spec, scenario.source)
        file = str(spec.file) if spec.file is not None else f"the shipped {spec.builtin} coastline"
        problem = attach_obstacles(
            problem, polygons, clearance=spec.clearance, snap=spec.snap, origin=scenario.source, file=file
        )
    check_memory(problem)
    return problem


def load_problem(path) -> Problem:
    """Parse the scenario TOML at ``path`` and build its :class:`Problem`."""
    from .io.scenario import load_scenario

    return problem_from_scenario(load_scenario(pathlib.Path(path)))


# Measured on CPU (one chain, Q = 4, padded to 2.5 times the route): about 2.6 kB per waypoint per chain.
BYTES_PER_WAYPOINT_CHAIN = 2600


def available_memory_bytes() -> int | None:
    """Memory the system can still give this process (Linux MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_memory(problem: Problem, available: int | None = None) -> None:
    """Refuse, before any array is made, a problem whose chains would not fit in memory.

    The estimate counts every chain (temperatures x replicas x initial
    routes) holding the straight route's waypoints; detours need more, so it
    is a lower bound of what the solve will take.
    """
    needed, _ = waypoints_of(problem, np.stack([problem.start, problem.end]))
    opt = problem.optimiser
    seeds = 1 + (opt.corridors + opt.bypass_families if problem.obstacles else 0)
    chains = opt.temperatures * opt.replicas * seeds
    estimate = float(BYTES_PER_WAYPOINT_CHAIN) * needed * chains
    available = available_memory_bytes() if available is None else available
    if available is None or estimate <= available:
        return
    raise InfeasibleProblemError(
        f"{problem.source}: the route needs {needed:,} waypoints at waypoints.spacing = {problem.spacing:g} nm, and the "
        f"optimiser's {chains} chains would take about {estimate / 1e9:.3g} GB of memory, more than the "
        f"{available / 1e9:.3g} GB available (raise waypoints.spacing, or lower optimiser.temperatures or replicas)"
    )


def waypoints_of(problem: Problem, polyline, spacing: float | None = None) -> tuple[int, float]:
    """Waypoints ``polyline`` needs once split at ``spacing`` (default: the problem's), and its length in nm.

    The split is the one ``kernel.route.densify`` makes.
    """
    line = np.asarray(polyline, dtype=np.float64)
    legs = np.asarray(problem.geometry_object.distance_np(line[:-1], line[1:]), dtype=np.float64)
    pieces = np.maximum(1.0, np.ceil(legs / (spacing or problem.spacing) - 1e-9))
    return int(min(np.sum(pieces), 2.0**62)) + 1, float(np.sum(legs))


# An initial route too long for the capacity at the spacing is split more
# coarsely, up to this many spacings per leg: still below the kernel's split
# limit of 2 L_d, so the annealer takes it as it is. (Seen: at alpha 0.3 on
# the demo, every lattice corridor runs 900 nm through the islands and needs
# 129 waypoints at 10 nm, one more than the capacity of 128; dropping them left
# only the bypass families, and a route 18 % dearer: S 40.47 against 33.14.)
COARSEST_SEED_SPACING = 1.875
SEED_SPACING_STEPS = 8


def seed_spacing(problem: Problem, polyline) -> float | None:
    """The waypoint spacing an initial route is split at: the problem's, coarser if it must, None if it cannot fit.

    The first of ``spacing * (1 + k / 8)``, k = 0 .. 7, at which the route fits
    ``waypoints.capacity``.
    """
    for k in range(SEED_SPACING_STEPS):
        spacing = problem.spacing * (1.0 + k * (COARSEST_SEED_SPACING - 1.0) / (SEED_SPACING_STEPS - 1))
        if waypoints_of(problem, polyline, spacing)[0] <= problem.capacity:
            return spacing
    return None


def routes_within_capacity(problem: Problem, polylines) -> list[int]:
    """Indices of the initial ``polylines`` that fit ``waypoints.capacity`` (:func:`seed_spacing`), before any array is made.

    When none fits (a detour round an obstacle far longer than the straight
    line, such as a wall across the whole sea), the error says how long the
    shortest one is, how many waypoints it needs, and what to change.
    """
    fitting = [i for i, line in enumerate(polylines) if seed_spacing(problem, line) is not None]
    if fitting or not polylines:
        return fitting
    counted = [waypoints_of(problem, line) for line in polylines]
    needed, length = min(counted)
    ratio = length / max(problem.straight_length_nm, 1e-300)
    raise InfeasibleProblemError(
        f"{problem.source}: the shortest way found round the obstacles is {length:,.6g} nm, {ratio:,.3g} times the "
        f"straight line; at waypoints.spacing = {problem.spacing:g} nm it needs {needed:,} waypoints, more than "
        f"waypoints.capacity = {problem.capacity} (raise waypoints.capacity or waypoints.spacing, or check the "
        "obstacles: one may wall the voyage off)"
    )


def linear_ill_posed(problem: Problem) -> bool:
    """True when, for the linear model, some leg can have negative cost (docs/model.md, Comfort models)."""
    if problem.comfort_model != "linear" or problem.alpha >= 1.0:
        return False
    values = problem.kernel_field().values
    z = values[..., 0:2] @ problem.Zw
    if values.shape[-1] == 4:
        z = z + values[..., 2:4] @ problem.Zv
    z_max = float(np.max(np.hypot(z[..., 0], z[..., 1])))
    return (1.0 - problem.alpha) * z_max > problem.alpha / problem.speed


def warn_if_ill_posed(problem: Problem) -> list[str]:
    if not linear_ill_posed(problem):
        return []
    message = (
        "linear comfort model: (1-alpha)|z| exceeds alpha/u somewhere, so a leg can cost less than nothing; "
        "in a field with curl the cost may be unbounded below (loops). The result is the best route found, not a proven optimum."
    )
    warnings.warn(message, IllPosedWarning, stacklevel=2)
    return [message]
