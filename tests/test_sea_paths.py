"""A port pair is refused only when no sea path joins it, judged by an independent connectivity check.

The oracle is benchmarks/reference/connectivity.py: the field's box minus the
union of the grown coast polygons (shapely), split into its connected parts.
"""

import os
import re
import subprocess
import sys

import numpy as np
import pytest
from shapely.geometry import Polygon

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO_ROOT)

import shiproute_jax as sr  # noqa: E402
from benchmarks.reference.connectivity import SeaAreas  # noqa: E402
from shiproute_jax.errors import InfeasibleProblemError, ShiprouteError  # noqa: E402
from shiproute_jax.evaluation import evaluate_exact  # noqa: E402
from shiproute_jax.seeding import initial_routes  # noqa: E402

DEMO = os.path.join(REPO_ROOT, "shiproute_jax", "data", "demo_aegean.toml")
# A ring of land around a lagoon: (0, 0)-(100, 100) minus the lagoon (30, 30)-(70, 70).
RING = Polygon([(20, 20), (80, 20), (80, 80), (20, 80)], [[(35, 35), (65, 35), (65, 65), (35, 65)]])
NO_PATH = "no sea path|no route can join them"  # a basin cut off by land; a lagoon inside an obstacle's hole
FAST = sr.OptimiserConfig(rounds=2, steps_per_round=5, temperatures=4)


def _lagoon_problem(start, end):
    return sr.create_problem(start, end, wave=[0.0, 1.0], spacing=5.0, obstacles=[RING], optimiser=FAST)


def test_a_lagoon_cut_off_by_land_is_refused_with_a_reason():
    with pytest.raises(ShiprouteError, match=NO_PATH) as raised:
        sr.solve(_lagoon_problem([50.0, 50.0], [5.0, 5.0]), seed=0)
    assert "\n" not in str(raised.value)


def test_the_command_line_says_so_in_one_line(tmp_path):
    obstacles = tmp_path / "ring.geojson"
    ring = [list(map(float, c)) for c in RING.exterior.coords]
    hole = [list(map(float, c)) for c in RING.interiors[0].coords]
    obstacles.write_text(
        '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {}, '
        f'"geometry": {{"type": "Polygon", "coordinates": [{ring}, {hole}]}}}}]}}'
    )
    scenario = tmp_path / "lagoon.toml"
    scenario.write_text(f"""
geometry = "plane"
start = [50.0, 50.0]
end = [5.0, 5.0]
speed = 10.0
alpha = 0.5
[field]
wave = [0.0, 1.0]
[obstacles]
file = "{obstacles.name}"
[waypoints]
spacing = 5.0
[optimiser]
rounds = 2
steps_per_round = 5
""")
    run = subprocess.run(
        [sys.executable, "-m", "shiproute_jax.cli", "solve", str(scenario), "--out", str(tmp_path / "r.json")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 2, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and re.search(NO_PATH, lines[0]) and "Traceback" not in run.stderr, run.stderr
    assert not (tmp_path / "r.json").exists()


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_a_pair_around_the_lagoon_is_solved():
    problem = _lagoon_problem([5.0, 50.0], [95.0, 50.0])
    result = sr.solve(problem, seed=0)
    assert result.feasible


def _water_points(areas: SeaAreas, box, rng, count):
    xmin, xmax, ymin, ymax = box
    points = []
    while len(points) < count:
        p = (rng.uniform(xmin, xmax), rng.uniform(ymin, ymax))
        if areas.component(p) is not None:
            points.append(p)
    return points


@pytest.mark.slow
def test_port_pairs_in_the_shipped_box_solve_or_truly_have_no_sea_path():
    base = sr.load_problem(DEMO)
    polygons = [g for p in base.obstacles for g in getattr(p, "geoms", [p])]
    extent = (float(base.field.x[0]), float(base.field.x[-1]), float(base.field.y[0]), float(base.field.y[-1]))
    areas = SeaAreas(extent, polygons)
    rng = np.random.default_rng(20261216)
    points = _water_points(areas, extent, rng, 12)
    # Also a point in a sea area other than the main one, where one exists (a basin the coast closes off).
    main = max(range(len(areas)), key=lambda i: areas.parts[i].area)
    others = [part for i, part in enumerate(areas.parts) if i != main and part.area > 1e-4]
    if others:
        points.append(tuple(others[0].representative_point().coords[0]))
    pairs = [(points[i], points[i + 1]) for i in range(0, len(points) - 1, 2)]
    if others:
        pairs.append((points[0], points[-1]))
    checked = {"connected": 0, "separate": 0}
    for a, b in pairs:
        problem = base.replace(start=np.asarray(a), end=np.asarray(b), snapped=())
        if areas.same_sea(a, b):
            seeds = initial_routes(problem)
            costs = [evaluate_exact(problem, s.polyline) for s in seeds]
            assert any(c.clear_of_land for c in costs), (a, b)
            checked["connected"] += 1
        else:
            with pytest.raises(InfeasibleProblemError, match="no sea path"):
                initial_routes(problem)
            checked["separate"] += 1
    assert checked["connected"] >= 5, checked


def test_a_wall_across_the_sea_gets_a_clear_message_not_a_hang(tmp_path):
    # A wall from y = -1e6 to 1e6 nm between the ports: the way round is 2e6 nm (20,000 times the straight line).
    (tmp_path / "wall.geojson").write_text(
        '{"type": "FeatureCollection", "features": [{"type": "Feature", '
        '"properties": {}, "geometry": {"type": "Polygon", "coordinates": '
        "[[[49, -1000000], [51, -1000000], [51, 1000000], [49, 1000000], [49, -1000000]]]}}]}"
    )
    scenario = tmp_path / "wall.toml"
    scenario.write_text(
        'start = [0.0, 0.0]\nend = [100.0, 0.0]\n[field]\nwave = [0.0, 1.0]\n[obstacles]\nfile = "wall.geojson"\n'
    )
    run = subprocess.run(
        [sys.executable, "-m", "shiproute_jax.cli", "solve", str(scenario), "--out", str(tmp_path / "r.json")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 2, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "times the straight line" in lines[0] and "waypoints.capacity" in lines[0], run.stderr
