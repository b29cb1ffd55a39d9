"""Between rounds, on the host: the temperature ladder, the step sizes, cooling, and when to stop.

:func:`adapt` re-spaces each problem's ladder so that swap rejection is even
along it (Syed et al., JRSSB 2021), tunes the step sizes of every move kind
to its target acceptance and may cool the whole ladder (the paper's annealing
schedule, i.e. annealed tempering); :func:`stalled` and :func:`converged`
say when a batch, or one problem of it, has stopped improving. Pure NumPy
functions of the round's statistics (``tempering.RoundStats``), so a test can
drive them with synthetic ones.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

TARGET_ACCEPTANCE = 0.3
TARGET_BUMP_ACCEPTANCE = 0.2
TARGET_SPEED_ACCEPTANCE = 0.25
MAX_LOG_SPEED_STEP = 0.5  # a speed bump changes speeds by at most a factor e^0.5 at one standard deviation


def adapt_ladder(temperature: np.ndarray, rejection: np.ndarray) -> np.ndarray:
    """Re-space one ladder so that the cumulative swap rejection is even along it.

    ``temperature[(K,)]`` ascending from coldest; ``rejection[(K-1,)]`` the
    mean rejection probability between neighbours. Endpoints stay fixed; the
    barrier is interpolated linearly in log temperature (Syed et al. 2021).
    """
    K = temperature.shape[0]
    if K < 3:
        return temperature
    barrier = np.concatenate([[0.0], np.cumsum(np.clip(rejection, 1e-6, 1.0))])
    log_t = np.log(temperature)
    targets = np.linspace(0.0, barrier[-1], K)
    return np.exp(np.interp(targets, barrier, log_t))


def global_barrier(rejection: np.ndarray) -> float:
    """Lambda: the summed rejection along the ladder (about 2 Lambda + 1 levels suit)."""
    return float(np.sum(rejection))


class Ladder(NamedTuple):
    """The host-side knobs of every chain slot between rounds (NumPy, ``(G, K)`` unless noted).

    relative: temperatures relative to each group's cost ``scale`` (``(G,)``).
    step_nm, bump_nm: proposal scales of the waypoint shift and the bump.
    speed_step: proposal scale of the speed move, in log speed (free speeds only).
    """

    relative: np.ndarray
    scale: np.ndarray
    step_nm: np.ndarray
    bump_nm: np.ndarray
    speed_step: np.ndarray

    @property
    def temperature(self) -> np.ndarray:
        return self.relative * self.scale[:, None]


class AdaptSettings(NamedTuple):
    """How :func:`adapt` moves the ladder (from the optimiser's settings)."""

    replicas: int  # groups of one problem are consecutive and pool their statistics
    spacing_nm: float  # the waypoint spacing L_d; step sizes stay within its multiples
    cooling: float
    adapt_ladder: bool
    max_span: float = 3e3  # the widest hottest/coldest ratio (the configured t_hot / t_cold)


SWAP_TARGET = 0.3  # the mean swap acceptance the ladder's span is steered to


def init_ladder(scale, levels: int, t_cold: float, t_hot: float, spacing_nm: float) -> Ladder:
    """Geometric temperatures from ``t_cold`` to ``t_hot`` times each group's ``scale``; steps that grow with them."""
    relative = np.geomspace(t_cold, t_hot, levels) if levels > 1 else np.array([t_cold])
    shape = np.clip(0.5 * np.sqrt(relative / t_hot), 1e-3, 0.5)
    step = spacing_nm * shape
    G = np.shape(scale)[0]
    return Ladder(
        np.tile(relative, (G, 1)),
        np.asarray(scale, np.float64),
        np.tile(step, (G, 1)),
        np.tile(2.0 * step, (G, 1)),
        np.tile(0.2 * shape, (G, 1)),
    )


def adapt(ladder: Ladder, stats, settings: AdaptSettings) -> Ladder:
    """The ladder after a round: steps tuned to their target acceptance, levels re-spaced, then cooled.

    ``stats`` is the round's statistics as NumPy arrays. Replicas of a problem
    pool their counts, so they share one ladder.
    """
    R = settings.replicas
    P = ladder.relative.shape[0] // R
    pooled = lambda a: np.repeat(a.reshape(P, R, -1).sum(1), R, axis=0)  # noqa: E731 - per group, pooled over replicas
    move_rate = pooled(stats.move_accepted) / np.maximum(pooled(stats.move_proposed), 1)
    bump_rate = pooled(stats.bump_accepted) / np.maximum(pooled(stats.bump_proposed), 1)
    step = np.clip(
        ladder.step_nm * np.exp(2.0 * (move_rate - TARGET_ACCEPTANCE)),
        1e-5 * settings.spacing_nm,
        2.0 * settings.spacing_nm,
    )
    bump = np.clip(
        ladder.bump_nm * np.exp(2.0 * (bump_rate - TARGET_BUMP_ACCEPTANCE)),
        1e-5 * settings.spacing_nm,
        5.0 * settings.spacing_nm,
    )
    speed = ladder.speed_step
    if np.ndim(stats.speed_proposed):  # speed moves ran (free speeds)
        speed_rate = pooled(stats.speed_accepted) / np.maximum(pooled(stats.speed_proposed), 1)
        speed = np.clip(speed * np.exp(2.0 * (speed_rate - TARGET_SPEED_ACCEPTANCE)), 1e-6, MAX_LOG_SPEED_STEP)
        speed = np.where(pooled(stats.speed_proposed) > 0, speed, ladder.speed_step)
    relative = ladder.relative
    if settings.adapt_ladder and relative.shape[1] > 2:
        rejection = pooled(stats.swap_rejection) / np.maximum(pooled(stats.swap_attempts), 1)
        relative = np.stack([adapt_ladder(t, r) for t, r in zip(relative, rejection)])
        relative = _respan(relative, 1.0 - rejection.mean(axis=1), settings.max_span)
    return Ladder(relative * settings.cooling, ladder.scale, step, bump, speed)


def _respan(relative: np.ndarray, swap_acceptance: np.ndarray, max_span: float) -> np.ndarray:
    """Narrow (or widen) each ladder about its coldest level so that neighbours keep swapping.

    A route of ``n`` waypoints has about ``2 n`` degrees of freedom, so
    neighbouring levels swap only when their temperatures are within a few
    ``1 / sqrt(n)`` of each other: a ladder spread wider than its levels can
    bridge never mixes (no round trips), and its hot levels are wasted work.
    """
    log_t = np.log(relative)
    span = log_t[:, -1:] - log_t[:, :1]
    # Proportional steering of the log-span: halved at most, widened by 30 % at most per round.
    factor = np.clip((swap_acceptance + 0.05) / (SWAP_TARGET + 0.05), 0.5, 1.3)[:, None]
    new_span = np.clip(span * factor, np.log(1.02), np.log(max_span))
    scale = np.where(span > 0, new_span / np.maximum(span, 1e-12), 1.0)
    return np.exp(log_t[:, :1] + (log_t - log_t[:, :1]) * scale)


def stalled(history, patience: int, min_rounds: int) -> bool:
    """No problem's best improved by more than 1e-7 relative over the last ``patience`` rounds.

    ``history`` lists each round's ``(P,)`` best energies; nothing stops
    before ``min_rounds`` rounds, or while a problem has no finite best.
    """
    if patience <= 0 or len(history) <= max(patience, min_rounds):
        return False
    then, now = np.asarray(history[-1 - patience]), np.asarray(history[-1])
    if not np.all(np.isfinite(now)):
        return False
    gain = np.where(np.isfinite(then), then - now, np.inf)
    return bool(np.all(gain <= 1e-7 * np.maximum(np.abs(now), 1e-12)))


# A float32 energy is a sum over some hundred pieces, each rounded to 2^-24
# relative: gains below about 64 ulps (7.6e-6 relative) are rounding noise, not
# progress, and a problem whose best moves by less has converged.
CONVERGED_TOLERANCE = 64 * float(np.finfo(np.float32).eps)


def converged(history, replica_best, patience: int, min_rounds: int, tolerance: float = CONVERGED_TOLERANCE):
    """Per problem: its best has stalled and its replicas agree, within ``tolerance`` relative.

    ``history`` lists each round's ``(P,)`` best energies (as for
    :func:`stalled`); ``replica_best[(P, R)]`` is each replica's best now.
    Stalled means no gain above ``tolerance`` over the last ``patience``
    rounds; nothing converges before ``min_rounds`` rounds, without patience,
    or without a finite best. Returns a ``(P,)`` bool array.
    """
    replica_best = np.asarray(replica_best)
    P = replica_best.shape[0]
    if patience <= 0 or len(history) <= max(patience, min_rounds):
        return np.zeros(P, bool)
    then, now = np.asarray(history[-1 - patience]), np.asarray(history[-1])
    size = np.maximum(np.abs(now), 1e-12)
    with np.errstate(invalid="ignore"):  # inf - inf: no finite best yet, judged by isfinite(now)
        gain = np.where(np.isfinite(then), then - now, np.inf)
        spread = replica_best.max(-1) - replica_best.min(-1)
    return np.isfinite(now) & (gain <= tolerance * size) & (spread <= tolerance * size)


def freeze_ladder(adapted: Ladder, previous: Ladder, active_groups) -> Ladder:
    """``adapted`` in the groups that are active, ``previous`` in frozen ones (they stand still)."""
    keep = np.asarray(active_groups, bool)[:, None]
    return Ladder(
        np.where(keep, adapted.relative, previous.relative),
        adapted.scale,
        np.where(keep, adapted.step_nm, previous.step_nm),
        np.where(keep, adapted.bump_nm, previous.bump_nm),
        np.where(keep, adapted.speed_step, previous.speed_step),
    )
