"""Compaction: frozen problems' lanes leave the batch, and no problem's result changes."""

import jax.numpy as jnp
import numpy as np
import pytest

from shiproute_jax import OptimiserConfig, create_problem
from shiproute_jax.kernel.tempering import RoundStats
from shiproute_jax.lanes import Lanes


def test_lanes_shrink_to_the_smallest_allowed_size_that_keeps_every_active_problem():
    from shiproute_jax.lanes import batch_sizes

    assert batch_sizes(768) == [1, 2, 3, 6, 12, 24, 48, 96, 192, 288, 384, 480, 576, 672, 768]
    lanes = Lanes(16, 2, mode="always")
    active = np.zeros(16, bool)
    active[[1, 4, 6, 9, 13]] = True  # 5 of 16: the next size up is 6 (3/8)
    part = lanes.narrowed(active, rounds_left=3, round_seconds=1.0, compile_seconds=0.0)
    assert part.size == 6 and set(np.flatnonzero(active)) <= set(part.live)
    np.testing.assert_array_equal(part.groups, (part.live[:, None] * 2 + np.arange(2)).ravel())
    assert part.narrowed(active, 2, 1.0, 0.0) is part  # still 5 active: no smaller size holds them
    one = part.narrowed(np.eye(16, dtype=bool)[9], 2, 1.0, 0.0)
    assert one.live.tolist() == [9]


def test_auto_halves_only_when_the_rounds_saved_outlast_a_compilation_and_never_on_several_devices():
    active = np.eye(8, dtype=bool)[0]
    auto = Lanes(8, 1)
    assert auto.narrowed(active, rounds_left=2, round_seconds=1.0, compile_seconds=5.0) is auto
    assert auto.narrowed(active, rounds_left=10, round_seconds=1.0, compile_seconds=5.0).size == 1
    assert Lanes(8, 1, mode="never").narrowed(active, 10, 1.0, 0.0).size == 8
    assert Lanes(8, 1, devices=2).narrowed(active, 10, 1.0, 0.0).size == 8
    assert Lanes(8, 1).narrowed(active, 0, 1.0, 0.0).size == 8  # nothing left to save
    with pytest.raises(ValueError, match="compaction must be one of"):
        Lanes(8, 1, mode="sometimes")


def test_gather_scatter_and_statistics_address_the_live_groups_only():
    lanes = Lanes(4, 2, mode="always", live=[1, 3])
    full = {"x": jnp.arange(8.0), "y": jnp.arange(16.0).reshape(8, 2)}
    part = lanes.gather(full)
    np.testing.assert_array_equal(part["x"], [2, 3, 6, 7])
    back = lanes.scatter(full, {"x": -part["x"], "y": part["y"]})
    np.testing.assert_array_equal(back["x"], [0, 1, -2, -3, 4, 5, -6, -7])
    np.testing.assert_array_equal(back["y"], full["y"])
    ones = np.ones((4, 3), np.int32)
    stats = lanes.full_stats(RoundStats(ones, ones, ones, ones, ones[:, :2], ones[:, :2], np.int64(7), np.int64(9)))
    assert stats.move_proposed.shape == (8, 3) and stats.move_proposed[:, 0].tolist() == [0, 0, 1, 1, 0, 0, 1, 1]
    assert stats.proposals == 7 and stats.swap_attempts.shape == (8, 2)
    np.testing.assert_array_equal(lanes.problems_of(np.array([5, 6, 7, 8])), [6, 8])


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_a_compacted_study_gives_every_problem_the_result_it_gets_in_the_whole_batch():
    from shiproute_jax.studies import run_study

    problem = create_problem(
        [0, 0], [100, 0], wave=[0.0, 1.2], speed=10.0, comfort_model="beam", spacing=10.0,
        optimiser=OptimiserConfig(rounds=12, refine_rounds=1, steps_per_round=10, polish_steps=10, patience=3),
    )  # fmt: skip
    alphas = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95]  # converge in rounds 4 to 11, or never
    whole = run_study(problem, alphas=alphas, seed=0, compaction="never")
    compact = run_study(problem, alphas=alphas, seed=0, compaction="always")
    assert set(whole.diagnostics.lanes) == {len(alphas)}
    lanes = compact.diagnostics.lanes
    assert lanes[0] == len(alphas) and min(lanes) < len(alphas)  # problems froze and left the batch
    assert all(a >= b for a, b in zip(lanes, lanes[1:]))
    for a, b in zip(whole.entries, compact.entries):
        assert b.converged_round == a.converged_round and b.proposals == a.proposals
        assert b.cost["S"] == pytest.approx(a.cost["S"], rel=1e-6)
        np.testing.assert_allclose(b.route, a.route, atol=1e-4)


def test_a_cached_first_round_borrows_the_compilation_time_seen_before():
    from shiproute_jax.lanes import compile_estimate

    seen = compile_estimate(30.0, 2.0)  # a cold first round: 28 s of compilation (or more seen before)
    assert seen >= 28.0
    assert compile_estimate(2.1, 2.0) == seen  # a cached first round measures nothing new
