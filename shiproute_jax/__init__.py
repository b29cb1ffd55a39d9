"""shiproute_jax: ship weather routing by parallel-tempering simulated annealing in JAX.

After Kosmas & Vlachos, "Simulated Annealing for Optimal Ship Routing". The
public API mirrors the command line::

    import shiproute_jax as sr
    problem = sr.load_problem("scenario.toml")      # or sr.create_problem(...)
    result = sr.solve(problem, seed=0)
    print(result.cost, result.feasible)
    sr.evaluate(problem, result.route)

Names load on first use (PEP 562), so ``import shiproute_jax`` costs
milliseconds and the ``shiproute`` command installs its Ctrl-C guard before
jax (about 2 s to import) is loaded.
"""

from __future__ import annotations

import importlib

from .interrupts import guard_the_command_line

guard_the_command_line()  # first: the command line's Ctrl-C guard, before jax (about 2 s to import)

from .errors import InfeasibleProblemError, ShiprouteError  # noqa: E402, F401 - cheap, and the public error types

# Public name -> the module (relative to this package) that defines it.
_LAZY = {
    "OptimiserConfig": ".config",
    "Problem": ".problem",
    "create_problem": ".loading",
    "load_problem": ".loading",
    "problem_from_scenario": ".loading",
    "Diagnostics": ".results",
    "Result": ".results",
    "evaluate": ".evaluation",
    "evaluate_exact": ".evaluation",
    "solve": ".solver",
}

__all__ = sorted(["InfeasibleProblemError", "ShiprouteError", *_LAZY])
__version__ = "0.1.0"


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted({*globals(), *_LAZY})
