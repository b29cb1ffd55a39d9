"""A voyage's figures: the route coloured by speed, the speed, power and sea along the passage, energy against time.

They read what a solve or an evaluation reports: ``result.speeds_kn`` (each
leg's speed through the water) and the exact evaluation's pieces
(``result.exact.pieces``: each piece's start time, power, speed through the
water after any speed loss, wave height and wind), so they show the route as
priced, not as annealed.
"""

from __future__ import annotations

import numpy as np

from .maps import new_axes, plot_map


def leg_speeds(result, problem=None) -> np.ndarray:
    """Each leg's speed through the water (kn): the result's own, or the problem's constant ``speed``."""
    n = np.asarray(result.route).reshape(-1, 2).shape[0]
    speeds = getattr(result, "speeds_kn", None)
    if speeds is not None:
        return np.asarray(speeds, dtype=np.float64).reshape(-1)
    if problem is None:
        raise ValueError("a result without speeds_kn needs its problem for the constant speed")
    return np.full(max(n - 1, 0), float(problem.speed))


def voyage_profile(result) -> dict:
    """The passage piece by piece, in time order: ``hours``, ``power_kW``, ``water_kn``, ``wave_height_m``, ``wind_ms``.

    Each entry is a flat array (legs times pieces per leg) of the values at
    each piece's start, from the result's exact evaluation; a result without
    one (a study entry) raises ValueError.
    """
    exact = getattr(result, "exact", None)
    pieces = None if exact is None else exact.pieces
    if pieces is None:
        raise ValueError("the result carries no per-piece evaluation (solve or evaluate a problem with a voyage)")
    hours = np.asarray(pieces["start_hours"], dtype=np.float64).reshape(-1)
    order = np.argsort(hours, kind="stable")
    names = ("power_kW", "water_kn", "wave_height_m", "wind_ms")
    profile = {"hours": hours[order]}
    for name in names:
        profile[name] = np.asarray(pieces[name], dtype=np.float64).reshape(-1)[order]
    return profile


def plot_speed_map(problem, result, ax=None, hours: float = 0.0, cmap: str = "plasma"):
    """The wave map of :func:`~.maps.plot_map` with the route drawn leg by leg in the colour of its speed.

    The colour is each leg's speed through the water (kn, before speed loss),
    on a scale that spans the speeds sailed (at least 1 kn); returns the Axes.
    """
    import matplotlib
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    ax = plot_map(problem, result, ax=ax, hours=hours, families=False)
    route = np.asarray(result.route, dtype=np.float64).reshape(-1, 2)
    speeds = leg_speeds(result, problem)
    # The colours span the speeds sailed (at least 1 kn), so that a change of half a knot shows.
    low, high = float(speeds.min()), float(speeds.max())
    middle, half = 0.5 * (low + high), max(0.5 * (high - low), 0.5)
    norm = Normalize(middle - half, middle + half)
    segments = np.stack([route[:-1], route[1:]], axis=1)
    lines = LineCollection(segments, cmap=matplotlib.colormaps[cmap], norm=norm, linewidths=4.0, zorder=6)
    lines.set_array(speeds)
    ax.add_collection(lines)
    ax.figure.colorbar(lines, ax=ax, label="speed through the water (kn)", shrink=0.8)
    return ax


def plot_voyage_profile(result, problem=None, axes=None):
    """Speed, power and wave height against hours after departure, one panel each; returns the three Axes.

    Speeds are drawn as steps, each leg's set speed (solid) and the speed it
    makes through the water after any speed loss (thin); power is each
    piece's; the wave height panel marks ``[limits] max_wave_height`` when
    the problem sets one, and the arrival time is marked on every panel.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True, layout="constrained")
    speed_ax, power_ax, sea_ax = axes
    profile = voyage_profile(result)
    eta = np.asarray(result.eta_hours, dtype=np.float64).reshape(-1)
    speeds = leg_speeds(result, problem)
    speed_ax.step(eta[:-1], speeds, where="post", color="C0", linewidth=1.8, label="set speed")
    speed_ax.plot(profile["hours"], profile["water_kn"], color="C0", linewidth=0.8, alpha=0.6,
                  label="after speed loss")  # fmt: skip
    speed_ax.set_ylabel("speed (kn)")
    speed_ax.legend(loc="best", fontsize=8)
    power_ax.step(profile["hours"], profile["power_kW"], where="post", color="C3", linewidth=1.2)
    power_ax.set_ylabel("power (kW)")
    sea_ax.plot(profile["hours"], profile["wave_height_m"], color="C2", linewidth=1.2, label="Hs met")
    limit = None if problem is None else problem.limits.max_wave_height
    if limit is not None:
        sea_ax.axhline(limit, color="C2", linestyle="--", linewidth=1.0, label=f"limit {limit:g} m")
    sea_ax.set_ylabel("wave height (m)")
    sea_ax.set_xlabel("hours after departure")
    sea_ax.legend(loc="best", fontsize=8)
    arrival = getattr(result, "arrival_hours", None)
    for ax in axes:
        ax.grid(alpha=0.3)
        if arrival is not None:
            ax.axvline(arrival, color="0.4", linestyle=":", linewidth=1.0)
    cost = result.cost
    energy = f"E = {cost['energy_MWh']:.4g} MWh, " if "energy_MWh" in cost else ""
    speed_ax.set_title(f"{energy}T = {cost['T']:.4g} h, {cost['length_nm']:.4g} nm", fontsize=10)
    return axes


def plot_energy_arrival(rows, ax=None):
    """Energy (MWh) against the latest arrival (h): an arrival study's trade-off curve; returns the Axes.

    ``rows`` are a sweep's results (dicts with ``arrival_hours``, ``cost``
    and ``feasible``); infeasible ones are drawn hollow and red.
    """
    ax = new_axes(ax, figsize=(7, 5))
    rows = [r for r in rows if r.get("arrival_hours") is not None and "energy_MWh" in r.get("cost", {})]
    rows = sorted(rows, key=lambda r: r["arrival_hours"])
    if rows:
        hours = np.array([r["arrival_hours"] for r in rows])
        energy = np.array([r["cost"]["energy_MWh"] for r in rows])
        passage = np.array([r["cost"]["T"] for r in rows])
        feasible = np.array([bool(r.get("feasible", True)) for r in rows])
        ax.plot(hours, energy, color="0.5", linewidth=1.0, zorder=1)
        ax.scatter(hours[feasible], energy[feasible], color="C0", s=40, edgecolors="k", zorder=2, label="feasible")
        if (~feasible).any():
            ax.scatter(hours[~feasible], energy[~feasible], facecolors="none", edgecolors="C3", s=50, zorder=2,
                       label="infeasible")  # fmt: skip
        for h, e, t in zip(hours, energy, passage):
            ax.annotate(f"{t:.3g} h", (h, e), textcoords="offset points", xytext=(5, 5), fontsize=8)
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel("latest arrival (h after departure); labels: the passage time sailed")
    ax.set_ylabel("energy (MWh)")
    ax.set_title("energy against passage time", fontsize=10)
    ax.grid(alpha=0.3)
    return ax
