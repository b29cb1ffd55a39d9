"""The ``shiproute`` command line (docs/cli.md): one module per command, and the entry point here.

Every user mistake ends in one line on standard error naming the file, key or
value, and exit status 2; never a traceback. Set ``SHIPROUTE_DEBUG=1`` to see
tracebacks of internal errors (exit status 3).

Outputs are safe: every output path is checked before solving (all
different, none an input, each writable), and all of a command's files are
written to temporaries and renamed into place together at the end
(:mod:`shiproute_jax.io.outputs`), so a failure or Ctrl-C (exit 130) leaves
the files of an earlier run as they were.
"""

from __future__ import annotations

import os
import pathlib
import sys

from ..errors import ShiprouteError
from ..interrupts import EXIT_INTERRUPTED, INTERRUPTED_MESSAGE
from ..stages import announce
from .compare import cmd_compare
from .data import cmd_data
from .evaluate import cmd_evaluate
from .parser import build_parser
from .solve import EXIT_INFEASIBLE, cmd_demo, cmd_solve
from .sweep import cmd_sweep

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 3

COMMANDS = {
    "solve": cmd_solve,
    "evaluate": cmd_evaluate,
    "compare": cmd_compare,
    "sweep": cmd_sweep,
    "demo": cmd_demo,
    "data": cmd_data,
}


def _usable_cache(location: str) -> pathlib.Path | None:
    """The cache folder, created if needed, when new files can really be made in it; else None."""
    from ..io.outputs import can_create_in

    folder = pathlib.Path(location).expanduser()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError):
        return None
    return folder if folder.is_dir() and can_create_in(folder) is None else None


def enable_compilation_cache() -> None:
    """Keep compiled kernels on disk so that a second run skips XLA compilation.

    The cache lives in ``$SHIPROUTE_CACHE`` (default ``~/.cache/shiproute_jax``);
    ``SHIPROUTE_CACHE=off`` disables it (cold runs, e.g. for benchmarks). A
    cache that cannot be written only costs time: it is skipped silently, and
    jax's warnings about cache entries it fails to read or write are muted.
    """
    location = os.environ.get("SHIPROUTE_CACHE", str(pathlib.Path.home() / ".cache" / "shiproute_jax"))
    if location.strip().lower() in ("off", "0", "none", ""):
        return
    folder = _usable_cache(location)
    if folder is None:
        return
    import logging
    import warnings

    import jax

    warnings.filterwarnings(
        "ignore", message=r"Error (writing|reading) persistent compilation cache", category=UserWarning
    )
    for name in ("jax._src.compilation_cache", "jax._src.compiler", "jax._src.cache_key", "jax._src.lru_cache"):
        logging.getLogger(name).setLevel(logging.ERROR)
    try:
        jax.config.update("jax_compilation_cache_dir", str(folder))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except (OSError, ValueError):
        pass


def _first_line(args) -> str:
    """What a long-running command (one with ``--quiet``) says first, before jax is imported."""
    if args.command == "demo":
        return "demo: loading the shipped Aegean scenario (Thessaloniki to Agios Nikolaos) and jax"
    return f"{args.command}: loading {args.scenario} and jax"


def main(argv=None) -> int:
    """Run the command line; returns the exit status (docs/cli.md, Exit statuses).

    Called as the program (no ``argv``), Ctrl-C at any moment ends it with
    ``shiproute: interrupted`` and status 130, leaving no half-written file
    (see :func:`shiproute_jax.interrupts.install_interrupt_guard`).
    """
    if argv is None:
        from ..interrupts import install_interrupt_guard

        install_interrupt_guard()
    import warnings

    from ..errors import DataWarning, IllPosedWarning

    try:
        args = build_parser().parse_args(argv)
        if not getattr(args, "quiet", True):
            announce(True, _first_line(args))
        enable_compilation_cache()
        with warnings.catch_warnings():
            # The summary says it once (and -q silences it): no second copy from Python's warnings.
            warnings.simplefilter("ignore", IllPosedWarning)
            warnings.simplefilter("always", DataWarning)
            shown = warnings.showwarning

            def one_line(message, category, *rest, **options):
                if issubclass(category, DataWarning):
                    print(f"shiproute: warning: {' '.join(str(message).splitlines())}", file=sys.stderr)
                else:
                    shown(message, category, *rest, **options)

            warnings.showwarning = one_line
            return COMMANDS[args.command](args)
    except ShiprouteError as error:
        print(f"shiproute: error: {' '.join(str(error).splitlines())}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(INTERRUPTED_MESSAGE, file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as error:  # noqa: BLE001 - the last line of defence against tracebacks
        if os.environ.get("SHIPROUTE_DEBUG"):
            raise
        print(
            f"shiproute: internal error: {type(error).__name__}: {' '.join(str(error).splitlines())[:300]} "
            "(set SHIPROUTE_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR


__all__ = ["main", "COMMANDS", "EXIT_INFEASIBLE", "EXIT_USER_ERROR", "EXIT_INTERNAL_ERROR", "enable_compilation_cache"]
