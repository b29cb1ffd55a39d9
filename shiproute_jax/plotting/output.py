"""PNG output: the ``--plot`` of ``shiproute solve`` and ``shiproute sweep``, drawn without pyplot (headless)."""

from __future__ import annotations

import pathlib

from ..errors import ShiprouteError
from .diagnostics import plot_convergence
from .maps import plot_map, plot_routes
from .sweeps import arrival_study, plot_leg_costs, plot_pareto, plot_sweep_routes, sweep_rows
from .voyage import plot_energy_arrival, plot_speed_map, plot_voyage_profile


def save_figure(fig, path, dpi: int = 130) -> pathlib.Path:
    """Save ``fig`` (a Figure, or an Axes of one) as PNG; an unwritable path is a ShiprouteError."""
    figure = getattr(fig, "figure", fig) if not hasattr(fig, "savefig") else fig
    target = pathlib.Path(path)
    try:
        figure.savefig(target, format="png", dpi=dpi)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise ShiprouteError(f"cannot write PNG file {str(target)!r}: {reason}") from None
    return target


def result_plot(problem, result, path, hours: float = 0.0, dpi: int = 130) -> pathlib.Path:
    """The ``--plot`` PNG of ``shiproute solve``: map (left), leg costs and convergence (right).

    Drawn on an Agg canvas without pyplot, so it needs no display and keeps
    no figure open.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(16, 9), layout="constrained")
    FigureCanvasAgg(fig)
    exact = getattr(result, "exact", None)
    if (
        exact is not None
        and exact.pieces is not None
        and (exact.energy_MWh is not None or result.speeds_kn is not None)
    ):
        return _voyage_plot(problem, result, fig, path, hours, dpi)
    grid = fig.add_gridspec(3, 2, width_ratios=[1.6, 1.0])
    plot_map(problem, result, ax=fig.add_subplot(grid[:, 0]), hours=hours)
    plot_leg_costs(result, ax=fig.add_subplot(grid[0, 1]))
    diagnostics = getattr(result, "diagnostics", None)
    if diagnostics is not None:
        plot_convergence(diagnostics, ax=[fig.add_subplot(grid[1, 1]), fig.add_subplot(grid[2, 1])])
    return save_figure(fig, path, dpi=dpi)


def compare_plot(problem, routes: dict, path, dpi: int = 130) -> pathlib.Path:
    """The ``--plot`` PNG of ``shiproute compare``: every route on one map (:func:`~.maps.plot_routes`), headless."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 8.5), layout="constrained")
    FigureCanvasAgg(fig)
    plot_routes(problem, routes, ax=fig.add_subplot(1, 1, 1))
    return save_figure(fig, path, dpi=dpi)


def _voyage_plot(problem, result, fig, path, hours: float, dpi: int) -> pathlib.Path:
    """A voyage's ``--plot``: the route coloured by speed (left); speed, power and wave height along it (right)."""
    grid = fig.add_gridspec(3, 2, width_ratios=[1.4, 1.0])
    plot_speed_map(problem, result, ax=fig.add_subplot(grid[:, 0]), hours=hours)
    first = fig.add_subplot(grid[0, 1])
    axes = [first, fig.add_subplot(grid[1, 1], sharex=first), fig.add_subplot(grid[2, 1], sharex=first)]
    plot_voyage_profile(result, problem, axes=axes)
    return save_figure(fig, path, dpi=dpi)


def sweep_plot(problem, sweep_results, path, dpi: int = 130) -> pathlib.Path:
    """The ``--plot`` PNG of ``shiproute sweep``: every route (left), the trade-off (right).

    The trade-off is energy against passage time for an arrival axis, else
    the paper's T/C front by alpha.

    ``sweep_results`` is the sweep JSON's ``results`` list (or the whole
    object); drawn on an Agg canvas without pyplot, like :func:`result_plot`.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1, 2, width_ratios=[1.3, 1.0])
    plot_sweep_routes(problem, sweep_results, ax=fig.add_subplot(grid[0, 0]))
    rows = sweep_rows(sweep_results)
    if arrival_study(rows):
        plot_energy_arrival(rows, ax=fig.add_subplot(grid[0, 1]))
    else:
        plot_pareto(sweep_results, ax=fig.add_subplot(grid[0, 1]))
    return save_figure(fig, path, dpi=dpi)
