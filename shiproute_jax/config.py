"""The optimiser's settings: one validated type for the scenario file and the Python API.

:class:`OptimiserConfig` is the single source of truth: its fields carry the
defaults, their documentation and their checks. The scenario's
``[optimiser]`` table is read through :meth:`OptimiserConfig.from_table`
(errors name ``optimiser.<key>``), the Python API builds it directly (the same
checks run in ``__post_init__``), and the kernel's static part is derived from
it by ``annealing.tempering_config``. ``docs/scenario.md`` is generated from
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
ROUNDS_CAP = 100_000  # the most rounds, steps or iterations any setting may ask for


def _setting(default, doc: str, kind: str, low=None, high=None, low_open=False, choices=None):
    return field(
        default=default,
        metadata={"doc": doc, "kind": kind, "low": low, "high": high, "low_open": low_open, "choices": choices},
    )


def _integer(default: int, doc: str, low: int, high: int):
    """An integer setting in ``[low, high]``."""
    return _setting(default, doc, "int", low, high)


def _real(default: float, doc: str, low: float, high: float, low_open: bool = False):
    """A finite number in ``[low, high]`` (``(low, high]`` when ``low_open``)."""
    return _setting(default, doc, "float", low, high, low_open)


def _flag(default: bool, doc: str):
    """A setting that is true or false."""
    return _setting(default, doc, "bool")


def _one_of(default: str, doc: str, choices: tuple):
    """A setting that is one of ``choices``."""
    return _setting(default, doc, "choice", choices=choices)


@dataclass(frozen=True)
class OptimiserConfig:
    """Optimiser settings (scenario table ``[optimiser]``); every one has a default.

    See :data:`SETTINGS` (and ``docs/scenario.md``) for what each one does.
    """

    seed: int = _integer(0, "seed of every random stream (an integer in [0, 2^32))", 0, MAX_SEED)
    temperatures: int = _integer(8, "temperature levels of each problem's ladder", 1, 64)
    replicas: int = _integer(1, "independent ladders per problem (initial route x alpha x departure ...)", 1, 64)
    rounds: int = _integer(
        12, "rounds of the main phase (the ladder and step sizes adapt between rounds)", 1, ROUNDS_CAP
    )
    steps_per_round: int = _integer(
        30, "compiled steps per round (each: a sweep of every waypoint, a bump, a swap)", 1, ROUNDS_CAP
    )
    polish: bool = _flag(
        True,
        "studies and sweeps: finish each problem's best route with an L-BFGS polish "
        "(solve finishes against the exact coast instead)",
    )
    polish_steps: int = _integer(60, "L-BFGS iterations of the polish", 0, ROUNDS_CAP)
    finish_candidates: int = _integer(
        4, "best routes of a solve polished against the exact coast (and their speeds) in the finish", 1, 64
    )
    move: str = _one_of(
        "sweep", '"sweep": red-black shifts of every waypoint (fast); "single": the paper\'s one-waypoint move', MOVES
    )
    guided_fraction: float = _real(0.3, "share of shifts along +-z, the paper's theorem direction", 0.0, 1.0)
    bump_fraction: float = _real(1.0, "probability that a step also tries a smooth bump of many waypoints", 0.0, 1.0)
    cooling: float = _real(
        0.85, "factor applied to the whole ladder after each round (1: plain tempering)", 0.0, 1.0, low_open=True
    )
    t_hot: float = _real(3e-2, "hottest temperature, relative to the problem's cost scale", 0.0, 1e6, low_open=True)
    t_cold: float = _real(
        1e-5, "coldest temperature, relative to the problem's cost scale (at most t_hot)", 0.0, 1e6, low_open=True
    )
    adapt_ladder: bool = _flag(True, "re-space the ladder between rounds for even swap rejection")
    adapt_waypoints: bool = _flag(True, "apply the paper's split/merge rule during annealing")
    devices: int = _integer(1, "devices to spread the batch over (host CPU devices or GPUs)", 1, 4096)
    patience: int = _integer(
        5, "stop once no problem improved (1e-7 relative) for this many rounds (0: never)", 0, ROUNDS_CAP
    )
    refine_rounds: int = _integer(4, "rounds of the final phase with every leg held to 2 L_d", 0, ROUNDS_CAP)
    corridors: int = _integer(4, "diverse corridors from the lattice search that seed the batch (0: none)", 0, 64)
    bypass_families: int = _integer(
        2, "island-bypass families (the paper's 2^n initial routes) that also seed it", 0, 1024
    )
    lattice_nm: float = _real(
        0.0, "lattice spacing of the corridor search in nm (0: a quarter of the waypoint spacing)", 0.0, 1e6
    )
    loop_tolerance: float = _real(
        1e-3,
        "relative rise of S accepted to take out the loops (legs doubling back) by which a constant-speed ship "
        "waits for the weather (0: only when that costs nothing)",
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

    @classmethod
    def preset(cls, budget: str = "default", **changes) -> OptimiserConfig:
        """The settings of budget preset ``budget`` (see :data:`BUDGETS`), then ``changes`` on top."""
        return cls(**{**BUDGETS[check_budget(budget, "budget")], **changes})

    def replace(self, **changes) -> OptimiserConfig:
        unknown = [k for k in changes if k not in SETTINGS]
        if unknown:
            raise ShiprouteError(f"unknown optimiser setting {unknown[0]!r}{_hint(unknown[0])}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_table(cls, table: Any, source: str = "<python>") -> OptimiserConfig:
        """Settings from a scenario's ``[optimiser]`` table; errors name ``source`` and the key.

        A ``budget`` key picks the preset (:data:`BUDGETS`) that the other keys start from; a key
        given explicitly overrides the preset's value.
        """
        if not isinstance(table, dict):
            raise ShiprouteError(f"{source}: optimiser must be a table ([optimiser]), got {table!r}")
        table = dict(table)
        where = "" if source == "<python>" else f"{source}: "
        try:
            preset = BUDGETS[check_budget(table.pop("budget", "default"), "optimiser.budget")]
        except ShiprouteError as error:
            raise ShiprouteError(f"{where}{error}") from None
        for key in table:
            if key not in SETTINGS:
                raise ShiprouteError(f"{source}: unknown key 'optimiser.{key}'{_hint(key)}")
        values = {key: _checked(SETTINGS[key], value, f"optimiser.{key}", source) for key, value in table.items()}
        try:
            return cls(**{**preset, **values})
        except ShiprouteError as error:
            raise ShiprouteError(f"{source}: {error}") from None


SETTINGS = {item.name: item for item in dataclasses.fields(OptimiserConfig)}

# The settings a budget preset decides; every other setting keeps its default.
BUDGET_SETTINGS = (
    "rounds",
    "steps_per_round",
    "refine_rounds",
    "patience",
    "polish_steps",
    "finish_candidates",
    "corridors",
    "bypass_families",
)


def _budget(**values) -> dict:
    return {name: values.get(name, SETTINGS[name].default) for name in BUDGET_SETTINGS}


# Budget presets, from the defaults: "default" is OptimiserConfig() exactly; "quick" makes about a
# third of its waypoint proposals ((rounds + refine_rounds) x steps_per_round: 8 x 20 against 16 x 30)
# from half the initial routes (2 corridors and 1 bypass family against 4 and 2), so half the finish;
# "thorough" runs three times its rounds (patience scaled alike, so that they are not cut short).
BUDGETS = {
    "quick": _budget(
        rounds=4,
        steps_per_round=20,
        refine_rounds=4,
        patience=3,
        polish_steps=30,
        finish_candidates=2,
        corridors=2,
        bypass_families=1,
    ),
    "default": _budget(),
    "thorough": _budget(rounds=36, refine_rounds=8, patience=15, polish_steps=120),
}


def check_budget(name, key: str) -> str:
    """``name`` when it names a budget preset; else a one-line error naming ``key`` and the presets."""
    if not isinstance(name, str) or name not in BUDGETS:
        raise ShiprouteError(f"{key} = {name!r} is not one of {', '.join(map(repr, BUDGETS))}")
    return name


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
