"""Genetic algorithm (pymoo GA, single objective) over the signed offsets of
the interior waypoints along the normal of the straight line (great circle on
the sphere), bounded to +-bound_fraction * L. Infeasible -> large penalty.
The straight line (all offsets zero) is part of the initial population."""

from __future__ import annotations

import numpy as np

from ._common import offset_baseline

__all__ = ["ga_pymoo", "solve"]


@offset_baseline
def ga_pymoo(seed: int, *, pop_size: int = 50, initial_sigma_fraction: float = 0.05):
    """pymoo GA (SBX crossover, polynomial mutation, tournament selection).

    Initial population: the straight line plus normal draws of standard
    deviation ``initial_sigma_fraction * L`` clipped to the bounds (uniform
    draws over +-L/2 are almost all far worse than the straight line)."""
    try:
        from pymoo.config import Config

        Config.warnings["not_compiled"] = False
    except Exception:  # pragma: no cover - older/newer pymoo
        pass
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    def body(param, objective, ev):
        n = param.n
        lo, hi = param.lower, param.upper

        class _P(Problem):
            def __init__(self):
                super().__init__(n_var=n, n_obj=1, xl=lo, xu=hi)

            def _evaluate(self, X, out, *args, **kwargs):
                out["F"] = np.array([objective(x) for x in np.atleast_2d(X)])[:, None]

        rng = np.random.default_rng(seed)
        init = rng.normal(0.0, initial_sigma_fraction * param.L, size=(pop_size, n))
        init[0] = 0.0
        init = np.clip(init, lo, hi)
        budget = None if ev.max_evaluations is None else max(ev.max_evaluations - ev.evaluations, 1)
        termination = ("n_evals", budget) if budget is not None else ("time", float(ev.time_limit_s))
        algorithm = GA(pop_size=pop_size, sampling=init, eliminate_duplicates=True)
        minimize(_P(), algorithm, termination, seed=int(seed), verbose=False)

    return body


solve = ga_pymoo
