"""``shiproute data``: preparing forecast files; ``data cut`` cuts a download to the voyage (docs/cli.md, data)."""

from __future__ import annotations

import math
import sys

from ..errors import ShiprouteError


def _numbers(text: str, count: int, flag: str, what: str) -> tuple[float, ...]:
    """``count`` comma-separated finite numbers, or a one-line error naming ``flag`` and the text."""
    parts = [part.strip() for part in str(text).split(",")]
    try:
        values = tuple(float(part) for part in parts)
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ShiprouteError(f"{flag} {text!r}: expected {what}")
    return values


def _variables(text: str):
    """``all``, ``used`` or the list of names of ``--variables``."""
    if text in ("all", "used"):
        return text
    names = [name.strip() for name in text.split(",")]
    if not all(names):
        raise ShiprouteError(f"--variables {text!r}: expected all, used or comma-separated variable names")
    return names


def cmd_cut(args) -> int:
    from ..io.field_cut import cut_forecast  # xarray: imported once there is work to do

    box = None if args.box is None else _numbers(args.box, 4, "--box", "4 numbers W,S,E,N in degrees")
    hours = None if args.hours is None else _numbers(args.hours, 2, "--hours", "2 numbers of hours H0,H1")
    cut = cut_forecast(
        args.file,
        args.out,
        box=box,
        hours=hours,
        start=args.start,
        margin=_numbers(args.margin, 1, "--margin", "a number of degrees >= 0")[0],
        variables=_variables(args.variables),
    )
    print(f"shiproute: {cut.summary()}", file=sys.stderr)
    return 0


DATA_COMMANDS = {"cut": cmd_cut}


def cmd_data(args) -> int:
    return DATA_COMMANDS[args.data_command](args)
