"""shiproute_jax: ship weather routing by parallel-tempering simulated annealing in JAX.

After Kosmas & Vlachos, "Simulated Annealing for Optimal Ship Routing". The
public API mirrors the command line::

    import shiproute_jax as sr
    problem = sr.load_problem("scenario.toml")      # or sr.create_problem(...)
    result = sr.solve(problem, seed=0)
    print(result.cost, result.feasible)
    sr.evaluate(problem, result.route)
"""

from .errors import InfeasibleProblemError, ShiprouteError
from .problem import OptimiserConfig, Problem, create_problem, load_problem, problem_from_scenario
from .solver import Diagnostics, Result, evaluate, evaluate_exact, solve

__all__ = [
    "Diagnostics",
    "InfeasibleProblemError",
    "OptimiserConfig",
    "Problem",
    "Result",
    "ShiprouteError",
    "create_problem",
    "evaluate",
    "evaluate_exact",
    "load_problem",
    "problem_from_scenario",
    "solve",
]
__version__ = "0.1.0"
