"""Independent reference cost and baseline optimisers for shiproute_jax.

Every baseline has the signature
``f(problem, n_waypoints, seed, max_evaluations, time_limit_s, target_S=None, **options)``
and returns ``{"route", "S", "evaluations", "wall_seconds", "history", "stop_reason"}``
(``history``: list of ``(evaluations, wall_seconds, best_S)`` at each improvement).
Third-party libraries are imported lazily, only when their baseline runs."""

from importlib import import_module

BASELINES = {
    "paper_sa": (".paper_sa", "paper_sa"),
    "ga_pymoo": (".ga_pymoo", "ga_pymoo"),
    "dual_annealing": (".dual_annealing", "dual_annealing_baseline"),
    "cmaes": (".cmaes_baseline", "cmaes_baseline"),
}


def get_baseline(name):
    """The optimiser function registered under ``name`` (see ``BASELINES``)."""
    module, func = BASELINES[name]
    return getattr(import_module(module, __name__), func)
