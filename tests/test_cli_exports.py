"""``shiproute solve`` export flags: each writes a file that parses and agrees with the result JSON.

``--gpx`` (GPX 1.1 XML), ``--geojson`` (a FeatureCollection), ``--csv`` (a
header row, one row per waypoint), ``--plot`` (a PNG), and the run options
``--snap`` (a start on land moved to open water) and ``--ensemble`` (which
combination of forecast members is optimised).
"""

import csv
import io
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import xarray as xr

from shiproute_jax.cli import main

GPX = "{http://www.topografix.com/GPX/1/1}"
BASE = """
geometry = "plane"
start = [0.0, 0.0]
end = [60.0, 0.0]
speed = 10.0
alpha = 0.8
departure = "2026-03-01T06:00:00"

[comfort]
model = "beam"

[waypoints]
spacing = 6.0

[optimiser]
seed = 1
rounds = 2
steps_per_round = 5
temperatures = 4
refine_rounds = 1
corridors = 1
bypass_families = 0
"""


def _run(args, capsys):
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """One solve writing every export (they share one compile)."""
    folder = tmp_path_factory.mktemp("exports")
    scenario = folder / "s.toml"
    scenario.write_text(BASE + "\n[field]\nwave = [0.0, 1.0]\n")
    paths = {name: folder / f"r.{name}" for name in ("json", "gpx", "geojson", "csv", "png")}
    code = main(
        [
            "solve",
            str(scenario),
            "--out",
            str(paths["json"]),
            "--gpx",
            str(paths["gpx"]),
            "--geojson",
            str(paths["geojson"]),
            "--csv",
            str(paths["csv"]),
            "--plot",
            str(paths["png"]),
            "-q",
        ]
    )
    assert code == 0
    result = json.loads(paths["json"].read_text())
    return paths, result


def test_gpx_is_a_gpx_11_route_with_one_point_per_waypoint(solved):
    paths, result = solved
    root = ET.fromstring(paths["gpx"].read_bytes())
    assert root.tag == f"{GPX}gpx" and root.get("version") == "1.1"
    points = root.findall(f"{GPX}rte/{GPX}rtept")
    assert len(points) == len(result["route"])
    latlon = np.array([[float(p.get("lat")), float(p.get("lon"))] for p in points])
    route = np.asarray(result["route"])
    # The plane is mapped at one nm per arc minute: lat = y / 60, lon = x / 60.
    np.testing.assert_allclose(latlon, route[:, ::-1] / 60.0, atol=1e-8)
    # The scenario has a departure, so every point carries its UTC time, starting at departure.
    times = [p.find(f"{GPX}time").text for p in points]
    assert times[0] == "2026-03-01T06:00:00Z" and all(t.endswith("Z") for t in times)
    assert times == sorted(times)


def test_geojson_is_a_feature_collection_led_by_the_route(solved):
    paths, result = solved
    collection = json.loads(paths["geojson"].read_text())
    assert collection["type"] == "FeatureCollection"
    first = collection["features"][0]
    assert first["type"] == "Feature" and first["geometry"]["type"] == "LineString"
    np.testing.assert_allclose(first["geometry"]["coordinates"], result["route"], rtol=0, atol=1e-12)
    properties = first["properties"]
    assert properties["eta_hours"] == pytest.approx(result["eta_hours"])
    for key in ("S", "T", "C", "length_nm"):
        assert properties["cost"][key] == pytest.approx(result["cost"][key])
    roles = [f["properties"]["role"] for f in collection["features"]]
    assert roles.count("route") == 1 and roles.count("waypoint") == len(result["route"])


def test_csv_has_its_header_and_one_row_per_waypoint(solved):
    paths, result = solved
    rows = list(csv.reader(io.StringIO(paths["csv"].read_text())))
    assert rows[0] == ["index", "x", "y", "eta_hours", "leg_length_nm", "leg_cost"]
    body = rows[1:]
    assert len(body) == len(result["route"])
    assert [int(r[0]) for r in body] == list(range(len(body)))
    np.testing.assert_allclose([[float(r[1]), float(r[2])] for r in body], result["route"], rtol=0, atol=0)
    np.testing.assert_allclose([float(r[3]) for r in body], result["eta_hours"], rtol=1e-12)
    legs = np.array([float(r[4]) for r in body[:-1]])
    assert body[-1][4] == "" and body[-1][5] == ""  # no leg starts at the end
    assert legs.sum() == pytest.approx(result["cost"]["length_nm"], rel=1e-9)
    # alpha * T + (1 - alpha) * C, leg by leg, adds up to S.
    assert sum(float(r[5]) for r in body[:-1]) == pytest.approx(result["cost"]["S"], rel=1e-9)


def test_plot_is_a_png_image(solved):
    import matplotlib.image

    paths, _ = solved
    data = paths["png"].read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = matplotlib.image.imread(paths["png"])
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100


@pytest.fixture()
def island_scenario(tmp_path):
    """A 4 nm square island around the start."""
    island = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {},
                "geometry": {
                    "type": "Polygon",
                    "coordinates": [[[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0], [-2.0, -2.0]]],
                },
            }
        ],
    }
    (tmp_path / "island.geojson").write_text(json.dumps(island))
    scenario = tmp_path / "s.toml"
    scenario.write_text(BASE + '\n[field]\nwave = [0.0, 1.0]\n\n[obstacles]\nfile = "island.geojson"\n')
    return scenario


def test_a_start_on_land_is_refused_without_snap(island_scenario, tmp_path, capsys):
    out = tmp_path / "r.json"
    code, err = _run(["solve", island_scenario, "--out", out, "-q"], capsys)
    assert code == 2 and "start" in err and "--snap" in err and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.slow  # seeding around the island and a land-aware compile: about 15-40 s on two cores
def test_snap_moves_a_start_on_land_to_open_water(island_scenario, tmp_path, capsys):
    out = tmp_path / "r.json"
    code, err = _run(
        ["solve", island_scenario, "--out", out, "--geojson", tmp_path / "r.geojson", "--snap", "-q"], capsys
    )
    assert code == 0, err
    result = json.loads(out.read_text())
    (entry,) = result["snapped"]
    assert entry["point"] == "start" and 1.9 < entry["moved_nm"] < 2.5
    first = np.asarray(result["route"][0])
    assert np.max(np.abs(first)) >= 2.0  # on or outside the island's edge
    np.testing.assert_allclose(first, entry["to"], atol=1e-9)
    assert result["feasible"] is True
    assert json.loads((tmp_path / "r.geojson").read_text())["features"][0]["geometry"]["coordinates"][
        0
    ] == pytest.approx(result["route"][0])


@pytest.fixture()
def ensemble_scenario(tmp_path):
    x, y = np.linspace(-20.0, 80.0, 6), np.linspace(-50.0, 50.0, 6)
    heights = [0.5, 1.0, 3.0]  # member 2 is by far the roughest
    waves = np.stack([np.full((y.size, x.size), h) for h in heights])
    field = xr.Dataset(
        {"wave_u": (("member", "y", "x"), np.zeros_like(waves)), "wave_v": (("member", "y", "x"), waves)},
        coords={"member": np.arange(3), "x": x, "y": y},
    )
    field.to_netcdf(tmp_path / "members.nc")
    scenario = tmp_path / "s.toml"
    scenario.write_text(BASE.replace('departure = "2026-03-01T06:00:00"\n', "") + '\n[field]\nfile = "members.nc"\n')
    return scenario


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
def test_ensemble_worst_reports_every_member_and_optimises_the_largest(ensemble_scenario, tmp_path, capsys):
    out = tmp_path / "worst.json"
    code, err = _run(["solve", ensemble_scenario, "--out", out, "--ensemble", "worst", "-q"], capsys)
    assert code == 0, err
    result = json.loads(out.read_text())
    ensemble = result["ensemble"]
    assert ensemble["mode"] == "worst" and ensemble["members"] == 3 and len(ensemble["member_S"]) == 3
    assert result["cost"]["S"] == pytest.approx(max(ensemble["member_S"]), rel=1e-9)
    assert int(np.argmax(ensemble["member_S"])) == 2


def test_ensemble_member_index_solves_that_member_alone(ensemble_scenario, tmp_path, capsys):
    out = tmp_path / "one.json"
    code, err = _run(["solve", ensemble_scenario, "--out", out, "--ensemble", "0", "-q"], capsys)
    assert code == 0, err
    result = json.loads(out.read_text())
    assert "ensemble" not in result  # a single member is a deterministic problem
    code, err = _run(["solve", ensemble_scenario, "--out", out, "--ensemble", "7", "-q"], capsys)
    assert code == 2 and "member 7" in err, err


def test_a_bad_ensemble_mode_is_a_one_line_error(ensemble_scenario, tmp_path, capsys):
    code, err = _run(["solve", ensemble_scenario, "--out", tmp_path / "r.json", "--ensemble", "median", "-q"], capsys)
    assert code == 2 and "median" in err and err.count("\n") == 1, err
