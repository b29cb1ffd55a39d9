"""evaluate and compare: routes read back from every format solve writes, the legs table, --snap-ends.

Quick tests price hand-made routes (no optimising); the round trip through a
real solve's --gpx and --csv is a slow test (CI runs it).
"""

import json
import math

import numpy as np
import pytest
from test_cli import SCENARIO as CLI_SCENARIO
from test_cli import run

from shiproute_jax.io.route_files import read_route_file
from shiproute_jax.loading import load_problem

# The command-line tests' beam-sea plane scenario, with a departure date-time (for the legs' ISO times).
SCENARIO = CLI_SCENARIO.replace("alpha = 0.88\n", 'alpha = 0.88\ndeparture = "2026-03-01T06:00:00"\n', 1)

ISLAND = {
    "type": "Feature",
    "properties": {},
    "geometry": {"type": "Polygon", "coordinates": [[[-3, -3], [2, -3], [2, 3], [-3, 3], [-3, -3]]]},
}


@pytest.fixture()
def scenario(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text(SCENARIO)
    return path


def _zigzag(n=21, amplitude=3.0):
    x = np.linspace(0.0, 100.0, n)
    y = amplitude * np.sin(np.arange(n) * 1.3)
    y[0] = y[-1] = 0.0
    return np.stack([x, y], axis=-1)


def _write_gpx(path, latlon, speeds=None):
    points = []
    for i, (lat, lon) in enumerate(latlon):
        extension = ""
        if speeds is not None and i < len(speeds):
            speed = f'<v:speed_kn xmlns:v="urn:shiproute_jax:gpx:voyage:1">{float(speeds[i])!r}</v:speed_kn>'
            extension = f"<extensions>{speed}</extensions>"
        points.append(f'<rtept lat="{float(lat)!r}" lon="{float(lon)!r}">{extension}</rtept>')
    path.write_text(
        '<?xml version="1.0"?><gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1"><rte>'
        + "".join(points)
        + "</rte></gpx>"
    )


def test_a_route_reads_the_same_from_json_geojson_gpx_and_csv(tmp_path):
    route = _zigzag()
    speeds = [float(v) for v in np.linspace(8.0, 12.0, route.shape[0] - 1)]
    (tmp_path / "r.json").write_text(json.dumps({"route": route.tolist(), "speeds_kn": speeds}))
    feature = {"type": "LineString", "coordinates": route.tolist()}
    (tmp_path / "r.geojson").write_text(json.dumps({"type": "Feature", "geometry": feature, "properties": {}}))
    _write_gpx(tmp_path / "r.gpx", np.stack([route[:, 1] / 60.0, route[:, 0] / 60.0], axis=-1), speeds)
    rows = ["index,x,y,eta_hours,speed_kn"] + [
        f"{i},{float(x)!r},{float(y)!r},0,{repr(speeds[i]) if i < len(speeds) else ''}"
        for i, (x, y) in enumerate(route)
    ]
    (tmp_path / "r.csv").write_text("\n".join(rows) + "\n")
    for name in ("r.json", "r.gpx", "r.csv"):
        points, read_speeds = read_route_file(tmp_path / name, "plane")
        np.testing.assert_allclose(points, route, rtol=0, atol=1e-12)
        np.testing.assert_allclose(read_speeds, speeds, rtol=1e-15)
    points, read_speeds = read_route_file(tmp_path / "r.geojson", "plane")
    np.testing.assert_allclose(points, route, atol=0)
    assert read_speeds is None


def test_a_gpx_track_and_a_sphere_csv_are_read_as_lon_lat(tmp_path):
    gpx = tmp_path / "t.gpx"
    gpx.write_text(
        '<gpx xmlns="http://www.topografix.com/GPX/1/0" version="1.0"><trk><trkseg>'
        '<trkpt lat="40.5" lon="22.9"/><trkpt lat="38.0" lon="24.0"/><trkpt lat="35.2" lon="25.7"/>'
        "</trkseg></trk></gpx>"
    )
    points, speeds = read_route_file(gpx, "sphere")
    assert points.tolist() == [[22.9, 40.5], [24.0, 38.0], [25.7, 35.2]] and speeds is None
    csv = tmp_path / "s.csv"
    csv.write_text("index,lon,lat,eta_hours\n0,22.9,40.5,0\n1,25.7,35.2,10\n")
    assert read_route_file(csv, "sphere")[0].tolist() == [[22.9, 40.5], [25.7, 35.2]]
    assert read_route_file(csv, None)[0].tolist() == [[22.9, 40.5], [25.7, 35.2]]


@pytest.mark.parametrize(
    "name, text, named",
    [
        ("a.gpx", "<gpx><rte>", "not valid GPX"),
        ("a.gpx", "<kml></kml>", "root element is <kml>"),
        ("a.gpx", "<gpx version='1.1'></gpx>", "no route found"),
        (
            "a.gpx",
            '<gpx><rte><rtept lat="1" lon="x"/><rtept lat="1" lon="2"/></rte></gpx>',
            "GPX point 0 has lon = 'x'",
        ),
        ("a.gpx", '<gpx><rte><rtept lat="1" lon="2"/></rte></gpx>', "at least two"),
        ("a.csv", "", "empty CSV"),
        ("a.csv", "index,lon,lat\n0,1,2\n1,3,4\n", "needs x,y columns, got 'index,lon,lat' (a sphere route?)"),
        ("a.csv", "x,y\n0,0\n1,nan\n", "line 3, column y = 'nan' is not a number"),
        ("a.csv", "x,y\n0,0\n5\n", "line 3, column y = '' is not a number"),
        ("a.csv", "x,y\n0,0\n", "at least two"),
        ("a.csv", "x,y,speed_kn\n0,0,0.05\n100,0,\n", "speeds_kn[0] = 0.05 kn is outside"),
    ],
)
def test_broken_gpx_and_csv_route_files_get_one_line_errors(scenario, tmp_path, capsys, name, text, named):
    path = tmp_path / name
    path.write_text(text)
    code, _, err = run(["evaluate", scenario, path], capsys)
    assert code == 2 and named in err and str(path) in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_the_legs_table_adds_up_to_the_route_and_names_the_legs_that_break_the_rule(scenario, tmp_path, capsys):
    coarse = tmp_path / "coarse.json"
    coarse.write_text(json.dumps({"route": [[0.0, 0.0], [40.0, 3.0], [41.0, 3.0], [100.0, 0.0]]}))
    code, out, err = run(["evaluate", scenario, coarse, "--legs"], capsys)
    assert code == 0, err
    payload = json.loads(out)
    legs = payload["legs"]
    assert [leg["leg"] for leg in legs] == [0, 1, 2]
    assert sum(leg["length_nm"] for leg in legs) == pytest.approx(payload["length_nm"], rel=1e-12)
    assert sum(leg["hours"] for leg in legs) == pytest.approx(payload["T"], rel=1e-12)
    assert sum(leg["cost"] for leg in legs) == pytest.approx(payload["S"], rel=1e-9)
    assert legs[1]["from"] == [40.0, 3.0] and legs[1]["length_nm"] == pytest.approx(1.0)
    assert legs[0]["arrives_hours"] == legs[1]["departs_hours"]
    assert legs[0]["departs"] == "2026-03-01T06:00:00Z" and legs[-1]["arrives"].startswith("2026-03-01T")
    assert payload["waypoint_rule"] == {"kept": False, "spacing_nm": 5.0, "long_legs": [0, 2], "short_legs": [1]}
    assert [leg["note"] for leg in legs] == ["over 2 L_d", "under L_d / 2", "over 2 L_d"]
    table = err.splitlines()
    assert table[0].split()[:3] == ["leg", "nm", "hours"] and len(table) == 1 + 3 + 1  # heading, legs, rule note
    fine = tmp_path / "fine.json"
    fine.write_text(json.dumps({"route": [[5.0 * k, 0.0] for k in range(21)]}))
    code, out, _ = run(["evaluate", scenario, fine, "--legs"], capsys)
    assert json.loads(out)["waypoint_rule"]["kept"] is True
    code, out, _ = run(["evaluate", scenario, fine], capsys)
    assert "legs" not in json.loads(out) and "waypoint_rule" not in json.loads(out)


def test_snap_ends_moves_ends_within_5_nm_and_refuses_further(tmp_path, capsys):
    (tmp_path / "island.geojson").write_text(json.dumps(ISLAND))
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO + '\n[obstacles]\nfile = "island.geojson"\n')
    snapping = tmp_path / "snapping.toml"
    snapping.write_text(path.read_text() + "snap = true\n")
    route = tmp_path / "route.json"
    # The raw start (0, 0) is inside the island; its snapped point is 2 nm east, on the island's edge.
    route.write_text(json.dumps({"route": [[0.0, 0.0], [50.0, 8.0], [100.0, 0.0]]}))
    code, _, err = run(["evaluate", path, route], capsys)
    assert code == 2 and "inside" in err, err
    code, out, err = run(["evaluate", path, route, "--snap-ends"], capsys)
    assert code == 0, err
    snapped = load_problem(snapping).start  # just east of the island's edge (x = 2)
    assert 2.0 < snapped[0] < 2.1 and snapped[1] == pytest.approx(0.0, abs=1e-9)
    assert f"--snap-ends moved the route's start {snapped[0]:.3f} nm" in err
    expected = math.hypot(50.0 - snapped[0], 8.0) + math.hypot(50.0, 8.0)
    assert json.loads(out)["length_nm"] == pytest.approx(expected, rel=1e-9)
    # The end: 4.99 nm off is moved (the last valid value), 5.01 nm off is refused (the first invalid one).
    for off, expected in ((4.99, 0), (5.01, 2)):
        route.write_text(json.dumps({"route": [[0.0, 0.0], [50.0, 8.0], [100.0 + off, 0.0]]}))
        code, _, err = run(["evaluate", path, route, "--snap-ends"], capsys)
        assert code == expected, err
    assert "5.010 nm from the scenario's end, more than 5 nm" in err and len(err.strip().splitlines()) == 1


def test_compare_prices_routes_side_by_side_and_draws_them(scenario, tmp_path, capsys):
    straight, zigzag = tmp_path / "straight.json", tmp_path / "zigzag.csv"
    straight.write_text(json.dumps({"route": [[5.0 * k, 0.0] for k in range(21)]}))
    zigzag.write_text("x,y\n" + "\n".join(f"{float(x)!r},{float(y)!r}" for x, y in _zigzag()) + "\n")
    table, plot = tmp_path / "table.json", tmp_path / "map.png"
    code, out, err = run(["compare", scenario, straight, zigzag, "--out", table, "--plot", plot], capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].split()[0] == "route" and lines[1].startswith("straight.json") and lines[2].startswith("zigzag.csv")
    rows = json.loads(table.read_text())["routes"]
    assert [row["name"] for row in rows] == ["straight.json", "zigzag.csv"]
    assert rows[0]["S_vs_first"] == 0.0
    assert rows[1]["S_vs_first"] == pytest.approx(rows[1]["S"] / rows[0]["S"] - 1.0, rel=1e-12)
    for row, route in zip(rows, (straight, zigzag)):
        code, out, _ = run(["evaluate", scenario, route], capsys)
        assert json.loads(out)["S"] == row["S"]
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "extra, named",
    [
        ((), "give two or more routes"),
        (("straight.json", "--out", "straight.json"), "--out 'straight.json' is route file"),
        (("straight.json", "--out", "t.json", "--plot", "t.json"), "--out and --plot name the same file"),
    ],
)
def test_compare_refuses_one_route_and_outputs_that_are_inputs(scenario, tmp_path, capsys, monkeypatch, extra, named):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "straight.json").write_text(json.dumps({"route": [[0.0, 0.0], [100.0, 0.0]]}))
    code, _, err = run(["compare", scenario, "straight.json", *extra], capsys)
    assert code == 2 and named in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.slow  # a real solve, then every export read back: CI runs it (make test-slow)
def test_solve_exports_read_back_with_the_same_cost(scenario, tmp_path, capsys):
    out, gpx, csv, geojson = (tmp_path / name for name in ("r.json", "r.gpx", "r.csv", "r.geojson"))
    code, _, err = run(
        ["solve", scenario, "--out", out, "--gpx", gpx, "--csv", csv, "--geojson", geojson, "-q"], capsys
    )
    assert code == 0, err
    expected = json.loads(out.read_text())["cost"]["S"]
    for route in (out, gpx, csv, geojson):
        code, printed, err = run(["evaluate", scenario, route], capsys)
        assert code == 0, err
        assert json.loads(printed)["S"] == pytest.approx(expected, rel=1e-6), route
