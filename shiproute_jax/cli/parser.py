"""The command line's parser: every command, argument and flag (docs/cli.md)."""

from __future__ import annotations

import argparse
import pathlib

from ..config import BUDGETS
from ..errors import ShiprouteError

# Seeds are integers in [0, 2^32) (docs/scenario.md).
MAX_SEED = 2**32 - 1

EPILOG = "Commands, flags, outputs and exit statuses: docs/cli.md. The scenario file (SCENARIO.toml): docs/scenario.md."
DEMO_OUT = pathlib.Path("demo_result.json")


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("epilog", EPILOG)
        super().__init__(*args, **kwargs)

    def error(self, message):  # one line, exit 2, like every user error
        raise ShiprouteError(f"{self.prog}: {message}")


def parse_seed(text) -> int:
    """A seed as given on the command line: an integer in [0, 2^32)."""
    try:
        seed = int(str(text).strip(), 10)
    except ValueError:
        seed = None
    if seed is None or not 0 <= seed <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer in [0, {MAX_SEED}], got {str(text)!r}")
    return seed


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="shiproute", description="Ship weather routing by parallel-tempering simulated annealing.")
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=_Parser, metavar="COMMAND", help="one of the commands below"
    )
    _add_solve(sub)
    _add_evaluate(sub)
    _add_compare(sub)
    _add_sweep(sub)
    _add_demo(sub)
    _add_data(sub)
    return parser


def _add_scenario(p) -> None:
    p.add_argument("scenario", type=pathlib.Path, help="the scenario file (TOML; see docs/scenario.md)")


def _add_budget(p, effect: str) -> None:
    p.add_argument(
        "--budget",
        choices=tuple(BUDGETS),
        help="optimiser budget preset: quick (about a third of the default's proposals), default, or thorough "
        f"(about 3x the rounds); {effect}",
    )


def _add_quiet_verbose(p) -> None:
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary (default: off)")
    p.add_argument("--verbose", "-v", action="store_true", help="also print the optimiser's diagnostics (default: off)")


def _add_run_options(p) -> None:
    p.add_argument(
        "--seed",
        type=parse_seed,
        help="seed of every random stream, an integer in [0, 2^32) (default: the scenario's optimiser.seed, else 0)",
    )
    _add_budget(
        p,
        "replaces the scenario's optimiser.budget, while its explicit [optimiser] keys (rounds, steps_per_round, "
        "...) and --seed still win (default: the scenario's optimiser.budget, else default)",
    )
    p.add_argument(
        "--snap",
        action="store_true",
        help="move a start or end on land to the nearest open water, as obstacles.snap = true (default: off)",
    )
    _add_quiet_verbose(p)
    p.add_argument(
        "--ensemble",
        help="for a field with ensemble members: mean (expected cost), worst, or a member index "
        "(default: the scenario's field.ensemble)",
    )


def _add_exports(p) -> None:
    p.add_argument(
        "--geojson",
        type=pathlib.Path,
        help="write the route as a GeoJSON FeatureCollection (coordinates as in the scenario; default: none)",
    )
    p.add_argument(
        "--gpx",
        type=pathlib.Path,
        help="write the route as a GPX 1.1 route (degrees; UTC times with a departure date; default: none)",
    )
    p.add_argument(
        "--csv",
        type=pathlib.Path,
        help="write one row per waypoint: position, eta_hours (hours after departure), leg_length_nm, leg_cost "
        "(default: none)",
    )
    p.add_argument("--plot", type=pathlib.Path, help="write a PNG map of field, obstacles and routes (default: none)")


def _add_solve(sub) -> None:
    solve = sub.add_parser(
        "solve",
        help="optimise the route of a scenario",
        description="Optimise the route of a scenario and write the result JSON.",
    )
    _add_scenario(solve)
    solve.add_argument(
        "--out",
        type=pathlib.Path,
        required=True,
        help="required: where to write the result JSON (route, eta_hours in hours, cost, units; see docs/cli.md)",
    )
    _add_run_options(solve)
    _add_exports(solve)


ROUTE_FILE_HELP = (
    "JSON with a 'route' key (as solve writes it; optional speeds_kn, knots per leg), GeoJSON (the first "
    "LineString), or, by suffix, .gpx or .csv as solve's --gpx and --csv write them"
)


def _add_route_checks(p) -> None:
    p.add_argument(
        "--snap",
        action="store_true",
        help="snap a start or end on land to open water first, so that the route may begin or end at the "
        "snapped point (default: off)",
    )
    p.add_argument(
        "--snap-ends",
        action="store_true",
        help="move the route's first and last points onto the scenario's start and end (snapped to open water, "
        "as --snap) when they lie within 5 nm of them, e.g. a route drawn from the raw port positions "
        "(default: off; without it a route must begin and end within 0.01 nm)",
    )


def _add_evaluate(sub) -> None:
    evaluate = sub.add_parser(
        "evaluate",
        help="print the cost of a given route",
        description="Print the cost of a given route as JSON on standard output (no optimising).",
    )
    _add_scenario(evaluate)
    evaluate.add_argument("route", type=pathlib.Path, help=f"the route: {ROUTE_FILE_HELP}")
    _add_route_checks(evaluate)
    evaluate.add_argument(
        "--legs",
        action="store_true",
        help="also print a table of the legs on standard error (length, hours, speeds, departure, cost, energy, "
        "wave height) and add 'legs' and the waypoint rule's verdict 'waypoint_rule' to the JSON (default: off)",
    )


def _add_compare(sub) -> None:
    compare = sub.add_parser(
        "compare",
        help="price several routes side by side, and draw them on one map",
        description="Price several routes of one scenario exactly as given and print them side by side on "
        "standard output, in the order given, each with its difference in S from the first; optionally draw them on "
        "one map.",
    )
    _add_scenario(compare)
    compare.add_argument(
        "routes", type=pathlib.Path, nargs="+", metavar="ROUTE", help=f"two or more routes: {ROUTE_FILE_HELP}"
    )
    _add_route_checks(compare)
    compare.add_argument(
        "--out", type=pathlib.Path, help="also write the table as JSON: one object per route (default: none)"
    )
    compare.add_argument(
        "--plot", type=pathlib.Path, help="write a PNG map of the field, the obstacles and every route (default: none)"
    )


def _add_sweep(sub) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="solve a study: alphas x departures x ensemble members x arrival times in one batch",
        description="Solve a study: every combination of the axes given, in one compiled batch.",
    )
    _add_scenario(sweep)
    sweep.add_argument(
        "--alpha",
        help="the alpha axis: comma-separated weights of time against comfort in [0, 1], e.g. 0.1,0.5,0.9 "
        "(default: the scenario's alpha only)",
    )
    sweep.add_argument(
        "--departures",
        help="the departure axis: comma-separated ISO date-times (2026-01-15T06:00) or hours after the "
        "scenario's departure (default: the scenario's departure only)",
    )
    sweep.add_argument(
        "--departure-every",
        help="a departure axis from the scenario's departure: the step, e.g. 90min, 3h, 1d or a bare number "
        "of hours; needs --count (default: none)",
    )
    sweep.add_argument("--count", help="the number of departures of --departure-every, at most 100000 (default: none)")
    sweep.add_argument(
        "--members",
        help="solve each ensemble member alone, in one batch: all, or indices such as 0,3,5 (default: none)",
    )
    sweep.add_argument(
        "--arrival",
        help="the arrival axis: comma-separated latest arrivals, hours after departure (30, 36h, 1.5d) or ISO "
        "date-times; with a power model, the energy against passage time curve (default: the scenario's arrival)",
    )
    sweep.add_argument(
        "--max-memory",
        help="memory the study may use, e.g. 8GiB or 512MiB (default: the memory available on the machine)",
    )
    sweep.add_argument(
        "--out",
        type=pathlib.Path,
        required=True,
        help="required: study.nc or .nc4 (an xarray Dataset), any other suffix: sweep JSON",
    )
    sweep.add_argument(
        "--plot",
        type=pathlib.Path,
        help="write a PNG of the routes and the trade-off (T/C front, or energy against arrival) (default: none)",
    )
    _add_run_options(sweep)
    _add_cluster_options(sweep)


def _add_cluster_options(sweep) -> None:
    cluster = sweep.add_argument_group("beyond one process (docs/studies.md)")
    cluster.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="send the study's chunks to the existing Dask scheduler at ADDRESS, e.g. tcp://10.0.0.5:8786 "
        "(default: none, the study runs in this process)",
    )
    cluster.add_argument(
        "--workers",
        metavar="N",
        help="start a local Dask cluster of N worker processes, one thread each, for this study and stop it at the "
        "end (default: none, the study runs in this process)",
    )
    cluster.add_argument(
        "--per-chunk",
        metavar="N",
        help="at most N combinations per chunk, each chunk one task (default: 8 with --scheduler or --workers, "
        "else as many as fit in memory)",
    )
    cluster.add_argument(
        "--resume",
        action="store_true",
        help="reuse the finished chunks that an interrupted run of the same study left beside --out "
        "(in OUT.chunks/), after checking that scenario and settings match (default: off, start afresh)",
    )


def _add_demo(sub) -> None:
    demo = sub.add_parser(
        "demo",
        help="the paper's field test: Thessaloniki to Agios Nikolaos on shipped data",
        description="The paper's field test on shipped data: Thessaloniki to Agios Nikolaos through the "
        f"Aegean islands. Writes {DEMO_OUT} unless --out says otherwise; no map, GeoJSON, GPX or CSV unless asked.",
    )
    demo.add_argument(
        "--out", type=pathlib.Path, default=DEMO_OUT, help="where to write the result JSON (default: %(default)s)"
    )
    demo.add_argument(
        "--plot",
        type=pathlib.Path,
        default=None,
        help="write a PNG map of the field, the islands and the routes (default: no map)",
    )
    demo.add_argument(
        "--seed",
        type=parse_seed,
        default=None,
        help="seed of every random stream, an integer in [0, 2^32) (default: the demo scenario's, 0)",
    )
    _add_budget(
        demo,
        "replaces the shipped scenario's own rounds and steps (default: those, 10 rounds of 25 steps)",
    )
    _add_quiet_verbose(demo)
    exports = demo.add_argument_group("exports")
    exports.add_argument(
        "--geojson", type=pathlib.Path, help="write the route as a GeoJSON FeatureCollection (default: none)"
    )
    exports.add_argument(
        "--gpx", type=pathlib.Path, help="write the route as a GPX 1.1 route with UTC times (default: none)"
    )
    exports.add_argument(
        "--csv", type=pathlib.Path, help="write one row per waypoint (lon, lat, eta_hours, ...) (default: none)"
    )


def _add_data(sub) -> None:
    data = sub.add_parser(
        "data",
        help="prepare forecast files: cut a downloaded forecast to the voyage",
        description="Prepare forecast files for a scenario (docs/data.md).",
    )
    actions = data.add_subparsers(dest="data_command", required=True, metavar="ACTION", help="cut")
    cut = actions.add_parser(
        "cut",
        help="cut a forecast NetCDF to a box and a time window",
        description="Cut a forecast NetCDF (Copernicus Marine, ERA5, or the reader's own names) to a box and a time "
        "window, keeping one cell beyond each edge and one step before and after the window, so that sampling "
        "inside them reads the same values as from the whole file. Prints what was kept on standard error.",
    )
    cut.add_argument("file", type=pathlib.Path, help="the forecast to cut (NetCDF, as downloaded)")
    cut.add_argument(
        "--out", type=pathlib.Path, required=True, help="required: the cut NetCDF to write (not the input file)"
    )
    cut.add_argument(
        "--box",
        metavar="W,S,E,N",
        help="west, south, east, north in degrees, inside the file's extent; longitudes in either -180..180 or "
        "0..360 (write --box=-10,35,5,45 when W is negative) (default: the whole extent)",
    )
    cut.add_argument(
        "--margin",
        default="0.25",
        metavar="DEG",
        help="degrees added to every side of --box, where the file has them (default: %(default)s)",
    )
    cut.add_argument(
        "--hours",
        metavar="H0,H1",
        help="the time window, hours after --start (or the file's first time), inside the file's times; "
        "the step at or before H0 and the one at or after H1 are kept too; write --hours=-6,24 when H0 is negative "
        "(default: every time)",
    )
    cut.add_argument(
        "--start",
        metavar="ISO",
        help="the date-time the hours of --hours count from, e.g. the departure 2026-01-15T06:00 (default: the "
        "file's first time)",
    )
    cut.add_argument(
        "--variables",
        default="all",
        metavar="all|used|NAMES",
        help="the variables to keep: all, used (only those shiproute reads: VHM0/VMDR, wave_u/wave_v, u10/v10, "
        "wind_u/wind_v, uo/vo, current_u/current_v) or comma-separated names (default: %(default)s)",
    )
