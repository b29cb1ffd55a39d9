"""scipy.optimize.dual_annealing over the signed offsets of the interior
waypoints along the normal of the straight line (great circle on the sphere),
bounded to +-bound_fraction * L; ``maxfun`` = the evaluation budget (enforced
exactly by the counting evaluator). Infeasible -> large penalty."""

from __future__ import annotations

import numpy as np

from ._common import offset_baseline

__all__ = ["dual_annealing_baseline", "solve"]


@offset_baseline
def dual_annealing_baseline(seed: int, *, no_local_search: bool = False):
    """scipy's dual annealing from the straight line; ``no_local_search`` as in scipy."""
    from scipy.optimize import dual_annealing

    def body(param, objective, ev):
        bounds = list(zip(param.lower, param.upper))
        maxfun = 1e7 if ev.max_evaluations is None else max(ev.max_evaluations - ev.evaluations, 1)
        dual_annealing(
            objective,
            bounds,
            maxfun=maxfun,
            maxiter=10**9,
            rng=int(seed),
            x0=np.zeros(param.n),
            no_local_search=no_local_search,
        )

    return body


solve = dual_annealing_baseline
