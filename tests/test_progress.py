"""The progress bars of a solve: one per phase, each counting the rounds the user set for it."""

from __future__ import annotations

import math

import pytest

from shiproute_jax import annealing, create_problem, solve
from shiproute_jax.config import OptimiserConfig


class RecordingProgress(annealing.Progress):
    made: list = []

    def __init__(self, total, enabled, desc="annealing", best=math.inf):
        super().__init__(total, False, desc, best)  # no terminal output in the test
        self.made.append({"total": total, "enabled": enabled, "desc": desc, "best_in": best, "updates": 0})

    def update(self, best_S) -> None:
        super().update(best_S)
        self.made[-1]["updates"] += 1


@pytest.mark.slow  # a whole (small) solve: about 30 s on two cores, mostly compiling
def test_the_annealing_bar_counts_the_rounds_set_and_the_refinement_has_its_own(monkeypatch):
    RecordingProgress.made = []
    monkeypatch.setattr(annealing, "Progress", RecordingProgress)
    config = OptimiserConfig(rounds=4, refine_rounds=1, steps_per_round=3, temperatures=4, patience=0, seed=0)
    problem = create_problem([0.0, 0.0], [40.0, 0.0], wave=[0.0, 1.0], speed=10.0, alpha=0.7, spacing=8.0,
                             optimiser=config)  # fmt: skip
    solve(problem, progress=True)
    (main, refine) = RecordingProgress.made
    assert (main["desc"], main["total"], main["enabled"]) == ("annealing", 4, True)
    assert (refine["desc"], refine["total"]) == ("refining", 1)
    assert main["updates"] <= 4 and refine["updates"] == 1
    assert math.isfinite(refine["best_in"])  # the best S so far carries over to the refinement's bar


def test_the_bar_follows_the_latest_rounds_so_compilation_leaves_the_eta():
    bar = annealing.Progress(4, True)
    try:
        assert bar.bar.total == 4 and bar.bar.smoothing == 1.0 and bar.bar.desc == "annealing"
    finally:
        bar.close()
    assert annealing.Progress(0, True).bar is None  # a phase without rounds shows no bar
