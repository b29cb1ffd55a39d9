"""Kwon (2008) speed loss (shiproute_jax.kernel.speed_loss) against the publication's
own numbers, its physical ordering, and the independent NumPy reference in
benchmarks/baselines/kwon_reference.py.

Hand-computed values below come straight from the published formulas: for
example C_U(Cb 0.55, Fn 0.2) = 1.7 - 1.4 * 0.2 - 7.4 * 0.04 = 1.124.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from benchmarks.baselines import kwon_reference as ref
from shiproute_jax.kernel import speed_loss as sl

# (Cb, loading, Fn, published C_U)
CU_CASES = [
    (0.55, "normal", 0.1, 1.486),
    (0.55, "normal", 0.2, 1.124),
    (0.60, "normal", 0.1, 1.853),
    (0.60, "normal", 0.2, 1.312),
    (0.65, "normal", 0.1, 2.114),
    (0.65, "normal", 0.2, 1.396),
    (0.70, "normal", 0.1, 2.446),
    (0.70, "normal", 0.2, 1.544),
    (0.75, "laden", 0.1, 1.245),
    (0.75, "laden", 0.15, 0.59625),
    (0.80, "laden", 0.1, 1.139),
    (0.80, "laden", 0.15, 0.29525),
    (0.85, "laden", 0.1, 1.51),
    (0.85, "laden", 0.15, 0.925),
    (0.75, "ballast", 0.1, 1.215),
    (0.75, "ballast", 0.15, 0.42125),
    (0.80, "ballast", 0.1, 1.154),
    (0.80, "ballast", 0.15, 0.069),
    (0.85, "ballast", 0.1, 1.628),
    (0.85, "ballast", 0.15, 0.9805),
]

# displacement 27000 m^3: D^(2/3) = 900; 4^6.5 = 8192, 9^6.5 = 1594323.
FORM_CASES = [
    (4.0, "laden", "general", 2.0 + 8192 / 2430),
    (9.0, "laden", "general", 4.5 + 656.1),
    (4.0, "ballast", "general", 2.8 + 8192 / 2430),
    (9.0, "ballast", "general", 6.3 + 656.1),
    (4.0, "laden", "container", 2.8 + 8192 / 19800),
    (9.0, "laden", "container", 6.3 + 1594323 / 19800),
]


def unit(deg):
    rad = np.radians(deg)
    return np.stack([np.cos(rad), np.sin(rad)], axis=-1)


def wind_from_bn(bn):
    return 0.836 * np.asarray(bn, float) ** 1.5


def head_wind(heading_deg, speed_ms, offset_deg=0.0):
    """Wind vector (where the air goes) that meets a ship on ``heading_deg`` at ``offset_deg``."""
    return -np.asarray(speed_ms, float)[..., None] * unit(np.asarray(heading_deg) + offset_deg)


SHIP = dict(length_m=200.0, block_coefficient=0.75, displacement_m3=40000.0)


def loss(speed_kn, wind, heading, smooth=False, **kw):
    args = {**SHIP, **kw}
    return sl.kwon_speed_change(
        speed_kn,
        wind,
        jnp.zeros(2),
        heading,
        args["length_m"],
        args["block_coefficient"],
        args["displacement_m3"],
        loading=args.get("loading", "laden"),
        hull=args.get("hull", "general"),
        smooth=smooth,
    )


# ---------------------------------------------------------------- published tables


@pytest.mark.parametrize("cb,loading,fn,expected", CU_CASES)
def test_speed_coefficient_rows(cb, loading, fn, expected):
    with jax.enable_x64(True):
        got = sl.speed_coefficient(jnp.float64(fn), jnp.float64(cb), loading)
        assert float(got) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_speed_coefficient_interpolates_linearly_and_clamps_cb():
    with jax.enable_x64(True):
        fn = jnp.float64(0.1)
        mid = sl.speed_coefficient(fn, jnp.float64(0.625))  # halfway between 0.60 and 0.65
        assert float(mid) == pytest.approx(0.5 * (1.853 + 2.114), rel=1e-12)
        assert float(sl.speed_coefficient(fn, 0.5)) == pytest.approx(1.486, rel=1e-12)
        assert float(sl.speed_coefficient(fn, 0.9)) == pytest.approx(1.51, rel=1e-12)
        # ballast below the first ballast row uses the normal rows
        assert float(sl.speed_coefficient(fn, 0.65, "ballast")) == pytest.approx(2.114, rel=1e-12)
        # rows that go negative at high Fn are clamped: 2.4 - 10.6*0.3 - 9.5*0.09 < 0
        assert float(sl.speed_coefficient(jnp.float64(0.3), 0.75)) == 0.0


@pytest.mark.parametrize("bn,loading,hull,expected", FORM_CASES)
def test_form_coefficient_rows(bn, loading, hull, expected):
    with jax.enable_x64(True):
        got = sl.form_coefficient(jnp.float64(bn), jnp.float64(27000.0), loading, hull)
        assert float(got) == pytest.approx(expected, rel=1e-12)


def test_sector_coefficients_published_values():
    with jax.enable_x64(True):
        c4 = np.asarray(sl.sector_coefficients(jnp.float64(4.0)))
        c6 = np.asarray(sl.sector_coefficients(jnp.float64(6.0)))
        c8 = np.asarray(sl.sector_coefficients(jnp.float64(8.0)))
    # head 1; bow (1.7 - 0.03 (BN-4)^2)/2; beam (0.9 - 0.06 (BN-6)^2)/2; following (0.4 - 0.03 (BN-8)^2)/2
    np.testing.assert_allclose(c4, [1.0, 0.85, 0.33, 0.0], rtol=1e-12)  # 0.4 - 0.48 < 0 clamps
    np.testing.assert_allclose(c6, [1.0, 0.79, 0.45, 0.14], rtol=1e-12)
    np.testing.assert_allclose(c8, [1.0, 0.61, 0.33, 0.20], rtol=1e-12)
    # negative polynomials clamp: following sea at BN 2 is 0.4 - 0.03*36 < 0
    assert float(sl.sector_coefficients(jnp.float32(2.0))[3]) == 0.0


@pytest.mark.parametrize(
    "theta,sector",
    [(0, 0), (15, 0), (29.9, 0), (30.1, 1), (45, 1), (59.9, 1), (60.1, 2), (90, 2), (149.9, 2), (150.1, 3), (180, 3)],
)
def test_direction_coefficient_steps(theta, sector):
    with jax.enable_x64(True):
        bn = jnp.float64(6.5)
        expected = np.asarray(sl.sector_coefficients(bn))[sector]
        assert float(sl.direction_coefficient(jnp.float64(theta), bn, smooth=False)) == expected
        if min(abs(theta - b) for b in sl.SECTOR_BOUNDS_DEG) > sl.SMOOTH_HALF_WIDTH_DEG:
            assert float(sl.direction_coefficient(jnp.float64(theta), bn, smooth=True)) == pytest.approx(expected)


def test_beaufort_number_inverts_wmo_relation():
    with jax.enable_x64(True):
        bn = np.array([0.0, 1.0, 4.0, 6.5, 9.0, 12.0])
        np.testing.assert_allclose(sl.beaufort_from_wind(jnp.asarray(wind_from_bn(bn))), bn, rtol=1e-12, atol=1e-12)
        assert float(sl.beaufort_from_wind(jnp.float64(80.0))) == 12.0
        # fully developed sea: Hs = 0.0246 U^2
        hs = 0.0246 * wind_from_bn(bn) ** 2
        np.testing.assert_allclose(sl.beaufort_from_wave_height(jnp.asarray(hs)), bn, rtol=1e-12, atol=1e-12)


def test_encounter_angle_conventions():
    east = jnp.array([1.0, 0.0])
    assert float(sl.encounter_angle(east, jnp.array([-5.0, 0.0]))) == pytest.approx(0.0, abs=1e-5)  # head
    assert float(sl.encounter_angle(east, jnp.array([5.0, 0.0]))) == pytest.approx(180.0, abs=1e-5)  # following
    assert float(sl.encounter_angle(east, jnp.array([0.0, 3.0]))) == pytest.approx(90.0, abs=1e-5)  # beam
    assert float(sl.encounter_angle(east, jnp.array([-1.0, -1.0]))) == pytest.approx(45.0, abs=1e-5)  # bow
    assert float(sl.encounter_angle(east, jnp.zeros(2))) == 0.0


def test_hand_worked_example():
    """L = 200 m, Cb 0.85 laden, D = 27000 m^3, BN 4 from dead ahead; the speed that gives Fn = 0.1."""
    with jax.enable_x64(True):
        speed = 0.1 * np.sqrt(9.80665 * 200.0) / (1852.0 / 3600.0)
        wind = head_wind(0.0, wind_from_bn(4.0))
        f = sl.kwon_speed_change(
            jnp.float64(speed),
            jnp.asarray(wind),
            jnp.zeros(2),
            jnp.array([1.0, 0.0]),
            200.0,
            0.85,
            27000.0,
            smooth=False,
        )
        percent = 1.0 * 1.51 * (2.0 + 8192 / 2430)  # C_beta * C_U * C_Form
        assert float(f) == pytest.approx(-speed * percent / 100.0, rel=1e-10)


# ---------------------------------------------------------------- physics


@pytest.mark.parametrize("bn", [5.0, 6.0, 7.0, 8.0])
def test_head_slows_more_than_bow_beam_following(bn):
    heading = unit(20.0)
    losses = [float(loss(14.0, head_wind(20.0, wind_from_bn(bn), off), heading)) for off in (10, 45, 100, 170)]
    assert losses[0] < losses[1] < losses[2] < losses[3] < 0.0


@pytest.mark.parametrize("has_wind", [True, False])
def test_head_seas_slow_more_than_following_seas_of_same_height(has_wind):
    heading = jnp.array([0.0, 1.0])
    for strength in (3.0, 8.0, 15.0):
        vec_head, vec_follow = jnp.array([0.0, -strength]), jnp.array([0.0, strength])
        if has_wind:
            args_h, args_f = (vec_head, jnp.zeros(2)), (vec_follow, jnp.zeros(2))
        else:
            args_h, args_f = (None, vec_head / 3.0), (None, vec_follow / 3.0)
        fh = sl.kwon_speed_change(12.0, *args_h, heading, 150.0, 0.7, 15000.0, has_wind=has_wind)
        ff = sl.kwon_speed_change(12.0, *args_f, heading, 150.0, 0.7, 15000.0, has_wind=has_wind)
        assert float(fh) < float(ff) <= 0.0


@pytest.mark.parametrize("smooth", [True, False])
def test_calm_gives_no_loss(smooth):
    heading = unit(33.0)
    assert float(loss(15.0, jnp.zeros(2), heading, smooth=smooth)) == 0.0
    f = sl.kwon_speed_change(15.0, None, jnp.zeros(2), heading, 200.0, 0.8, 40000.0, has_wind=False, smooth=smooth)
    assert float(f) == 0.0
    # waves without wind do nothing when the model reads the wind
    f = sl.kwon_speed_change(15.0, jnp.zeros(2), jnp.array([0.0, 4.0]), heading, 200.0, 0.8, 40000.0)
    assert float(f) == 0.0


def test_monotone_in_beaufort_head_sea():
    bn = np.linspace(0.0, 12.0, 241)
    heading = unit(np.full(bn.shape, 70.0))
    f = np.asarray(loss(16.0, head_wind(np.full(bn.shape, 70.0), wind_from_bn(bn)), heading))
    assert np.all(np.diff(f) <= 0.0)
    unclamped = f[1:] > -16.0 * sl.MAX_LOSS_FRACTION * (1 - 1e-6)
    assert unclamped[:150].all() and np.all(np.diff(f)[unclamped] < 0.0)


def test_loss_never_reaches_speed():
    heading = unit(0.0)
    f = loss(12.0, head_wind(0.0, 60.0), heading, block_coefficient=0.6, displacement_m3=500.0)
    assert -12.0 < float(f)
    assert float(f) == pytest.approx(-12.0 * sl.MAX_LOSS_FRACTION, rel=1e-6)


# ---------------------------------------------------------------- smoothing


def test_smooth_sectors_match_steps_away_from_boundaries():
    with jax.enable_x64(True):
        theta = jnp.linspace(0.0, 180.0, 36001)
        for bn in np.linspace(0.0, 12.0, 25):
            step = np.asarray(sl.direction_coefficient(theta, bn, smooth=False))
            smooth = np.asarray(sl.direction_coefficient(theta, bn, smooth=True))
            distance = np.min(np.abs(np.asarray(theta)[:, None] - np.array(sl.SECTOR_BOUNDS_DEG)), axis=1)
            diff = np.abs(smooth - step)
            assert np.all(diff[distance > 5.0] < 1e-3)
            assert np.all(diff[distance > sl.SMOOTH_HALF_WIDTH_DEG] < 1e-12)
            sectors = np.asarray(sl.sector_coefficients(jnp.float64(bn)))
            largest_jump = np.max(np.abs(np.diff(sectors)))
            assert np.all(diff <= largest_jump + 1e-12)
            # the blend stays between the two sector values it joins
            assert np.all(smooth >= sectors.min() - 1e-12) and np.all(smooth <= sectors.max() + 1e-12)


@pytest.mark.parametrize("has_wind", [True, False])
def test_the_arctangent_free_form_is_the_same_function(has_wind):
    """The kernel evaluates the smoothed sectors without an arctangent where it does not differentiate them."""
    rng = np.random.default_rng(11)
    n = 20000
    heading_rad = rng.uniform(0.0, 2.0 * np.pi, n)
    heading = np.stack([np.cos(heading_rad), np.sin(heading_rad)], axis=1)
    # half the samples within 4 deg of a sector bound (the blend windows), half anywhere; some calm
    theta = np.where(np.arange(n) < n // 2, rng.choice(sl.SECTOR_BOUNDS_DEG, n) + rng.uniform(-4, 4, n), 0.0)
    theta = np.where(np.arange(n) < n // 2, theta, rng.uniform(0.0, 180.0, n))
    side = rng.choice([-1.0, 1.0], n)
    comes_from = heading_rad + side * np.radians(theta)
    size = rng.uniform(0.0, 30.0 if has_wind else 12.0, (n, 1))
    weather = -np.stack([np.cos(comes_from), np.sin(comes_from)], axis=1) * size
    weather[:10] = 0.0
    with jax.enable_x64(True):

        def loss(weather, heading, arctangent):
            wind, waves = (weather, jnp.zeros_like(weather)) if has_wind else (None, weather)
            return sl.kwon_speed_change(
                14.0, wind, waves, heading, 180.0, 0.7, 3e4, has_wind=has_wind, arctangent=arctangent
            )

        args = (jnp.asarray(weather), jnp.asarray(heading))
        with_atan, without = loss(*args, True), loss(*args, False)
        assert np.max(np.abs(np.asarray(with_atan - without))) < 1e-12
        assert float(jnp.min(with_atan)) < -0.5  # real losses were compared, not only zeros
        gradient = jax.vmap(jax.grad(loss, argnums=(0, 1)), in_axes=(0, 0, None))
        for g_atan, g_free in zip(gradient(*args, True), gradient(*args, False)):
            assert np.max(np.abs(np.asarray(g_atan - g_free))) < 1e-9
        # Forward mode, as the kernel takes time rates (the closed-form derivative of the free form).
        rates = (jnp.asarray(rng.normal(0.0, 1.0, (n, 2))), jnp.asarray(rng.normal(0.0, 0.1, (n, 2))))
        _, d_atan = jax.jvp(lambda w, h: loss(w, h, True), args, rates)
        _, d_free = jax.jvp(lambda w, h: loss(w, h, False), args, rates)
        assert np.max(np.abs(np.asarray(d_atan - d_free))) < 1e-9 and float(jnp.max(jnp.abs(d_atan))) > 0.1
        # The blend window computed once and passed in (the kernel's time rates reuse its scan's): the same
        # values and forward-mode derivatives, the window itself held fixed.
        model = sl.KwonSpeedLoss(has_wind=has_wind)
        window = model.window(args[0] if not has_wind else jnp.concatenate([0 * args[0], args[0]], -1), args[1])

        def given(w, h):
            wind, waves = (w, jnp.zeros_like(w)) if has_wind else (None, w)
            return sl.kwon_speed_change(
                14.0, wind, waves, h, 180.0, 0.7, 3e4, has_wind=has_wind, arctangent=False, window=window
            )

        value, d_given = jax.jvp(given, args, rates)
        assert np.max(np.abs(np.asarray(value - without))) < 1e-12
        assert np.max(np.abs(np.asarray(d_given - d_free))) < 1e-12


def test_gradients_finite_with_smooth_sectors():
    def f(speed, wind, heading_deg, length, cb, disp):
        rad = jnp.radians(heading_deg)
        heading = jnp.stack([jnp.cos(rad), jnp.sin(rad)])
        return sl.kwon_speed_change(speed, wind, jnp.zeros(2), heading, length, cb, disp, smooth=True)

    grad = jax.jit(jax.grad(f, argnums=(0, 1, 2, 3, 4, 5)))
    for wind in ([0.0, 0.0], [3.0, -4.0], [-12.0, 1.0], [0.0, 25.0], [1e-6, 0.0]):
        for heading_deg in (0.0, 29.0, 30.0, 31.0, 60.0, 90.0, 150.0, 180.0, 271.0):
            g = grad(15.0, jnp.asarray(wind), heading_deg, 180.0, 0.72, 30000.0)
            assert all(np.all(np.isfinite(np.asarray(x))) for x in g), (wind, heading_deg, g)
    # the loss varies with heading across a sector boundary
    wind = jnp.asarray(head_wind(0.0, wind_from_bn(5.0)))
    g = grad(15.0, wind, 31.0, 180.0, 0.72, 30000.0)
    assert float(g[2]) != 0.0


def test_gradient_in_wave_mode_finite_at_calm():
    g = jax.grad(lambda w: sl.kwon_speed_change(15.0, None, w, jnp.array([1.0, 0.0]), 180.0, 0.7, 3e4, has_wind=False))(
        jnp.zeros(2)
    )
    assert np.all(np.isfinite(np.asarray(g)))


# ---------------------------------------------------------------- transforms, dtypes, class


def test_jit_and_vmap_match_eager():
    rng = np.random.default_rng(3)
    wind = jnp.asarray(rng.normal(0.0, 8.0, (64, 2)), jnp.float32)
    heading = jnp.asarray(unit(rng.uniform(0, 360, 64)), jnp.float32)
    eager = loss(14.0, wind, heading, smooth=True)

    def one(w, h):
        return sl.kwon_speed_change(14.0, w, jnp.zeros(2), h, 200.0, 0.75, 40000.0)

    np.testing.assert_allclose(jax.jit(jax.vmap(one))(wind, heading), eager, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(jax.vmap(one)(wind, heading), eager, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("x64", [False, True])
def test_dtype_preserved_and_close_to_reference(x64):
    rng = np.random.default_rng(4)
    n = 200
    wind = rng.normal(0.0, 9.0, (n, 2))
    heading = unit(rng.uniform(0, 360, n))
    with jax.enable_x64(x64):
        dtype = jnp.float64 if x64 else jnp.float32
        f = sl.kwon_speed_change(
            jnp.asarray(14.0, dtype),
            jnp.asarray(wind, dtype),
            jnp.zeros(2, dtype),
            jnp.asarray(heading, dtype),
            jnp.asarray(220.0, dtype),
            jnp.asarray(0.68, dtype),
            jnp.asarray(35000.0, dtype),
            smooth=False,
        )
        assert f.dtype == dtype
    expected = ref.speed_change_kn(14.0, wind, np.zeros(2), heading, 220.0, 0.68, 35000.0)
    near_boundary = np.min(np.abs(ref.weather_angle_deg(heading, wind)[:, None] - [30, 60, 150]), axis=1) < 1e-3
    # float32: the beam polynomial cancels near BN 9.9, so an absolute tolerance (knots) as well
    rtol, atol = (1e-9, 1e-12) if x64 else (2e-5, 1e-4)
    np.testing.assert_allclose(np.asarray(f)[~near_boundary], expected[~near_boundary], rtol=rtol, atol=atol)


@pytest.mark.parametrize("loading", ["laden", "ballast"])
@pytest.mark.parametrize("hull", ["general", "container"])
@pytest.mark.parametrize("has_wind", [True, False])
def test_matches_independent_reference(loading, hull, has_wind):
    rng = np.random.default_rng([len(loading), len(hull), int(has_wind)])
    n = 500
    speed = rng.uniform(4.0, 25.0, n)
    wind = rng.normal(0.0, 10.0, (n, 2))
    wave = rng.normal(0.0, 3.0, (n, 2))
    heading = unit(rng.uniform(0, 360, n))
    length, cb, disp = rng.uniform(60, 350, n), rng.uniform(0.5, 0.9, n), rng.uniform(2e3, 2.5e5, n)
    expected = ref.speed_change_kn(speed, wind, wave, heading, length, cb, disp, loading, hull, has_wind)
    with jax.enable_x64(True):
        got = np.asarray(
            sl.kwon_speed_change(
                speed,
                wind if has_wind else None,
                wave,
                heading,
                length,
                cb,
                disp,
                loading=loading,
                hull=hull,
                has_wind=has_wind,
                smooth=False,
            )
        )
    assert np.mean(expected < 0) > 0.5  # the comparison exercises real losses
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_model_class_is_static_and_particulars_do_not_recompile():
    model = sl.KwonSpeedLoss(loading="ballast", hull="general", smooth=True, has_wind=True)
    assert hash(model) == hash(sl.KwonSpeedLoss(loading="ballast"))
    with pytest.raises(ValueError, match="loading"):
        sl.KwonSpeedLoss(loading="half")
    traces = []

    @jax.jit
    def run(channels, heading, particulars):
        traces.append(1)
        return model.speed_change(13.0, channels, heading, particulars)

    channels = jnp.array([[1.0, 2.0, -9.0, 0.5], [0.0, 0.0, 3.0, 3.0]])
    heading = jnp.asarray(unit([0.0, 200.0]), jnp.float32)
    out = []
    for ship in ((150.0, 0.7, 2e4), (300.0, 0.82, 1.5e5)):
        particulars = sl.ShipParticulars(*(jnp.float32(v) for v in ship))
        out.append(run(channels, heading, particulars))
        direct = sl.kwon_speed_change(13.0, channels[:, 2:], channels[:, :2], heading, *ship, loading="ballast")
        np.testing.assert_allclose(out[-1], direct, rtol=1e-6)
    assert len(traces) == 1
    assert float(out[0][0]) < 0.0

    waves_only = sl.KwonSpeedLoss(has_wind=False)
    f = waves_only.speed_change(13.0, channels[:, :2], heading, sl.ShipParticulars(150.0, 0.7, 2e4))
    direct = sl.kwon_speed_change(13.0, None, channels[:, :2], heading, 150.0, 0.7, 2e4, has_wind=False)
    np.testing.assert_allclose(f, direct, rtol=1e-6)
