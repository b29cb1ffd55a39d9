"""User-facing errors: one line that names the file, key or value at fault."""


class ShiprouteError(ValueError):
    """A problem with the user's input (scenario, field, route, obstacles, a Python argument).

    The CLI prints ``str(error)`` on one line and exits non-zero, without a
    traceback. Messages should name the offending file, key or value. It is
    a ``ValueError``, so Python callers may catch either.
    """


class InfeasibleProblemError(ShiprouteError):
    """The problem cannot be solved as posed (e.g. start outside the field)."""


class IllPosedWarning(UserWarning):
    """The linear comfort model can make a leg cost less than nothing (docs/model.md, Comfort models): the optimum may not exist.

    The command line says so once, in its summary (``result.warnings``), and
    hides the Python warning.
    """


class DataWarning(UserWarning):
    """An input file held values that were repaired to be used (for example infinite cells filled like missing ones).

    The command line prints each one on a line of its own, ``shiproute: warning: ...``, naming the file.
    """
