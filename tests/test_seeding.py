"""Initial routes: seeds too long for the capacity, and the lattice search when comfort outweighs time."""

import numpy as np
import pytest
import xarray as xr
from shapely.geometry import box

from shiproute_jax import OptimiserConfig, create_problem, seeding
from shiproute_jax.problem_checks import COARSEST_SEED_SPACING, routes_within_capacity, seed_spacing, waypoints_of


def _zigzag(legs: int, leg_nm: float) -> np.ndarray:
    """``legs`` legs of ``leg_nm`` each, alternating 30 deg either side of east."""
    steps = leg_nm * np.array([[np.cos(np.radians(a)), np.sin(np.radians(a))] for a in (30.0, -30.0)])
    return np.vstack([[0.0, 0.0], np.cumsum([steps[i % 2] for i in range(legs)], axis=0)])


def test_a_seed_too_long_for_the_capacity_at_the_spacing_is_split_more_coarsely():
    problem = create_problem((0.0, 0.0), (200.0, 0.0), wave=(0.0, 1.0), spacing=5.0, capacity=48)
    line = _zigzag(40, 5.5)  # 40 legs just over the spacing: 81 waypoints at 5 nm, 41 at 5.5 or more
    assert waypoints_of(problem, line)[0] == 81
    spacing = seed_spacing(problem, line)
    assert 5.5 <= spacing <= COARSEST_SEED_SPACING * 5.0 < 2.0 * 5.0  # below the kernel's split limit 2 L_d
    dense = seeding.densify_polyline(problem, line)
    legs = np.hypot(*np.diff(dense, axis=0).T)
    assert dense.shape[0] == 41 <= problem.capacity and legs.max() <= spacing + 1e-9
    np.testing.assert_allclose(dense[[0, -1]], line[[0, -1]])
    assert routes_within_capacity(problem, [line]) == [0]


def test_a_seed_that_fits_at_no_allowed_spacing_is_still_dropped():
    problem = create_problem((0.0, 0.0), (200.0, 0.0), wave=(0.0, 1.0), spacing=5.0, capacity=48)
    line = _zigzag(60, 4.0)  # 61 vertices: more than 48 whatever the spacing
    assert seed_spacing(problem, line) is None
    assert routes_within_capacity(problem, [line, _zigzag(40, 5.5)]) == [1]
    fine = _zigzag(40, 4.0)  # fits at the spacing itself: split exactly as before
    assert seed_spacing(problem, fine) == 5.0


def test_the_search_weighs_time_more_in_steps_and_ends_at_time_alone():
    assert seeding.search_alphas(0.2) == pytest.approx([0.2, 0.6, 0.8, 1.0])
    assert seeding.search_alphas(1.0) == [1.0]


def _short_forecast_problem(alpha: float, horizon_hours: float):
    """Heavy beam seas within 45 nm of the track, calm beyond; an island on it; a forecast of ``horizon_hours``."""
    x, y = np.arange(-10.0, 111.0, 2.0), np.arange(-70.0, 71.0, 2.0)
    hs = np.where(np.abs(y)[:, None] < 45.0, 3.0, 0.1) * np.ones_like(x)[None, :]
    hs = np.stack([hs, hs])
    times = np.datetime64("2026-01-01T00:00") + np.array([0, int(horizon_hours * 60)], "timedelta64[m]")
    ds = xr.Dataset(
        {"wave_u": (("time", "y", "x"), np.zeros_like(hs)), "wave_v": (("time", "y", "x"), hs)},
        coords={"time": times, "x": x, "y": y},
    )
    return create_problem(
        [0, 0], [100, 0], field=ds, speed=10, alpha=alpha, spacing=5.0, departure="2026-01-01T00:00",
        obstacles=[box(45, -10, 55, 10)], optimiser=OptimiserConfig(corridors=2),
    )  # fmt: skip


def test_corridors_are_found_when_the_cheapest_labels_arrive_too_late_to_go_on(monkeypatch):
    # At alpha 0.05 the calm water 45 nm off the track is far cheaper, but a
    # detour there takes 14 h or more and the forecast ends at 16 h: the
    # search's cheapest labels near the end arrive too late to sail on.
    problem = _short_forecast_problem(0.05, 16.0)
    seeds = seeding.corridor_seeds(problem, 2)
    assert seeds and all(seed.origin == "corridor" for seed in seeds)
    for seed in seeds:
        np.testing.assert_allclose(seed.polyline[[0, -1]], [[0.0, 0.0], [100.0, 0.0]])
    monkeypatch.setattr(seeding, "search_alphas", lambda alpha: [alpha])
    assert seeding.corridor_seeds(problem, 2) == []  # the problem's own weight alone finds none


def _polylines(seeds):
    return [seed.polyline for seed in seeds]


def test_a_study_seeds_each_problem_with_the_corridors_it_would_get_alone():
    problem = _short_forecast_problem(0.5, 130.0)
    pairs = [(0.05, 0.0), (0.5, 0.0), (1.0, 10.0)]
    seeded = seeding.study_initial_routes(problem, pairs)
    families = seeding.family_seeds(problem, problem.optimiser.bypass_families)
    assert families and len({len(routes) for routes in seeded}) == 1  # one batch shape
    for (alpha, departure), routes in zip(pairs, seeded):
        alone = seeding.initial_routes(problem.replace(alpha=alpha, departure_offset_hours=departure))
        assert [seed.name for seed in routes] == [seed.name for seed in alone]
        for mine, own in zip(_polylines(routes), _polylines(alone)):
            np.testing.assert_array_equal(mine, own)
    corridors = [[s.polyline for s in routes if s.origin == "corridor"] for routes in seeded]
    assert any(not np.array_equal(a, b) for a, b in zip(corridors[0], corridors[1]))  # the weight matters here


def test_a_study_problem_with_fewer_corridors_repeats_its_own_or_the_families(monkeypatch):
    # A 16 h forecast: at alpha 0.05 with its own weight alone the search finds
    # no corridor (the cheapest labels arrive too late), at 1 (time alone) it does.
    problem = _short_forecast_problem(0.5, 16.0)
    monkeypatch.setattr(seeding, "search_alphas", lambda alpha: [alpha])
    none, some = seeding.study_initial_routes(problem, [(0.05, 0.0), (1.0, 0.0)])
    families = seeding.family_seeds(problem, problem.optimiser.bypass_families)
    found = [seed for seed in some if seed.origin == "corridor"]
    assert found and len(none) == len(some) == len(found) + len(families)
    assert [seed.origin for seed in none] == ["family"] * len(none)  # no corridor: the families stand in
    for stand_in, family in zip(none, families * len(none)):
        np.testing.assert_array_equal(stand_in.polyline, family.polyline)
