"""The voyage's tables of a scenario file: ``[ship]``, ``[objective]`` and ``[limits]`` (docs/scenario.md).

Each reader takes the raw TOML tables and returns its checked, frozen spec;
every problem is a one-line :class:`~shiproute_jax.errors.ShiprouteError`
naming the source and the key.
"""

from __future__ import annotations

from . import validate as check
from .scenario_types import (
    FUEL_CO2_FACTORS,
    POWER_MODELS,
    SHIP_HULLS,
    SHIP_LOADINGS,
    SPEED_LOSS_MODELS,
    SWOPP3_COEFFICIENTS,
    LimitsSpec,
    ObjectiveSpec,
    PowerSpec,
    ShipSpec,
)

SHIP_KEYS = (
    "speed_loss",
    "length_m",
    "block_coefficient",
    "displacement_m3",
    "loading",
    "hull",
    "power",
    "sfoc",
    "fuel",
    "speed_range",
)
LIMITS_KEYS = ("max_wave_height", "max_wind")


def sub_table(raw: dict, name: str, source: str, allowed) -> dict:
    """The sub-table ``[name]`` (empty when absent), with its keys checked."""
    table = raw.get(name, {})
    if not isinstance(table, dict):
        raise check.fail(source, f"{name} must be a table ([{name}]), got {check.show(table)}")
    check.known_keys(table, allowed, source, prefix=f"{name}.")
    return table


def _ship_number(value, source, key, low, high, low_open=False):
    return check.number(
        value, source, key, f"a number in {check.interval(low, high, low_open)}", low=low, high=high, low_open=low_open
    )


def ship_spec(raw: dict, source: str, speed: float) -> ShipSpec:
    """The ``[ship]`` table, with defaults for what is not given (``speed``: the scenario's, inside any speed range)."""
    table = sub_table(raw, "ship", source, SHIP_KEYS)
    default = ShipSpec()
    return ShipSpec(
        **_ship_voyage(table, source, speed, default),
        speed_loss=check.choice(
            table.get("speed_loss", default.speed_loss), SPEED_LOSS_MODELS, source, "ship.speed_loss"
        ),
        length_m=_ship_number(
            table.get("length_m", default.length_m), source, "ship.length_m", 10.0, 500.0, low_open=True
        ),
        block_coefficient=_ship_number(
            table.get("block_coefficient", default.block_coefficient), source, "ship.block_coefficient", 0.5, 0.9
        ),
        displacement_m3=check.number(
            table.get("displacement_m3", default.displacement_m3),
            source,
            "ship.displacement_m3",
            "a positive number of m^3",
            low=0.0,
            low_open=True,
        ),
        loading=check.choice(table.get("loading", default.loading), SHIP_LOADINGS, source, "ship.loading"),
        hull=check.choice(table.get("hull", default.hull), SHIP_HULLS, source, "ship.hull"),
    )


def _ship_voyage(table: dict, source: str, speed: float, default: ShipSpec) -> dict:
    """The ship's power model, fuel and speed range (docs/model.md, Power), as ``ShipSpec`` fields."""
    power = None
    if "power" in table:
        model, coefficients = check.power_model(
            table["power"], source, models=POWER_MODELS, defaults=SWOPP3_COEFFICIENTS
        )
        power = PowerSpec(model=model, **coefficients)
    speeds = check.speed_range(table["speed_range"], speed, source) if "speed_range" in table else None
    return {
        "power": power,
        "sfoc": check.sfoc(table.get("sfoc", default.sfoc), source),
        "fuel": check.fuel_type(table.get("fuel", default.fuel), FUEL_CO2_FACTORS, source),
        "speed_range": speeds,
    }


def objective_spec(raw: dict, ship: ShipSpec, source: str) -> ObjectiveSpec | None:
    """``[objective]``'s weights (None: the paper's alpha); refused beside ``alpha``, or pricing energy without power."""
    if "objective" not in raw:
        return None
    if "alpha" in raw:
        raise check.fail(
            source, "[objective] replaces alpha: give the weights time, comfort and energy, or alpha, not both"
        )
    time, comfort, energy = check.objective_weights(raw["objective"], source)
    if energy > 0 and ship.power is None:
        raise check.fail(
            source, f'objective.energy = {energy:g} needs a power model: add power = "swopp3" under [ship]'
        )
    return ObjectiveSpec(time=time, comfort=comfort, energy=energy)


def limits_spec(raw: dict, source: str) -> LimitsSpec:
    """``[limits]``: the weather limits, each a positive number (None: no limit)."""
    table = sub_table(raw, "limits", source, LIMITS_KEYS)
    wave = table.get("max_wave_height")
    wind = table.get("max_wind")
    return LimitsSpec(
        max_wave_height=None
        if wave is None
        else check.weather_limit(wave, source, "limits.max_wave_height", "m", check.MAX_WAVE_HEIGHT_M),
        max_wind=None
        if wind is None
        else check.weather_limit(wind, source, "limits.max_wind", "m/s", check.MAX_WIND_MS),
    )
