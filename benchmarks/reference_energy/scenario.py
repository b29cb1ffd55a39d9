"""Reading a scenario's energy keys (power, speed range, arrival, weights, limits) with tomllib.

The keys of power, energy, fuel and CO2, speed as a choice, arrival and
weather limits are read here, from the TOML itself; the rest of the
scenario (field arrays, coast polygons, snapped ports, Q, L_d) is read by
``shiproute_jax.load_problem`` from a temporary copy with those keys taken
out, written next to the original so that relative paths still resolve,
then turned into a ``ReferenceProblem`` by ``benchmarks.common``.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
import pathlib
import tomllib
from dataclasses import dataclass

from benchmarks.baselines.reference_energy import FUEL_FACTORS, PowerModel, Voyage

POWER_MODELS = {"swopp3": PowerModel()}
SHIP_ENERGY_KEYS = ("power", "speed_range", "sfoc", "fuel")
ENERGY_TABLES = ("objective", "limits")
OBJECTIVE_KEYS = ("time", "comfort", "energy")
LIMIT_KEYS = ("max_wave_height", "max_wind")
POWER_KEYS = ("model", "K_h", "K_a", "A_w", "K_w")

__all__ = ["EnergyInputs", "read_energy_keys", "strip_energy_keys", "toml_text", "load_energy_scenario"]


@dataclass
class EnergyInputs:
    """A scenario's inputs for the energy reference: ``inputs`` (the
    ``benchmarks.reference.optimise.ReferenceInputs``: problem, polygons,
    spacing L_d nm, extent), the ``voyage`` (power, weights, sfoc, fuel,
    arrival, limits, speed range), the speed range (knots) and the arrival
    (hours after departure, or None)."""

    inputs: object
    voyage: Voyage
    v_min: float
    v_max: float
    arrival_hours: float | None

    @property
    def problem(self):
        return self.inputs.problem


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _power(ship: dict) -> PowerModel | None:
    spec = ship.get("power")
    if spec is None:
        return None
    if isinstance(spec, str):
        spec = {"model": spec}
    if not isinstance(spec, dict):
        raise ValueError(f"ship.power must be a model name or a table, got {spec!r}")
    unknown = sorted(set(spec) - set(POWER_KEYS))
    if unknown:
        raise ValueError(f"unknown key ship.power.{unknown[0]}")
    name = spec.get("model", "swopp3")
    if name not in POWER_MODELS:
        raise ValueError(f"ship.power.model must be one of {sorted(POWER_MODELS)}, got {name!r}")
    base = POWER_MODELS[name]
    coefficients = {k: _number(spec.get(k, getattr(base, k)), f"ship.power.{k}") for k in POWER_KEYS[1:]}
    return PowerModel(**coefficients)


def _hours_after(value, departure, where: str) -> float:
    """A time given as hours after departure, an ISO datetime string or a TOML datetime."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return _number(value, where)
    when = dt.datetime.fromisoformat(value) if isinstance(value, str) else value
    if not isinstance(when, dt.datetime):
        raise ValueError(f"{where} must be hours after departure or a datetime, got {value!r}")
    if departure is None:
        raise ValueError(f"{where} is a datetime: the scenario needs a departure")
    start = dt.datetime.fromisoformat(departure) if isinstance(departure, str) else departure
    return (when.replace(tzinfo=None) - start.replace(tzinfo=None)).total_seconds() / 3600.0


def _table(raw: dict, name: str, keys) -> dict:
    table = raw.get(name, {})
    if not isinstance(table, dict):
        raise ValueError(f"[{name}] must be a table")
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise ValueError(f"unknown key {name}.{unknown[0]}")
    return table


def read_energy_keys(raw: dict) -> dict:
    """The energy keys of a parsed scenario: power (PowerModel or None),
    weights (w_T, w_C, w_E) or None (the paper's alpha), sfoc, fuel,
    speed_range (v_min, v_max) or None, arrival_hours or None,
    max_wave_height, max_wind (or None)."""
    ship = raw.get("ship", {})
    objective = _table(raw, "objective", OBJECTIVE_KEYS)
    limits = _table(raw, "limits", LIMIT_KEYS)
    weights = None
    if "objective" in raw:
        if "alpha" in raw:
            raise ValueError("alpha must be absent when [objective] sets the weights")
        weights = tuple(_number(objective.get(k, 0.0), f"objective.{k}") for k in OBJECTIVE_KEYS)
    fuel = ship.get("fuel", "HFO")
    if fuel not in FUEL_FACTORS:
        raise ValueError(f"ship.fuel must be one of {sorted(FUEL_FACTORS)}, got {fuel!r}")
    speed_range = ship.get("speed_range")
    if speed_range is not None:
        if not isinstance(speed_range, list) or len(speed_range) != 2:
            raise ValueError(f"ship.speed_range must be [v_min, v_max], got {speed_range!r}")
        speed_range = tuple(_number(v, "ship.speed_range") for v in speed_range)
    arrival = raw.get("arrival")
    return {
        "power": _power(ship),
        "weights": weights,
        "sfoc": _number(ship.get("sfoc", 190.0), "ship.sfoc"),
        "fuel": fuel,
        "speed_range": speed_range,
        "arrival_hours": None if arrival is None else _hours_after(arrival, raw.get("departure"), "arrival"),
        "max_wave_height": None if "max_wave_height" not in limits else _number(limits["max_wave_height"], "limits"),
        "max_wind": None if "max_wind" not in limits else _number(limits["max_wind"], "limits"),
    }


def strip_energy_keys(raw: dict) -> dict:
    """A copy of a parsed scenario without the energy keys (and an emptied [ship])."""
    out = {k: v for k, v in raw.items() if k != "arrival" and k not in ENERGY_TABLES}
    if "ship" in out:
        ship = {k: v for k, v in out["ship"].items() if k not in SHIP_ENERGY_KEYS}
        if ship:
            out["ship"] = ship
        else:
            del out["ship"]
    return out


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, (dt.date, dt.time)):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise ValueError(f"cannot write {value!r} as TOML")


def toml_text(raw: dict, prefix: str = "") -> str:
    """A parsed TOML document written back (tables as [a.b] sections)."""
    scalars = {k: v for k, v in raw.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in raw.items() if isinstance(v, dict)}
    lines = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in scalars.items()]
    for name, table in tables.items():
        full = f"{prefix}{json.dumps(name)}"
        lines.append(f"\n[{full}]")
        lines.append(toml_text(table, prefix=f"{full}."))
    return "\n".join(line for line in lines if line != "") + "\n"


def load_energy_scenario(path, samples_per_leg=None) -> EnergyInputs:
    """Read a scenario TOML: the energy keys here, the rest through the package's reader."""
    from benchmarks.reference.optimise import inputs_from_problem

    path = pathlib.Path(path).resolve()
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    keys = read_energy_keys(raw)
    tmp = path.with_name(f".{path.stem}.energy-inputs-{os.getpid()}.toml")
    tmp.write_text(toml_text(strip_energy_keys(raw)), encoding="utf-8")
    try:
        import shiproute_jax

        problem = shiproute_jax.load_problem(str(tmp))
    finally:
        tmp.unlink(missing_ok=True)
    inputs = inputs_from_problem(problem, samples_per_leg, str(path))
    ref = inputs.problem
    v_min, v_max = keys["speed_range"] if keys["speed_range"] is not None else (ref.speed, ref.speed)
    if not 0.0 < v_min <= ref.speed <= v_max:
        raise ValueError(f"ship.speed_range [{v_min:g}, {v_max:g}] must hold speed = {ref.speed:g} with v_min > 0")
    voyage = Voyage(
        power=keys["power"],
        weights=keys["weights"],
        sfoc=keys["sfoc"],
        fuel=keys["fuel"],
        arrival_hours=keys["arrival_hours"],
        max_wave_height=keys["max_wave_height"],
        max_wind=keys["max_wind"],
        speed_range=(v_min, v_max),
    )
    return EnergyInputs(inputs=inputs, voyage=voyage, v_min=v_min, v_max=v_max, arrival_hours=keys["arrival_hours"])
