"""User-facing errors: one line that names the file, key or value at fault."""


class ShiprouteError(Exception):
    """A problem with the user's input (scenario, field, route, obstacles).

    The CLI prints ``str(error)`` on one line and exits non-zero, without a
    traceback. Messages should name the offending file, key or value.
    """


class InfeasibleProblemError(ShiprouteError):
    """The problem cannot be solved as posed (e.g. start outside the field)."""
