"""CMA-ES (package ``cmaes``) over the signed offsets of the interior
waypoints along the normal of the straight line (great circle on the sphere),
bounded to +-bound_fraction * L, started at the straight line.
Infeasible -> large penalty. If it converges before the budget is spent it
restarts from the straight line with a doubled population (IPOP-CMA-ES)."""

from __future__ import annotations

import numpy as np

from ._common import offset_baseline

__all__ = ["cmaes_baseline", "solve"]


@offset_baseline
def cmaes_baseline(seed: int, *, sigma_fraction: float = 0.05, population_size: int | None = None):
    """IPOP-CMA-ES: initial step ``sigma_fraction * L``, population ``population_size`` (None: the package's)."""
    from cmaes import CMA

    def body(param, objective, ev):
        bounds = np.stack([param.lower, param.upper], axis=1)
        restart = 0
        popsize = population_size
        while True:
            opt = CMA(
                mean=np.zeros(param.n),
                sigma=sigma_fraction * param.L,
                bounds=bounds,
                seed=int(seed) + 1000 * restart,
                population_size=popsize,
            )
            popsize = 2 * opt.population_size  # IPOP: double on each restart
            while not opt.should_stop():
                sols = []
                for _ in range(opt.population_size):
                    x = opt.ask()
                    sols.append((x, objective(x)))
                opt.tell(sols)
            restart += 1

    return body


solve = cmaes_baseline
