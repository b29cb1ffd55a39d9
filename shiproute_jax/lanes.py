"""Which problems a phase's compiled rounds run: compaction of frozen problems out of the batch.

With per-problem budgets (``solver.PhasePlan.budgets``) a problem that has
converged freezes: its chains stand still and its proposals stop counting.
Frozen chains still fill their vmapped lanes, though, so until the whole
batch has converged each round costs as much as the first. :class:`Lanes`
drops them: the next rounds run only the smallest part of the batch that
holds every active problem, topped up with frozen ones to that size. Sizes
are eighths of the batch (7/8, 6/8, ...), then halvings below an eighth
(:func:`batch_sizes`), so a phase compiles at most ``7 + log2(P / 8)`` new
shapes; a batch shrinks only when the rounds it would save are expected to
take longer than compiling the new shape (``mode="auto"``, from the
compilations this process has timed: :func:`compile_estimate`).

The full state stays the phase's record: each round gathers the lanes it
runs from it and scatters them back, so the ladder's adaptation, the
waypoint rule, the logs and the results see every problem as before. A
problem's own numbers (its random streams, its ladder, its chains) do not
depend on which lanes run beside it, so compaction changes only the shapes
XLA computes with (tests/test_lanes.py checks the results against a batch
run whole). Compaction is used on one device only: a sliced batch would
have to be re-split across several.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .kernel.ladder import Ladder
from .kernel.tempering import RoundStats

COMPACTION_MODES = ("auto", "always", "never")

# The longest compilation of a round seen in this process (seconds): a phase
# whose first round hit the compilation cache cannot measure one itself, and
# a halving compiles a new shape whether or not the first was cached.
_compile_seconds_seen = [0.0]


def compile_estimate(first_round_seconds: float, round_seconds: float) -> float:
    """Seconds a new round shape is expected to take to compile: this phase's first-round excess, or the longest seen."""
    _compile_seconds_seen[0] = max(_compile_seconds_seen[0], first_round_seconds - round_seconds)
    return _compile_seconds_seen[0]


def batch_sizes(problems: int) -> list[int]:
    """The sizes a compacted batch may take: eighths of ``problems`` (rounded up), then halvings below an eighth."""
    sizes = {-(-problems * k // 8) for k in range(1, 9)}
    size = -(-problems // 8)
    while size > 1:
        size = -(-size // 2)
        sizes.add(size)
    return sorted(sizes)


class Lanes:
    """The problems (``live``, sorted indices; None: all ``problems``) the compiled round runs."""

    def __init__(self, problems: int, replicas: int, mode: str = "auto", devices: int = 1, live=None):
        if mode not in COMPACTION_MODES:
            raise ValueError(f"compaction must be one of {COMPACTION_MODES}, got {mode!r}")
        self.problems, self.replicas, self.mode, self.devices = problems, replicas, mode, devices
        self.live = None if live is None else np.asarray(live, np.int64)
        groups = None if self.live is None else (self.live[:, None] * replicas + np.arange(replicas)).ravel()
        self.groups = groups
        self._index = None if groups is None else jnp.asarray(groups, jnp.int32)
        self._context = None

    @property
    def size(self) -> int:
        return self.problems if self.live is None else int(self.live.size)

    def gather(self, tree):
        """The live groups of a tree whose leaves lead with the group axis (device arrays)."""
        if self._index is None:
            return tree
        return jax.tree_util.tree_map(lambda a: a[self._index], tree)

    def scatter(self, full, part):
        """``full`` with the live groups replaced by ``part``."""
        if self._index is None:
            return part
        return jax.tree_util.tree_map(lambda a, b: a.at[self._index].set(b), full, part)

    def context(self, context):
        """The moves' context for the live groups (per-group parameters sliced; field and land shared)."""
        if self._index is None:
            return context
        if self._context is None:
            self._context = context._replace(params=self.gather(context.params))
        return self._context

    def ladder(self, ladder: Ladder) -> Ladder:
        """The host-side ladder of the live groups."""
        return ladder if self.groups is None else Ladder(*(np.asarray(a)[self.groups] for a in ladder))

    def problems_of(self, per_problem):
        """A per-problem host array (or None) for the live problems."""
        return per_problem if per_problem is None or self.live is None else per_problem[self.live]

    def full_stats(self, stats: RoundStats) -> RoundStats:
        """A round's statistics (NumPy) over every group: zero in the groups that did not run."""
        if self.groups is None:
            return stats
        G = self.problems * self.replicas

        def widen(a):
            if np.ndim(a) == 0:
                return a
            out = np.zeros((G,) + a.shape[1:], a.dtype)
            out[self.groups] = a
            return out

        return RoundStats(*(widen(a) for a in stats))

    def narrowed(self, active, rounds_left: int, round_seconds: float, compile_seconds: float) -> Lanes:
        """The lanes for the next round: the smallest of :func:`batch_sizes` that holds every active problem.

        ``mode="auto"`` halves only when ``rounds_left`` rounds at
        ``round_seconds`` each would save more than ``compile_seconds`` (the
        cost of compiling the new shape, estimated from the first round's).
        """
        if self.mode == "never" or self.devices > 1 or rounds_left <= 0 or active is None:
            return self
        live = np.arange(self.problems) if self.live is None else self.live
        running = np.asarray(active, bool)[live]
        needed = max(int(running.sum()), 1)
        size = min((n for n in batch_sizes(self.problems) if n >= needed), default=live.size)
        if size >= live.size:
            return self
        saving = rounds_left * round_seconds * (1.0 - size / live.size)
        if self.mode == "auto" and saving <= compile_seconds:
            return self
        keep = np.concatenate([live[running], live[~running][: size - int(running.sum())]])
        return Lanes(self.problems, self.replicas, self.mode, self.devices, np.sort(keep))
