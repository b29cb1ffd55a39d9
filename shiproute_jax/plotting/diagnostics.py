"""Tempering diagnostics: the best energy per round, acceptance, swaps and the temperature ladder."""

from __future__ import annotations

import numpy as np

from .maps import new_axes


def _two_axes(ax):
    """Two Axes: new ones, the pair given, or the given Axes' slot split in two."""
    if ax is None:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
        return fig, axes[0], axes[1]
    if isinstance(ax, (list, tuple, np.ndarray)):
        first, second = list(np.ravel(ax))[:2]
        return first.figure, first, second
    fig = ax.figure
    spec = ax.get_subplotspec()
    if spec is None:
        return fig, ax, ax.twinx()
    ax.remove()
    inner = spec.subgridspec(2, 1, hspace=0.35)
    return fig, fig.add_subplot(inner[0]), fig.add_subplot(inner[1])


def _matrix(values) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 1:
        values = values[:, None] if values.size else values.reshape(0, 0)
    return values


def plot_convergence(diagnostics, ax=None):
    """Best cost per problem by round (top) and acceptance rates by round (bottom); returns the figure.

    ``ax`` may be None (a new figure), a pair of Axes, or one Axes whose slot
    is split in two. The bottom axes shows the swap acceptance of each
    neighbouring level pair (solid) and the move acceptance of each level
    (dashed), coloured from the coldest level (blue) to the hottest (red).
    """
    from matplotlib.ticker import MaxNLocator

    fig, top, bottom = _two_axes(ax)
    _plot_best_energy(top, diagnostics)
    top.xaxis.set_major_locator(MaxNLocator(integer=True))
    bottom.xaxis.set_major_locator(MaxNLocator(integer=True))
    top.set_ylabel("best kernel energy\n(S + land penalty; dashed: refinement)", fontsize=8)
    top.set_title("convergence", fontsize=10)
    top.grid(alpha=0.3)
    _plot_acceptance(bottom, diagnostics)
    return fig


def _plot_best_energy(ax, diagnostics) -> None:
    """Best kernel energy per problem by round on ``ax``; the refinement phase dashed after the main phase."""
    best = _matrix(diagnostics.best_energy)
    if not best.size:
        return
    rounds = np.arange(best.shape[0])
    many = best.shape[1] > 8
    refine = getattr(diagnostics, "refine_energy", None)
    refine = _matrix(refine) if refine is not None else np.zeros((0, best.shape[1]))
    for p in range(best.shape[1]):
        (line,) = ax.plot(
            rounds,
            best[:, p],
            linewidth=1.0 if many else 1.5,
            alpha=0.7 if many else 1.0,
            label=None if many else f"problem {p}",
        )
        if refine.size:
            # The refinement restarts from the best routes split to 2 L_d (legs held there).
            ax.plot(
                rounds[-1] + np.arange(refine.shape[0]),
                refine[:, p],
                linestyle="--",
                color=line.get_color(),
                linewidth=1.0,
                alpha=line.get_alpha(),
            )
    if not many:
        ax.legend(fontsize=7, loc="upper right")


def _plot_acceptance(ax, diagnostics) -> None:
    """Swap acceptance per level pair (solid) and move acceptance per level (dashed) by round, cold blue to hot red."""
    import matplotlib
    from matplotlib.lines import Line2D

    acceptance = _matrix(diagnostics.acceptance)
    swaps = _matrix(diagnostics.swap_acceptance)
    levels = max(acceptance.shape[1] if acceptance.size else 0, swaps.shape[1] + 1 if swaps.size else 0, 1)
    cmap = matplotlib.colormaps["coolwarm"]
    colour = lambda k: cmap(k / max(levels - 1, 1))  # noqa: E731
    if swaps.size:
        rounds = np.arange(1, swaps.shape[0] + 1)
        for k in range(swaps.shape[1]):
            ax.plot(rounds, swaps[:, k], color=colour(k + 0.5), linewidth=1.3)
    if acceptance.size:
        rounds = np.arange(1, acceptance.shape[0] + 1)
        for k in range(acceptance.shape[1]):
            ax.plot(rounds, acceptance[:, k], color=colour(k), linewidth=1.0, linestyle="--")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("round")
    ax.set_ylabel("acceptance")
    ax.grid(alpha=0.3)
    ax.legend(
        handles=[
            Line2D([], [], color="0.3", linewidth=1.3, label="swap, level pair k/k+1"),
            Line2D([], [], color="0.3", linewidth=1.0, linestyle="--", label="move, level k"),
            Line2D([], [], color=cmap(0.0), label="cold"),
            Line2D([], [], color=cmap(1.0), label="hot"),
        ],
        fontsize=7,
        loc="best",
        ncol=2,
    )


def plot_ladder(diagnostics, ax=None):
    """The temperature ladder (relative to the cost scale) per round, log scale; returns the Axes."""
    import matplotlib

    ax = new_axes(ax, figsize=(7, 4.5))
    temperatures = _matrix(diagnostics.temperatures)
    if temperatures.size:
        rounds = np.arange(temperatures.shape[0])
        levels = temperatures.shape[1]
        cmap = matplotlib.colormaps["coolwarm"]
        for k in range(levels):
            ax.plot(
                rounds,
                temperatures[:, k],
                color=cmap(k / max(levels - 1, 1)),
                marker="." if rounds.size < 60 else None,
                label=f"level {k}" if levels <= 10 else None,
            )
        if np.all(temperatures[np.isfinite(temperatures)] > 0):
            ax.set_yscale("log")
        if levels <= 10:
            ax.legend(fontsize=7, ncol=2, loc="best")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("round")
    ax.set_ylabel("temperature / cost scale")
    ax.set_title("temperature ladder", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    return ax
