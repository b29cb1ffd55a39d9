"""Route exports (SPEC section 7): GeoJSON, GPX, CSV, parsed back with standard libraries."""

from __future__ import annotations

import csv
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import xarray as xr
from builders import make_diagnostics

from shiproute_jax.errors import ShiprouteError
from shiproute_jax.io import export
from shiproute_jax.loading import create_problem
from shiproute_jax.results import Result

GPX_NS = "http://www.topografix.com/GPX/1/1"
NS = {"gpx": GPX_NS}


def make_result(route, speed=10.0, alpha=0.5, geometry="plane", initial=None) -> Result:
    """A plausible Result built by hand (no solver): plane or sphere lengths, leg costs."""
    route = np.asarray(route, dtype=np.float64)
    if geometry == "sphere":
        lon, lat = np.radians(route[:, 0]), np.radians(route[:, 1])
        a = np.sin(np.diff(lat) / 2) ** 2 + np.cos(lat[:-1]) * np.cos(lat[1:]) * np.sin(np.diff(lon) / 2) ** 2
        lengths = 2 * 3440.065 * np.arcsin(np.sqrt(a))
    else:
        lengths = np.hypot(*np.diff(route, axis=0).T)
    hours = lengths / speed
    eta = np.concatenate([[0.0], np.cumsum(hours)])
    comfort = 0.1 * lengths
    leg_cost = alpha * hours + (1 - alpha) * comfort
    cost = {
        "S": float(leg_cost.sum()),
        "T": float(hours.sum()),
        "C": float(comfort.sum()),
        "length_nm": float(lengths.sum()),
    }
    if initial is None:
        initial = [np.array([route[0], route[-1]]), np.array([route[0], route[len(route) // 2] + 1.0, route[-1]])]
    return Result(
        route=route,
        eta_hours=eta,
        cost=cost,
        feasible=True,
        initial_routes=len(initial),
        evaluations=3000,
        wall_seconds=1.5,
        seed=7,
        leg_length_nm=lengths,
        leg_cost=leg_cost,
        families=[
            {"name": f"fam{i}", "S": cost["S"], "feasible": True, "initial_S": cost["S"]} for i in range(len(initial))
        ],
        best_family="fam1",
        diagnostics=make_diagnostics(),
        initial_polylines=initial,
        alpha=alpha,
    )


def plane_route(n=6):
    x = np.linspace(0.0, 100.0, n)
    return np.stack([x, 10.0 * np.sin(np.pi * x / 100.0)], axis=-1)


def sphere_dataset(times=None):
    lon = np.arange(22.0, 26.01, 0.5)
    lat = np.arange(35.0, 41.01, 0.5)
    shape = (lat.size, lon.size)
    u = np.add.outer(0.1 * (lat - 35.0), np.ones(lon.size))
    v = np.add.outer(np.ones(lat.size), 0.2 * (lon - 22.0))
    dims = ("latitude", "longitude")
    coords = {"longitude": lon, "latitude": lat}
    if times is not None:
        coords["time"] = times
        factor = np.arange(len(times), dtype=float)[:, None, None] + 1.0
        u, v, dims = u[None] * factor, v[None] * factor, ("time",) + dims
    assert u.shape[-2:] == shape
    return xr.Dataset({"wave_u": (dims, u), "wave_v": (dims, v)}, coords=coords)


SPHERE_ROUTE = np.array([[23.0, 40.0], [23.5, 39.0], [24.2, 38.0], [24.8, 36.8], [25.5, 35.5]])


@pytest.fixture(scope="module")
def plane():
    problem = create_problem([0, 0], [100, 0], wave=[0, 2])
    return problem, make_result(plane_route())


@pytest.fixture(scope="module")
def plane_departed():
    problem = create_problem([0, 0], [100, 0], wave=[0, 2], departure="2026-01-15T06:00:00")
    return problem, make_result(plane_route())


@pytest.fixture(scope="module")
def sphere():
    times = np.array(["2026-01-15T00:00", "2026-01-15T12:00", "2026-01-16T00:00"], dtype="datetime64[ns]")
    problem = create_problem(
        SPHERE_ROUTE[0],
        SPHERE_ROUTE[-1],
        field=sphere_dataset(times),
        geometry="sphere",
        departure="2026-01-15T03:00:00",
    )
    return problem, make_result(SPHERE_ROUTE, geometry="sphere")


# --------------------------------------------------------------------------
# JSON


def test_result_json_is_to_json(plane, tmp_path):
    _, result = plane
    assert export.result_json(result) == result.to_json()
    path = export.write_json(tmp_path / "r.json", result)
    assert json.loads(path.read_text())["route"] == result.route.tolist()


# --------------------------------------------------------------------------
# GeoJSON


def check_route_feature(document, result):
    assert document["type"] == "FeatureCollection"
    first = document["features"][0]
    assert first["type"] == "Feature"
    assert first["geometry"]["type"] == "LineString"
    coordinates = first["geometry"]["coordinates"]
    assert len(coordinates) == len(result.route)
    np.testing.assert_allclose(coordinates, result.route)
    props = first["properties"]
    np.testing.assert_allclose(props["eta_hours"], result.eta_hours)
    assert set(props["cost"]) == {"S", "T", "C", "length_nm"}
    for key in ("S", "T", "C", "length_nm"):
        assert props["cost"][key] == pytest.approx(result.cost[key])
        assert props[key] == pytest.approx(result.cost[key])
    assert props["feasible"] is True
    assert props["seed"] == 7
    assert props["alpha"] == pytest.approx(0.5)
    assert props["best_family"] == "fam1"
    return props


def test_geojson_plane(plane, tmp_path):
    problem, result = plane
    path = tmp_path / "route.geojson"
    assert export.write_geojson(path, result, problem) == path
    document = json.loads(path.read_text())
    props = check_route_feature(document, result)
    assert "eta" not in props  # no departure
    assert props["geometry"] == "plane"
    points = [f for f in document["features"] if f["geometry"]["type"] == "Point"]
    assert [f["properties"]["index"] for f in points] == list(range(len(result.route)))
    assert points[-1]["properties"]["leg_cost"] is None
    assert points[0]["properties"]["leg_cost"] == pytest.approx(result.leg_cost[0])
    assert points[2]["properties"]["eta_hours"] == pytest.approx(result.eta_hours[2])
    initial = [f for f in document["features"] if f["properties"].get("role") == "initial"]
    assert len(initial) == len(result.initial_polylines)
    assert all(f["geometry"]["type"] == "LineString" for f in initial)
    assert [f["properties"]["family"] for f in initial] == ["fam0", "fam1"]


def test_geojson_without_problem_or_extras(plane):
    _, result = plane
    document = export.route_geojson(result, waypoints=False, initial=False)
    check_route_feature(document, result)
    assert len(document["features"]) == 1
    json.dumps(document, allow_nan=False)


def test_geojson_eta_iso(plane_departed, sphere):
    problem, result = plane_departed
    props = export.route_geojson(result, problem)["features"][0]["properties"]
    assert props["departure"] == "2026-01-15T06:00:00Z"
    assert len(props["eta"]) == len(result.route)
    assert props["eta"][0] == "2026-01-15T06:00:00Z"
    # The last ETA: 6 h + T, to the second.
    expected = np.datetime64("2026-01-15T06:00:00") + np.timedelta64(int(round(result.eta_hours[-1] * 3600)), "s")
    assert props["eta"][-1] == str(expected) + "Z"
    problem, result = sphere
    document = export.route_geojson(result, problem)
    props = check_route_feature(document, result)
    assert props["eta"][0] == "2026-01-15T03:00:00Z"
    assert props["geometry"] == "sphere"
    # [lon, lat] order on the sphere.
    assert document["features"][0]["geometry"]["coordinates"][0] == [23.0, 40.0]


def test_geojson_nonfinite_is_null(plane):
    _, result = plane
    broken = make_result(plane_route())
    broken.cost = dict(result.cost, S=float("inf"))
    document = export.route_geojson(broken)
    text = json.dumps(document, allow_nan=False)
    assert json.loads(text)["features"][0]["properties"]["S"] is None


# --------------------------------------------------------------------------
# GPX


def parse_gpx(path):
    root = ET.parse(path).getroot()
    assert root.tag == f"{{{GPX_NS}}}gpx"
    assert root.get("version") == "1.1"
    assert root.get("creator") == "shiproute_jax"
    points = root.findall("gpx:rte/gpx:rtept", NS)
    return root, points


def test_gpx_plane_mapping(plane, tmp_path):
    problem, result = plane
    path = tmp_path / "route.gpx"
    export.write_gpx(path, result, problem)
    root, points = parse_gpx(path)
    assert len(root.findall("gpx:rte", NS)) == 1
    assert len(points) == len(result.route)
    lat = np.array([float(p.get("lat")) for p in points])
    lon = np.array([float(p.get("lon")) for p in points])
    np.testing.assert_allclose(lat, result.route[:, 1] / 60.0, atol=1e-8)
    np.testing.assert_allclose(lon, result.route[:, 0] / 60.0, atol=1e-8)
    assert [p.find("gpx:name", NS).text for p in points] == [f"WP{i:03d}" for i in range(len(points))]
    assert all(p.find("gpx:time", NS) is None for p in points)  # no departure: no time
    description = root.find("gpx:rte/gpx:desc", NS).text
    assert "lat = y/60" in description and "lon = x/60" in description


def test_gpx_sphere_times(sphere, tmp_path):
    problem, result = sphere
    path = tmp_path / "route.gpx"
    export.write_gpx(path, result, problem)
    _, points = parse_gpx(path)
    assert len(points) == len(result.route)
    np.testing.assert_allclose([float(p.get("lat")) for p in points], SPHERE_ROUTE[:, 1], atol=1e-8)
    np.testing.assert_allclose([float(p.get("lon")) for p in points], SPHERE_ROUTE[:, 0], atol=1e-8)
    times = [p.find("gpx:time", NS).text for p in points]
    assert times[0] == "2026-01-15T03:00:00Z"
    assert all(t.endswith("Z") for t in times)
    # The time element precedes the name (GPX 1.1 wptType order).
    assert [child.tag.split("}")[1] for child in points[0]] == ["time", "name"]


def test_gpx_sphere_wraps_longitude(sphere):
    problem, _ = sphere
    route = SPHERE_ROUTE.copy()
    route[:, 0] += 360.0  # a 0..360 convention for the same places
    text = export.route_gpx(make_result(route, geometry="sphere"), problem)
    root = ET.fromstring(text)
    lon = [float(p.get("lon")) for p in root.findall("gpx:rte/gpx:rtept", NS)]
    np.testing.assert_allclose(lon, SPHERE_ROUTE[:, 0], atol=1e-8)


def test_gpx_read_by_gpxpy(sphere, plane, tmp_path):
    gpxpy = pytest.importorskip("gpxpy")
    problem, result = sphere
    path = export.write_gpx(tmp_path / "sphere.gpx", result, problem)
    gpx = gpxpy.parse(path.read_text())
    assert gpx.creator == "shiproute_jax"
    assert len(gpx.routes) == 1
    pts = gpx.routes[0].points
    assert len(pts) == len(result.route)
    assert pts[1].latitude == pytest.approx(39.0)
    assert pts[1].longitude == pytest.approx(23.5)
    assert pts[0].name == "WP000"
    assert pts[0].time.year == 2026 and pts[0].time.hour == 3
    assert pts[0].time.utcoffset().total_seconds() == 0
    problem, result = plane
    gpx = gpxpy.parse(export.route_gpx(result, problem))
    assert len(gpx.routes[0].points) == len(result.route)
    assert gpx.routes[0].points[-1].longitude == pytest.approx(100.0 / 60.0)
    assert gpx.routes[0].points[-1].time is None


def test_gpx_plane_out_of_latitude_range():
    far = make_result(np.array([[0.0, 0.0], [0.0, 6000.0]]))
    with pytest.raises(ShiprouteError, match="latitude"):
        export.route_gpx(far, create_problem([0, 0], [0, 6000], wave=[0, 1]))


# --------------------------------------------------------------------------
# CSV


def read_csv(path):
    with open(path, newline="") as handle:
        return list(csv.reader(handle))


def test_csv_plane(plane, tmp_path):
    problem, result = plane
    path = export.write_csv(tmp_path / "route.csv", result, problem)
    rows = read_csv(path)
    assert rows[0] == ["index", "x", "y", "eta_hours", "leg_length_nm", "leg_cost"]
    body = rows[1:]
    assert len(body) == len(result.route)
    for i, row in enumerate(body):
        assert int(row[0]) == i
        assert float(row[1]) == result.route[i, 0]  # full precision
        assert float(row[2]) == result.route[i, 1]
        assert float(row[3]) == pytest.approx(result.eta_hours[i])
        if i < len(body) - 1:
            assert float(row[4]) == pytest.approx(result.leg_length_nm[i])
            assert float(row[5]) == pytest.approx(result.leg_cost[i])
    assert body[-1][4:] == ["", ""]
    # Without a problem the columns are x, y.
    assert read_csv(export.write_csv(tmp_path / "plain.csv", result))[0][1:3] == ["x", "y"]


def test_csv_sphere_columns(sphere, tmp_path):
    problem, result = sphere
    rows = read_csv(export.write_csv(tmp_path / "route.csv", result, problem))
    assert rows[0] == ["index", "lon", "lat", "eta_hours", "leg_length_nm", "leg_cost"]
    assert len(rows) == len(result.route) + 1
    assert [float(v) for v in rows[1][1:3]] == [23.0, 40.0]
    assert sum(float(r[4]) for r in rows[1:-1]) == pytest.approx(result.cost["length_nm"])
    assert all(math.isfinite(float(r[5])) for r in rows[1:-1])
    assert export.route_csv(result, geometry="sphere").splitlines()[0].startswith("index,lon,lat")


# --------------------------------------------------------------------------
# Unwritable paths


@pytest.mark.parametrize(
    "writer",
    [
        lambda path, problem, result: export.write_geojson(path, result, problem),
        lambda path, problem, result: export.write_gpx(path, result, problem),
        lambda path, problem, result: export.write_csv(path, result, problem),
        lambda path, problem, result: export.write_json(path, result),
    ],
    ids=["geojson", "gpx", "csv", "json"],
)
def test_unwritable_path_is_one_line_error(writer, plane, tmp_path):
    problem, result = plane
    for bad in (tmp_path / "missing-dir" / "out.file", tmp_path):  # no such folder; a folder
        with pytest.raises(ShiprouteError) as info:
            writer(bad, problem, result)
        message = str(info.value)
        assert len(message.splitlines()) == 1
        assert str(bad) in message


# --------------------------------------------------------------------------
# Files written whole; JSON never holds NaN


def test_json_text_refuses_non_finite_numbers_naming_them():
    assert export.json_text({"a": [1.0, 2]}) == '{\n  "a": [\n    1.0,\n    2\n  ]\n}\n'
    for payload, where in [
        ({"cost": {"S": math.nan}}, "cost.S"),
        ({"route": [[0.0, 1.0], [math.inf, 0.0]]}, "route[1][0]"),
        ([-math.inf], "[0]"),
    ]:
        with pytest.raises(ShiprouteError) as info:
            export.json_text(payload, "result")
        assert str(info.value).startswith(f"result: {where} is ") and "not a finite number" in str(info.value)


def test_a_failing_writer_leaves_the_previous_file_and_no_temporary(plane, tmp_path, monkeypatch):
    problem, result = plane
    target = tmp_path / "route.csv"
    target.write_text("previous\n")

    def failing(*args, **kwargs):
        raise RuntimeError("the writer broke half-way")

    monkeypatch.setattr(export, "route_csv", failing)
    with pytest.raises(RuntimeError):
        export.write_csv(target, result, problem)
    assert target.read_text() == "previous\n" and [p.name for p in tmp_path.iterdir()] == ["route.csv"]


def test_pending_outputs_rename_all_or_nothing(tmp_path):
    from shiproute_jax.io.outputs import PendingOutputs, write_whole

    first, second = tmp_path / "a.txt", tmp_path / "b.txt"
    first.write_text("old a")
    with pytest.raises(ShiprouteError, match="b.txt"):
        with PendingOutputs() as pending:
            pending.stage_text(first, "new a", "text")
            pending.stage(second, lambda path: (_ for _ in ()).throw(OSError(28, "No space left on device")), "text")
            pending.commit()
    assert first.read_text() == "old a" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
    with PendingOutputs() as pending:
        pending.stage_text(first, "new a", "text")
        pending.stage_text(second, "new b", "text")
        assert first.read_text() == "old a"  # nothing renamed before commit
        pending.commit()
    assert (first.read_text(), second.read_text()) == ("new a", "new b")
    write_whole(first, lambda path: path.write_bytes(b"bytes"), "binary")
    assert first.read_bytes() == b"bytes" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
