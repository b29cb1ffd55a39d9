"""What speed loss, currents and the energy voyage cost the kernel: proposals per second against the constant-speed kernel.

Usage: python benchmarks/bench_physics.py [--chains 128] [--capacity 64] [--samples-per-leg 4] [--repeats 3]

One compiled tempering round (sweep moves) on the same batch, the same route
and the same time-dependent gridded sea (waves and wind), four ways in one run:

* ``constant``: the paper's constant speed (the baseline);
* ``currents``: plus a time-dependent current on its own grid;
* ``speed loss``: plus Kwon's (2008) speed loss, smoothed sectors;
* ``both``: currents and speed loss;
* ``energy``: the SWOPP3 power priced at every piece (energy in the
  objective) and each leg's speed free: a speed move per step beside the
  waypoint moves (its proposals count);
* ``voyage``: ``energy`` with an arrival time and a wave-height limit.

All four are compiled first, then timed over ``--repeats`` rounds each,
taken in turn (constant, currents, speed loss, both, constant, ...), so that a
change of load on a shared machine falls on every variant alike (median,
``block_until_ready``); the ratio column is the baseline's proposals per second
over the variant's, i.e. the cost of one proposal relative to the constant-speed
kernel (the target is at most 1.5). The load average is printed with the table.
"""

from __future__ import annotations

import argparse
import functools
import os
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from shiproute_jax.kernel.cost import CostModel, CostParams, VoyageParams  # noqa: E402
from shiproute_jax.kernel.field import Field, field_layout  # noqa: E402
from shiproute_jax.kernel.geometry import Plane  # noqa: E402
from shiproute_jax.kernel.land import empty_land  # noqa: E402
from shiproute_jax.kernel.moves import Context  # noqa: E402
from shiproute_jax.kernel.power import DEFAULT_COEFFICIENTS, PowerCoefficients  # noqa: E402
from shiproute_jax.kernel.route import pad_route, straight_route  # noqa: E402
from shiproute_jax.kernel.speed_loss import KwonSpeedLoss, ShipParticulars  # noqa: E402
from shiproute_jax.kernel.tempering import Schedule, TemperingConfig, build_chains, init_state, tempering_round  # noqa: E402

VARIANTS = ("constant", "currents", "speed loss", "both", "energy", "voyage")
VOYAGE_VARIANTS = ("energy", "voyage")
LENGTH_NM = 100.0


def sea_field(nt=49, n=128) -> Field:
    """Waves and wind that change over two days (the gridded field of the kernel benchmark)."""
    x = np.linspace(-20, 120, n)
    y = np.linspace(-70, 70, n)
    hours = np.linspace(0, 48, nt)
    gx, gy = np.meshgrid(x, y)
    values = np.zeros((nt, n, n, 4))
    for i, h in enumerate(hours):
        values[i, ..., 0] = np.sin(gx / 30 + h / 10)
        values[i, ..., 1] = 1.5 + np.cos(gy / 25 - h / 12)
        values[i, ..., 2] = 5 * np.cos(gx / 40)
        values[i, ..., 3] = 3.0
    return Field(x, y, hours, values)


def current_field(nt=25, n=64) -> Field:
    """A current (knots) that swirls and changes over two days, on a grid of its own."""
    x = np.linspace(-30.0, 130.0, n)
    y = np.linspace(-80.0, 80.0, n)
    hours = np.linspace(0.0, 48.0, nt)
    gx, gy = np.meshgrid(x, y)
    values = np.zeros((nt, n, n, 2))
    for i, h in enumerate(hours):
        values[i, ..., 0] = 1.2 * np.sin(gy / 35.0 + h / 9.0)
        values[i, ..., 1] = 0.8 * np.cos(gx / 28.0 - h / 14.0)
    return Field(x, y, hours, values)


def variant_model(name: str, samples_per_leg: int):
    sea = sea_field()
    field = sea._replace(current=current_field()) if name in ("currents", "both") else sea
    loss = KwonSpeedLoss(has_wind=True) if name in ("speed loss", "both") else None
    voyage = name in VOYAGE_VARIANTS
    model = CostModel(
        geometry=Plane(),
        comfort="beam",
        layout=field_layout(field),
        samples_per_leg=samples_per_leg,
        speed_loss=loss,
        power=voyage,
        free_speed=voyage,
        deadline=name == "voyage",
        limits=name == "voyage",
    )
    return field, model


def voyage_params(G: int) -> VoyageParams:
    """SWOPP3 power, energy weighed, speeds in [6, 16] kn; an arrival and a wave limit that most routes keep."""
    full = lambda v: jnp.full((G,), v, jnp.float32)  # noqa: E731
    coefficients = PowerCoefficients(*(full(DEFAULT_COEFFICIENTS[k]) for k in ("K_h", "K_a", "A_w", "K_w")))
    return VoyageParams(
        energy_weight=full(0.5),
        power=coefficients,
        arrival_hours=full(11.0),
        late_weight=full(5.0),
        max_wave_height=full(2.4),
        max_wind=full(np.inf),
        limit_weight=full(5.0),
        min_speed=full(6.0),
        max_speed=full(16.0),
    )


def prepare(name: str, chains: int, capacity: int, samples_per_leg: int, steps: int) -> dict:
    """The variant's batch, compiled and run once: a dict with ``run()`` (one timed round) and its figures."""
    K = 8
    G = max(1, chains // K)
    field, model = variant_model(name, samples_per_leg)
    spacing = LENGTH_NM / (capacity - 1)
    route = straight_route(np.array([0.0, 0.0]), np.array([LENGTH_NM, 0.0]), spacing, model.geometry)
    points, count = pad_route(route, capacity)
    ship = None
    if model.speed_loss is not None:
        ship = ShipParticulars(jnp.full((G,), 150.0), jnp.full((G,), 0.7), jnp.full((G,), 20000.0))
    params = CostParams(
        time_weight=jnp.full((G,), 0.5),
        comfort_weight=jnp.full((G,), 0.5),
        speed=jnp.full((G,), 10.0),
        Zw=jnp.broadcast_to(jnp.eye(2), (G, 2, 2)),
        Zv=jnp.broadcast_to(0.1 * jnp.eye(2), (G, 2, 2)),
        departure_offset=jnp.zeros((G,)),
        land_weight=jnp.zeros((G,)),
        ship=ship,
        voyage=voyage_params(G) if name in VOYAGE_VARIANTS else None,
    )
    land = type(empty_land())(*(jnp.asarray(a, jnp.float32) for a in empty_land()))
    context = Context(params=params, field=field.astype(jnp.float32), land=land)
    pts = jnp.broadcast_to(jnp.asarray(points, jnp.float32), (G, K, capacity, 2))
    cnt = jnp.full((G, K), count, jnp.int32)
    state = init_state(
        jnp.stack([jax.random.PRNGKey(g) for g in range(G)]),
        build_chains(pts, cnt, jnp.float32(spacing), context, model, False),
    )
    schedule = Schedule(
        temperature=jnp.broadcast_to(jnp.geomspace(1e-4, 1e-1, K), (G, K)),
        step_nm=jnp.full((G, K), 0.3),
        bump_nm=jnp.full((G, K), 0.6),
        guided_fraction=jnp.float32(0.3),
        bump_fraction=jnp.float32(1.0),
        max_leg_nm=jnp.float32(4 * spacing),
        speed_step=jnp.full((G, K), 0.05) if name in VOYAGE_VARIANTS else None,
    )
    config = TemperingConfig(steps_per_round=steps, move="sweep", speed_moves_per_step=int(name in VOYAGE_VARIANTS))
    t0 = time.perf_counter()
    state, stats = tempering_round(state, schedule, context, config, model, False)
    jax.block_until_ready(state)
    record = dict(variant=name, chains=G * K, compile_s=time.perf_counter() - t0, times=[], state=state)
    record["run"] = functools.partial(timed_round, record, schedule, context, config, model)
    return record


def timed_round(record: dict, schedule, context, config, model) -> None:
    """One round from the record's state; its time, proposals and feasible share go into the record."""
    t0 = time.perf_counter()
    state, stats = tempering_round(record["state"], schedule, context, config, model, False)
    jax.block_until_ready(state)
    record["times"].append(time.perf_counter() - t0)
    # A speed move is a proposal too: it prices a whole route, as a bump does.
    proposals = float(stats.proposals) + float(np.sum(np.asarray(stats.speed_proposed)))
    record.update(state=state, proposals=proposals, feasible=float(np.mean(np.asarray(state.chains.feasible))))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", type=int, default=128)
    parser.add_argument("--capacity", type=int, default=64)
    parser.add_argument("--samples-per-leg", type=int, default=4)
    parser.add_argument("--steps", type=int, default=10, help="compiled steps per timed round")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    print(
        f"device: {jax.devices()[0].device_kind}; {args.chains} chains, {args.capacity} waypoints, "
        f"Q = {args.samples_per_leg}, {args.steps} steps per round\n"
    )
    print("| kernel | compile s | round s | proposals/s | time per proposal vs constant speed | chains feasible |")
    print("|---|---|---|---|---|---|")
    records = [prepare(name, args.chains, args.capacity, args.samples_per_leg, args.steps) for name in VARIANTS]
    for _ in range(args.repeats):
        for record in records:
            record["run"]()
    baseline = None
    for r in records:
        round_s = float(np.median(r["times"]))
        rate = r["proposals"] / round_s
        baseline = baseline or rate
        print(
            f"| {r['variant']} | {r['compile_s']:.2f} | {round_s:.3f} | {rate:.3g} | "
            f"{baseline / rate:.2f}x | {r['feasible']:.2f} |"
        )
    print(f"\nload average (1, 5, 15 min): {', '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
