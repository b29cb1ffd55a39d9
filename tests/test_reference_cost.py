"""Hand-computed checks of the independent NumPy reference cost
(benchmarks/baselines/reference_cost.py, written from SPEC sections 1-4) and
smoke tests of the baseline optimisers built on it."""

import math
import os
import sys

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO_ROOT)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from benchmarks.baselines import BASELINES, get_baseline  # noqa: E402
from benchmarks.baselines.paper_sa import adapt_waypoints  # noqa: E402
from benchmarks.baselines.reference_cost import (  # noqa: E402
    EARTH_RADIUS_NM,
    ReferenceProblem,
    closed_form_beam,
    haversine_nm,
    initial_bearing_tangent,
    route_cost,
    route_cost_loop,
    sample_field,
    sample_field_many,
    straight_route,
    uniform_problem,
    wave_vector_from_vhm0,
    z_vectors,
)


def _grid_problem(
    f,
    *,
    geometry="plane",
    x=None,
    y=None,
    hours=(0.0,),
    model="linear",
    alpha=0.5,
    speed=10.0,
    Zw=None,
    Zv=None,
    offset=0.0,
    start=(0, 0),
    end=(100, 0),
    channels=4,
    samples_per_leg=4,
):
    """Problem whose channel c at (t, y, x) is f(c, x, y, t)."""
    x = np.asarray(x if x is not None else [-20.0, 30.0, 55.0, 120.0])
    y = np.asarray(y if y is not None else [-60.0, -5.0, 10.0, 60.0])
    hours = np.asarray(hours, float)
    T, Y, X = np.meshgrid(hours, y, x, indexing="ij")
    vals = np.stack([f(c, X, Y, T) for c in range(channels)], axis=-1)
    return ReferenceProblem(
        geometry=geometry,
        start=np.array(start, float),
        end=np.array(end, float),
        speed=speed,
        alpha=alpha,
        model=model,
        Zw=np.eye(2) if Zw is None else np.asarray(Zw, float),
        Zv=np.zeros((2, 2)) if Zv is None else np.asarray(Zv, float),
        x=x,
        y=y,
        hours=hours,
        values=vals,
        departure_offset_hours=offset,
        samples_per_leg=samples_per_leg,
    )


def _eastward(**changes):
    """``uniform_problem`` of a voyage from (0, 0) to (100, 0) at 10 kn, alpha 0.5, unless ``changes`` say otherwise."""
    return uniform_problem(**{"start": [0, 0], "end": [100, 0], "speed": 10, "alpha": 0.5, **changes})


# The baselines' small voyage: 20 nm in beam waves of |z| = 2.
TINY = dict(end=[20, 0], model="beam", wave=(0.0, 2.0), extent=(-15, 35, -30, 30))


# ---------------------------------------------------------------- route basics
def test_plane_straight_line_time():
    pb = _eastward(alpha=1.0, model="beam", wave=(0, 2))
    r = straight_route(pb, 4)
    res = route_cost(pb, r)
    assert res["T"] == pytest.approx(10.0, abs=1e-12)
    assert res["length_nm"] == pytest.approx(100.0, abs=1e-12)
    assert res["S"] == pytest.approx(10.0, abs=1e-12)  # alpha = 1: time only
    np.testing.assert_allclose(res["eta_hours"], [0, 2, 4, 6, 8, 10], atol=1e-12)
    np.testing.assert_allclose(res["leg_length"], [20] * 5, atol=1e-12)
    assert res["feasible"]
    # beam comfort of the straight line in a perpendicular field: |z|^2 L
    assert res["C"] == pytest.approx(4.0 * 100.0, rel=1e-12)
    # a 3-4-5 triangle detour
    res2 = route_cost(pb, np.array([[0, 0], [30, 40], [100, 0]]))
    assert res2["length_nm"] == pytest.approx(50 + math.hypot(70, 40), rel=1e-12)


def test_leg_cost_sums_to_S():
    pb = _eastward(speed=12, alpha=0.3, model="beam", wave=(1.0, 2.0), wind=(3.0, -1.0), Zv=[[0.1, 0.0], [0.02, 0.05]])
    r = np.array([[0, 0], [20, 10], [50, -15], [80, 5], [100, 0]], float)
    res = route_cost(pb, r)
    assert np.sum(res["leg_cost"]) == pytest.approx(res["S"], rel=1e-12)
    assert res["S"] == pytest.approx(0.3 * res["T"] + 0.7 * res["C"], rel=1e-12)


# ---------------------------------------------------------------- beam closed form
def test_beam_zigzag_reaches_closed_form():
    L, u, alpha, zn = 100.0, 10.0, 0.5, 2.0
    c_star, S_star = closed_form_beam(L, alpha, u, zn)
    assert c_star == pytest.approx(math.sqrt(alpha / (u * (1 - alpha) * zn**2)), rel=1e-15)
    assert S_star == pytest.approx(2 * L * math.sqrt(alpha * (1 - alpha) * zn**2 / u), rel=1e-15)
    pb = uniform_problem(
        start=[0, 0], end=[L, 0], speed=u, alpha=alpha, model="beam", wave=(0.0, zn), extent=(-10, 110, -400, 400)
    )
    for m in (2, 4, 10):
        dx = L / m
        dy = dx * math.sqrt(1 - c_star**2) / c_star
        xs = np.linspace(0, L, m + 1)
        ys = np.array([0.0 if i % 2 == 0 else dy for i in range(m + 1)])  # m even
        res = route_cost(pb, np.stack([xs, ys], axis=1))
        assert res["feasible"]
        assert res["S"] == pytest.approx(S_star, rel=1e-9, abs=1e-9)
    # the straight line is worse, and an off-angle zigzag too
    assert route_cost(pb, straight_route(pb, 3))["S"] > S_star
    res_off = route_cost(pb, np.array([[0, 0], [50, 200.0], [100, 0]]))
    assert res_off["feasible"]
    assert res_off["S"] > S_star


def test_closed_form_beam_straight_regime():
    # c* >= 1: straight line optimal; S = its time + beam comfort
    c, S = closed_form_beam(100.0, 0.9, 10.0, 0.5)
    assert c == 1.0
    assert S == pytest.approx(0.9 * 10.0 + 0.1 * 0.25 * 100.0, rel=1e-15)
    c, S = closed_form_beam(100.0, 0.5, 10.0, 0.0)  # no waves: alpha L / u
    assert c == 1.0 and S == pytest.approx(5.0)
    c, S = closed_form_beam(100.0, 1.0, 10.0, 3.0)  # alpha = 1: time only
    assert c == 1.0 and S == pytest.approx(10.0)


# ---------------------------------------------------------------- linear model
def test_linear_uniform_path_independence():
    rng = np.random.default_rng(1)
    Zw = np.array([[0.7, 0.4], [-0.2, 1.3]])
    Zv = np.array([[0.05, -0.03], [0.01, 0.08]])
    w, v = np.array([1.5, -0.8]), np.array([6.0, 4.0])
    z = Zw.T @ w + Zv.T @ v
    pb = _eastward(
        end=[100, 30], alpha=0.4, model="linear", wave=w, wind=v, Zw=Zw, Zv=Zv, extent=(-300, 400, -300, 300)
    )
    for _ in range(20):
        n = int(rng.integers(0, 12))
        inner = rng.uniform([-200, -200], [300, 200], size=(n, 2))
        r = np.vstack([[0, 0], inner, [100, 30]])
        res = route_cost(pb, r)
        assert res["C"] == pytest.approx(float(z @ np.array([100.0, 30.0])), rel=1e-10, abs=1e-10)


def test_transposes_nonsymmetric_Zw_and_vhm0():
    # VMDR = 0: waves come from the north, go south: w = Hs * (0, -1)
    np.testing.assert_allclose(wave_vector_from_vhm0(2.0, 0.0), [0.0, -2.0], atol=1e-15)
    np.testing.assert_allclose(wave_vector_from_vhm0(3.0, 90.0), [-3.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(wave_vector_from_vhm0(1.0, 225.0), [math.sqrt(0.5), math.sqrt(0.5)], atol=1e-15)
    w = wave_vector_from_vhm0(2.0, 0.0)  # (0, -2)
    Zw = np.array([[0.0, 0.0], [1.0, 0.0]])  # z_i = sum_j Zw[j, i] w_j -> z = (w_1, 0)
    pb = _eastward(alpha=0.0, model="linear", wave=w, Zw=Zw)
    np.testing.assert_allclose(z_vectors(pb, np.array([0.0, -2.0, 0.0, 0.0])), [-2.0, 0.0])
    res = route_cost(pb, straight_route(pb, 3))
    assert res["C"] == pytest.approx(-200.0, rel=1e-12)  # z . (end - start) = -2 * 100
    # the (wrong) untransposed product Zw @ w = (0, 0) would give C = 0
    assert not np.allclose(Zw @ w, Zw.T @ w)
    # wind tensor, transposed the same way: z = Zv^T v
    Zv = np.array([[0.0, 0.5], [0.0, 0.0]])  # z = (0, 0.5 v_0)
    pb2 = uniform_problem(
        start=[0, 0], end=[0, 100], speed=10, alpha=0.0, model="linear", wave=(0, 0), wind=(4.0, 0.0), Zv=Zv
    )
    assert route_cost(pb2, straight_route(pb2, 2))["C"] == pytest.approx(200.0, rel=1e-12)


# ---------------------------------------------------------------- sampling
def _multilinear(c, X, Y, T):
    return (1.0 + c) + 0.3 * X - 0.7 * Y + 0.01 * X * Y + (0.5 - 0.2 * c) * T + 0.002 * X * T - 0.001 * X * Y * T


def test_sampling_exact_on_multilinear_functions():
    pb = _grid_problem(_multilinear, hours=(0.0, 1.5, 4.0, 10.0))
    rng = np.random.default_rng(3)
    pts = rng.uniform([-20, -60], [120, 60], size=(50, 2))
    ts = rng.uniform(0, 10, size=50)
    many, inside = sample_field_many(pb, pts, ts)
    assert inside.all()
    for p, t, row in zip(pts, ts, many):
        val, ok = sample_field(pb, p, t)
        assert ok
        expect = np.array([_multilinear(c, p[0], p[1], t) for c in range(4)])
        np.testing.assert_allclose(val, expect, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(row, expect, rtol=1e-12, atol=1e-12)
    # grid nodes and the extreme corners are inside and exact
    val, ok = sample_field(pb, (120.0, 60.0), 10.0)
    assert ok
    np.testing.assert_allclose(val, [_multilinear(c, 120.0, 60.0, 10.0) for c in range(4)])


def test_time_dependent_arrival_sampling():
    # wave_east(t) = t, on the field's own time axis; departure offset 1 h
    def f(c, X, Y, T):
        return T if c == 0 else 0.0 * T

    pb = _grid_problem(f, hours=(0.0, 10.0), model="linear", alpha=0.0, offset=1.0, samples_per_leg=1)
    r = np.array([[0, 0], [25, 0], [50, 0], [75, 0], [100, 0]], float)
    res = route_cost(pb, r)
    # Q = 1 (the paper's rule): samples at T_k + 1 = 1, 3.5, 6, 8.5 h; C = sum z_k,east * 25
    assert res["C"] == pytest.approx(25 * (1 + 3.5 + 6 + 8.5), rel=1e-12)
    assert res["feasible"]
    np.testing.assert_allclose(res["eta_hours"], [0, 2.5, 5, 7.5, 10])
    assert route_cost_loop(pb, r)["C"] == pytest.approx(res["C"], rel=1e-12)
    # slower ship: the last sample falls after the field's last step -> infeasible
    pb.speed = 5.0
    assert not route_cost(pb, r)["feasible"]
    # sampling before the first step is outside too
    pb.speed, pb.departure_offset_hours = 10.0, -0.5
    assert not route_cost(pb, r)["feasible"]


def test_steady_field_any_time_is_inside():
    pb = _grid_problem(_multilinear, hours=(0.0,), offset=1e6)
    assert route_cost(pb, straight_route(pb, 5))["feasible"]


# ---------------------------------------------------------------- sphere
def test_sphere_haversine_and_bearing():
    assert haversine_nm([0, 0], [0, 1]) == pytest.approx(60.0405, abs=5e-5)
    assert haversine_nm([10, 45], [10, 46]) == pytest.approx(EARTH_RADIUS_NM * math.pi / 180, rel=1e-12)
    assert haversine_nm([0, 0], [1, 0]) == pytest.approx(EARTH_RADIUS_NM * math.pi / 180, rel=1e-12)
    np.testing.assert_allclose(initial_bearing_tangent([0, 0], [1, 0]), [1, 0], atol=1e-15)
    np.testing.assert_allclose(initial_bearing_tangent([0, 0], [-1, 0]), [-1, 0], atol=1e-15)
    np.testing.assert_allclose(initial_bearing_tangent([5, 40], [5, 41]), [0, 1], atol=1e-15)
    np.testing.assert_allclose(initial_bearing_tangent([5, 40], [5, 39]), [0, -1], atol=1e-15)
    # due east at 60N: the great circle starts north of east (bearing < 90 deg)
    t = initial_bearing_tangent([0, 60], [10, 60])
    assert t[0] > 0 and t[1] > 0 and np.hypot(*t) == pytest.approx(1.0)
    # NE from the equator: bearing 45 deg for small steps
    np.testing.assert_allclose(initial_bearing_tangent([0, 0], [1e-6, 1e-6]), [math.sqrt(0.5)] * 2, atol=1e-9)


def test_sphere_route_cost_and_linear_cost():
    pb = uniform_problem(
        geometry="sphere",
        start=[0, 0],
        end=[1, 0],
        speed=10,
        alpha=0.5,
        model="linear",
        wave=(2.0, 1.0),
        extent=(-5, 5, -5, 5),
    )
    res = route_cost(pb, np.array([[0, 0], [0.5, 0], [1, 0]], float))
    L = EARTH_RADIUS_NM * math.pi / 180
    assert res["length_nm"] == pytest.approx(L, rel=1e-12)
    assert res["T"] == pytest.approx(L / 10, rel=1e-12)
    assert res["C"] == pytest.approx(2.0 * L, rel=1e-12)  # z . t = 2 along the equator
    # a north-going leg sees only the north component
    res = route_cost(pb, np.array([[0, 0], [0, 1]], float))
    assert res["C"] == pytest.approx(1.0 * L, rel=1e-12)

    # vectorised == loop on a random sphere route in a varying field
    def f(c, X, Y, T):
        return np.sin(0.3 * X + c) + 0.1 * Y * np.cos(T + c)

    pb2 = _grid_problem(
        f,
        geometry="sphere",
        x=np.linspace(20, 28, 9),
        y=np.linspace(34, 42, 7),
        hours=(0, 6, 12, 48),
        model="beam",
        start=(22.97, 40.52),
        end=(25.72, 35.15),
    )
    r = straight_route(pb2, 8)
    r[1:-1] += np.random.default_rng(0).normal(0, 0.2, size=(8, 2))
    a, b = route_cost(pb2, r), route_cost_loop(pb2, r)
    for key in ("S", "T", "C", "length_nm"):
        assert a[key] == pytest.approx(b[key], rel=1e-12)
    np.testing.assert_allclose(a["leg_cost"], b["leg_cost"], rtol=1e-12)
    assert a["feasible"] == b["feasible"]


def test_vectorised_matches_loop_plane_random():
    rng = np.random.default_rng(7)

    def f(c, X, Y, T):
        return np.cos(0.05 * X * (c + 1)) + 0.02 * Y * np.sin(0.3 * T + c)

    for model in ("linear", "beam"):
        pb = _grid_problem(
            f,
            x=np.linspace(-20, 120, 15),
            y=np.linspace(-60, 60, 13),
            hours=(0, 3, 7, 30),
            model=model,
            alpha=0.3,
            Zw=[[0.9, 0.3], [-0.1, 1.2]],
            Zv=[[0.04, 0.01], [0.0, 0.06]],
        )
        for _ in range(5):
            r = straight_route(pb, 10)
            r[1:-1] += rng.normal(0, 10, size=(10, 2))
            a, b = route_cost(pb, r), route_cost_loop(pb, r)
            assert a["S"] == pytest.approx(b["S"], rel=1e-12)
            np.testing.assert_allclose(a["eta_hours"], b["eta_hours"], rtol=1e-12)


# ---------------------------------------------------------------- feasibility
def test_outside_grid_infeasible():
    pb = _eastward(model="beam", wave=(0, 1), extent=(-10, 110, -20, 20))
    assert route_cost(pb, straight_route(pb, 3))["feasible"]
    bad = np.array([[0, 0], [50, 30], [100, 0]], float)  # sample at (50, 30) outside
    res = route_cost(pb, bad)
    assert not res["feasible"] and np.isfinite(res["S"])
    assert not route_cost_loop(pb, bad)["feasible"]
    # only segment start points are sampled: an end just outside is not a sample
    pb2 = _eastward(model="beam", wave=(0, 1), extent=(-10, 99, -20, 20))
    assert route_cost(pb2, np.array([[0, 0], [50, 0], [100, 0]], float))["feasible"]
    v, ok = sample_field(pb, (200.0, 0.0), 0.0)
    assert not ok and np.all(np.isfinite(v))


def test_obstacle_crossing_infeasible():
    island = np.array([[40, -10], [60, -10], [60, 10], [40, 10]], float)
    pb = _eastward(model="beam", wave=(0, 1), extent=(-10, 110, -50, 50), obstacles=[island])
    assert not route_cost(pb, straight_route(pb, 0))["feasible"]
    assert route_cost(pb, np.array([[0, 0], [50, 20], [100, 0]], float))["feasible"]
    # running along the coast (an edge) or touching a corner is allowed
    assert route_cost(pb, np.array([[0, 0], [40, 10], [60, 10], [100, 0]], float))["feasible"]
    # a waypoint inside
    assert not route_cost(pb, np.array([[0, 0], [50, 0], [50, 0], [100, 30]], float))["feasible"]


def test_zero_length_segment_no_nan():
    for geometry, start, end in (("plane", [0, 0], [100, 0]), ("sphere", [0, 0], [1, 0])):
        for model in ("linear", "beam"):
            pb = uniform_problem(
                geometry=geometry, start=start, end=end, speed=10, alpha=0.5, model=model, wave=(1.0, 2.0)
            )
            r = straight_route(pb, 3)
            r_dup = np.vstack([r[:2], r[1:2], r[2:]])  # a repeated waypoint
            a, b = route_cost(pb, r), route_cost(pb, r_dup)
            for key in ("S", "T", "C", "length_nm"):
                assert np.isfinite(b[key])
                assert b[key] == pytest.approx(a[key], rel=1e-12, abs=1e-12)
            assert np.all(np.isfinite(b["leg_cost"])) and b["leg_cost"][1] == 0.0
            assert route_cost_loop(pb, r_dup)["S"] == pytest.approx(a["S"], rel=1e-12)
            # start == end
            res = route_cost(pb, np.array([start, start], float))
            assert res["S"] == 0.0 and res["feasible"]


# ---------------------------------------------------------------- adaptive rule
def test_adapt_waypoints_split_and_merge():
    r = np.array([[0, 0], [1, 0], [12, 0], [14, 0]], float)
    out = adapt_waypoints("plane", r, spacing=5.0)
    # [0,1] is 1 < 2.5 from its predecessor -> removed; [1,12] (11 > 10) split at 6.5
    np.testing.assert_allclose(out, [[0, 0], [6.5, 0], [12, 0], [14, 0]])


# ---------------------------------------------------------------- baselines
def _tiny_beam():
    pb = _eastward(**TINY)
    S0 = route_cost(pb, straight_route(pb, 4))["S"]
    _, S_star = closed_form_beam(20.0, 0.5, 10.0, 2.0)
    return pb, S0, S_star


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_baseline_smoke(name):
    pb, S0, S_star = _tiny_beam()
    f = get_baseline(name)
    res = f(pb, 4, seed=1, max_evaluations=400, time_limit_s=10.0)
    assert set(res) >= {"route", "S", "evaluations", "wall_seconds", "history"}
    assert res["evaluations"] <= 400
    assert res["S"] < S0 - 1e-6 and res["S"] >= S_star - 1e-9
    r = res["route"]
    assert r.shape == (6, 2)
    np.testing.assert_array_equal(r[0], pb.start)
    np.testing.assert_array_equal(r[-1], pb.end)
    chk = route_cost(pb, r)
    assert chk["feasible"] and chk["S"] == pytest.approx(res["S"], rel=1e-12)
    hist = res["history"]
    assert hist and all(h1[2] <= h0[2] for h0, h1 in zip(hist, hist[1:]))
    assert hist[-1][2] == pytest.approx(res["S"])
    # target stopping: an easy target stops early
    target = S0 - 0.1 * (S0 - S_star)
    res_t = f(pb, 4, seed=1, max_evaluations=5000, time_limit_s=10.0, target_S=target)
    assert res_t["S"] <= target
    assert res_t["evaluations"] < 5000


def test_paper_sa_variants_and_sphere():
    pb, S0, S_star = _tiny_beam()
    sa = get_baseline("paper_sa")
    g = sa(pb, 4, seed=0, max_evaluations=400, guided=True)
    assert g["S"] < S0
    m = sa(pb, 4, seed=0, max_evaluations=400, guided=True, guided_fraction=0.5)
    assert m["S"] < S0
    a = sa(pb, 4, seed=0, max_evaluations=400, adaptive=True, spacing=3.0, adapt_every=100)
    assert a["S"] < S0 and a["route"].shape[0] != 6
    assert route_cost(pb, a["route"])["S"] == pytest.approx(a["S"], rel=1e-12)
    # sphere: a short leg east along the equator, waves from the south
    ps = _eastward(**TINY | dict(geometry="sphere", end=[0.5, 0], extent=(-1, 1.5, -1, 1)))
    S0s = route_cost(ps, straight_route(ps, 4))["S"]
    for name in ("paper_sa", "cmaes"):
        res = get_baseline(name)(ps, 4, seed=0, max_evaluations=300)
        assert res["S"] < S0s
        assert route_cost(ps, res["route"])["feasible"]


def test_paper_sa_leaves_infeasible_start():
    island = np.array([[8, -2], [12, -2], [12, 2], [8, 2]], float)
    pb = _eastward(**TINY, obstacles=[island])
    assert not route_cost(pb, straight_route(pb, 4))["feasible"]
    res = get_baseline("paper_sa")(pb, 4, seed=0, max_evaluations=500)
    assert np.isfinite(res["S"]) and route_cost(pb, res["route"])["feasible"]


# ---------------------------------------------------------------- quadrature (SPEC 4)
def _wavy(c, X, Y, T):
    """A field with wind that varies in space and time (channels 0-3)."""
    return np.sin(0.07 * X * (c + 1) + 0.3 * c) + 0.03 * Y * np.cos(0.4 * T + c) + 0.05 * T


@pytest.mark.parametrize("geometry", ["plane", "sphere"])
@pytest.mark.parametrize("model", ["linear", "beam"])
def test_quadrature_equals_paper_rule_on_densified_route(geometry, model):
    from benchmarks.baselines.reference_cost import densify

    rng = np.random.default_rng(11)
    if geometry == "plane":
        kw = dict(x=np.linspace(-20, 120, 15), y=np.linspace(-60, 60, 13), start=(0, 0), end=(100, 0))
        jitter = 8.0
    else:
        kw = dict(x=np.linspace(20, 28, 17), y=np.linspace(34, 42, 17), start=(22.97, 40.52), end=(25.72, 35.15))
        jitter = 0.2
    kw |= dict(hours=(0, 4, 9, 40), model=model, alpha=0.35, offset=0.7)
    kw |= dict(Zw=[[0.9, 0.3], [-0.1, 1.2]], Zv=[[0.04, 0.01], [0.0, 0.06]])
    for q in (2, 3, 5):
        pb = _grid_problem(_wavy, geometry=geometry, samples_per_leg=q, **kw)
        pb1 = _grid_problem(_wavy, geometry=geometry, samples_per_leg=1, **kw)
        r = straight_route(pb, 5)
        r[1:-1] += rng.normal(0, jitter, size=(5, 2))
        dense = densify(geometry, r, q)
        assert dense.shape == (6 * q + 1, 2)
        np.testing.assert_array_equal(dense[::q], r)  # the waypoints are kept exactly
        a, b, loop = route_cost(pb, r), route_cost(pb1, dense), route_cost_loop(pb, r)
        for key in ("S", "T", "C", "length_nm"):
            assert a[key] == pytest.approx(b[key], rel=1e-10), key
            assert loop[key] == pytest.approx(a[key], rel=1e-10), key
        np.testing.assert_allclose(a["eta_hours"], b["eta_hours"][::q], rtol=1e-12)
        np.testing.assert_allclose(a["leg_cost"], b["leg_cost"].reshape(-1, q).sum(axis=1), rtol=1e-10)
        np.testing.assert_allclose(loop["leg_cost"], a["leg_cost"], rtol=1e-10)
        assert a["feasible"] == b["feasible"] == loop["feasible"]
        # the Q pieces really see different water: the price moves with Q
        assert abs(a["S"] - route_cost(pb1, r)["S"]) > 1e-6 * abs(a["S"])


def test_quadrature_changes_nothing_in_a_uniform_steady_field():
    rng = np.random.default_rng(5)
    r = np.vstack([[0, 0], rng.uniform([-30, -40], [130, 40], size=(6, 2)), [100, 0]])
    for model in ("linear", "beam"):
        costs = []
        for q in (1, 2, 4, 7):
            pb = uniform_problem(
                start=[0, 0],
                end=[100, 0],
                speed=12,
                alpha=0.4,
                model=model,
                wave=(0.7, 1.9),
                wind=(3.0, -2.0),
                Zv=[[0.1, 0.0], [0.02, 0.05]],
                samples_per_leg=q,
            )
            costs.append(route_cost(pb, r))
        for res in costs[1:]:
            for key in ("S", "T", "C", "length_nm"):
                assert res[key] == pytest.approx(costs[0][key], rel=1e-12, abs=1e-12)
    # on the sphere the time (length / u) does not depend on Q either
    T = [
        route_cost(
            uniform_problem(
                geometry="sphere", start=[22.9, 40.5], end=[25.7, 35.2], speed=14, alpha=1.0, samples_per_leg=q
            ),
            np.array([[22.9, 40.5], [24.0, 38.0], [25.7, 35.2]]),
        )["T"]
        for q in (1, 4, 9)
    ]
    assert T[1] == pytest.approx(T[0], rel=1e-12) and T[2] == pytest.approx(T[0], rel=1e-12)


# ---------------------------------------------------------------- currents and speed loss (SPEC 4b)
def test_following_current_shortens_time_exactly():
    L, u, c = 100.0, 10.0, 1.5
    route = np.array([[0, 0], [30, 0], [60, 0], [100, 0]], float)
    still = uniform_problem(start=[0, 0], end=[L, 0], speed=u, alpha=1.0, wave=(0.0, 1.0))
    follow = uniform_problem(start=[0, 0], end=[L, 0], speed=u, alpha=1.0, wave=(0.0, 1.0), current=(c, 0.0))
    a, b = route_cost(still, route), route_cost(follow, route)
    assert a["T"] - b["T"] == pytest.approx(L / u - L / (u + c), rel=1e-12)
    assert b["T"] == pytest.approx(L / (u + c), rel=1e-12)
    np.testing.assert_allclose(b["eta_hours"], [0, 30 / 11.5, 60 / 11.5, 100 / 11.5], rtol=1e-12)
    assert b["feasible"] and b["C"] == pytest.approx(a["C"], rel=1e-12)  # heading = track
    head = route_cost(uniform_problem(start=[0, 0], end=[L, 0], speed=u, alpha=1.0, current=(-c, 0.0)), route)
    assert head["T"] == pytest.approx(L / (u - c), rel=1e-12)
    assert route_cost_loop(follow, route)["T"] == pytest.approx(b["T"], rel=1e-12)


def test_cross_current_stronger_than_the_ship_is_infeasible():
    route = np.array([[0, 0], [50, 0], [100, 0]], float)
    pb = _eastward(wave=(0.0, 1.0), current=(0.0, 12.0))
    res = route_cost(pb, route)
    assert not res["feasible"] and np.isfinite(res["S"])
    assert set(res["piece_reason"]) == {"no headway against the current"}
    assert len(res["reasons"]) == 2 * 4 and "no headway" in res["reasons"][0]
    assert not route_cost_loop(pb, route)["feasible"]
    # exactly u across: still no headway (u_k <= |c x t|); just below: feasible
    assert not route_cost(_eastward(current=(0.0, 10.0)), route)["feasible"]
    assert route_cost(_eastward(current=(0.0, 9.9)), route)["feasible"]


def test_cross_current_heading_replaces_the_tangent():
    # track east, current 1 kn north, u = 10: g = sqrt(99), heading = unit(g t - c)
    pb = _eastward(alpha=0.0, model="beam", wave=(1.0, 0.0), current=(0.0, 1.0))
    res = route_cost(pb, np.array([[0, 0], [100, 0]], float))
    g = math.sqrt(99.0)
    assert res["T"] == pytest.approx(100.0 / g, rel=1e-12)
    np.testing.assert_allclose(res["piece_heading"], [[g / 10, -0.1]] * 4, rtol=1e-12)
    assert res["C"] == pytest.approx(0.01 * 100.0, rel=1e-12)  # (z x e)^2 = 0.1^2 per nm
    lin = route_cost(
        _eastward(alpha=0.0, model="linear", wave=(0.0, 1.0), current=(0.0, 1.0)), np.array([[0, 0], [100, 0]])
    )
    assert lin["C"] == pytest.approx(-0.1 * 100.0, rel=1e-12)  # z . e with z = (0, 1)


def test_speed_loss_hook_and_floor():
    route = np.array([[0, 0], [50, 0], [100, 0]], float)
    seen = {}

    def loss(u, wind, wave, heading):
        seen["shapes"] = (np.shape(wind), np.shape(wave), np.shape(heading))
        return np.full(heading.shape[0], -2.0)

    pb = _eastward(alpha=1.0, wave=(0, 1), speed_loss=loss)
    assert route_cost(pb, route)["T"] == pytest.approx(100.0 / 8.0, rel=1e-12)
    assert seen["shapes"] == ((1, 2), (1, 2), (1, 2))
    floor = _eastward(alpha=1.0, speed_loss=lambda u, wind, wave, h: np.full(h.shape[0], -50.0))
    assert route_cost(floor, route)["T"] == pytest.approx(100.0 / 1.0, rel=1e-12)  # max(u + F, 0.1 u)

    # head seas slow the ship more than following seas (a toy model, as SPEC 4b asks of real ones)
    def toy(u, wind, wave, heading):
        return -0.5 * (1.0 - np.einsum("ij,ij->i", wave, heading) / np.maximum(np.hypot(*wave.T), 1e-12))

    east = _eastward(alpha=1.0, wave=(-2.0, 0.0), speed_loss=toy)
    west = _eastward(alpha=1.0, wave=(2.0, 0.0), speed_loss=toy)
    assert route_cost(east, route)["T"] == pytest.approx(100.0 / 9.0, rel=1e-12)
    assert route_cost(west, route)["T"] == pytest.approx(10.0, rel=1e-12)


def test_time_dependent_current_grid_sequential_times_and_other_entry_points():
    from benchmarks.baselines.reference_cost import CurrentGrid, price_legs, route_costs_batch

    x, y, hours = np.linspace(-20, 120, 8), np.linspace(-60, 60, 7), np.array([0.0, 5.0, 20.0])
    T, Y, X = np.meshgrid(hours, y, x, indexing="ij")
    cur = np.stack([1.5 * np.sin(0.05 * X + 0.2 * T), 0.8 * np.cos(0.04 * Y - 0.1 * T)], axis=-1)

    def loss(u, wind, wave, heading):
        return -0.1 * np.hypot(*wind.T) - 0.2 * np.abs(wave[:, 0] * heading[:, 1] - wave[:, 1] * heading[:, 0])

    pb = _grid_problem(_wavy, x=x, y=y, hours=hours, model="beam", alpha=0.4, offset=0.5, Zv=[[0.03, 0.0], [0.0, 0.03]])
    pb.current = CurrentGrid(x, y, hours, cur)
    pb.speed_loss = loss
    rng = np.random.default_rng(2)
    routes = np.stack(
        [
            np.vstack([[0, 0], np.column_stack([np.linspace(15, 85, 5), rng.normal(0, 10, 5)]), [100, 0]])
            for _ in range(3)
        ]
    )
    batch = route_costs_batch(pb, routes)
    for b, r in enumerate(routes):
        a, loop = route_cost(pb, r), route_cost_loop(pb, r)
        assert a["feasible"] and loop["feasible"] and batch["ok"][b]
        for key in ("S", "T", "C", "length_nm"):
            assert loop[key] == pytest.approx(a[key], rel=1e-10), key
            assert batch[key][b] == pytest.approx(a[key], rel=1e-12), key
        np.testing.assert_allclose(loop["eta_hours"], a["eta_hours"], rtol=1e-10)
        # legs priced one by one at their arrival times add up to the route
        clock, total = 0.0, 0.0
        for k in range(r.shape[0] - 1):
            leg = price_legs(pb, r[k : k + 1], r[k + 1 : k + 2], clock)
            clock, total = float(leg["arrival"][0]), total + float(leg["cost"][0])
        assert clock == pytest.approx(a["T"], rel=1e-12) and total == pytest.approx(a["S"], rel=1e-12)
    # a sample outside the current grid is infeasible, named as such
    pb.current = CurrentGrid(x[:4], y, hours, cur[:, :, :4])
    res = route_cost(pb, routes[0])
    assert not res["feasible"] and "sample outside the current field" in res["piece_reason"]
