"""The parallel-tempering kernel: swaps, ladder adaptation, retracing, batch invariance."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from shiproute_jax.annealing import run_batch, tempering_config
from shiproute_jax.config import OptimiserConfig
from shiproute_jax.kernel import ladder, tempering
from shiproute_jax.kernel.ladder import adapt_ladder
from shiproute_jax.kernel.route import densify
from shiproute_jax.kernel.tempering import swap_group
from shiproute_jax.loading import create_problem

SMALL = OptimiserConfig(temperatures=4, replicas=1, rounds=3, steps_per_round=5, polish=False)


def _problem(**overrides):
    settings = dict(wave=[0.0, 1.2], speed=10.0, alpha=0.9, comfort_model="beam", spacing=10.0, optimiser=SMALL)
    settings.update(overrides)
    return create_problem([0.0, 0.0], [100.0, 0.0], **settings)


def _initial(problem):
    return [densify(np.array([problem.start, problem.end]), problem.spacing, problem.geometry_object)]


@pytest.mark.parametrize("parity", [0, 1])
def test_swap_is_a_permutation_and_only_touches_its_parity(parity):
    K = 6
    key = jax.random.PRNGKey(3)
    level = jnp.array([2, 0, 1, 5, 3, 4], jnp.int32)
    # Equal temperatures: every attempted swap has ratio 1 and is accepted.
    new_level, rejection, attempts = swap_group(key, jnp.arange(K, dtype=jnp.float32), level, jnp.ones(K), parity)
    assert sorted(np.asarray(new_level).tolist()) == list(range(K))
    np.testing.assert_array_equal(np.asarray(attempts), (np.arange(K - 1) % 2 == parity).astype(float))
    np.testing.assert_allclose(np.asarray(rejection), 0.0, atol=1e-7)
    moved = np.asarray(new_level) != np.asarray(level)
    for chain in np.flatnonzero(moved):
        old = int(level[chain])
        lower = old if old % 2 == parity else old - 1
        assert lower % 2 == parity and abs(int(new_level[chain]) - old) == 1


def test_swap_rejects_moving_a_much_worse_route_to_the_cold_end():
    energy = jnp.array([0.0, 100.0])  # chain 0 at level 0 (cold) is far better
    temperature = jnp.array([1e-3, 1.0])
    new_level, rejection, _ = swap_group(jax.random.PRNGKey(0), energy, jnp.array([0, 1]), temperature, 0)
    np.testing.assert_array_equal(np.asarray(new_level), [0, 1])
    assert float(rejection[0]) > 0.999


def test_adapt_ladder_equalises_rejection_and_keeps_endpoints():
    temperature = np.geomspace(1e-4, 1.0, 5)
    rejection = np.array([0.9, 0.1, 0.1, 0.1])
    new = adapt_ladder(temperature, rejection)
    assert new[0] == pytest.approx(temperature[0]) and new[-1] == pytest.approx(temperature[-1])
    assert np.all(np.diff(new) > 0)
    # The hard first gap is refined: the second level moves towards the first.
    assert new[1] < temperature[1]


def test_no_retrace_for_new_alpha_speed_departure_or_field_values():
    problem = _problem()
    run_batch(problem, _initial(problem), [0.9])
    jitted = (tempering.tempering_round, tempering.build_chains, tempering.init_state, tempering.replace_chains)
    before = [f._cache_size() for f in jitted]
    other = _problem(alpha=0.7, speed=12.0, wave=[0.3, 2.0])
    run_batch(other, _initial(other), [0.7], departures=[5.0])
    assert [f._cache_size() for f in jitted] == before


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_one_problem_alone_equals_the_same_problem_inside_a_batch():
    problem = _problem()
    initial = _initial(problem)
    alone = run_batch(problem, initial, [0.8], seed=7, problem_ids=[1])
    batch = run_batch(problem, initial, [0.6, 0.8], seed=7, problem_ids=[0, 1])
    np.testing.assert_allclose(alone.points[0], batch.points[1], rtol=0, atol=1e-5)
    assert float(alone.energies[0]) == pytest.approx(float(batch.energies[1]), rel=1e-6)


def test_same_seed_same_route_and_different_seed_differs():
    problem = _problem()
    initial = _initial(problem)
    first = run_batch(problem, initial, [0.9], seed=1)
    again = run_batch(problem, initial, [0.9], seed=1)
    other = run_batch(problem, initial, [0.9], seed=2)
    np.testing.assert_array_equal(first.points[0], again.points[0])
    assert not np.array_equal(first.points[0], other.points[0])


def test_annealing_improves_and_diagnostics_have_their_shapes():
    problem = _problem(optimiser=SMALL.replace(rounds=4))
    out = run_batch(problem, _initial(problem), [0.9])
    d = out.diagnostics
    assert d.best_energy.shape == (5, 1)
    assert np.all(np.diff(d.best_energy[:, 0]) <= 1e-6)  # best never gets worse
    assert d.best_energy[-1, 0] < d.best_energy[0, 0]
    refine = problem.optimiser.refine_rounds
    assert refine > 0 and d.refine_energy.shape == (refine + 1, 1)
    assert np.all(np.diff(d.refine_energy[:, 0]) <= 1e-6) and np.all(np.isfinite(d.refine_energy))
    assert d.acceptance.shape == (4 + refine, 4) and d.swap_acceptance.shape == (4 + refine, 3)
    assert np.all((d.swap_acceptance >= 0) & (d.swap_acceptance <= 1))
    assert d.proposals > 0 and d.exact_evaluations > 0


def test_single_move_mode_runs_and_improves():
    problem = _problem(optimiser=SMALL.replace(move="single", rounds=4))
    out = run_batch(problem, _initial(problem), [0.9])
    assert out.diagnostics.best_energy[-1, 0] < out.diagnostics.best_energy[0, 0]


def test_normal_from_uniform_is_standard_normal():
    from scipy import stats

    from shiproute_jax.kernel.acceptance import normal_from_uniform, uniform_draws

    u = uniform_draws(jax.random.PRNGKey(3), (20000,))
    assert float(u.min()) >= 0.0 and float(u.max()) < 1.0
    z = np.asarray(normal_from_uniform(u), np.float64)
    assert np.all(np.isfinite(z))
    # A wrong transform (a missing sqrt(2), a shifted or halved range) fails this at any seed.
    assert stats.kstest(z, "norm").pvalue > 1e-3
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1.0) < 0.03
    # Edge draws stay finite: u = 0 maps to the lowest float32 deviate, not -inf.
    assert np.isfinite(float(normal_from_uniform(jnp.float32(0.0))))


@pytest.mark.parametrize("delta_over_t", [0.0, 0.5, 2.0])
def test_metropolis_accepts_with_probability_exp_minus_delta_over_t(delta_over_t):
    from shiproute_jax.kernel.acceptance import metropolis, uniform_draws

    n, temperature = 40000, 0.7
    u = uniform_draws(jax.random.PRNGKey(11), (n,))
    accepted = np.asarray(metropolis(u, jnp.full((n,), delta_over_t * temperature), temperature))
    expected = min(1.0, np.exp(-delta_over_t))
    assert abs(accepted.mean() - expected) < 4 * np.sqrt(expected * (1 - expected) / n) + 1e-9
    # A non-finite change is never accepted, an improvement always is.
    assert not bool(metropolis(jnp.float32(0.0), jnp.float32(np.inf), temperature))
    assert not bool(metropolis(jnp.float32(0.5), jnp.float32(np.nan), temperature))
    assert bool(metropolis(jnp.float32(0.999), jnp.float32(-1e-6), temperature))


def test_converged_needs_a_stall_within_float32_resolution_and_agreeing_replicas():
    tol = ladder.CONVERGED_TOLERANCE
    assert 1e-6 < tol < 1e-5  # 64 float32 ulps
    history = [np.array([2.0, 2.0, 2.0, np.inf])] + [np.array([1.0, 1.0, 1.0 - 0.1 * r, np.inf]) for r in range(1, 6)]
    history[-1] = np.array([1.0 - 0.5 * tol, 1.0, 0.5, np.inf])  # problem 0 gains less than the tolerance
    replicas = np.array([[1.0, 1.0], [1.0, 1.0 + 10 * tol], [0.5, 0.5], [np.inf, np.inf]])
    done = ladder.converged(history, replicas, patience=2, min_rounds=3)
    # 0: stalled, replicas agree; 1: replicas disagree; 2: still falling; 3: no finite best yet.
    assert done.tolist() == [True, False, False, False]
    assert not ladder.converged(history[:3], replicas, patience=2, min_rounds=3).any()  # too early
    assert not ladder.converged(history, replicas, patience=0, min_rounds=3).any()  # patience 0: never


def test_a_frozen_problem_stands_still_and_draws_no_work():
    from shiproute_jax.annealing import round_schedule
    from shiproute_jax.batch import build_batch, runtime_for, start_state, stream_keys

    problem = _problem()
    batch = build_batch(problem, _initial(problem), [0.7, 0.9])
    runtime = runtime_for(problem, batch)
    state, context, scale, _ = start_state(problem, batch, runtime, stream_keys(0, batch.ids, 1, 0))
    levels = ladder.init_ladder(scale, runtime.levels, 1e-5, 3e-2, runtime.spacing)
    schedule = round_schedule(runtime, levels, SMALL, 30.0, 0.0, np.array([True, False]))
    after, stats = tempering.tempering_round(state, schedule, context, tempering_config(SMALL), runtime.model, False)
    np.testing.assert_array_equal(np.asarray(after.chains.points[1]), np.asarray(state.chains.points[1]))
    np.testing.assert_array_equal(np.asarray(after.level[1]), np.asarray(state.level[1]))
    assert not np.array_equal(np.asarray(after.chains.points[0]), np.asarray(state.chains.points[0]))
    moved = np.asarray(stats.move_proposed)
    assert moved[1].sum() == 0 and moved[0].sum() > 0 and float(stats.proposals) == moved[0].sum()


@pytest.mark.slow  # whole solves or studies: tens of seconds each on two cores
def test_per_problem_budgets_save_work_and_do_not_depend_on_the_batch():
    config = SMALL.replace(rounds=12, steps_per_round=10, patience=5)
    problem = _problem(optimiser=config)
    initial = _initial(problem)
    full = run_batch(problem, initial, [0.6, 0.9], seed=3, problem_ids=[0, 1])
    budget = run_batch(problem, initial, [0.6, 0.9], seed=3, problem_ids=[0, 1], budgets=True)
    alone = run_batch(problem, initial, [0.9], seed=3, problem_ids=[1], budgets=True)
    assert (full.converged_round == -1).all() and (budget.converged_round > 0).any()
    assert budget.problem_proposals.sum() < full.problem_proposals.sum()
    frozen = budget.converged_round > 0
    assert (budget.problem_proposals[frozen] < full.problem_proposals[frozen]).all()
    np.testing.assert_allclose(np.asarray(budget.energies), np.asarray(full.energies), rtol=1e-3)
    # A problem's budget is its own: alone it converges at the same round, to the same route.
    assert alone.converged_round[0] == budget.converged_round[1]
    np.testing.assert_allclose(alone.points[0], budget.points[1], rtol=0, atol=1e-4)
