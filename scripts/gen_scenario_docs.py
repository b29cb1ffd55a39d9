"""Generate docs/scenario.md, the scenario file reference, from the code that validates scenarios.

The ``[optimiser]`` table comes from :data:`shiproute_jax.config.SETTINGS`
(each setting's default, range and documentation live on the
``OptimiserConfig`` field). Every other key comes from :data:`ENTRIES` below,
whose defaults, limits and choices are read from ``shiproute_jax.io.scenario``
(the validators' own constants), so the page changes when they do. The script
refuses to run when a key the reader accepts is not documented here, or a
documented key is not accepted.

    python scripts/gen_scenario_docs.py          # rewrite docs/scenario.md
    python scripts/gen_scenario_docs.py --check  # exit 1 if docs/scenario.md is stale

``tests/test_docs.py`` runs the check.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import sys
from typing import NamedTuple

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from shiproute_jax import config  # noqa: E402
from shiproute_jax.io import scenario, scenario_types, shipped, validate  # noqa: E402

TARGET = ROOT / "docs" / "scenario.md"


class Entry(NamedTuple):
    """One scenario key: where it lives, its type, default, accepted values and meaning.

    ``low``/``high`` (with ``low_open``) are the numeric limits the reader
    enforces, for ``tests/test_docs.py`` to probe; None where there is none.
    """

    key: str  # dotted: "speed", "waypoints.spacing"
    kind: str
    default: str
    accepted: str
    meaning: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False


def _choices(values) -> str:
    return " \\| ".join(f'`"{v}"`' for v in values)


def _code(value) -> str:
    return f"`{value}`"


SHIP = scenario_types.ShipSpec()


def _entries() -> list[Entry]:
    return [
        Entry(
            "geometry",
            "string",
            _code(f'"{validate.DEFAULT_GEOMETRY}"'),
            _choices(scenario_types.GEOMETRIES),
            "coordinates of every position: `(x, y)` in nm on the plane, `(lon, lat)` in degrees on the sphere",
        ),
        Entry(
            "start",
            "[number, number]",
            "required",
            "plane: any finite pair; sphere: lon in [-180, 360], lat in [-90, 90]",
            "departure point, in the geometry's coordinates; never moves (unless snapped off land)",
        ),
        Entry(
            "end",
            "[number, number]",
            "required",
            "as `start`; must differ from it",
            "arrival point; never moves (unless snapped off land)",
        ),
        Entry(
            "speed",
            "number (knots)",
            _code(validate.DEFAULT_SPEED_KNOTS),
            f"[{validate.MIN_SPEED_KNOTS:g}, {validate.MAX_SPEED_KNOTS:g}]",
            "the ship's calm-water speed through the water, `u`",
            validate.MIN_SPEED_KNOTS,
            validate.MAX_SPEED_KNOTS,
        ),
        Entry(
            "alpha",
            "number",
            _code(validate.DEFAULT_ALPHA),
            "[0, 1]",
            "weight of time in the cost `S = alpha T + (1 - alpha) C` (1: fastest route, 0: most comfortable)",
            0.0,
            1.0,
        ),
        Entry(
            "arrival",
            "date-time, or number (hours)",
            "none",
            "after `departure`, and within the forecast's last step; a number is hours after departure (> 0)",
            "arrive no later than this: a later route is infeasible; one that cannot make it at the top of "
            "`ship.speed_range` (or at `speed`) on the shortest sea route is refused, naming the speed it needs",
        ),
        Entry(
            "departure",
            "date-time (TOML or ISO-8601 string)",
            "none",
            'e.g. `2026-01-01T00:00:00`, `"2026-01-01T00:00:00Z"`, a date alone; a zone is converted to UTC',
            "departure time; needed only when the field's `time` axis holds dates",
        ),
        Entry(
            "comfort.model",
            "string",
            _code(f'"{validate.DEFAULT_COMFORT_MODEL}"'),
            _choices(scenario_types.COMFORT_MODELS),
            "comfort term `C`: `linear` is the paper's `(z . t) d`, `beam` is `|z x t|^2 d` (see model.md)",
        ),
        Entry(
            "comfort.Zw",
            "2x2 array",
            "`[[1, 0], [0, 1]]`",
            "finite numbers",
            "response tensor of the waves: `z = Zv^T v + Zw^T w`",
        ),
        Entry("comfort.Zv", "2x2 array", "`[[0, 0], [0, 0]]`", "finite numbers", "response tensor of the wind"),
        Entry(
            "field.file",
            "path",
            "—",
            "an existing NetCDF file (relative to the scenario file)",
            "the forecast grid; exactly one of `field.file`, `field.builtin` and `field.wave`",
        ),
        Entry(
            "field.builtin",
            "string",
            "—",
            _choices(shipped.BUILTIN_FORECASTS),
            "a forecast shipped with the package, read exactly as a `field.file` naming it would be "
            "(synthetic; its box and times are in [data.md](data.md#the-shipped-forecast))",
        ),
        Entry(
            "field.wave",
            "[east, north] (m)",
            "—",
            f"Hs = |w| <= {validate.MAX_WAVE_HEIGHT_M:g} m",
            "a uniform, steady wave propagation vector of length Hs, instead of a file",
        ),
        Entry(
            "field.wind",
            "[east, north] (m/s)",
            "no wind",
            f"|v| <= {validate.MAX_WIND_MS:g} m/s; only with `field.wave`",
            "a uniform wind (where the air goes)",
        ),
        Entry(
            "field.current",
            "[east, north] (knots)",
            "no current",
            f"|c| <= {validate.MAX_CURRENT_KNOTS:g} kn; only with `field.wave`",
            "a uniform current (where the water goes)",
        ),
        Entry(
            "field.ensemble",
            "string or integer",
            '`"mean"` when the file has members',
            '`"mean"` \\| `"worst"` \\| a member index >= 0; only with `field.file` or `field.builtin`',
            "for a field with a `member` (or ERA5 `number`) dimension: optimise the expected cost, the worst member's, "
            "or one member alone",
        ),
        Entry(
            "field.member_weights",
            "list of numbers",
            "equal weights",
            "one per member, non-negative, not all zero; only with a field file (or builtin) that has members",
            "member probabilities (normalised); for `worst`, members of zero weight are ignored",
        ),
        Entry(
            "currents.file",
            "path",
            "—",
            "an existing NetCDF file with `current_u`/`current_v` (kn) or `uo`/`vo` (m/s)",
            "currents on their own grid; not together with `field.current`",
        ),
        Entry(
            "obstacles.file",
            "path",
            "—",
            "an existing GeoJSON file of Polygon/MultiPolygon features",
            "land or no-go areas in the scenario's coordinates; exactly one of `file` and `builtin`",
        ),
        Entry(
            "obstacles.builtin",
            "string",
            "—",
            _choices(scenario_types.BUILTIN_COASTLINES),
            "a coastline shipped with the package (GSHHS-h, clipped)",
        ),
        Entry(
            "obstacles.clearance",
            "number (nm)",
            _code(0.0),
            f"[0, {validate.MAX_CLEARANCE_NM:g}]",
            "every polygon is grown by this distance",
            0.0,
            validate.MAX_CLEARANCE_NM,
        ),
        Entry(
            "obstacles.snap",
            "boolean",
            _code("false"),
            "`true` \\| `false`",
            "move a start or end that lies inside an obstacle to the nearest open water (same as `--snap`)",
        ),
        Entry(
            "waypoints.spacing",
            "number (nm)",
            f"straight-line length / {validate.DEFAULT_SPACING_DIVISIONS}",
            "> 0",
            "`L_d` of the waypoint rule: legs longer than `2 L_d` are split, shorter than `L_d / 2` merged",
            0.0,
            None,
            True,
        ),
        Entry(
            "waypoints.capacity",
            "integer",
            _code(validate.DEFAULT_CAPACITY),
            f">= {validate.MIN_CAPACITY}, at least `ceil(length / spacing) + 1`",
            "the most waypoints a route may have (the padded array size)",
            validate.MIN_CAPACITY,
            None,
        ),
        Entry(
            "waypoints.samples_per_leg",
            "integer",
            _code(validate.DEFAULT_SAMPLES_PER_LEG),
            f"[1, {validate.MAX_SAMPLES_PER_LEG}]",
            "`Q`: each leg is priced as `Q` equal pieces (1 is the paper's rule)",
            1,
            validate.MAX_SAMPLES_PER_LEG,
        ),
        Entry(
            "ship.speed_loss",
            "string",
            _code(f'"{SHIP.speed_loss}"'),
            _choices(scenario_types.SPEED_LOSS_MODELS),
            "involuntary speed loss in wind and waves: `none` keeps the speed constant, `kwon` is Kwon (2008)",
        ),
        Entry(
            "ship.length_m",
            "number (m)",
            _code(SHIP.length_m),
            "(10, 500]",
            "length between perpendiculars (Kwon's Froude number)",
            10.0,
            500.0,
            True,
        ),
        Entry(
            "ship.block_coefficient",
            "number",
            _code(SHIP.block_coefficient),
            "[0.5, 0.9]",
            "block coefficient `C_B`",
            0.5,
            0.9,
        ),
        Entry(
            "ship.displacement_m3",
            "number (m^3)",
            _code(SHIP.displacement_m3),
            "> 0",
            "displacement volume",
            0.0,
            None,
            True,
        ),
        Entry(
            "ship.loading",
            "string",
            _code(f'"{SHIP.loading}"'),
            _choices(scenario_types.SHIP_LOADINGS),
            "loading condition",
        ),
        Entry(
            "ship.hull",
            "string",
            _code(f'"{SHIP.hull}"'),
            _choices(scenario_types.SHIP_HULLS),
            "`general` (tankers, bulk carriers, general cargo) or `container`",
        ),
        Entry(
            "ship.power",
            "string or table",
            "none: no energy is priced",
            '`"swopp3"`, or a table `[ship.power]` with `model = "swopp3"` and any of `K_h` (> 0), `K_a`, `A_w`, '
            "`K_w` (>= 0, each at most 1e6)",
            "the power model (model.md, Power): energy, fuel and CO2 are then reported, and `objective.energy` may "
            "weigh them; the table's coefficients replace the SWOPP3 ship's",
        ),
        Entry(
            "ship.sfoc",
            "number (g/kWh)",
            _code(SHIP.sfoc),
            f"(0, {validate.MAX_SFOC_G_PER_KWH:g}]",
            "specific fuel oil consumption: fuel (t) = sfoc x energy (MWh) / 1000",
            0.0,
            validate.MAX_SFOC_G_PER_KWH,
            True,
        ),
        Entry(
            "ship.fuel",
            "string",
            _code(f'"{SHIP.fuel}"'),
            _choices(scenario_types.FUEL_CO2_FACTORS),
            "IMO fuel type: CO2 (t) = its factor x fuel (t); "
            + ", ".join(f"{name} {factor:g}" for name, factor in scenario_types.FUEL_CO2_FACTORS.items()),
        ),
        Entry(
            "ship.speed_range",
            "[number, number] (knots)",
            "none: every leg at `speed`",
            f"`0 < v_min <= speed <= v_max <= {validate.MAX_SPEED_KNOTS:g}`",
            "each leg's speed through the water becomes a choice of the optimiser, within this range; `speed` "
            "is where it starts",
        ),
        Entry(
            "objective.time",
            "number (per hour)",
            "0",
            "[0, 1e6]; not all three weights zero",
            "with `[objective]`, `S = time T + comfort C + energy E` replaces the paper's alpha (which must then "
            "be absent)",
        ),
        Entry("objective.comfort", "number (per unit of C)", "0", "[0, 1e6]", "the weight of the comfort `C`"),
        Entry(
            "objective.energy",
            "number (per MWh)",
            "0",
            "[0, 1e6]; above 0 needs `ship.power`",
            "the weight of the energy `E`",
        ),
        Entry(
            "limits.max_wave_height",
            "number (m)",
            "none",
            f"(0, {validate.MAX_WAVE_HEIGHT_M:g}]",
            "a route that meets a significant wave height above this (at any piece's sample) is infeasible",
            0.0,
            validate.MAX_WAVE_HEIGHT_M,
            True,
        ),
        Entry(
            "limits.max_wind",
            "number (m/s)",
            "none",
            f"(0, {validate.MAX_WIND_MS:g}]",
            "a route that meets a wind above this (at any piece's sample) is infeasible",
            0.0,
            validate.MAX_WIND_MS,
            True,
        ),
    ]


ENTRIES = _entries()


def _budget_entry() -> Entry:
    presets = "; ".join(
        f"{name}: " + ", ".join(f"{key} = {value}" for key, value in values.items())
        for name, values in config.BUDGETS.items()
    )
    meaning = (
        "budget preset the other settings start from: quick makes about a third of the default's waypoint "
        "proposals, thorough runs about three times its rounds; a key given here overrides the preset's value, "
        f"and `--budget` on the command line replaces this key ({presets})"
    )
    return Entry("optimiser.budget", "string", _code('"default"'), _choices(tuple(config.BUDGETS)), meaning, None, None)


def _optimiser_entries() -> list[Entry]:
    rows = [_budget_entry()]
    for name, item in config.SETTINGS.items():
        meta = item.metadata
        kind = {"int": "integer", "float": "number", "bool": "boolean", "choice": "string"}[meta["kind"]]
        if meta["kind"] == "bool":
            default, accepted = _code(str(item.default).lower()), "`true` \\| `false`"
        elif meta["kind"] == "choice":
            default, accepted = _code(f'"{item.default}"'), _choices(meta["choices"])
        else:
            default = _code(f"{item.default:g}" if isinstance(item.default, float) else item.default)
            left = "(" if meta["low_open"] else "["
            high = meta["high"]
            accepted = f"{left}{meta['low']:g}, {high:g}]"
            if name == "seed":
                accepted = "[0, 2^32 - 1]"
        rows.append(
            Entry(
                f"optimiser.{name}", kind, default, accepted, meta["doc"], meta["low"], meta["high"], meta["low_open"]
            )
        )
    return rows


def check_coverage() -> None:
    """Every key the reader accepts is documented, and nothing else."""
    accepted = {k for k in scenario.TOP_LEVEL_KEYS if k not in scenario.TABLE_KEYS and k != "optimiser"}
    accepted |= {f"{table}.{key}" for table, keys in scenario.TABLE_KEYS.items() for key in keys}
    documented = {e.key for e in ENTRIES}
    missing, extra = sorted(accepted - documented), sorted(documented - accepted)
    if missing or extra:
        raise SystemExit(f"gen_scenario_docs: undocumented keys {missing}, documented but not accepted {extra}")


def _cell(text: str) -> str:
    """``text`` safe inside a Markdown table cell: every bare ``|`` escaped (also inside code spans)."""
    return re.sub(r"(?<!\\)\|", r"\\|", text)


def _table(rows) -> list[str]:
    lines = ["| key | type | default | accepted | meaning |", "|---|---|---|---|---|"]
    for e in rows:
        cells = (f"`{e.key}`", e.kind, e.default, e.accepted, e.meaning)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return lines


SECTIONS = (
    ("Top level", lambda e: "." not in e.key),
    ("`[comfort]`", lambda e: e.key.startswith("comfort.")),
    ("`[field]`", lambda e: e.key.startswith("field.")),
    ("`[currents]`", lambda e: e.key.startswith("currents.")),
    ("`[obstacles]`", lambda e: e.key.startswith("obstacles.")),
    ("`[waypoints]`", lambda e: e.key.startswith("waypoints.")),
    ("`[ship]`", lambda e: e.key.startswith("ship.")),
)

HEAD = """# Scenario file reference

<!-- Generated by scripts/gen_scenario_docs.py from shiproute_jax/config.py (SETTINGS) and the
     validators of shiproute_jax/io/scenario.py. Do not edit by hand: run the script. -->

A scenario is a TOML file. `start`, `end` and a `[field]` table (a file, the
shipped forecast or an inline `wave`) are required; everything else has a
default. A key the reader does not know is an error that names it (and
suggests the closest known key), so a typo is never ignored silently. Paths
are relative to the scenario file. Every error is one line naming the file,
the key and the value. Units and sign conventions are in [model.md](model.md).

```toml
geometry  = "plane"                 # or "sphere"
start     = [0.0, 0.0]
end       = [100.0, 0.0]
speed     = 10.0                    # knots
alpha     = 0.5

[comfort]
model = "beam"

[field]
wave = [0.0, 2.0]                   # or: file = "forecast.nc"

[waypoints]
spacing = 5.0

[optimiser]
seed = 0
```
"""

OPTIMISER_HEAD = """
## `[optimiser]`

The same settings, with the same defaults and checks, make
`shiproute_jax.OptimiserConfig` in Python: `OptimiserConfig(rounds=24)`, and
`OptimiserConfig(rounds=0)` is refused with a one-line error that names
`optimiser.rounds`, as the scenario file's `rounds = 0` is.
What each one steers is explained in [algorithm.md](algorithm.md).
"""


def render() -> str:
    check_coverage()
    lines = [HEAD]
    for title, belongs in SECTIONS:
        lines += [f"## {title}", ""] + _table([e for e in ENTRIES if belongs(e)]) + [""]
    lines += [OPTIMISER_HEAD] + _table(_optimiser_entries()) + [""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is stale instead of writing it")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = TARGET.read_text(encoding="utf-8") if TARGET.exists() else ""
        if current != text:
            print(f"{TARGET.relative_to(ROOT)} is stale: run python scripts/gen_scenario_docs.py", file=sys.stderr)
            return 1
        return 0
    TARGET.parent.mkdir(parents=True, exist_ok=True)
    TARGET.write_text(text, encoding="utf-8")
    print(f"wrote {TARGET.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
