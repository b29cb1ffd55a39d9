"""The optimiser's settings: one validated type for the scenario file and the Python API.

:class:`OptimiserConfig` is the single source of truth: its fields carry the
defaults, their documentation and their checks. The scenario's
``[optimiser]`` table is read through :meth:`OptimiserConfig.from_table`
(errors name ``optimiser.<key>``), the Python API builds it directly (the same
checks run in ``__post_init__``), and the kernel's static part is derived from
it by :meth:`OptimiserConfig.kernel`. ``docs/scenario.md`` is generated from
:data:`SETTINGS`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

from .errors import ShiprouteError

MOVES = ("sweep", "single")
MAX_SEED = 2**32 - 1
MAX_COUNT = 2**31 - 1


def _setting(default, doc: str, kind: str, low=None, high=None, low_open=False, choices=None):
    return field(
        default=default,
        metadata={"doc": doc, "kind": kind, "low": low, "high": high, "low_open": low_open, "choices": choices},
    )


@dataclass(frozen=True)
class OptimiserConfig:
    """Optimiser settings (scenario table ``[optimiser]``); every one has a default.

    See :data:`SETTINGS` (and ``docs/scenario.md``) for what each one does.
    """

    seed: int = _setting(0, "seed of every random stream (an integer in [0, 2^32))", "int", 0, MAX_SEED)
    temperatures: int = _setting(8, "temperature levels of each problem's ladder", "int", 1, 64)
    replicas: int = _setting(1, "independent ladders per problem (initial route x alpha x departure ...)", "int", 1, 64)
    rounds: int = _setting(
        12, "rounds of the main phase (the ladder and step sizes adapt between rounds)", "int", 1, 100_000
    )
    steps_per_round: int = _setting(
        30, "compiled steps per round (each: a sweep of every waypoint, a bump, a swap)", "int", 1, 100_000
    )
    polish: bool = _setting(
        True,
        "studies and sweeps: finish each problem's best route with an L-BFGS polish "
        "(solve finishes against the exact coast instead)",
        "bool",
    )
    polish_steps: int = _setting(60, "L-BFGS iterations of the polish", "int", 0, 100_000)
    move: str = _setting(
        "sweep",
        '"sweep": red-black shifts of every waypoint (fast); "single": the paper\'s one-waypoint move',
        "choice",
        choices=MOVES,
    )
    guided_fraction: float = _setting(
        0.3, "share of shifts along +-z, the paper's theorem direction", "float", 0.0, 1.0
    )
    bump_fraction: float = _setting(
        1.0, "probability that a step also tries a smooth bump of many waypoints", "float", 0.0, 1.0
    )
    cooling: float = _setting(
        0.85, "factor applied to the whole ladder after each round (1: plain tempering)", "float", 0.0, 1.0, True
    )
    t_hot: float = _setting(3e-2, "hottest temperature, relative to the problem's cost scale", "float", 0.0, 1e6, True)
    t_cold: float = _setting(
        1e-5, "coldest temperature, relative to the problem's cost scale (at most t_hot)", "float", 0.0, 1e6, True
    )
    adapt_ladder: bool = _setting(True, "re-space the ladder between rounds for even swap rejection", "bool")
    adapt_waypoints: bool = _setting(True, "apply the paper's split/merge rule during annealing", "bool")
    devices: int = _setting(1, "devices to spread the batch over (host CPU devices or GPUs)", "int", 1, 4096)
    patience: int = _setting(
        5, "stop once no problem improved (1e-7 relative) for this many rounds (0: never)", "int", 0, 100_000
    )
    refine_rounds: int = _setting(4, "rounds of the final phase with every leg held to 2 L_d", "int", 0, 100_000)
    corridors: int = _setting(
        4, "diverse corridors from the lattice search that seed the batch (0: none)", "int", 0, 64
    )
    bypass_families: int = _setting(
        2, "island-bypass families (the paper's 2^n initial routes) that also seed it", "int", 0, 1024
    )
    lattice_nm: float = _setting(
        0.0, "lattice spacing of the corridor search in nm (0: a quarter of the waypoint spacing)", "float", 0.0, 1e6
    )
    loop_tolerance: float = _setting(
        1e-3,
        "relative rise of S accepted to take out the loops (legs doubling back) by which a constant-speed ship "
        "waits for the weather (0: only when that costs nothing)",
        "float",
        0.0,
        1.0,
    )

    def __post_init__(self):
        for item in dataclasses.fields(self):
            object.__setattr__(
                self, item.name, _checked(item, getattr(self, item.name), f"optimiser.{item.name}", "<python>")
            )
        if self.t_cold > self.t_hot:
            raise ShiprouteError(f"optimiser.t_cold = {self.t_cold:g} is above optimiser.t_hot = {self.t_hot:g}")

    def replace(self, **changes) -> OptimiserConfig:
        unknown = [k for k in changes if k not in SETTINGS]
        if unknown:
            raise ShiprouteError(f"unknown optimiser setting {unknown[0]!r}{_hint(unknown[0])}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_table(cls, table: Any, source: str = "<python>") -> OptimiserConfig:
        """Settings from a scenario's ``[optimiser]`` table; errors name ``source`` and the key."""
        if not isinstance(table, dict):
            raise ShiprouteError(f"{source}: optimiser must be a table ([optimiser]), got {table!r}")
        for key in table:
            if key not in SETTINGS:
                raise ShiprouteError(f"{source}: unknown key 'optimiser.{key}'{_hint(key)}")
        values = {key: _checked(SETTINGS[key], value, f"optimiser.{key}", source) for key, value in table.items()}
        try:
            return cls(**values)
        except ShiprouteError as error:
            raise ShiprouteError(f"{source}: {error}") from None

    def kernel(self):
        """The static part the compiled round depends on (shapes come from the arrays)."""
        from .kernel.tempering import TemperingConfig

        return TemperingConfig(
            steps_per_round=self.steps_per_round, move=self.move, bumps_per_step=1 if self.bump_fraction > 0 else 0
        )


SETTINGS = {item.name: item for item in dataclasses.fields(OptimiserConfig)}


def _hint(key: str) -> str:
    close = difflib.get_close_matches(key, list(SETTINGS), n=1)
    return f" (did you mean {close[0]!r}?)" if close else f"; known settings: {', '.join(SETTINGS)}"


def _checked(item, value, key: str, source: str):
    """``value`` checked against the metadata of setting ``item``; a one-line error otherwise."""
    meta = item.metadata
    where = "" if source == "<python>" else f"{source}: "
    kind = meta["kind"]
    if kind == "bool":
        if not isinstance(value, bool):
            raise ShiprouteError(f"{where}{key} must be true or false, got {value!r}")
        return value
    if kind == "choice":
        if value not in meta["choices"]:
            raise ShiprouteError(f"{where}{key} = {value!r} is not one of {', '.join(map(repr, meta['choices']))}")
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or (kind == "int" and not _is_integer(value)):
        what = "an integer" if kind == "int" else "a number"
        raise ShiprouteError(f"{where}{key} must be {what}, got {value!r}")
    number = int(value) if kind == "int" else float(value)
    low, high, low_open = meta["low"], meta["high"], meta["low_open"]
    if (
        (kind == "float" and not math.isfinite(number))
        or (low is not None and (number <= low if low_open else number < low))
        or (high is not None and number > high)
    ):
        left = "(" if low_open else "["
        raise ShiprouteError(f"{where}{key} = {value!r} is outside {left}{low:g}, {high:g}]")
    return number


def _is_integer(value) -> bool:
    return isinstance(value, numbers.Integral)
