"""The data shipped inside the package (``shiproute_jax/data``, described in its README)."""

from __future__ import annotations

from importlib import resources


def demo_scenario_path():
    """Path of the shipped demo scenario (a TOML file next to its data)."""
    return resources.files("shiproute_jax") / "data" / "demo_aegean.toml"
