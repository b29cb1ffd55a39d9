"""Building a :class:`~shiproute_jax.problem.Problem`: from a scenario file, or from Python objects (the notebook API).

:func:`load_problem` reads a TOML scenario (``io.scenario``) and
:func:`create_problem` takes Python objects (an ``xarray.Dataset``, shapely
polygons, numbers); both check every value with the same rules
(``io.validate``), so a bad value gets the same one-line message either way.
The coastline and the forecast are read here and handed to ``geography`` and
the problem as polygons and arrays.
"""

from __future__ import annotations

import pathlib

import numpy as np

from .config import OptimiserConfig
from .errors import ShiprouteError
from .geography.obstacles import attach_obstacles
from .io import scenario as scenario_reader
from .io import validate as check
from .io.coastline import load_builtin, polygons_from_geojson
from .io.field_extent import describe_range
from .io.field_loading import field_from_spec, load_currents, load_field
from .io.scenario_types import GEOMETRIES
from .kernel.cost import COMFORT_MODELS
from .kernel.field import Field, uniform_field
from .problem import Problem, chosen_ensemble, on_one_turn
from .problem_checks import check_memory


def create_problem(
    start,
    end,
    *,
    field=None,
    wave=None,
    wind=None,
    current=None,
    currents=None,
    geometry: str = "plane",
    speed: float = 10.0,
    alpha: float | None = None,
    comfort_model: str = "beam",
    Zw=None,
    Zv=None,
    departure=None,
    arrival=None,
    obstacles=None,
    clearance: float = 0.0,
    snap: bool = False,
    spacing: float | None = None,
    capacity: int = 256,
    samples_per_leg: int = 4,
    ship=None,
    objective=None,
    limits=None,
    optimiser: OptimiserConfig | dict | None = None,
    ensemble=None,
    member_weights=None,
) -> Problem:
    """Build a :class:`Problem` from Python objects (the notebook API): everything a scenario file says.

    ``field``: an ``xarray.Dataset``, a NetCDF path or a ``Field``; or a
    uniform ``wave`` (and ``wind``, and ``current`` in knots). ``currents``: a
    Dataset or NetCDF path of currents on their own grid. ``obstacles``:
    shapely polygons or a GeoJSON path. ``ship``, ``objective`` and ``limits``:
    dicts with the keys of the scenario's ``[ship]``, ``[objective]`` and
    ``[limits]`` (e.g. ``ship={"power": "swopp3", "speed_range": [8, 16]}``);
    ``arrival``: a date-time or hours after departure. ``alpha`` (default
    0.5) and ``objective`` exclude each other. ``ensemble``: for a field with
    members, "mean" (the default), "worst" or a member index.

    Every argument is checked as the scenario file's key is: a bad value
    raises a :class:`~shiproute_jax.errors.ShiprouteError` (a ``ValueError``)
    whose one line names the argument.
    """
    return _from_arguments(dict(locals()))


def _from_arguments(a: dict) -> Problem:
    """``create_problem``'s arguments (by name) checked, read and assembled into a :class:`Problem`."""
    where = "create_problem"
    alpha = 0.5 if a["alpha"] is None else a["alpha"]
    numbers = (a["speed"], alpha, a["spacing"], a["capacity"], a["samples_per_leg"], a["comfort_model"])
    checked, clearance, snap = _checked_arguments(
        where, a["geometry"], a["start"], a["end"], *numbers, a["clearance"], a["snap"]
    )
    departure = check.to_datetime64(a["departure"], where)
    grid, offset, member_values = _api_field(a["field"], a["wave"], a["wind"], checked["geometry"], departure, where)
    currents = (a["current"], a["currents"], a["field"], a["wave"], checked["geometry"], departure, offset, where)
    problem = Problem(
        **checked,
        Zw=np.eye(2) if a["Zw"] is None else np.array(check.matrix(a["Zw"], where, "Zw")),
        Zv=np.zeros((2, 2)) if a["Zv"] is None else np.array(check.matrix(a["Zv"], where, "Zv")),
        field=grid,
        departure_offset_hours=float(offset),
        departure=departure,
        current=_api_currents(*currents),
        optimiser=_optimiser_config(a["optimiser"], where),
        member_values=member_values,
        **_api_voyage(a["ship"], a["objective"], a["limits"], a["alpha"] is not None, checked["speed"], where),
        arrival_hours=arrival_hours_of(a["arrival"], departure, grid, offset, where),
    )
    problem = chosen_ensemble(on_one_turn(problem), a["ensemble"], a["member_weights"])
    problem = _with_obstacles(problem, a["obstacles"], clearance, snap)
    check_memory(problem)
    return problem


def _api_voyage(ship, objective, limits, alpha_given: bool, speed: float, where: str) -> dict:
    """The ship, objective and limits of ``create_problem`` read as the scenario's tables are (``Problem`` fields)."""
    tables = {}
    for name, value in (("ship", ship), ("objective", objective), ("limits", limits)):
        if value is not None:
            if not isinstance(value, dict):
                raise ShiprouteError(f"{where}: {name} must be a dict of [{name}] settings, got {type(value).__name__}")
            tables[name] = value
    if alpha_given:
        tables["alpha"] = True  # only its presence matters: [objective] refuses it
    ship_spec = scenario_reader.ship_spec(tables, where, speed)
    spec = scenario_reader.objective_spec(tables, ship_spec, where)
    return {
        "ship": ship_spec,
        "objective": None if spec is None else (spec.time, spec.comfort, spec.energy),
        "limits": scenario_reader.limits_spec(tables, where),
    }


def _api_currents(current, currents, field, wave, geometry: str, departure, offset: float, where: str):
    """Currents of ``create_problem``: a uniform ``current`` (with an inline wave) or a ``currents`` file or Dataset."""
    if current is not None and currents is not None:
        raise ShiprouteError(f"{where}: current and currents both give currents: keep one")
    if current is not None:
        if field is not None or wave is None:
            raise ShiprouteError(f"{where}: current (a uniform vector) is only allowed with a uniform wave")
        return uniform_field(check.inline_current(current, where, "current"))
    if currents is None:
        return None
    return load_currents(currents, geometry, departure, offset, origin=str(getattr(currents, "name", "currents")))


def arrival_hours_of(arrival, departure, field: Field, offset: float, where: str, key: str = "arrival"):
    """The latest arrival as hours after departure; refused before departure or beyond the forecast's last step.

    ``arrival`` is None, a date-time or hours after departure (as
    ``io.validate.arrival`` reads it); ``offset`` is the departure on the
    field's time axis.
    """
    if arrival is None:
        return None
    arrival = check.arrival(arrival, where, key)
    if isinstance(arrival, np.datetime64):
        if departure is None:
            raise ShiprouteError(
                f"{where}: {key} = {arrival} is a date-time, but there is no departure date: "
                "give departure, or the arrival in hours after departure"
            )
        hours = float((arrival - departure) / np.timedelta64(1, "s")) / 3600.0
        if hours <= 0:
            raise ShiprouteError(f"{where}: {key} = {arrival} is not after departure = {departure}")
        shown = str(arrival)
    else:
        hours, shown = float(arrival), f"{float(arrival):g} h after departure"
    last = float(field.hours[-1]) - offset
    if not field.steady and hours > last + 1e-9:
        raise ShiprouteError(
            f"{where}: {key} = {shown} lies beyond the forecast, whose last step is {last:g} h after departure "
            f"(the forecast's time range: {describe_range(field, offset, departure)})"
        )
    return hours


def _with_obstacles(problem: Problem, obstacles, clearance: float, snap: bool) -> Problem:
    """The problem with ``obstacles`` (shapely polygons or a GeoJSON path) grown and attached; unchanged for None."""
    if obstacles is None:
        return problem
    file = None
    if isinstance(obstacles, (str, bytes)) or hasattr(obstacles, "__fspath__"):
        file, obstacles = str(obstacles), polygons_from_geojson(obstacles)
    return attach_obstacles(problem, obstacles, clearance=clearance, snap=snap, file=file)


def obstacles_from_spec(spec) -> list:
    """Polygons named by a scenario's ``[obstacles]`` table (a GeoJSON file or a shipped coastline)."""
    if spec.builtin:
        return load_builtin(spec.builtin)
    return polygons_from_geojson(spec.file)


def _checked_arguments(
    where, geometry, start, end, speed, alpha, spacing, capacity, samples_per_leg, comfort_model, clearance, snap
):
    """``create_problem``'s plain arguments checked as the scenario's keys are, in the order of its signature.

    Returns the :class:`Problem` fields they give (a dict), the clearance and ``snap``.
    """
    geometry = check.choice(geometry, GEOMETRIES, where, "geometry")
    start = np.asarray(check.point(start, geometry, where, "start"), dtype=np.float64)
    end = np.asarray(check.point(end, geometry, where, "end"), dtype=np.float64)
    speed, alpha, spacing, capacity, samples_per_leg = _checked_numbers(
        start, end, geometry, speed, alpha, spacing, capacity, samples_per_leg, where
    )
    comfort_model = check.choice(comfort_model, COMFORT_MODELS, where, "comfort_model")
    clearance = check.number(
        clearance, where, "clearance", "a number of nm in [0, 1000]", low=0.0, high=check.MAX_CLEARANCE_NM
    )
    snap = check.boolean(snap, where, "snap")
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
    length = check.distinct_ends(tuple(start), tuple(end), geometry, where)
    speed = check.speed(speed, where)
    alpha = check.alpha(alpha, where)
    spacing = length / check.DEFAULT_SPACING_DIVISIONS if spacing is None else check.spacing(spacing, where, "spacing")
    capacity = check.capacity(capacity, where, "capacity")
    samples_per_leg = check.samples_per_leg(samples_per_leg, where, "samples_per_leg")
    check.capacity_fits(length, spacing, capacity, where, names=("capacity", "spacing"))
    return speed, alpha, spacing, capacity, samples_per_leg


def _api_field(field, wave, wind, geometry: str, departure, where: str):
    """``(Field, departure offset hours, member values)`` from a Dataset, a path, a Field or a uniform wave."""
    if field is None:
        if wave is None:
            raise ShiprouteError(f"{where}: give a field or a uniform wave vector")
        inline_wind = None if wind is None else check.inline_wind(wind, where, "wind")
        return uniform_field(check.inline_wave(wave, where, "wave"), inline_wind), 0.0, None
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


def problem_from_scenario(scenario) -> Problem:
    """Build a :class:`Problem` from a parsed ``scenario.Scenario``."""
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
        objective=None if scenario.objective is None else _weights(scenario.objective),
        limits=scenario.limits,
        field_origin=None if scenario.field.file is None else pathlib.Path(scenario.field.file).name,
        current_origin=None if scenario.field.current_file is None else pathlib.Path(scenario.field.current_file).name,
        arrival_hours=arrival_hours_of(
            scenario.arrival, scenario.departure, loaded.field, float(loaded.departure_offset_hours), scenario.source
        ),
    )
    problem = chosen_ensemble(
        on_one_turn(problem),
        scenario.field.ensemble,
        scenario.field.member_weights,
        origin=scenario.source,
        key="field.member_weights",
    )
    if scenario.obstacles is not None:
        spec = scenario.obstacles
        polygons = obstacles_from_spec(spec)
        file = str(spec.file) if spec.file is not None else f"the shipped {spec.builtin} coastline"
        problem = attach_obstacles(
            problem, polygons, clearance=spec.clearance, snap=spec.snap, origin=scenario.source, file=file
        )
    check_memory(problem)
    return problem


def _weights(objective) -> tuple[float, float, float]:
    return float(objective.time), float(objective.comfort), float(objective.energy)


def load_problem(path) -> Problem:
    """Parse the scenario TOML at ``path`` and build its :class:`Problem`."""
    from .io.scenario import load_scenario  # tomllib: read only when a file is

    return problem_from_scenario(load_scenario(pathlib.Path(path)))
