"""Host-side adaptation of the tempering (kernel/tempering.py), driven by synthetic round statistics.

``adapt(ladder, stats, settings) -> ladder`` is pure, so these tests feed it
made-up acceptance and rejection counts and check where it moves the ladder.
Also: round-trip counting, the stopping rule, and the bump move at T -> 0.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from shiproute_jax.kernel import tempering
from shiproute_jax.kernel.ladder import (
    TARGET_ACCEPTANCE,
    TARGET_BUMP_ACCEPTANCE,
    AdaptSettings,
    Ladder,
    adapt,
    init_ladder,
    stalled,
)
from shiproute_jax.kernel.land import empty_land
from shiproute_jax.kernel.moves import Context, bump_move, make_chain
from shiproute_jax.kernel.route import pad_route
from shiproute_jax.kernel.tempering import RoundStats
from shiproute_jax.loading import create_problem

SPACING = 5.0


def _stats(move_rate, bump_rate=None, rejection=None, G=1, K=4, proposed=1000.0):
    """Round statistics with the given per-level acceptance rates and per-pair swap rejections."""
    move_rate = np.broadcast_to(np.asarray(move_rate, np.float64), (G, K))
    bump_rate = move_rate if bump_rate is None else np.broadcast_to(np.asarray(bump_rate, np.float64), (G, K))
    rejection = (
        np.zeros((G, K - 1)) if rejection is None else np.broadcast_to(np.asarray(rejection, np.float64), (G, K - 1))
    )
    full = np.full((G, K), proposed)
    attempts = np.full((G, K - 1), 50.0)
    return RoundStats(
        move_rate * full, full, bump_rate * full, full, rejection * attempts, attempts, np.float64(0), np.float64(0)
    )


def _settings(replicas=1, cooling=1.0, adapt_ladder=True, max_span=3e3):
    return AdaptSettings(
        replicas=replicas, spacing_nm=SPACING, cooling=cooling, adapt_ladder=adapt_ladder, max_span=max_span
    )


# --------------------------------------------------------------------------
# init_ladder and Ladder


def test_init_ladder_is_geometric_between_t_cold_and_t_hot_per_group():
    ladder = init_ladder(np.array([2.0, 5.0]), 5, 1e-4, 1e-1, SPACING)
    assert ladder.relative.shape == (2, 5) and ladder.step_nm.shape == (2, 5) and ladder.bump_nm.shape == (2, 5)
    np.testing.assert_allclose(ladder.relative[0], np.geomspace(1e-4, 1e-1, 5))
    np.testing.assert_allclose(np.diff(np.log(ladder.relative[1])), np.log(10.0) * 3 / 4, rtol=1e-12)
    # Hotter levels take bigger steps; bumps start at twice the step.
    assert np.all(np.diff(ladder.step_nm[0]) > 0)
    np.testing.assert_allclose(ladder.bump_nm, 2.0 * ladder.step_nm)
    # The temperatures are relative to each group's own cost scale.
    np.testing.assert_allclose(ladder.temperature, ladder.relative * np.array([[2.0], [5.0]]))


def test_a_one_level_ladder_sits_at_t_cold():
    ladder = init_ladder(np.array([3.0]), 1, 1e-3, 1e-1, SPACING)
    np.testing.assert_allclose(ladder.relative, [[1e-3]])


# --------------------------------------------------------------------------
# Step sizes


def test_steps_grow_when_acceptance_is_above_target_and_shrink_below():
    ladder = init_ladder(np.array([1.0]), 4, 1e-4, 1e-1, SPACING)
    up = adapt(ladder, _stats([0.9, 0.9, 0.9, 0.9]), _settings(adapt_ladder=False))
    down = adapt(ladder, _stats([0.01, 0.01, 0.01, 0.01]), _settings(adapt_ladder=False))
    at_target = adapt(ladder, _stats(TARGET_ACCEPTANCE, TARGET_BUMP_ACCEPTANCE), _settings(adapt_ladder=False))
    assert np.all(up.step_nm > ladder.step_nm) and np.all(down.step_nm < ladder.step_nm)
    assert np.all(up.bump_nm > ladder.bump_nm) and np.all(down.bump_nm < ladder.bump_nm)
    np.testing.assert_allclose(at_target.step_nm, ladder.step_nm)
    np.testing.assert_allclose(at_target.bump_nm, ladder.bump_nm)


def test_steps_stay_within_multiples_of_the_spacing():
    ladder = init_ladder(np.array([1.0]), 4, 1e-4, 1e-1, SPACING)
    for _ in range(200):
        ladder = adapt(ladder, _stats(1.0), _settings(adapt_ladder=False))
    assert np.all(ladder.step_nm <= 2.0 * SPACING + 1e-12) and np.all(ladder.bump_nm <= 5.0 * SPACING + 1e-12)
    for _ in range(2000):
        ladder = adapt(ladder, _stats(0.0), _settings(adapt_ladder=False))
    assert np.all(ladder.step_nm >= 1e-5 * SPACING - 1e-15) and np.all(ladder.step_nm > 0)


def test_step_adaptation_converges_to_the_target_acceptance():
    """A chain whose acceptance falls with the step, ``exp(-step / s0)``: adapt finds the step of the target rate."""
    s0 = np.array([0.5, 1.0, 2.0, 4.0])
    ladder = init_ladder(np.array([1.0]), 4, 1e-4, 1e-1, SPACING)
    for _ in range(60):
        rate = np.exp(-ladder.step_nm / s0)
        ladder = adapt(ladder, _stats(rate, TARGET_BUMP_ACCEPTANCE), _settings(adapt_ladder=False))
    np.testing.assert_allclose(np.exp(-ladder.step_nm[0] / s0), TARGET_ACCEPTANCE, atol=0.02)


def test_replicas_of_one_problem_pool_their_counts_and_share_one_ladder():
    ladder = init_ladder(np.ones(4), 4, 1e-4, 1e-1, SPACING)  # 2 problems x 2 replicas
    rates = np.array([[0.9] * 4, [0.1] * 4, [0.5] * 4, [0.5] * 4])
    new = adapt(ladder, _stats(rates, G=4), _settings(replicas=2, adapt_ladder=False))
    np.testing.assert_allclose(new.step_nm[0], new.step_nm[1])  # pooled: (0.9 + 0.1) / 2 = 0.5
    np.testing.assert_allclose(new.step_nm[0], new.step_nm[2])
    assert np.all(new.step_nm[0] > ladder.step_nm[0])


# --------------------------------------------------------------------------
# The ladder: re-spacing, span and cooling


def test_cooling_scales_every_level_and_keeps_the_scale():
    ladder = init_ladder(np.array([7.0]), 4, 1e-4, 1e-1, SPACING)
    cooled = adapt(ladder, _stats(TARGET_ACCEPTANCE), _settings(cooling=0.5, adapt_ladder=False))
    np.testing.assert_allclose(cooled.relative, 0.5 * ladder.relative)
    np.testing.assert_allclose(cooled.scale, ladder.scale)


def test_ladder_respacing_refines_the_hard_gap_and_keeps_the_order():
    ladder = init_ladder(np.array([1.0]), 5, 1e-4, 1e-1, SPACING)
    # The first gap rejects almost every swap; the rest swap easily. Mean acceptance 0.3 -> the span is kept.
    rejection = np.array([0.95, 0.55, 0.55, 0.75])
    new = adapt(ladder, _stats(TARGET_ACCEPTANCE, rejection=rejection, K=5), _settings())
    assert np.all(np.diff(new.relative[0]) > 0)
    assert new.relative[0, 0] == pytest.approx(ladder.relative[0, 0])
    # The hard gap is narrowed in log temperature.
    gap = np.diff(np.log(new.relative[0]))
    assert gap[0] < np.diff(np.log(ladder.relative[0]))[0]


def test_a_ladder_that_does_not_swap_is_narrowed_and_one_that_swaps_freely_widened():
    ladder = init_ladder(np.array([1.0]), 4, 1e-4, 1e-2, SPACING)
    span = lambda lad: np.log(lad.relative[0, -1] / lad.relative[0, 0])  # noqa: E731
    stuck = adapt(ladder, _stats(TARGET_ACCEPTANCE, rejection=[1.0, 1.0, 1.0]), _settings())
    free = adapt(ladder, _stats(TARGET_ACCEPTANCE, rejection=[0.0, 0.0, 0.0]), _settings())
    assert span(stuck) < span(ladder) < span(free)
    # Never wider than max_span (the configured t_hot / t_cold).
    for _ in range(50):
        free = adapt(free, _stats(TARGET_ACCEPTANCE, rejection=[0.0, 0.0, 0.0]), _settings(max_span=1e3))
    assert span(free) <= np.log(1e3) + 1e-9


def test_adapt_ladder_false_leaves_the_levels_alone():
    ladder = init_ladder(np.array([1.0]), 5, 1e-4, 1e-1, SPACING)
    new = adapt(ladder, _stats(TARGET_ACCEPTANCE, rejection=[0.99, 0.1, 0.1, 0.1], K=5), _settings(adapt_ladder=False))
    np.testing.assert_allclose(new.relative, ladder.relative)


def test_adapt_returns_a_ladder():
    ladder = init_ladder(np.array([1.0]), 3, 1e-4, 1e-1, SPACING)
    assert isinstance(adapt(ladder, _stats(0.3, K=3), _settings()), Ladder)


# --------------------------------------------------------------------------
# Stopping


def test_stalled_waits_for_patience_and_min_rounds():
    flat = [np.array([5.0, 3.0])] * 10
    assert stalled(flat, patience=3, min_rounds=2)
    assert not stalled(flat[:3], patience=3, min_rounds=2)  # not enough history
    assert not stalled(flat, patience=3, min_rounds=12)
    assert not stalled(flat, patience=0, min_rounds=0)  # 0: never stop


def test_stalled_is_false_while_any_problem_improves_or_has_no_best():
    improving = [np.array([5.0, 3.0 - 0.01 * i]) for i in range(10)]
    assert not stalled(improving, patience=3, min_rounds=0)
    tiny = [np.array([5.0, 3.0 - 1e-9 * i]) for i in range(10)]
    assert stalled(tiny, patience=3, min_rounds=0)  # below 1e-7 relative
    none_yet = [np.array([5.0, np.inf])] * 10
    assert not stalled(none_yet, patience=3, min_rounds=0)


# --------------------------------------------------------------------------
# Round trips


def _trips_along(levels_over_time, K):
    """Run ``_update_trips`` over a path of levels of one group ``(steps, K)``; starts as init_state does."""
    level = jnp.asarray(levels_over_time[0], jnp.int32)[None]
    last = jnp.where(level == 0, 0, -1)
    trips = jnp.zeros_like(level)
    for row in levels_over_time[1:]:
        level = jnp.asarray(row, jnp.int32)[None]
        last, trips = tempering._update_trips(level, last, trips, K)
    return np.asarray(trips)[0]


def test_a_round_trip_is_counted_once_cold_to_hot_to_cold():
    # Two chain slots on K = 2 levels swap back and forth.
    path = [[0, 1], [1, 0], [0, 1], [1, 0], [0, 1]]
    trips = _trips_along(path, 2)
    # Slot 0: 0 -> 1 -> 0 -> 1 -> 0: two trips. Slot 1 starts hot (no cold visit yet): 1 -> 0 -> 1 -> 0 -> 1: one trip.
    np.testing.assert_array_equal(trips, [2, 1])


def test_going_back_to_cold_without_reaching_hot_is_no_round_trip():
    K = 3
    path = [[0, 1, 2], [1, 0, 2], [0, 1, 2], [1, 0, 2], [0, 1, 2]]
    np.testing.assert_array_equal(_trips_along(path, K), [0, 0, 0])


def test_the_compiled_round_counts_round_trips_on_the_state():
    """In a real round with equal energies, swaps are always accepted and the trips add up."""
    problem = create_problem([0.0, 0.0], [40.0, 0.0], wave=[0.0, 0.0], speed=10.0, alpha=1.0, spacing=SPACING)
    state, schedule, context, model = _one_group_state(problem, K=2)
    config = tempering.TemperingConfig(steps_per_round=8, move="sweep", bumps_per_step=0)
    flat = schedule._replace(temperature=jnp.full((1, 2), 1e6, jnp.float32), step_nm=jnp.zeros((1, 2), jnp.float32))
    state, stats = tempering.tempering_round(state, flat, context, config, model, False)
    # Every attempted pair swaps (equal energies, equal temperatures); with K = 2 the pair is tried on even
    # steps: 4 swaps. Slot 0 (starts cold): 0 1 0 1 0 -> 2 trips; slot 1 (starts hot): 1 0 1 0 1 -> 1 trip.
    np.testing.assert_array_equal(np.asarray(state.round_trips)[0], [2, 1])
    assert float(np.asarray(stats.swap_attempts).sum()) == 4.0


# --------------------------------------------------------------------------
# The bump move under Metropolis at T -> 0


def _one_group_state(problem, K):
    from shiproute_jax.kernel.route import straight_route

    route = straight_route(problem.start, problem.end, problem.spacing, problem.geometry_object)
    padded, count = pad_route(route, 16)
    params = jax.tree_util.tree_map(lambda a: jnp.asarray(a)[None], problem.cost_params()._replace(ship=None))
    land = type(empty_land())(*(jnp.asarray(np.asarray(a, np.float32)) for a in empty_land()))
    context = Context(params, problem.kernel_arrays(jnp.float32), land)
    model = problem.cost_model()
    points = jnp.broadcast_to(jnp.asarray(padded, jnp.float32), (1, K, 16, 2))
    counts = jnp.full((1, K), count, jnp.int32)
    chains = tempering.build_chains(points, counts, np.float32(problem.spacing), context, model, False)
    state = tempering.init_state(jax.random.PRNGKey(0)[None], chains)
    schedule = tempering.Schedule(
        temperature=jnp.full((1, K), 1.0, jnp.float32),
        step_nm=jnp.full((1, K), 0.5, jnp.float32),
        bump_nm=jnp.full((1, K), 1.0, jnp.float32),
        guided_fraction=np.float32(0.0),
        bump_fraction=np.float32(1.0),
        max_leg_nm=np.float32(3 * problem.spacing),
    )
    return state, schedule, context, model


def test_the_bump_move_at_zero_temperature_never_raises_the_energy():
    problem = create_problem([0.0, 0.0], [100.0, 0.0], wave=[0.0, 1.5], speed=10.0, alpha=0.6, spacing=10.0)
    rng = np.random.default_rng(4)
    route = np.column_stack([np.linspace(0, 100, 11), np.r_[0.0, rng.normal(0, 4, 9), 0.0]])
    padded, count = pad_route(route, 16)
    land = type(empty_land())(*(jnp.asarray(np.asarray(a, np.float32)) for a in empty_land()))
    context = Context(
        jax.tree_util.tree_map(jnp.asarray, problem.cost_params()._replace(ship=None)),
        problem.kernel_arrays(jnp.float32),
        land,
    )
    model = problem.cost_model()
    chain = make_chain(jnp.asarray(padded, jnp.float32), jnp.int32(count), context, model, False)

    @jax.jit
    def walk(key, chain):
        def step(chain, key):
            new, accepted, proposed = bump_move(
                key, chain, jnp.float32(1e-30), jnp.float32(3.0), jnp.float32(1.0), context, model, False
            )
            return new, (new.energy - chain.energy, accepted, proposed)

        return jax.lax.scan(step, chain, jax.random.split(key, 200))

    final, (rise, accepted, proposed) = walk(jax.random.PRNGKey(1), chain)
    assert np.all(np.asarray(rise) <= 1e-6)
    assert int(np.asarray(proposed).sum()) == 200
    assert 0 < int(np.asarray(accepted).sum()) < 200  # it both improves and refuses
    assert float(final.energy) < float(chain.energy)
    # The ends never move.
    np.testing.assert_array_equal(np.asarray(final.points)[[0, count - 1]], padded[[0, count - 1]].astype(np.float32))


def test_the_bump_move_is_skipped_with_probability_zero():
    problem = create_problem([0.0, 0.0], [100.0, 0.0], wave=[0.0, 1.5], speed=10.0, alpha=0.6, spacing=10.0)
    route = np.column_stack([np.linspace(0, 100, 11), np.r_[0.0, np.full(9, 5.0), 0.0]])
    padded, count = pad_route(route, 16)
    land = type(empty_land())(*(jnp.asarray(np.asarray(a, np.float32)) for a in empty_land()))
    context = Context(
        jax.tree_util.tree_map(jnp.asarray, problem.cost_params()._replace(ship=None)),
        problem.kernel_arrays(jnp.float32),
        land,
    )
    chain = make_chain(jnp.asarray(padded, jnp.float32), jnp.int32(count), context, problem.cost_model(), False)
    new, accepted, proposed = bump_move(
        jax.random.PRNGKey(0),
        chain,
        jnp.float32(1e9),
        jnp.float32(3.0),
        jnp.float32(0.0),
        context,
        problem.cost_model(),
        False,
    )
    assert int(proposed) == 0 and int(accepted) == 0
    np.testing.assert_array_equal(np.asarray(new.points), np.asarray(chain.points))
