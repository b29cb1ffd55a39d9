"""The data shipped inside the package (``shiproute_jax/data``, described in its README)."""

from __future__ import annotations

import pathlib
from importlib import resources

from ..errors import ShiprouteError

# Scenario name (``[field] builtin``) -> the shipped forecast file.
BUILTIN_FORECASTS = {"aegean": "aegean_forecast.nc"}


def demo_scenario_path():
    """Path of the shipped demo scenario (a TOML file next to its data)."""
    return resources.files("shiproute_jax") / "data" / "demo_aegean.toml"


def forecast_path(name: str) -> pathlib.Path:
    """Absolute path of the shipped forecast ``name`` (one of ``BUILTIN_FORECASTS``); others raise ShiprouteError."""
    if name not in BUILTIN_FORECASTS:
        raise ShiprouteError(f"unknown built-in forecast {name!r} (known: {', '.join(sorted(BUILTIN_FORECASTS))})")
    return pathlib.Path(str(resources.files("shiproute_jax") / "data" / BUILTIN_FORECASTS[name])).resolve()
