"""The kernel's L-BFGS polish (kernel/polish.py): it lowers the cost, keeps the ends, never worsens."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from shapely.geometry import box

from shiproute_jax.kernel.land import empty_land
from shiproute_jax.kernel.moves import Context
from shiproute_jax.kernel.polish import normal_angles, polish_routes
from shiproute_jax.kernel.route import pad_route
from shiproute_jax.loading import create_problem

CAPACITY = 32


def _bent_route(height):
    """A route from (0, 0) to (100, 0) bent into a tent of the given height (11 waypoints)."""
    x = np.linspace(0.0, 100.0, 11)
    y = height * (1.0 - np.abs(x - 50.0) / 50.0)
    return np.column_stack([x, y])


def _polish(problem, routes, steps=30, land=None, has_land=False):
    padded = [pad_route(r, CAPACITY) for r in routes]
    points = jnp.asarray(np.stack([p for p, _ in padded]), jnp.float32)
    counts = jnp.asarray([c for _, c in padded], jnp.int32)
    params = problem.cost_params()
    batch = jax.tree_util.tree_map(
        lambda a: jnp.broadcast_to(jnp.asarray(a), (len(routes),) + np.shape(a)), params._replace(ship=None)
    )
    if has_land:
        batch = batch._replace(land_weight=jnp.full((len(routes),), 5.0, jnp.float32))
    land = empty_land() if land is None else land
    land = type(land)(*(jnp.asarray(np.asarray(a, np.float32)) for a in land))
    context = Context(batch, problem.kernel_arrays(jnp.float32), land)
    speeds = jnp.full(points.shape[:2], problem.speed, jnp.float32)
    model = problem.cost_model()
    polished, chains = polish_routes(points, counts, speeds, context, model, has_land, steps, np.float32(20.0))
    return np.asarray(polished), chains, counts


def _start_energy(problem, routes):
    from shiproute_jax.evaluation import evaluate_exact

    return [evaluate_exact(problem, r).S for r in routes]


@pytest.fixture(scope="module")
def calm_problem():
    # alpha = 1: the cost is time alone, so the straight line is optimal.
    return create_problem([0.0, 0.0], [100.0, 0.0], wave=[0.0, 0.0], speed=10.0, alpha=1.0, spacing=10.0)


def test_polish_lowers_the_cost_and_keeps_the_endpoints(calm_problem):
    routes = [_bent_route(20.0), _bent_route(-8.0)]
    polished, chains, counts = _polish(calm_problem, routes)
    before = _start_energy(calm_problem, routes)
    after = np.asarray(chains.evaluation.S)
    for i, route in enumerate(routes):
        assert after[i] < before[i] - 1e-3
        n = int(counts[i])
        np.testing.assert_array_equal(polished[i, 0], route[0].astype(np.float32))
        np.testing.assert_array_equal(polished[i, n - 1], route[-1].astype(np.float32))
    # The tent (20 nm high: 10.77 h) is pulled most of the way to the straight 10 h.
    assert after[0] < 10.3


def test_polish_never_worsens_an_optimal_route(calm_problem):
    straight = np.column_stack([np.linspace(0, 100, 11), np.zeros(11)])
    polished, chains, _ = _polish(calm_problem, [straight])
    assert float(chains.evaluation.S[0]) <= 10.0 + 1e-4
    np.testing.assert_allclose(polished[0, :11], straight, atol=1e-3)


def test_normal_angles_are_perpendicular_to_the_chord(calm_problem):
    route, count = pad_route(_bent_route(10.0), CAPACITY)
    phi = np.asarray(normal_angles(jnp.asarray(route), count, calm_problem.geometry_object))
    chord = route[2:count] - route[: count - 2]
    normal = np.column_stack([np.cos(phi[1 : count - 1]), np.sin(phi[1 : count - 1])])
    np.testing.assert_allclose(np.sum(chord * normal, axis=1), 0.0, atol=1e-4)


def test_polish_does_not_pull_a_route_onto_land():
    """With an island on the straight line, the polished detour stays provably clear."""
    from shiproute_jax.geography.exact import obstacle_index

    island = box(45.0, -6.0, 55.0, 6.0)
    problem = create_problem(
        [0.0, 0.0], [100.0, 0.0], wave=[0.0, 0.0], speed=10.0, alpha=1.0, spacing=10.0, obstacles=[island]
    )
    detour = _bent_route(15.0)
    assert not obstacle_index(problem.obstacles).blocked_legs(detour)
    polished, chains, counts = _polish(problem, [detour], land=problem.land, has_land=True)
    route = polished[0, : int(counts[0])].astype(np.float64)
    assert float(chains.evaluation.S[0]) < _start_energy(problem, [detour])[0]
    assert not obstacle_index(problem.obstacles).blocked_legs(route)
