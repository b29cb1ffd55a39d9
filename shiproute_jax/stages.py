"""One line on a terminal as each stage of a long run begins (loading, seeding, annealing, finishing).

The progress bars count rounds; these lines say what happens before and
between them, so that a run shows what it is doing within a second or two
of its start, long before the first round (which also compiles the kernel)
ends. They are written only when standard error is a terminal: a log file
or a pipe gets the bars and the summary, and an error stays the one line
that names it.
"""

from __future__ import annotations

import sys


def announce(enabled: bool, text: str) -> None:
    """Print ``shiproute: <text>`` to standard error (flushed) when ``enabled`` and it is a terminal."""
    if enabled and sys.stderr.isatty():
        print(f"shiproute: {text}", file=sys.stderr, flush=True)
