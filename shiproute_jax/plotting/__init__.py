"""Figures of a routing problem and its solution (matplotlib only, no map tiles).

Functions draw into a given Axes, or into a new pyplot figure when ``ax`` is
None (handy in notebooks). :func:`result_plot`, the ``--plot`` PNG of
``shiproute solve``, builds its figure without pyplot (an Agg canvas), so it
works headless and leaves no figure behind. Nothing here selects a backend.

- :func:`plot_map`: wave height colour map and direction arrows at a time,
  obstacles, initial and optimal routes.
- :func:`plot_routes`: several routes of one problem on one map (``shiproute compare``).
- :func:`plot_convergence`, :func:`plot_ladder`: tempering diagnostics.
- :func:`plot_pareto`, :func:`plot_sweep_routes`: an alpha sweep.
- :func:`plot_leg_costs`: cost per leg along the route.
- :func:`plot_speed_map`, :func:`plot_voyage_profile`: a voyage's route
  coloured by speed; its speed, power and wave height against time.
- :func:`plot_energy_arrival`: energy against passage time (an arrival study).
- :func:`save_figure`, :func:`result_plot`, :func:`sweep_plot`: PNG output
  (the ``--plot`` of ``shiproute solve`` and ``shiproute sweep``).
"""

from __future__ import annotations

from .diagnostics import plot_convergence, plot_ladder
from .maps import field_slab, plot_map, plot_routes
from .output import compare_plot, result_plot, save_figure, sweep_plot
from .sweeps import plot_leg_costs, plot_pareto, plot_sweep_routes
from .voyage import plot_energy_arrival, plot_speed_map, plot_voyage_profile, voyage_profile

__all__ = [
    "plot_map",
    "plot_routes",
    "compare_plot",
    "plot_convergence",
    "plot_ladder",
    "plot_pareto",
    "plot_sweep_routes",
    "plot_leg_costs",
    "plot_speed_map",
    "plot_voyage_profile",
    "plot_energy_arrival",
    "voyage_profile",
    "save_figure",
    "result_plot",
    "sweep_plot",
    "field_slab",
]
