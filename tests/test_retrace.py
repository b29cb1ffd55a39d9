"""Retrace guard on every jitted entry point of the package (the equivalent of ``chex.assert_max_traces``).

Every number that may change between runs (alpha, speed, Zw, departure,
field values, the land weight, temperatures, seeds) is an array argument, so
a second run with new values but the same shapes must reuse every compiled
program: ``f._cache_size()`` of each jitted function must not grow.

The guard also lists the package's jitted functions itself, so a new ``jit``
added without a guard here makes :func:`test_every_jitted_entry_point_is_guarded`
fail.
"""

import importlib
import pkgutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from shapely.geometry import box

import shiproute_jax
from shiproute_jax import annealing, batch, evaluation, exact_polish, seeding, speed_polish
from shiproute_jax.config import OptimiserConfig
from shiproute_jax.geography import corridors
from shiproute_jax.kernel import lattice_search, polish, tempering
from shiproute_jax.kernel.land import empty_land
from shiproute_jax.kernel.moves import Context
from shiproute_jax.kernel.route import densify, pad_route

# rounds=5: the waypoint rule re-adapts the chains after round 4 (replace_chains).
from shiproute_jax.loading import create_problem

# rounds=5: the waypoint rule re-adapts the chains after round 4 (replace_chains).
SMALL = OptimiserConfig(
    temperatures=4, rounds=5, steps_per_round=3, refine_rounds=1, polish=True, polish_steps=3, patience=0
)

GUARDED = {
    "shiproute_jax.kernel.tempering.tempering_round": tempering.tempering_round,
    "shiproute_jax.kernel.tempering.build_chains": tempering.build_chains,
    "shiproute_jax.kernel.tempering.init_state": tempering.init_state,
    "shiproute_jax.kernel.tempering.replace_chains": tempering.replace_chains,
    "shiproute_jax.kernel.polish.polish_routes": polish.polish_routes,
    "shiproute_jax.kernel.lattice_search.edge_geometry": lattice_search.edge_geometry,
    "shiproute_jax.kernel.lattice_search.lattice_search": lattice_search.lattice_search,
    "shiproute_jax.geography.corridors._edge_reach": corridors._edge_reach,
    "shiproute_jax.exact_polish._value_and_gradient": exact_polish._value_and_gradient,
    "shiproute_jax.exact_polish._shift_deltas": exact_polish._shift_deltas,
    "shiproute_jax.evaluation._evaluate64": evaluation._evaluate64,
    "shiproute_jax.annealing._split_routes": annealing._split_routes,
    "shiproute_jax.batch._group_keys": batch._group_keys,
    "shiproute_jax.speed_polish._parts": speed_polish._parts,
    "shiproute_jax.speed_polish._values": speed_polish._values,
}

# Two settings of every dynamic number; shapes (waypoints, levels, grid) are the same.
RUNS = (
    dict(alpha=0.8, speed=10.0, wave=[0.0, 1.0], Zw=None, departure=0.0, seed=0, arrival=6.0, energy=1.0),
    dict(alpha=0.55, speed=13.0, wave=[0.4, 2.1], Zw=[[1.0, 0.2], [0.0, 0.7]], departure=6.0, seed=9, arrival=5.0,
         energy=2.5),
)  # fmt: skip


def _jitted_functions():
    """Every module-level jitted function of the package, by dotted name (a re-export counts once)."""
    found = {}  # id -> (dotted name, defined in that module)
    for info in pkgutil.walk_packages(shiproute_jax.__path__, "shiproute_jax."):
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if not (hasattr(value, "_cache_size") and hasattr(value, "lower")):
                continue
            home = getattr(value, "__module__", None) == info.name
            if id(value) not in found or (home and not found[id(value)][1]):
                found[id(value)] = (f"{info.name}.{name}", home)
    return {name for name, _ in found.values()}


def _problems(run):
    """The open-sea and the island problem of one run: its numbers, the same shapes."""
    common = dict(
        wave=run["wave"],
        speed=run["speed"],
        alpha=run["alpha"],
        comfort_model="beam",
        Zw=run["Zw"],
        spacing=6.0,
        optimiser=SMALL,
    )
    open_sea = create_problem([0.0, 0.0], [60.0, 0.0], **common)
    island = create_problem([0.0, 0.0], [60.0, 0.0], obstacles=[box(25.0, -4.0, 35.0, 4.0)], **common)
    del common["alpha"]
    voyage = create_problem(
        [0.0, 0.0],
        [60.0, 0.0],
        ship={"power": "swopp3", "speed_range": [8.0, 16.0]},
        objective={"time": 0.1, "energy": run["energy"]},
        arrival=run["arrival"],
        limits={"max_wave_height": 5.0},
        **common,
    )
    return open_sea, island, voyage


def _exercise(run):
    """Call every guarded entry point once with this run's numbers."""
    open_sea, island, voyage = _problems(run)
    initial = [densify(np.array([open_sea.start, open_sea.end]), open_sea.spacing, open_sea.geometry_object)]
    # Tempering (both phases), the split of final routes, the group keys and the kernel polish.
    annealing.run_batch(open_sea, initial, [run["alpha"]], departures=[run["departure"]], seed=run["seed"])
    # The same with free speeds, power, a deadline and a limit; the speeds' float64 polish.
    annealing.run_batch(voyage, initial, [None], departures=[run["departure"]], seed=run["seed"])
    speed_polish.polish_speeds(voyage, initial[0], np.full(len(initial[0]) - 1, run["speed"]))
    # The lattice corridor search (lattice build, edge pieces, Dijkstra).
    (corridor,) = seeding.corridor_seeds(island, 1)
    # The finish against the exact coast and the float64 evaluation.
    bent = np.array([[0.0, 0.0], [15.0, 8.0], [30.0, 7.0], [45.0, 8.0], [60.0, 0.0]])
    exact_polish.tighten(island, bent, lbfgs_iterations=2, pattern_passes=2, rounds=1)
    evaluation.evaluate_exact(island, corridor.polyline)


@pytest.fixture(scope="module")
def cache_sizes():
    _exercise(RUNS[0])
    before = {name: f._cache_size() for name, f in GUARDED.items()}
    _exercise(RUNS[1])
    after = {name: f._cache_size() for name, f in GUARDED.items()}
    return before, after


def test_every_jitted_entry_point_is_guarded():
    missing = sorted(_jitted_functions() - set(GUARDED))
    assert not missing, f"jitted functions without a retrace guard in tests/test_retrace.py: {missing}"


@pytest.mark.slow  # two passes over every entry point: about 30-50 s of compiling on two cores
@pytest.mark.parametrize("name", sorted(GUARDED))
def test_no_retrace_for_new_values_of_the_same_shapes(cache_sizes, name):
    before, after = cache_sizes
    assert before[name] >= 1, f"{name} was never called: the guard would prove nothing"
    assert after[name] == before[name], (
        f"{name} compiled again for new values: {before[name]} -> {after[name]} programs"
    )


def test_a_new_shape_does_compile_so_the_guard_can_fail():
    """The guard's premise: ``_cache_size`` does count a genuinely new program."""
    problem = _problems(RUNS[0])[0]
    route, count = pad_route(np.array([[0.0, 0.0], [30.0, 2.0], [60.0, 0.0]]), 7)  # a capacity no other test uses
    model = problem.cost_model(exact=True)
    size = evaluation._evaluate64._cache_size()
    with jax.enable_x64(True):
        params = jax.tree_util.tree_map(jnp.asarray, problem.cost_params(dtype=np.float64))
        evaluation._evaluate64(jnp.asarray(route), jnp.int64(count), params, problem.kernel_arrays(jnp.float64), model)
    assert evaluation._evaluate64._cache_size() == size + 1


@pytest.mark.slow  # its own compile of the round: about 25 s on two cores
def test_new_temperatures_and_step_sizes_do_not_recompile_the_round():
    """The schedule is an array argument: a cooled ladder reuses the compiled round."""
    problem = _problems(RUNS[0])[0]
    route, count = pad_route(
        densify(np.array([problem.start, problem.end]), problem.spacing, problem.geometry_object), 16
    )
    params = jax.tree_util.tree_map(
        lambda a: jnp.asarray(a)[None], problem.cost_params()._replace(land_weight=np.float32(0.0))
    )
    land = type(empty_land())(*(jnp.asarray(np.asarray(a, np.float32)) for a in empty_land()))
    context = Context(params, problem.kernel_arrays(jnp.float32), land)
    model = problem.cost_model()
    points = jnp.broadcast_to(jnp.asarray(route, jnp.float32), (1, 4, 16, 2))
    chains = tempering.build_chains(
        points, jnp.full((1, 4), count, jnp.int32), np.float32(problem.spacing), context, model, False
    )
    state = tempering.init_state(jax.random.PRNGKey(0)[None], chains)
    config = annealing.tempering_config(SMALL)

    def schedule(t, step):
        return tempering.Schedule(
            temperature=jnp.full((1, 4), t, jnp.float32),
            step_nm=jnp.full((1, 4), step, jnp.float32),
            bump_nm=jnp.full((1, 4), 2 * step, jnp.float32),
            guided_fraction=np.float32(0.3),
            bump_fraction=np.float32(1.0),
            max_leg_nm=np.float32(3 * problem.spacing),
        )

    state, _ = tempering.tempering_round(state, schedule(1e-2, 0.5), context, config, model, False)
    size = tempering.tempering_round._cache_size()
    for t, step in ((1e-4, 0.1), (3.0, 2.0)):
        state, _ = tempering.tempering_round(state, schedule(t, step), context, config, model, False)
    assert tempering.tempering_round._cache_size() == size
