"""The command line's parser: every command, argument and flag (docs/cli.md)."""

from __future__ import annotations

import argparse
import pathlib

from ..errors import ShiprouteError

# Seeds are integers in [0, 2^32) (docs/scenario.md).
MAX_SEED = 2**32 - 1


class _Parser(argparse.ArgumentParser):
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
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_solve(sub)
    _add_evaluate(sub)
    _add_sweep(sub)
    _add_demo(sub)
    return parser


def _add_run_options(p) -> None:
    p.add_argument("--seed", type=parse_seed, help="override the scenario's [optimiser] seed (0 .. 2^32 - 1)")
    p.add_argument("--snap", action="store_true", help="move a start or end on land to the nearest open water")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")
    p.add_argument("--verbose", "-v", action="store_true", help="print a summary of the optimiser's diagnostics")
    p.add_argument(
        "--ensemble", help="for a field with ensemble members: mean (expected cost), worst, or a member index"
    )


def _add_exports(p) -> None:
    p.add_argument("--geojson", type=pathlib.Path, help="write the route as a GeoJSON FeatureCollection")
    p.add_argument("--gpx", type=pathlib.Path, help="write the route as a GPX 1.1 route")
    p.add_argument("--csv", type=pathlib.Path, help="write one row per waypoint")
    p.add_argument("--plot", type=pathlib.Path, help="write a PNG map of field, obstacles and routes")


def _add_solve(sub) -> None:
    solve = sub.add_parser("solve", help="optimise the route of a scenario")
    solve.add_argument("scenario", type=pathlib.Path)
    solve.add_argument("--out", type=pathlib.Path, required=True, help="result JSON")
    _add_run_options(solve)
    _add_exports(solve)


def _add_evaluate(sub) -> None:
    evaluate = sub.add_parser("evaluate", help="print the cost of a given route")
    evaluate.add_argument("scenario", type=pathlib.Path)
    evaluate.add_argument("route", type=pathlib.Path, help="JSON with a 'route' key, or GeoJSON")
    evaluate.add_argument("--snap", action="store_true", help=argparse.SUPPRESS)


def _add_sweep(sub) -> None:
    sweep = sub.add_parser(
        "sweep", help="solve a study: alphas x departures x ensemble members x arrival times in one batch"
    )
    sweep.add_argument("scenario", type=pathlib.Path)
    sweep.add_argument("--alpha", help="comma-separated alphas, e.g. 0.1,0.5,0.9")
    sweep.add_argument(
        "--departures",
        help="comma-separated departures: ISO date-times (2026-01-15T06:00) or hours after the scenario's",
    )
    sweep.add_argument("--departure-every", help="a departure axis from the scenario's departure: the step, e.g. 3h")
    sweep.add_argument("--count", help="the number of departures of --departure-every")
    sweep.add_argument(
        "--members", help="solve each ensemble member alone, in one batch: all, or indices such as 0,3,5"
    )
    sweep.add_argument(
        "--arrival",
        help="comma-separated latest arrivals: hours after departure (30, 36h) or ISO date-times; "
        "with a power model, the energy against passage time curve",
    )
    sweep.add_argument("--max-memory", help="memory the study may use, e.g. 8GiB (default: the available memory)")
    sweep.add_argument("--out", type=pathlib.Path, required=True, help="study.nc (xarray Dataset) or sweep JSON")
    sweep.add_argument(
        "--plot",
        type=pathlib.Path,
        help="write a PNG of the routes and the trade-off (T/C front, or energy against arrival)",
    )
    _add_run_options(sweep)


def _add_demo(sub) -> None:
    demo = sub.add_parser("demo", help="the paper's field test: Thessaloniki to Agios Nikolaos on shipped data")
    demo.add_argument("--out", type=pathlib.Path, default=pathlib.Path("demo_result.json"))
    demo.add_argument("--plot", type=pathlib.Path, default=None)
    demo.add_argument("--seed", type=parse_seed, default=None)
    demo.add_argument("--quiet", "-q", action="store_true")
    demo.add_argument("--verbose", "-v", action="store_true")
    exports = demo.add_argument_group("exports")
    exports.add_argument("--geojson", type=pathlib.Path)
    exports.add_argument("--gpx", type=pathlib.Path)
    exports.add_argument("--csv", type=pathlib.Path)
