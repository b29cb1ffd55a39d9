"""Scenario files (TOML, docs/scenario.md): parsing, defaults and validation.

:func:`load_scenario` and :func:`parse_scenario` turn a TOML scenario into a
frozen :class:`Scenario` whose values are already checked and normalised
(floats, tuples, ``datetime64[s]``, resolved paths). Every problem with the
user's input is a :class:`~shiproute_jax.errors.ShiprouteError` with a
one-line message that names the source, the key and the value at fault.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..config import BUDGETS, SETTINGS, OptimiserConfig
from . import validate as check
from .scenario_ship import LIMITS_KEYS, SHIP_KEYS, limits_spec, objective_spec, ship_spec, sub_table
from .scenario_types import (
    BUILTIN_COASTLINES,
    COMFORT_MODELS,
    GEOMETRIES,
    FieldSpec,
    LimitsSpec,
    ObjectiveSpec,
    ObstacleSpec,
    Scenario,
    ShipSpec,
)
from .shipped import BUILTIN_FORECASTS, forecast_path
from .validate import (
    DEFAULT_ALPHA,
    DEFAULT_CAPACITY,
    DEFAULT_COMFORT_MODEL,
    DEFAULT_GEOMETRY,
    DEFAULT_SAMPLES_PER_LEG,
    DEFAULT_SPACING_DIVISIONS,
    DEFAULT_SPEED_KNOTS,
    check_seed,
    to_datetime64,
)

TOP_LEVEL_KEYS = (
    "geometry",
    "start",
    "end",
    "speed",
    "alpha",
    "departure",
    "comfort",
    "field",
    "currents",
    "obstacles",
    "waypoints",
    "ship",
    "optimiser",
    "arrival",
    "objective",
    "limits",
)
TABLE_KEYS = {
    "comfort": ("model", "Zw", "Zv"),
    "field": ("file", "builtin", "wave", "wind", "current", "ensemble", "member_weights"),
    "currents": ("file",),
    "obstacles": ("file", "builtin", "clearance", "snap"),
    "waypoints": ("spacing", "capacity", "samples_per_leg"),
    "ship": SHIP_KEYS,
    "objective": ("time", "comfort", "energy"),
    "limits": LIMITS_KEYS,
}


# --------------------------------------------------------------------------
# Tables


def _currents_file(raw: dict, source: str, base_dir: pathlib.Path) -> pathlib.Path | None:
    if "currents" not in raw:
        return None
    table = sub_table(raw, "currents", source, TABLE_KEYS["currents"])
    if "file" not in table:
        raise check.fail(
            source, '[currents] needs currents.file = "..." (a NetCDF file with current_u/current_v or uo/vo)'
        )
    return check.existing_file(table["file"], base_dir, source, "currents.file")


FIELD_SOURCES = ("file", "builtin", "wave")


def _field_spec(raw: dict, source: str, base_dir: pathlib.Path) -> FieldSpec:
    if "field" not in raw:
        raise check.fail(
            source, 'no [field] given: add a [field] table with file = "...", builtin = "..." or wave = [east, north]'
        )
    table = sub_table(raw, "field", source, TABLE_KEYS["field"])
    given = [f"field.{key}" for key in FIELD_SOURCES if key in table]
    if len(given) != 1:
        shown = "neither" if not given else ("both " if len(given) == 2 else "") + " and ".join(given)
        raise check.fail(source, f"[field] needs exactly one of field.file, field.builtin or field.wave, got {shown}")
    current_file = _currents_file(raw, source, base_dir)
    if "current" in table and current_file is not None:
        raise check.fail(source, "field.current and [currents] file both give currents: keep one")
    if "file" in table:
        return _file_field(
            table, check.existing_file(table["file"], base_dir, source, "field.file"), None, current_file, source
        )
    if "builtin" in table:
        name = check.choice(table["builtin"], tuple(BUILTIN_FORECASTS), source, "field.builtin")
        return _file_field(table, forecast_path(name), name, current_file, source)
    for key in ("ensemble", "member_weights"):
        if key in table:
            raise check.fail(source, f"field.{key} is only allowed with a field file (an inline field has no members)")
    wave = check.inline_wave(table["wave"], source)
    wind = check.inline_wind(table["wind"], source) if "wind" in table else None
    current = check.inline_current(table["current"], source) if "current" in table else None
    return FieldSpec(file=None, wave=wave, wind=wind, current=current, current_file=current_file)


def _file_field(table: dict, file: pathlib.Path, builtin: str | None, current_file, source: str) -> FieldSpec:
    """A ``[field]`` read from ``file`` (the user's, or the shipped forecast ``builtin``): its ensemble keys checked."""
    if "wind" in table:
        raise check.fail(
            source, "field.wind is only allowed with an inline field.wave (a field file carries its own wind)"
        )
    if "current" in table:
        raise check.fail(
            source,
            "field.current is only allowed with an inline field.wave "
            "(with a field file, currents come from that file or from a [currents] file)",
        )
    ensemble = table.get("ensemble")
    index = isinstance(ensemble, int) and not isinstance(ensemble, bool) and ensemble >= 0
    if not (index or ensemble is None or ensemble in ("mean", "worst")):
        raise check.fail(
            source,
            f'field.ensemble = {check.show(ensemble)}: expected "mean", "worst" or a member index (0, 1, ...)',
        )
    return FieldSpec(
        file=file,
        wave=None,
        wind=None,
        ensemble=ensemble,
        member_weights=_member_weights(table.get("member_weights"), source),
        current_file=current_file,
        builtin=builtin,
    )


def _member_weights(weights, source: str) -> tuple[float, ...] | None:
    if weights is None:
        return None
    if (
        not isinstance(weights, list)
        or not weights
        or not all(isinstance(w, (int, float)) and not isinstance(w, bool) and 0 <= w < math.inf for w in weights)
        or max(weights) <= 0
    ):
        raise check.fail(
            source,
            f"field.member_weights = {check.show(weights)}: expected a list of finite non-negative numbers, not all zero",
        )
    return tuple(float(w) for w in weights)


def _obstacle_spec(raw: dict, source: str, base_dir: pathlib.Path) -> ObstacleSpec | None:
    if "obstacles" not in raw:
        return None
    table = sub_table(raw, "obstacles", source, TABLE_KEYS["obstacles"])
    if ("file" in table) == ("builtin" in table):
        given = "both" if "file" in table else "neither"
        raise check.fail(source, f"[obstacles] needs exactly one of obstacles.file or obstacles.builtin, got {given}")
    file = check.existing_file(table["file"], base_dir, source, "obstacles.file") if "file" in table else None
    builtin = (
        check.choice(table["builtin"], BUILTIN_COASTLINES, source, "obstacles.builtin") if "builtin" in table else None
    )
    clearance = check.number(
        table.get("clearance", 0.0),
        source,
        "obstacles.clearance",
        "a number of nm in [0, 1000]",
        low=0.0,
        high=check.MAX_CLEARANCE_NM,
    )
    snap = check.boolean(table.get("snap", False), source, "obstacles.snap")
    return ObstacleSpec(file=file, clearance=clearance, snap=snap, builtin=builtin)


def _rule(setting):
    """The check of one optimiser setting, from its declaration in ``config.SETTINGS`` (kind, range, choices)."""
    meta = setting.metadata
    kind, low, high, low_open = meta["kind"], meta["low"], meta["high"], meta["low_open"]
    if setting.name == "seed":
        return check_seed
    if kind == "bool":
        return check.boolean
    if kind == "choice":
        return lambda value, source, key: check.choice(value, meta["choices"], source, key)
    if kind == "int":
        return lambda value, source, key: check.integer(value, source, key, low, high)
    what = f"a number in {check.interval(low, high, low_open)}"
    return lambda value, source, key: check.number(value, source, key, what, low=low, high=high, low_open=low_open)


# One source of truth: the settings, their defaults and ranges are declared once, in config.OptimiserConfig.
OPTIMISER_RULES = {name: _rule(setting) for name, setting in SETTINGS.items()}
# A budget preset (config.BUDGETS) that the other [optimiser] keys start from; OptimiserConfig.from_table applies it.
OPTIMISER_RULES["budget"] = lambda value, source, key: check.choice(value, tuple(BUDGETS), source, key)


def _optimiser(table, source: str) -> dict:
    """The given ``[optimiser]`` keys, each checked against ``OPTIMISER_RULES``."""
    if not isinstance(table, dict):
        raise check.fail(source, f"optimiser must be a table ([optimiser]), got {check.show(table)}")
    check.known_keys(table, tuple(OPTIMISER_RULES), source, prefix="optimiser.")
    checked = {key: OPTIMISER_RULES[key](value, source, f"optimiser.{key}") for key, value in table.items()}
    _check_temperatures(checked, source)
    return checked


def _check_temperatures(optimiser: dict, source: str) -> None:
    """The ladder runs from t_cold up to t_hot: refuse a hot end below the cold one."""
    if "t_hot" not in optimiser and "t_cold" not in optimiser:
        return
    if "t_hot" in optimiser and "t_cold" in optimiser:
        hot, cold, given = optimiser["t_hot"], optimiser["t_cold"], ""
    else:
        hot = optimiser.get("t_hot", OptimiserConfig.t_hot)
        cold = optimiser.get("t_cold", OptimiserConfig.t_cold)
        given = " (the default)"
    if hot < cold:
        hot_text = f"{hot:g}" + ("" if "t_hot" in optimiser else given)
        cold_text = f"{cold:g}" + ("" if "t_cold" in optimiser else given)
        raise check.fail(
            source,
            f"optimiser.t_hot = {hot_text} is below optimiser.t_cold = {cold_text}: "
            "the hottest temperature must be at least the coldest",
        )


# --------------------------------------------------------------------------
# Public API


def load_scenario(path) -> Scenario:
    """Read and validate the TOML scenario at ``path``.

    Relative paths inside it (field, obstacles) resolve against its folder.
    A missing or unreadable file is a ShiprouteError naming the path.
    """
    path = pathlib.Path(path)
    try:
        data = path.read_bytes()
    except (OSError, ValueError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise check.fail(str(path), f"cannot read scenario file: {reason}") from None
    return parse_scenario(data, source=str(path), base_dir=path.parent)


def parse_scenario(text, source: str = "<string>", base_dir=None) -> Scenario:
    """Validate scenario TOML ``text`` (str or UTF-8 bytes).

    ``source`` names the scenario in messages; relative paths resolve against
    ``base_dir`` (default: the current folder). Raises ShiprouteError only.
    """
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise check.fail(source, f"not UTF-8 text: {exc.reason} at byte {exc.start}") from None
    # Editors on Windows often start UTF-8 files with a byte-order mark, which TOML does not allow.
    text = text.removeprefix("\ufeff")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise check.fail(source, f"invalid TOML: {exc}") from None
    except RecursionError:
        raise check.fail(source, "invalid TOML: nested too deeply") from None
    base = pathlib.Path.cwd() if base_dir is None else pathlib.Path(base_dir)
    return _build(raw, source, base)


def _build(raw: dict, source: str, base_dir: pathlib.Path) -> Scenario:
    check.known_keys(raw, TOP_LEVEL_KEYS, source)
    for name in TABLE_KEYS:
        sub_table(raw, name, source, TABLE_KEYS[name])
    geometry = check.choice(raw.get("geometry", DEFAULT_GEOMETRY), GEOMETRIES, source, "geometry")
    for key in ("start", "end"):
        if key not in raw:
            raise check.fail(source, f"missing required key {key!r}")
    start = check.point(raw["start"], geometry, source, "start")
    end = check.point(raw["end"], geometry, source, "end")
    length = check.distinct_ends(start, end, geometry, source)
    comfort = raw.get("comfort", {})
    waypoints = raw.get("waypoints", {})
    spacing = (
        length / DEFAULT_SPACING_DIVISIONS
        if "spacing" not in waypoints
        else check.spacing(waypoints["spacing"], source)
    )
    capacity = check.capacity(waypoints.get("capacity", DEFAULT_CAPACITY), source)
    check.capacity_fits(length, spacing, capacity, source)
    speed = check.speed(raw.get("speed", DEFAULT_SPEED_KNOTS), source)
    ship = ship_spec(raw, source, speed)
    return Scenario(
        source=source,
        geometry=geometry,
        start=start,
        end=end,
        speed=speed,
        alpha=check.alpha(raw.get("alpha", DEFAULT_ALPHA), source),
        departure=to_datetime64(raw.get("departure"), source),
        comfort_model=check.choice(
            comfort.get("model", DEFAULT_COMFORT_MODEL), COMFORT_MODELS, source, "comfort.model"
        ),
        Zw=check.matrix(comfort.get("Zw", [[1.0, 0.0], [0.0, 1.0]]), source, "comfort.Zw"),
        Zv=check.matrix(comfort.get("Zv", [[0.0, 0.0], [0.0, 0.0]]), source, "comfort.Zv"),
        field=_field_spec(raw, source, base_dir),
        obstacles=_obstacle_spec(raw, source, base_dir),
        spacing=spacing,
        capacity=capacity,
        optimiser=_optimiser(raw.get("optimiser", {}), source),
        samples_per_leg=check.samples_per_leg(waypoints.get("samples_per_leg", DEFAULT_SAMPLES_PER_LEG), source),
        ship=ship,
        arrival=check.arrival(raw["arrival"], source) if "arrival" in raw else None,
        objective=objective_spec(raw, ship, source),
        limits=limits_spec(raw, source),
    )


def _spec_of(kind):
    def checked(value, source, key):
        if not isinstance(value, kind):
            raise check.fail(source, f"{key} must be a {kind.__name__}, got {check.show(value)}")
        return value

    return checked


def _optional_obstacles(value, source, key):
    return None if value is None else _spec_of(ObstacleSpec)(value, source, key)


def _source(value, source, key):
    if not isinstance(value, str):
        raise check.fail(source, f"{key} must be a string, got {check.show(value)}")
    return value


# Scenario attribute -> (scenario key named in messages, check).
_OVERRIDES = {
    "source": ("source", _source),
    "geometry": ("geometry", lambda v, s, k: check.choice(v, GEOMETRIES, s, k)),
    "start": ("start", None),
    "end": ("end", None),
    "speed": ("speed", check.speed),
    "alpha": ("alpha", check.alpha),
    "departure": ("departure", to_datetime64),
    "comfort_model": ("comfort.model", lambda v, s, k: check.choice(v, COMFORT_MODELS, s, k)),
    "Zw": ("comfort.Zw", check.matrix),
    "Zv": ("comfort.Zv", check.matrix),
    "field": ("field", _spec_of(FieldSpec)),
    "obstacles": ("obstacles", _optional_obstacles),
    "spacing": ("waypoints.spacing", check.spacing),
    "capacity": ("waypoints.capacity", check.capacity),
    "optimiser": ("optimiser", lambda v, s, k: _optimiser(v, s)),
    "samples_per_leg": ("waypoints.samples_per_leg", check.samples_per_leg),
    "ship": ("ship", _spec_of(ShipSpec)),
    "arrival": ("arrival", lambda v, s, k: None if v is None else check.arrival(v, s, k)),
    "objective": ("objective", lambda v, s, k: None if v is None else _spec_of(ObjectiveSpec)(v, s, k)),
    "limits": ("limits", _spec_of(LimitsSpec)),
}


def with_overrides(scenario: Scenario, **changes) -> Scenario:
    """A copy of ``scenario`` with ``changes`` applied and checked like the file.

    Keys are Scenario attribute names (``alpha=0.3``, ``optimiser={...}``).
    The spacing is kept as it was even when start or end change.
    """
    source = scenario.source
    unknown = [name for name in changes if name not in _OVERRIDES]
    if unknown:
        raise check.fail(source, f"unknown scenario setting {unknown[0]!r}{check.suggest(unknown[0], _OVERRIDES)}")
    checked = {}
    for name, value in changes.items():
        key, rule = _OVERRIDES[name]
        checked[name] = value if rule is None else rule(value, source, key)
    updated = dataclasses.replace(scenario, **checked)
    if {"start", "end", "geometry"} & set(changes):
        start = check.point(updated.start, updated.geometry, source, "start")
        end = check.point(updated.end, updated.geometry, source, "end")
        updated = dataclasses.replace(updated, start=start, end=end)
    if {"start", "end", "geometry", "spacing", "capacity"} & set(changes):
        length = check.distinct_ends(updated.start, updated.end, updated.geometry, source)
        check.capacity_fits(length, updated.spacing, updated.capacity, source)
    return updated
