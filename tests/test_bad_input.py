"""A corpus of careless and hostile inputs (SPEC sections 6 and 7).

Every case runs the command line in-process (``shiproute_jax.cli.main``) and
must be refused with exit status 2 and one line on standard error that names
the culprit (key, file or value), with no traceback and no RuntimeWarning.
Every case is refused before any solve or evaluation runs, so the corpus is
fast. A hypothesis test then mutates a full scenario at random and checks
that nothing ever ends in a traceback or an internal error (exit 3).
"""

from __future__ import annotations

import datetime
import json
import math
import pathlib
import re
import warnings
from typing import NamedTuple

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shiproute_jax.cli import main

# --------------------------------------------------------------------------
# A small TOML writer, so that scenarios can be written as dicts.


def toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (datetime.datetime, datetime.date)):
        return value.isoformat()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def to_toml(data: dict) -> str:
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for name, table in data.items():
        if isinstance(table, dict):
            lines.append(f"[{toml_key(name)}]")
            lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


class _Drop:
    """Marks a key to remove; its repr is fixed so that test ids are the same in every process."""

    def __repr__(self) -> str:
        return "DROP"


DROP = _Drop()


def plane(**changes) -> dict:
    """A small, valid plane scenario with an inline field; ``"table.key"`` reaches into tables."""
    data = {
        "geometry": "plane",
        "start": [0.0, 0.0],
        "end": [100.0, 0.0],
        "speed": 10.0,
        "alpha": 0.5,
        "field": {"wave": [0.0, 1.2]},
        "waypoints": {"spacing": 5.0},
        "optimiser": {"seed": 3, "rounds": 2},
    }
    for dotted, value in changes.items():
        *tables, key = dotted.split(".")
        target = data
        for table in tables:
            target = target.setdefault(table, {})
        if value is DROP:
            target.pop(key, None)
        else:
            target[key] = value
    return data


def sphere(**changes) -> dict:
    """A small, valid sphere scenario (lon/lat degrees), changed like :func:`plane`."""
    return plane(**{"geometry": "sphere", "start": [10.0, 40.0], "end": [12.0, 41.0], **changes})


# --------------------------------------------------------------------------
# Files the cases refer to, made once.


def _wave_dataset(hs=1.0, wind=None, extra=None, x=None, y=None):
    x = np.linspace(-10.0, 110.0, 7) if x is None else x
    y = np.linspace(-40.0, 40.0, 5) if y is None else y
    shape = (y.size, x.size)
    variables = {"wave_u": (("y", "x"), np.zeros(shape)), "wave_v": (("y", "x"), np.full(shape, hs))}
    if wind is not None:
        variables["wind_u"] = (("y", "x"), np.full(shape, wind))
        variables["wind_v"] = (("y", "x"), np.zeros(shape))
    for name, value in (extra or {}).items():
        variables[name] = (("y", "x"), np.full(shape, value))
    return xr.Dataset(variables, coords={"x": x, "y": y})


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> pathlib.Path:
    root = tmp_path_factory.mktemp("bad_input")
    _wave_dataset().to_netcdf(root / "good.nc")
    (root / "text.nc").write_text("this is not\nNetCDF at all\n")
    (root / "image.nc").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    (root / "empty.nc").write_bytes(b"")
    _wave_dataset(hs=45.0).to_netcdf(root / "tall_vector.nc")
    _wave_dataset(wind=150.0).to_netcdf(root / "gale.nc")
    hs = xr.Dataset(
        {"VHM0": (("y", "x"), np.full((5, 7), 45.0)), "VMDR": (("y", "x"), np.zeros((5, 7)))},
        coords={"x": np.linspace(-10.0, 110.0, 7), "y": np.linspace(-40.0, 40.0, 5)},
    )
    hs.to_netcdf(root / "tall_vhm0.nc")
    hs.assign(VHM0=hs.VHM0 * 0 - 2.0).to_netcdf(root / "negative_vhm0.nc")
    _wave_dataset().drop_vars("wave_v").to_netcdf(root / "half_wave.nc")
    _wave_dataset(extra={"uo": 0.5}).to_netcdf(root / "half_current.nc")
    _wave_dataset(extra={"current_u": 0.5, "current_v": 0.0}).to_netcdf(root / "with_currents.nc")
    xr.Dataset(
        {"uo": (("y", "x"), np.full((5, 7), 10.0)), "vo": (("y", "x"), np.zeros((5, 7)))},
        coords={"x": np.linspace(-10.0, 110.0, 7), "y": np.linspace(-40.0, 40.0, 5)},
    ).to_netcdf(root / "fast_currents.nc")
    xr.Dataset(
        {"uo": (("y", "x"), np.zeros((3, 3))), "vo": (("y", "x"), np.zeros((3, 3)))},
        coords={"x": [0.0, 25.0, 50.0], "y": [-10.0, 0.0, 10.0]},
    ).to_netcdf(root / "small_currents.nc")
    xr.Dataset(
        {"vo": (("y", "x"), np.zeros((3, 3)))}, coords={"x": [0.0, 50.0, 100.0], "y": [-10.0, 0.0, 10.0]}
    ).to_netcdf(root / "vo_only.nc")
    timed = _wave_dataset().expand_dims(time=np.array(["2026-01-01T00", "2026-01-01T06"], dtype="datetime64[ns]"))
    timed.to_netcdf(root / "timed.nc")
    _wave_dataset().expand_dims(member=np.arange(3)).to_netcdf(root / "members.nc")
    island = {"type": "Polygon", "coordinates": [[[40, -5], [60, -5], [60, 5], [40, 5], [40, -5]]]}
    write_json(
        root / "nan.geojson",
        {
            "type": "FeatureCollection",
            "features": [
                {
                    "type": "Feature",
                    "properties": {},
                    "geometry": {"type": "Polygon", "coordinates": [[[40, -5], [float("nan"), -5], [60, 5], [40, -5]]]},
                }
            ],
        },
    )
    (root / "broken.geojson").write_text('{"type": "FeatureCollection", "features": [')
    write_json(
        root / "line.geojson",
        {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}},
    )
    write_json(
        root / "start_island.geojson",
        {
            "type": "Feature",
            "properties": {},
            "geometry": {"type": "Polygon", "coordinates": [[[-5, -5], [5, -5], [5, 5], [-5, 5], [-5, -5]]]},
        },
    )
    write_json(root / "island.geojson", {"type": "Feature", "properties": {}, "geometry": island})
    routes = {
        "strings.json": {"route": [["0", "0"], ["100", "0"]]},
        "booleans.json": {"route": [[True, False], [100, 0]]},
        "one_point.json": {"route": [[0, 0]]},
        "not_a_list.json": {"route": "0,0 100,0"},
        "short_points.json": {"route": [[0], [100]]},
        "off_start.json": {"route": [[0, 3], [50, 0], [100, 0]]},
        "off_end.json": {"route": [[0, 0], [50, 0], [99.5, 0]]},
        "lat_100.json": {"route": [[10, 40], [11, 100], [12, 41]]},
        "lon_far.json": {"route": [[10, 40], [1000, 40], [12, 41]]},
        "null_geometry.json": {"type": "Feature", "geometry": None, "properties": {}},
        "no_route.json": {"path": [[0, 0], [100, 0]]},
        "nested_junk.json": {"route": [{"x": 0, "y": 0}, {"x": 100, "y": 0}]},
        "straight.json": {"route": [[0, 0], [100, 0]]},
        "slow_legs.json": {"route": [[0, 0], [50, 0], [100, 0]], "speeds_kn": [1e-300, 10.0]},
        "fast_legs.json": {"route": [[0, 0], [50, 0], [100, 0]], "speeds_kn": [1e300, 10.0]},
    }
    for name, payload in routes.items():
        write_json(root / name, payload)
    (root / "nan_route.json").write_text('{"route": [[0, 0], [NaN, 0], [100, 0]]}')
    (root / "huge_route.json").write_text('{"route": [[0, 0], [1e400, 0], [100, 0]]}')
    (root / "not_json.json").write_text("route: [[0, 0], [100, 0]]")
    (root / "latin1.json").write_bytes('{"route": "é"}'.encode("latin-1"))
    (root / "a_folder").mkdir()
    (root / "a_file").write_text("I am a file\n")
    (root / "same.toml").write_text(to_toml(plane()))
    (root / "sphere.toml").write_text(to_toml(sphere()))
    return root


def write_json(path: pathlib.Path, payload) -> None:
    path.write_text(json.dumps(payload))


# --------------------------------------------------------------------------
# The corpus


class Case(NamedTuple):
    """A bad input: a scenario (dict, text or bytes; None: use ``same.toml``), the arguments, what the message names."""

    id: str
    scenario: object
    argv: tuple  # {scenario}, {folder} and {out} are filled in
    named: tuple


SOLVE = ("solve", "{scenario}", "--out", "{out}", "-q")
EVALUATE = ("evaluate", "{scenario}")


def solve_case(name, scenario, *named, extra=()):
    return Case(name, scenario, SOLVE + tuple(extra), named)


SCENARIO_CASES = [
    # waypoints.capacity must hold the straight route at the spacing: ceil(L / spacing) + 1.
    solve_case(
        "capacity-spacing-1e-3",
        plane(**{"waypoints.spacing": 1e-3}),
        "waypoints.capacity = 256",
        "100,001",
        "waypoints.spacing",
    ),
    solve_case("capacity-spacing-1e-6", plane(**{"waypoints.spacing": 1e-6}), "100,000,001", "waypoints.capacity"),
    solve_case("spacing-1e-300", plane(**{"waypoints.spacing": 1e-300}), "waypoints.spacing = 1e-300", "32-bit"),
    solve_case(
        "capacity-default-spacing",
        plane(**{"waypoints.spacing": DROP, "waypoints.capacity": 8}),
        "waypoints.capacity = 8",
        "21 waypoints",
    ),
    solve_case("capacity-huge", plane(**{"waypoints.capacity": 2**40}), "waypoints.capacity", "too large"),
    # seeds are integers in [0, 2^32)
    solve_case("seed-2^32", plane(**{"optimiser.seed": 2**32}), "optimiser.seed", "4294967295"),
    solve_case("seed-2^63", plane(**{"optimiser.seed": 2**63 - 1}), "optimiser.seed", "[0, 4294967295]"),
    solve_case("seed-negative", plane(**{"optimiser.seed": -1}), "optimiser.seed", "-1"),
    solve_case("seed-float", plane(**{"optimiser.seed": 1.5}), "optimiser.seed", "1.5"),
    # speeds
    solve_case("speed-1e-300", plane(speed=1e-300), "speed = 1e-300", "[0.1, 100]"),
    solve_case("speed-500", plane(speed=500.0), "speed = 500.0", "[0.1, 100]"),
    solve_case("speed-huge-int", plane(speed=10**400), "speed"),
    solve_case("speed-string", plane(speed="10 kn"), "speed", "'10 kn'"),
    # temperatures
    solve_case(
        "t_hot-below-t_cold",
        plane(**{"optimiser.t_hot": 1e-4, "optimiser.t_cold": 1e-2}),
        "optimiser.t_hot = 0.0001",
        "optimiser.t_cold = 0.01",
    ),
    solve_case(
        "t_cold-above-default-t_hot",
        plane(**{"optimiser.t_cold": 0.5}),
        "optimiser.t_hot",
        "(the default)",
        "optimiser.t_cold = 0.5",
    ),
    # non-physical inline fields
    solve_case("inline-wave-40m", plane(**{"field.wave": [40.0, 0.0]}), "field.wave", "30 m"),
    solve_case("inline-wind-150", plane(**{"field.wind": [0.0, 150.0]}), "field.wind", "100 m/s"),
    solve_case("inline-current-20kn", plane(**{"field.current": [20.0, 0.0]}), "field.current", "15 kn"),
    solve_case("inline-wave-text", plane(**{"field.wave": "north"}), "field.wave", "'north'"),
    # currents
    solve_case(
        "current-with-file",
        plane(field={"file": "good.nc", "current": [1.0, 0.0]}),
        "field.current",
        "only allowed with an inline field.wave",
    ),
    solve_case("currents-without-file", plane(currents={}), "currents.file"),
    solve_case("currents-missing-file", plane(currents={"file": "nowhere.nc"}), "currents.file", "nowhere.nc"),
    solve_case(
        "currents-twice-inline",
        plane(**{"field.current": [1.0, 0.0]}, currents={"file": "small_currents.nc"}),
        "field.current",
        "[currents]",
    ),
    solve_case("currents-unknown-key", plane(currents={"file": "small_currents.nc", "scale": 2}), "'currents.scale'"),
    # samples per leg
    solve_case("samples-zero", plane(**{"waypoints.samples_per_leg": 0}), "waypoints.samples_per_leg", "0"),
    solve_case(
        "samples-absurd", plane(**{"waypoints.samples_per_leg": 1000}), "waypoints.samples_per_leg", "at most 64"
    ),
    solve_case("samples-float", plane(**{"waypoints.samples_per_leg": 2.5}), "waypoints.samples_per_leg", "2.5"),
    # [ship]
    solve_case(
        "ship-unknown-model", plane(ship={"speed_loss": "kwan"}), "ship.speed_loss = 'kwan'", "'none'", "'kwon'"
    ),
    solve_case(
        "ship-negative-cb", plane(ship={"block_coefficient": -0.7}), "ship.block_coefficient = -0.7", "[0.5, 0.9]"
    ),
    solve_case("ship-cb-0.95", plane(ship={"block_coefficient": 0.95}), "ship.block_coefficient", "[0.5, 0.9]"),
    solve_case("ship-length-5", plane(ship={"length_m": 5.0}), "ship.length_m", "(10, 500]"),
    solve_case("ship-length-1000", plane(ship={"length_m": 1000}), "ship.length_m", "(10, 500]"),
    solve_case("ship-displacement-0", plane(ship={"displacement_m3": 0}), "ship.displacement_m3", "0"),
    solve_case("ship-loading", plane(ship={"loading": "full"}), "ship.loading = 'full'", "'laden'", "'ballast'"),
    solve_case("ship-hull", plane(ship={"hull": "tanker"}), "ship.hull = 'tanker'", "'container'"),
    solve_case("ship-typo", plane(ship={"lenght_m": 120.0}), "'ship.lenght_m'", "'ship.length_m'"),
    solve_case("ship-not-a-table", plane(ship=3), "ship must be a table"),
    # text-level junk
    solve_case("bom-then-typo", b"\xef\xbb\xbf" + to_toml(plane(sped=10.0)).encode(), "unknown key 'sped'"),
    solve_case("unicode-key", plane(**{"spéed": 10.0}), "unknown key 'spéed'"),
    solve_case("latin-1-bytes", to_toml(plane()).encode() + "# café\n".encode("latin-1"), "not UTF-8"),
    solve_case("sphere-latitude-100", sphere(start=[10.0, 100.0]), "start latitude = 100.0", "[-90, 90]"),
]

FIELD_CASES = [
    solve_case("field-text-file", plane(field={"file": "text.nc"}), "text.nc", "not a NetCDF file xarray can open"),
    solve_case("field-png-file", plane(field={"file": "image.nc"}), "image.nc", "not a NetCDF file"),
    solve_case("field-empty-file", plane(field={"file": "empty.nc"}), "empty.nc", "not a NetCDF file"),
    solve_case("field-hs-vector-45", plane(field={"file": "tall_vector.nc"}), "tall_vector.nc", "wave_u", "30 m"),
    solve_case("field-vhm0-45", plane(field={"file": "tall_vhm0.nc"}), "tall_vhm0.nc", "VHM0", "30 m"),
    solve_case("field-vhm0-negative", plane(field={"file": "negative_vhm0.nc"}), "VHM0", "negative"),
    solve_case("field-wind-150", plane(field={"file": "gale.nc"}), "gale.nc", "wind_u", "100 m/s"),
    solve_case("field-half-wave", plane(field={"file": "half_wave.nc"}), "'wave_u'", "'wave_v'"),
    solve_case("field-half-current", plane(field={"file": "half_current.nc"}), "'uo'", "'vo'"),
    solve_case("field-no-departure", plane(field={"file": "timed.nc"}), "timed.nc", "departure"),
    solve_case("currents-fast", plane(currents={"file": "fast_currents.nc"}), "fast_currents.nc", "uo", "15 kn"),
    solve_case("currents-vo-only", plane(currents={"file": "vo_only.nc"}), "vo_only.nc", "'vo'", "'uo'"),
    solve_case(
        "currents-small-grid",
        plane(currents={"file": "small_currents.nc"}),
        "small_currents.nc",
        "covers x in [0, 50]",
        "spans x in [0, 100]",
    ),
    solve_case("currents-not-netcdf", plane(currents={"file": "text.nc"}), "text.nc", "not a NetCDF file"),
    Case(
        "member-weights-without-members",
        plane(field={"file": "good.nc", "member_weights": [1.0, 2.0]}),
        EVALUATE + ("{folder}/straight.json",),
        ("field.member_weights = [1.0, 2.0]", "member (or number) dimension", "good.nc"),
    ),
    Case(
        "member-weights-one-per-member",
        plane(field={"file": "members.nc", "member_weights": [1.0]}),
        EVALUATE + ("{folder}/straight.json",),
        ("field.member_weights = [1.0]", "3 non-negative numbers"),
    ),
    solve_case(
        "currents-given-twice",
        plane(field={"file": "with_currents.nc"}, currents={"file": "small_currents.nc"}),
        "twice",
        "with_currents.nc",
        "small_currents.nc",
    ),
]

OBSTACLE_CASES = [
    solve_case("geojson-nan", plane(obstacles={"file": "nan.geojson"}), "nan.geojson", "non-finite"),
    solve_case("geojson-broken", plane(obstacles={"file": "broken.geojson"}), "broken.geojson", "not valid JSON"),
    solve_case("geojson-linestring", plane(obstacles={"file": "line.geojson"}), "line.geojson", "LineString"),
    solve_case("geojson-missing", plane(obstacles={"file": "gone.geojson"}), "obstacles.file", "gone.geojson"),
    solve_case("geojson-not-geojson", plane(obstacles={"file": "good.nc"}), "good.nc"),
    solve_case(
        "start-on-island", plane(obstacles={"file": "start_island.geojson"}), "start", "inside an obstacle", "nm"
    ),
    solve_case(
        "clearance-negative", plane(obstacles={"file": "island.geojson", "clearance": -1.0}), "obstacles.clearance"
    ),
]


def evaluate_case(name, route, *named, scenario=None):
    return Case(name, scenario, EVALUATE + ("{folder}/" + route,), named)


ROUTE_CASES = [
    evaluate_case("route-strings", "strings.json", "strings.json", "route point 0", "pair of numbers"),
    evaluate_case("route-booleans", "booleans.json", "route point 0", "True"),
    evaluate_case("route-one-point", "one_point.json", "one_point.json", "at least two"),
    evaluate_case("route-not-a-list", "not_a_list.json", "at least two", "str"),
    evaluate_case("route-short-points", "short_points.json", "route point 0", "[0]"),
    evaluate_case("route-off-start", "off_start.json", "first point (0, 3)", "3.000 nm", "start"),
    evaluate_case("route-off-end", "off_end.json", "last point (99.5, 0)", "0.500 nm", "end"),
    evaluate_case(
        "route-latitude-100", "lat_100.json", "route point 1 latitude = 100", "[-90, 90]", scenario="sphere.toml"
    ),
    evaluate_case("route-longitude-1000", "lon_far.json", "route point 1 longitude = 1000", scenario="sphere.toml"),
    evaluate_case("route-nan", "nan_route.json", "route point 1", "non-finite"),
    evaluate_case("route-1e400", "huge_route.json", "route point 1", "non-finite"),
    evaluate_case("route-null-geometry", "null_geometry.json", "no route found"),
    evaluate_case("route-no-route-key", "no_route.json", "no_route.json", "no route found"),
    evaluate_case("route-dict-points", "nested_junk.json", "route point 0"),
    evaluate_case("route-not-json", "not_json.json", "not_json.json", "not valid JSON"),
    evaluate_case("route-latin-1", "latin1.json", "latin1.json", "not UTF-8"),
    evaluate_case("route-missing", "missing.json", "missing.json", "no such route file"),
    evaluate_case("route-folder", "a_folder", "a_folder", "folder"),
    evaluate_case(
        "route-speed-1e-300",
        "slow_legs.json",
        "slow_legs.json",
        "speeds_kn[0] = 1e-300 kn",
        "[0.1, 100]",
        scenario=plane(departure="2026-01-01T00:00:00", arrival=20.0),
    ),
    evaluate_case(
        "route-speed-1e300",
        "fast_legs.json",
        "fast_legs.json",
        "speeds_kn[0] = 1e+300 kn",
        "[0.1, 100]",
        scenario=plane(alpha=DROP, **{"ship.power": "swopp3", "ship.speed_range": [8.0, 12.0]}),
    ),
]

TIMED_PLANE = plane(field={"file": "timed.nc"}, departure="2026-01-01T00:00:00")


def sweep_case(name, flags, *named, scenario=None):
    return Case(name, scenario, ("sweep", "{scenario}", *flags, "--out", "{out}", "-q"), named)


FLAG_CASES = [
    Case("seed-flag-negative", None, SOLVE + ("--seed", "-1"), ("--seed", "'-1'", "[0, 4294967295]")),
    Case("seed-flag-2^32", None, SOLVE + ("--seed", "4294967296"), ("--seed", "4294967296")),
    Case("seed-flag-text", None, SOLVE + ("--seed", "abc"), ("--seed", "'abc'")),
    Case("seed-flag-float", None, SOLVE + ("--seed", "1.5"), ("--seed", "'1.5'")),
    Case("demo-seed-negative", None, ("demo", "--seed", "-5", "--out", "{out}"), ("--seed", "'-5'")),
    Case(
        "out-equals-plot",
        None,
        ("solve", "{scenario}", "--out", "{folder}/r.json", "--plot", "{folder}/r.json"),
        ("--out and --plot", "r.json", "same file"),
    ),
    Case(
        "out-equals-geojson-respelled",
        None,
        ("solve", "{scenario}", "--out", "{folder}/r.json", "--geojson", "{folder}/a_folder/../r.json"),
        ("--out and --geojson", "same file"),
    ),
    Case("gpx-equals-csv", None, SOLVE + ("--gpx", "{folder}/x.out", "--csv", "{folder}/x.out"), ("--gpx and --csv",)),
    Case(
        "out-is-scenario", None, ("solve", "{scenario}", "--out", "{scenario}"), ("--out", "the scenario", "overwrite")
    ),
    Case(
        "out-is-folder",
        None,
        ("solve", "{scenario}", "--out", "{folder}/a_folder"),
        ("--out", "a_folder", "is a folder"),
    ),
    Case(
        "out-under-a-file",
        None,
        ("solve", "{scenario}", "--out", "{folder}/a_file/r.json"),
        ("--out", "a_file", "is a file, not a folder"),
    ),
    Case(
        "out-in-sys", None, ("solve", "{scenario}", "--out", "/sys/r.json"), ("--out", "/sys/r.json", "cannot create")
    ),
    Case(
        "out-dev-null",
        None,
        ("solve", "{scenario}", "--out", "/dev/null"),
        ("--out", "/dev/null", "not a regular file"),
    ),
    Case("plot-is-folder", None, SOLVE + ("--plot", "{folder}"), ("--plot", "is a folder")),
    Case(
        "sweep-out-equals-plot",
        None,
        ("sweep", "{scenario}", "--alpha", "0.5", "--out", "{folder}/s.json", "--plot", "{folder}/s.json"),
        ("--out and --plot",),
    ),
    Case("sweep-alpha-2", None, ("sweep", "{scenario}", "--alpha", "0.5,2", "--out", "{out}"), ("--alpha", "2.0")),
    Case("unknown-flag", None, SOLVE + ("--outt", "x.json"), ("--outt",)),
    Case("unknown-command", None, ("sovle", "{scenario}"), ("sovle",)),
    Case("ensemble-bogus", None, SOLVE + ("--ensemble", "bogus"), ("bogus",)),
    # "³" is a digit to str.isdigit, but not to int().
    Case("ensemble-superscript-digit", None, SOLVE + ("--ensemble", "\u00b3"), ("--ensemble \u00b3", "'\u00b3'")),
    sweep_case(
        "sweep-count-superscript-digit", ("--departure-every", "1h", "--count", "\u00b3"), "--count", "'\u00b3'"
    ),
    sweep_case("sweep-members-superscript-digit", ("--members", "\u00b3"), "--members", "'\u00b3'"),
    sweep_case(
        "sweep-departures-nan", ("--departures", "nan"), "--departures", "'nan'", "finite", scenario=TIMED_PLANE
    ),
    sweep_case(
        "sweep-departures-past-any-date",
        ("--departure-every", "25620734088h", "--count", "100000"),
        "departure +2.56205e+15 h",
        "outside the forecast's time range",
        scenario=TIMED_PLANE,
    ),
    sweep_case(
        "sweep-arrival-inf-with-departures",
        ("--departures", "0", "--arrival", "inf"),
        "--arrival",
        "'inf' is neither a finite duration",
        scenario=TIMED_PLANE,
    ),
]

CORPUS = SCENARIO_CASES + FIELD_CASES + OBSTACLE_CASES + ROUTE_CASES + FLAG_CASES


def test_the_corpus_is_large_and_its_names_unique():
    assert len(CORPUS) >= 60
    assert len({case.id for case in CORPUS}) == len(CORPUS)


def _scenario_path(case: Case, folder: pathlib.Path, tmp_path: pathlib.Path) -> pathlib.Path:
    if case.scenario is None:
        return folder / "same.toml"
    if isinstance(case.scenario, str) and case.scenario.endswith(".toml"):
        return folder / case.scenario
    # Written beside the data files, so that relative paths resolve there.
    path = folder / f"case-{case.id}.toml"
    content = case.scenario if isinstance(case.scenario, (str, bytes)) else to_toml(case.scenario)
    if isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    else:
        path.write_bytes(content)
    return path


def run_cli(argv, capsys) -> tuple[int, str, list]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.err, [w for w in caught if issubclass(w.category, RuntimeWarning)]


def assert_refused_in_one_line(argv, capsys, named, out) -> str:
    """Run the command line; it must exit 2 with one line naming every fragment, writing nothing."""
    code, err, runtime_warnings = run_cli(argv, capsys)
    assert code == 2, err
    assert err.startswith("shiproute: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and not runtime_warnings, (err, runtime_warnings)
    for fragment in named:
        assert fragment in err, (fragment, err)
    assert not out.exists()  # refused before anything was written
    return err


@pytest.mark.parametrize("case", CORPUS, ids=[case.id for case in CORPUS])
def test_bad_input_is_refused_in_one_line_naming_the_culprit(case, folder, tmp_path, capsys):
    scenario = _scenario_path(case, folder, tmp_path)
    out = tmp_path / "result.json"
    argv = [a.format(scenario=scenario, folder=folder, out=out) for a in case.argv]
    assert_refused_in_one_line(argv, capsys, case.named, out)


# --------------------------------------------------------------------------
# Property: a mutated scenario never ends in a traceback or an internal error.


def full_scenario() -> dict:
    return {
        "geometry": "plane",
        "start": [0.0, 0.0],
        "end": [100.0, 0.0],
        "speed": 10.0,
        "alpha": 0.5,
        "departure": "2026-01-01T00:00:00",
        "comfort": {"model": "beam", "Zw": [[1.0, 0.0], [0.0, 1.0]], "Zv": [[0.0, 0.0], [0.0, 0.0]]},
        "field": {"wave": [0.0, 1.2], "wind": [1.0, 0.0], "current": [0.5, 0.0]},
        "obstacles": {"file": "island.geojson", "clearance": 1.0, "snap": True},
        "waypoints": {"spacing": 5.0, "capacity": 64, "samples_per_leg": 4},
        "ship": {
            "speed_loss": "kwon",
            "length_m": 150.0,
            "block_coefficient": 0.7,
            "displacement_m3": 20000.0,
            "loading": "laden",
            "hull": "general",
        },
        "optimiser": {"seed": 0, "rounds": 2, "t_hot": 0.03, "t_cold": 1e-5},
    }


DOTTED_KEYS = (
    [k for k, v in full_scenario().items() if not isinstance(v, dict)]
    + [f"{table}.{key}" for table, keys in full_scenario().items() if isinstance(keys, dict) for key in keys]
    + ["currents.file", "field.file", "obstacles.builtin", "field.ensemble"]
)
junk_text = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=8)
junk = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, -1, 2**31, 2**32, 2**63 - 1, 2**64, 10**30]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e-300, -1e-300, 1e300, 0.0, -0.0, 31.0, 101.0, 16.0]),
    st.booleans(),
    junk_text,
    st.sampled_from(
        [
            "plane",
            "sphere",
            "kwon",
            "none",
            "laden",
            "container",
            "good.nc",
            "text.nc",
            "island.geojson",
            "nan.geojson",
            "small_currents.nc",
            "2026-13-01",
            "\u202e\u0000",
            "",
            "é" * 40,
        ]
    ),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32) | st.integers(-(2**65), 2**65), max_size=3),
    st.dates(),
)


@st.composite
def mutated_scenario(draw) -> dict:
    data = json.loads(json.dumps(full_scenario()))
    for _ in range(draw(st.integers(1, 4))):
        dotted = draw(st.sampled_from(DOTTED_KEYS) | junk_text.filter(lambda k: k and "." not in k))
        *tables, key = dotted.split(".")
        target = data
        for table in tables:
            if not isinstance(target.get(table), dict):
                target[table] = {}
            target = target[table]
        if draw(st.booleans()):
            target.pop(key, None)
        else:
            target[key] = draw(junk)
    return data


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(data=mutated_scenario())
def test_mutated_scenarios_never_give_a_traceback_or_an_internal_error(data, folder, capsys):
    try:
        text = to_toml(data)
    except TypeError:
        return
    path = folder / "mutated.toml"
    path.write_text(text, encoding="utf-8")
    # A route that ends nowhere near the scenario's: refused after the whole scenario is loaded, before any evaluation.
    code, err, _ = run_cli(["evaluate", path, folder / "off_start.json"], capsys)
    assert code != 3 and "Traceback" not in err and "internal error" not in err, err
    assert code == 2 and err.count("\n") == 1, err
