"""Scenario TOML parsing and validation (SPEC section 6)."""

from __future__ import annotations

import datetime
import json
import math
import pathlib
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shiproute_jax.errors import ShiprouteError
from shiproute_jax.io.scenario import load_scenario, parse_scenario, with_overrides
from shiproute_jax.io.scenario_types import BUILTIN_COASTLINES, FieldSpec, ObstacleSpec, Scenario, ShipSpec
from shiproute_jax.io.validate import waypoints_needed
from shiproute_jax.kernel.earth import EARTH_RADIUS_NM

SOURCE = "scenario.toml"


class _Drop:
    """Marks a key to remove; its repr is fixed so that test ids are the same in every process."""

    def __repr__(self) -> str:
        return "DROP"


DROP = _Drop()


# --------------------------------------------------------------------------
# A tiny TOML writer, so that cases can be written as dicts.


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


def base_data() -> dict:
    return {
        "geometry": "plane",
        "start": [0.0, 0.0],
        "end": [100.0, 0.0],
        "speed": 10.0,
        "alpha": 0.5,
        "field": {"wave": [0.0, 2.0], "wind": [1.0, 0.0]},
    }


def scenario_data(**changes) -> dict:
    """``base_data`` with changes; keys like ``"field.wave"`` reach into tables, DROP removes."""
    data = base_data()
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


def parse(data: dict, base_dir=None) -> Scenario:
    return parse_scenario(to_toml(data), source=SOURCE, base_dir=base_dir)


def assert_error(data_or_text, *fragments, base_dir=None):
    text = data_or_text if isinstance(data_or_text, (str, bytes)) else to_toml(data_or_text)
    with pytest.raises(ShiprouteError) as info:
        parse_scenario(text, source=SOURCE, base_dir=base_dir)
    message = str(info.value)
    assert len(message.splitlines()) == 1, message
    assert message.startswith(f"{SOURCE}: "), message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    return message


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> pathlib.Path:
    folder = tmp_path_factory.mktemp("scenario")
    (folder / "field.nc").write_bytes(b"not checked here")
    (folder / "islands.geojson").write_text('{"type": "FeatureCollection", "features": []}')
    return folder


# --------------------------------------------------------------------------
# Valid scenarios


def test_plane_inline_defaults():
    data = {"start": [0, 0], "end": [30, 40], "field": {"wave": [0, 2]}}
    scenario = parse(data)
    assert scenario.source == SOURCE
    assert scenario.geometry == "plane"
    assert scenario.start == (0.0, 0.0) and scenario.end == (30.0, 40.0)
    assert isinstance(scenario.start[0], float)
    assert scenario.speed == 10.0 and scenario.alpha == 0.5
    assert scenario.departure is None
    assert scenario.comfort_model == "beam"
    np.testing.assert_array_equal(scenario.Zw, np.eye(2))
    np.testing.assert_array_equal(scenario.Zv, np.zeros((2, 2)))
    assert scenario.Zw.dtype == np.float64 and not scenario.Zw.flags.writeable
    assert scenario.field == FieldSpec(file=None, wave=(0.0, 2.0), wind=None)
    assert scenario.obstacles is None
    assert scenario.spacing == pytest.approx(50.0 / 20)
    assert scenario.capacity == 256
    assert scenario.optimiser == {}


def test_plane_full_round_trip(files):
    data = scenario_data(
        **{
            "speed": 12,
            "alpha": 0.25,
            "departure": "2026-01-01T06:30:00",
            "comfort.model": "linear",
            "comfort.Zw": [[2, 0], [0, 1]],
            "comfort.Zv": [[0.1, 0], [0, 0.1]],
            "waypoints.spacing": 5.0,
            "waypoints.capacity": 64,
        }
    )
    scenario = parse(data, base_dir=files)
    assert scenario.speed == 12.0 and scenario.alpha == 0.25
    assert scenario.departure == np.datetime64("2026-01-01T06:30:00", "s")
    assert scenario.departure.dtype == np.dtype("datetime64[s]")
    assert scenario.comfort_model == "linear"
    np.testing.assert_array_equal(scenario.Zw, [[2, 0], [0, 1]])
    np.testing.assert_array_equal(scenario.Zv, [[0.1, 0], [0, 0.1]])
    assert scenario.field.wind == (1.0, 0.0)
    assert scenario.spacing == 5.0 and scenario.capacity == 64
    assert parse(data, base_dir=files) == scenario


def test_sphere_file_field_and_obstacles(files):
    data = {
        "geometry": "sphere",
        "start": [22.9709, 40.5197],
        "end": [25.7227, 35.1508],
        "departure": "2026-01-01",
        "field": {"file": "field.nc"},
        "obstacles": {"file": "islands.geojson", "clearance": 0.5, "snap": True},
        "optimiser": {"seed": 3, "move": "single", "polish": False},
    }
    scenario = parse(data, base_dir=files)
    assert scenario.geometry == "sphere"
    assert scenario.field == FieldSpec(file=files / "field.nc", wave=None, wind=None)
    assert scenario.field.file.is_absolute()
    assert scenario.obstacles == ObstacleSpec(file=files / "islands.geojson", clearance=0.5, snap=True, builtin=None)
    assert scenario.optimiser == {"seed": 3, "move": "single", "polish": False}
    lon0, lat0, lon1, lat1 = map(math.radians, (22.9709, 40.5197, 25.7227, 35.1508))
    h = math.sin((lat1 - lat0) / 2) ** 2 + math.cos(lat0) * math.cos(lat1) * math.sin((lon1 - lon0) / 2) ** 2
    assert scenario.spacing == pytest.approx(2 * EARTH_RADIUS_NM * math.asin(math.sqrt(h)) / 20)


def test_spec_example_parses(files):
    text = """
geometry  = "plane"
start     = [0.0, 0.0]
end       = [100.0, 0.0]
speed     = 10.0
alpha     = 0.5
departure = "2026-01-01T00:00:00"

[comfort]
model = "beam"
Zw = [[1.0, 0.0], [0.0, 1.0]]
Zv = [[0.0, 0.0], [0.0, 0.0]]

[field]
file = "field.nc"

[obstacles]
file = "islands.geojson"
clearance = 0.0

[waypoints]
spacing = 5.0
capacity = 256

[optimiser]
seed = 0
"""
    scenario = parse_scenario(text, source=SOURCE, base_dir=files)
    assert scenario.spacing == 5.0 and scenario.optimiser == {"seed": 0}
    assert scenario.obstacles.clearance == 0.0 and scenario.obstacles.snap is False


def test_builtin_coastline():
    scenario = parse(scenario_data(**{"obstacles.builtin": "aegean"}))
    assert scenario.obstacles == ObstacleSpec(file=None, clearance=0.0, snap=False, builtin="aegean")
    assert "aegean" in BUILTIN_COASTLINES


def test_all_optimiser_keys_accepted():
    options = {
        "seed": 7,
        "temperatures": 8,
        "replicas": 4,
        "rounds": 10,
        "steps_per_round": 50,
        "polish": True,
        "polish_steps": 0,
        "move": "sweep",
        "guided_fraction": 0.5,
        "bump_fraction": 0,
        "cooling": 1.0,
        "t_hot": 10,
        "t_cold": 0.01,
        "adapt_ladder": False,
        "adapt_waypoints": True,
        "devices": 1,
    }
    scenario = parse(scenario_data(optimiser=options))
    assert scenario.optimiser == options
    assert isinstance(scenario.optimiser["t_hot"], float)


def test_load_scenario_resolves_against_its_folder(files, monkeypatch, tmp_path):
    path = files / "run.toml"
    path.write_text(to_toml(scenario_data(field={"file": "field.nc"})))
    monkeypatch.chdir(tmp_path)
    scenario = load_scenario(path)
    assert scenario.source == str(path)
    assert scenario.field.file == files / "field.nc"


def test_load_scenario_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ShiprouteError) as info:
        load_scenario(path)
    assert str(path) in str(info.value) and len(str(info.value).splitlines()) == 1


def test_parse_accepts_bytes():
    assert parse_scenario(to_toml(base_data()).encode(), source=SOURCE).end == (100.0, 0.0)


@pytest.mark.parametrize(
    "departure, expected",
    [
        ("2026-01-01T00:00:00", "2026-01-01T00:00:00"),
        ("2026-01-01T00:00:00Z", "2026-01-01T00:00:00"),
        ("2026-01-01T03:00:00+02:00", "2026-01-01T01:00:00"),
        ("2026-03-04", "2026-03-04T00:00:00"),
        (datetime.datetime(2026, 1, 2, 12, 0), "2026-01-02T12:00:00"),
        (datetime.datetime(2026, 1, 2, 12, 0, tzinfo=datetime.UTC), "2026-01-02T12:00:00"),
        (datetime.date(2026, 1, 2), "2026-01-02T00:00:00"),
    ],
)
def test_departure_forms(departure, expected):
    scenario = parse(scenario_data(departure=departure))
    assert scenario.departure == np.datetime64(expected, "s")
    assert scenario.departure.dtype == np.dtype("datetime64[s]")


# --------------------------------------------------------------------------
# Validation: every rule, with the key and value named on one line.

ERROR_CASES = [
    # unknown keys, with suggestions and tables named
    ({"optimizer": {"seed": 1}}, ["unknown key 'optimizer'", "did you mean 'optimiser'?"]),
    ({"alpah": 0.5}, ["unknown key 'alpah'", "'alpha'"]),
    ({"colour": "red"}, ["unknown key 'colour'"]),
    ({"field.wavee": [0, 1]}, ["unknown key 'field.wavee'", "'field.wave'"]),
    ({"comfort.modle": "beam"}, ["'comfort.modle'", "'comfort.model'"]),
    ({"waypoints.spacng": 3}, ["'waypoints.spacng'", "'waypoints.spacing'"]),
    ({"obstacles.builtin": "aegean", "obstacles.clearence": 1}, ["'obstacles.clearence'", "'obstacles.clearance'"]),
    ({"optimiser.sed": 1}, ["'optimiser.sed'", "'optimiser.seed'"]),
    ({"optimiser.temperature": 4}, ["'optimiser.temperature'", "'optimiser.temperatures'"]),
    # required keys
    ({"start": DROP}, ["start"]),
    ({"end": DROP}, ["end"]),
    # geometry
    ({"geometry": "plain"}, ["geometry", "'plain'", "did you mean 'plane'"]),
    ({"geometry": 3}, ["geometry", "3"]),
    # numbers
    ({"alpha": 1.5}, ["alpha = 1.5 is outside [0, 1]"]),
    ({"alpha": -0.1}, ["alpha = -0.1 is outside [0, 1]"]),
    ({"alpha": True}, ["alpha", "true"]),
    ({"alpha": "0.5"}, ["alpha", "'0.5'"]),
    ({"alpha": math.nan}, ["alpha", "nan"]),
    ({"speed": -3}, ["speed must be a positive number of knots, got -3"]),
    ({"speed": 0}, ["speed", "got 0"]),
    ({"speed": math.inf}, ["speed", "inf"]),
    ({"speed": False}, ["speed", "false"]),
    ({"speed": [10]}, ["speed", "[10]"]),
    ({"speed": 10**400}, ["speed"]),
    # positions
    ({"start": [1.0]}, ["start", "2 numbers", "[1.0]"]),
    ({"start": [1, 2, 3]}, ["start", "[1, 2, 3]"]),
    ({"start": "0,0"}, ["start", "'0,0'"]),
    ({"start": [True, 1]}, ["start", "[True, 1]"]),
    ({"end": [math.nan, 0]}, ["end", "finite"]),
    ({"end": {"x": 1, "y": 2}}, ["end", "table"]),
    ({"start": [5.0, 5.0], "end": [5, 5]}, ["start", "end", "same point"]),
    ({"geometry": "sphere", "start": [400, 10], "end": [20, 10]}, ["start longitude = 400 is outside [-180, 360]"]),
    ({"geometry": "sphere", "start": [10, 10], "end": [-190, 10]}, ["end longitude = -190"]),
    ({"geometry": "sphere", "start": [10, 95], "end": [20, 10]}, ["start latitude = 95 is outside [-90, 90]"]),
    ({"geometry": "sphere", "start": [-10, 30], "end": [350, 30]}, ["same point"]),
    # departure
    ({"departure": "tomorrow"}, ["departure", "'tomorrow'"]),
    ({"departure": "2026-13-01"}, ["departure", "'2026-13-01'"]),
    ({"departure": 5}, ["departure", "5"]),
    # comfort
    ({"comfort.model": "bem"}, ["comfort.model = 'bem'", "did you mean 'beam'"]),
    ({"comfort.model": 1}, ["comfort.model", "1"]),
    ({"comfort.Zw": [[1, 0]]}, ["comfort.Zw", "2x2", "[[1, 0]]"]),
    ({"comfort.Zw": "I"}, ["comfort.Zw", "'I'"]),
    ({"comfort.Zw": [[1, 0], [0, math.inf]]}, ["comfort.Zw", "finite"]),
    ({"comfort.Zv": [[1, 0], [0, True]]}, ["comfort.Zv", "True"]),
    ({"comfort.Zv": [[1, 0, 0], [0, 1, 0]]}, ["comfort.Zv"]),
    ({"comfort": 3}, ["comfort must be a table"]),
    # field
    ({"field": DROP}, ["no [field] given"]),
    ({"field": 3}, ["field must be a table"]),
    ({"field": {}}, ["[field]", "exactly one of field.file, field.builtin or field.wave", "neither"]),
    ({"field.file": "field.nc"}, ["exactly one of field.file, field.builtin or field.wave", "both"]),
    ({"field": {"file": "field.nc", "wind": [1, 1]}}, ["field.wind", "only allowed with an inline field.wave"]),
    ({"field.wave": [1, 2, 3]}, ["field.wave", "[1, 2, 3]"]),
    ({"field.wave": ["a", 1]}, ["field.wave", "'a'"]),
    ({"field.wind": [math.nan, 1]}, ["field.wind", "finite"]),
    ({"field": {"file": "missing.nc"}}, ["field.file = 'missing.nc'", "missing.nc"]),
    ({"field": {"file": 7}}, ["field.file", "7"]),
    # obstacles
    ({"obstacles.file": "missing.geojson"}, ["obstacles.file = 'missing.geojson'", "no such file"]),
    ({"obstacles": {}}, ["exactly one of obstacles.file or obstacles.builtin", "neither"]),
    ({"obstacles": {"file": "islands.geojson", "builtin": "aegean"}}, ["exactly one", "both"]),
    ({"obstacles.builtin": "atlantis"}, ["obstacles.builtin = 'atlantis'", "'aegean'"]),
    ({"obstacles.builtin": "aegean", "obstacles.clearance": -1}, ["obstacles.clearance", "-1"]),
    ({"obstacles.builtin": "aegean", "obstacles.clearance": "1nm"}, ["obstacles.clearance", "'1nm'"]),
    ({"obstacles.builtin": "aegean", "obstacles.snap": "yes"}, ["obstacles.snap", "'yes'"]),
    ({"obstacles.builtin": "aegean", "obstacles.snap": 1}, ["obstacles.snap", "1"]),
    # waypoints
    ({"waypoints.spacing": 0}, ["waypoints.spacing", "0"]),
    ({"waypoints.spacing": -5.0}, ["waypoints.spacing", "-5.0"]),
    ({"waypoints.spacing": True}, ["waypoints.spacing", "true"]),
    ({"waypoints.capacity": 3}, ["waypoints.capacity", ">= 4", "3"]),
    ({"waypoints.capacity": 4.5}, ["waypoints.capacity", "4.5"]),
    ({"waypoints.capacity": 8.0}, ["waypoints.capacity", "8.0"]),
    ({"waypoints.capacity": True}, ["waypoints.capacity", "true"]),
    ({"waypoints.capacity": 2**40}, ["waypoints.capacity", "too large"]),
    # optimiser
    ({"optimiser": 1}, ["optimiser must be a table"]),
    ({"optimiser.seed": -1}, ["optimiser.seed", "-1"]),
    ({"optimiser.seed": 1.5}, ["optimiser.seed", "1.5"]),
    ({"optimiser.seed": True}, ["optimiser.seed", "true"]),
    ({"optimiser.seed": 2**64}, ["optimiser.seed", "[0, 4294967295]"]),
    ({"optimiser.seed": 2**32}, ["optimiser.seed", "[0, 4294967295]", "4294967296"]),
    ({"optimiser.seed": 2**63 - 1}, ["optimiser.seed", "9223372036854775807"]),
    ({"optimiser.temperatures": 0}, ["optimiser.temperatures", "0"]),
    ({"optimiser.replicas": 0}, ["optimiser.replicas", "0"]),
    ({"optimiser.rounds": "many"}, ["optimiser.rounds", "'many'"]),
    ({"optimiser.steps_per_round": 0}, ["optimiser.steps_per_round"]),
    ({"optimiser.polish": 1}, ["optimiser.polish", "true or false"]),
    ({"optimiser.polish_steps": -1}, ["optimiser.polish_steps", "-1"]),
    ({"optimiser.move": "up"}, ["optimiser.move = 'up'", "'sweep'", "'single'"]),
    ({"optimiser.guided_fraction": 1.5}, ["optimiser.guided_fraction = 1.5 is outside [0, 1]"]),
    ({"optimiser.bump_fraction": -0.1}, ["optimiser.bump_fraction = -0.1 is outside [0, 1]"]),
    ({"optimiser.cooling": 0}, ["optimiser.cooling = 0 is outside (0, 1]"]),
    ({"optimiser.cooling": 1.5}, ["optimiser.cooling = 1.5 is outside (0, 1]"]),
    ({"optimiser.t_hot": 0}, ["optimiser.t_hot", "0"]),
    ({"optimiser.t_cold": -1.0}, ["optimiser.t_cold", "-1.0"]),
    ({"optimiser.t_cold": math.nan}, ["optimiser.t_cold", "nan"]),
    ({"optimiser.adapt_ladder": "no"}, ["optimiser.adapt_ladder", "'no'"]),
    ({"optimiser.adapt_waypoints": 0}, ["optimiser.adapt_waypoints", "0"]),
    ({"optimiser.devices": 0}, ["optimiser.devices", "0"]),
    ({"optimiser.devices": True}, ["optimiser.devices", "true"]),
]


@pytest.mark.parametrize("changes, fragments", ERROR_CASES, ids=lambda v: str(v)[:40] if isinstance(v, dict) else "")
def test_validation_errors(changes, fragments, files):
    assert_error(scenario_data(**changes), *fragments, base_dir=files)


def test_missing_field_file_names_resolved_path(files):
    message = assert_error(scenario_data(field={"file": "sub/missing.nc"}), base_dir=files)
    assert str(files / "sub" / "missing.nc") in message


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("start = [0, 0\n", "invalid TOML"),
        ("start = [0, 0]\nstart = [1, 1]\n", "invalid TOML"),
        ("= 3\n", "invalid TOML"),
        ('a = """\n\n', "invalid TOML"),
        (b"start = [0, 0]\n\xff\xfe", "not UTF-8"),
    ],
)
def test_invalid_toml(text, fragment):
    assert_error(text, fragment)


def test_toml_time_only_departure_rejected():
    text = to_toml(base_data()).replace("speed = 10.0", "departure = 07:32:00\nspeed = 10.0")
    assert_error(text, "departure")


# --------------------------------------------------------------------------
# with_overrides


def test_with_overrides_valid():
    scenario = parse(base_data())
    changed = with_overrides(
        scenario, alpha=0.2, speed=15, optimiser={"seed": 9}, departure="2026-01-01T00:00:00Z", Zw=np.eye(2) * 2
    )
    assert changed.alpha == 0.2 and changed.speed == 15.0
    assert changed.optimiser == {"seed": 9}
    assert changed.departure == np.datetime64("2026-01-01T00:00:00", "s")
    assert changed.Zw[0, 0] == 2.0
    assert scenario.alpha == 0.5  # the original is untouched
    assert with_overrides(scenario) == scenario


@pytest.mark.parametrize(
    "changes, fragment",
    [
        ({"alpha": 1.5}, "alpha = 1.5 is outside [0, 1]"),
        ({"speed": -3}, "speed must be a positive number of knots, got -3"),
        ({"capacity": 2}, "waypoints.capacity"),
        ({"spacing": 0.0}, "waypoints.spacing"),
        ({"comfort_model": "bem"}, "comfort.model = 'bem'"),
        ({"geometry": "torus"}, "geometry = 'torus'"),
        ({"optimiser": {"seed": -2}}, "optimiser.seed"),
        ({"optimiser": {"sed": 1}}, "'optimiser.sed'"),
        ({"end": (0.0, 0.0)}, "same point"),
        ({"start": (1.0,)}, "start"),
        ({"geometry": "sphere", "start": (0.0, 100.0)}, "start latitude"),
        ({"field": "field.nc"}, "field must be a FieldSpec"),
        ({"departure": "soon"}, "departure"),
        ({"aplha": 0.1}, "'aplha'"),
    ],
)
def test_with_overrides_errors(changes, fragment):
    scenario = parse(base_data())
    with pytest.raises(ShiprouteError) as info:
        with_overrides(scenario, **changes)
    assert fragment in str(info.value) and len(str(info.value).splitlines()) == 1


# --------------------------------------------------------------------------
# Property: malformed input gives a Scenario or a ShiprouteError, nothing else.

TOP_KEYS = [
    "geometry",
    "start",
    "end",
    "speed",
    "alpha",
    "departure",
    "comfort",
    "field",
    "obstacles",
    "waypoints",
    "optimiser",
]
TABLE_KEYS = {
    "comfort": ["model", "Zw", "Zv"],
    "field": ["file", "wave", "wind"],
    "obstacles": ["file", "builtin", "clearance", "snap"],
    "waypoints": ["spacing", "capacity"],
    "optimiser": [
        "seed",
        "temperatures",
        "replicas",
        "rounds",
        "steps_per_round",
        "polish",
        "polish_steps",
        "move",
        "guided_fraction",
        "bump_fraction",
        "cooling",
        "t_hot",
        "t_cold",
        "adapt_ladder",
        "adapt_waypoints",
        "devices",
    ],
}
ALL_DOTTED = TOP_KEYS + [f"{t}.{k}" for t, keys in TABLE_KEYS.items() for k in keys]
# Lone surrogates cannot be written to TOML at all; they would only test the writer.
safe_text = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=8)

scalars = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.sampled_from(["plane", "sphere", "beam", "linear", "aegean", "sweep", "field.nc", "2026-01-01", ""]),
    safe_text,
    st.datetimes(min_value=datetime.datetime(1, 1, 2), max_value=datetime.datetime(9999, 12, 30)),
    st.dates(),
)
values = st.recursive(
    scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=3),
        st.dictionaries(safe_text.filter(bool), children, max_size=2),
    ),
    max_leaves=6,
)
keys = st.one_of(st.sampled_from(ALL_DOTTED), safe_text.filter(lambda k: k and "." not in k))


def full_data() -> dict:
    data = base_data()
    data["departure"] = "2026-01-01T00:00:00"
    data["comfort"] = {"model": "linear", "Zw": [[1.0, 0.0], [0.0, 1.0]], "Zv": [[0.0, 0.0], [0.0, 0.0]]}
    data["obstacles"] = {"builtin": "aegean", "clearance": 1.0, "snap": True}
    data["waypoints"] = {"spacing": 5.0, "capacity": 64}
    data["optimiser"] = {"seed": 0, "cooling": 0.9, "move": "sweep"}
    return data


@st.composite
def mutated_data(draw) -> dict:
    data = full_data()
    for _ in range(draw(st.integers(1, 4))):
        dotted = draw(keys)
        kind = draw(st.sampled_from(["drop", "set", "rename"]))
        if kind == "drop":
            data = scenario_like(data, dotted, DROP)
        elif kind == "set":
            data = scenario_like(data, dotted, draw(values))
        else:
            old = scenario_like(data, dotted, DROP)
            data = scenario_like(old, draw(keys), draw(values))
    return data


def scenario_like(data: dict, dotted: str, value) -> dict:
    """A copy of ``data`` with ``dotted`` set (or dropped), tolerant of non-table parents."""
    data = json.loads(json.dumps(data, default=str))
    *tables, key = dotted.split(".")
    target = data
    for table in tables:
        if not isinstance(target.get(table), dict):
            target[table] = {}
        target = target[table]
    if value is DROP:
        target.pop(key, None)
    else:
        target[key] = value
    return data


@st.composite
def mutated_text(draw) -> bytes:
    encoded = to_toml(full_data()).encode()
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(encoded)))
        action = draw(st.sampled_from(["insert", "delete", "replace"]))
        junk = draw(
            st.binary(max_size=6) | st.sampled_from([b"[", b"]", b"=", b'"', b"\n", b"#", b"[[x]]", b".", b"nan"])
        )
        width = draw(st.integers(0, 8))
        if action == "insert":
            encoded = encoded[:at] + junk + encoded[at:]
        elif action == "delete":
            encoded = encoded[:at] + encoded[at + width :]
        else:
            encoded = encoded[:at] + junk + encoded[at + width :]
    return encoded


def check_never_crashes(text):
    try:
        result = parse_scenario(text, source=SOURCE)
    except ShiprouteError as error:
        message = str(error)
        assert len(message.splitlines()) == 1, message
        assert message.startswith(SOURCE)
        return
    assert isinstance(result, Scenario)
    assert 0.0 <= result.alpha <= 1.0 and result.speed > 0 and result.capacity >= 4


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_data())
def test_property_mutated_values_only_raise_shiproute_error(data):
    try:
        text = to_toml(data)
    except TypeError:
        return
    check_never_crashes(text)


@settings(max_examples=80, deadline=None)
@given(mutated_text())
def test_property_mutated_bytes_only_raise_shiproute_error(text):
    check_never_crashes(text)


# --------------------------------------------------------------------------
# Reliability: capacity, seeds, speeds, temperatures, BOM; the new keys (SPEC 4, 4b, 6).


def test_new_keys_have_their_defaults():
    scenario = parse(base_data())
    assert scenario.samples_per_leg == 4
    assert scenario.ship == ShipSpec() == ShipSpec("none", 150.0, 0.70, 20000.0, "laden", "general")
    assert scenario.field.current is None and scenario.field.current_file is None


def test_new_keys_are_parsed_and_stored(files):
    (files / "currents.nc").write_bytes(b"not checked here")
    data = scenario_data(
        **{
            "waypoints.samples_per_leg": 16,
            "field.current": [1.5, -0.5],
            "ship.speed_loss": "kwon",
            "ship.length_m": 200,
            "ship.block_coefficient": 0.8,
            "ship.displacement_m3": 50000,
            "ship.loading": "ballast",
            "ship.hull": "container",
        }
    )
    scenario = parse(data, base_dir=files)
    assert scenario.samples_per_leg == 16
    assert scenario.field.current == (1.5, -0.5)
    assert scenario.ship == ShipSpec("kwon", 200.0, 0.8, 50000.0, "ballast", "container")
    assert isinstance(scenario.ship.length_m, float)
    with_file = parse(scenario_data(field={"file": "field.nc"}, currents={"file": "currents.nc"}), base_dir=files)
    assert with_file.field.current_file == files / "currents.nc"
    inline_and_file = parse(scenario_data(currents={"file": "currents.nc"}), base_dir=files)
    assert inline_and_file.field.current_file == files / "currents.nc" and inline_and_file.field.current is None


def test_capacity_is_checked_against_the_straight_route_quickly():
    import time

    # 100 nm at 5 nm: ceil(20) + 1 = 21 waypoints.
    assert parse(scenario_data(**{"waypoints.spacing": 5.0, "waypoints.capacity": 21})).capacity == 21
    assert_error(
        scenario_data(**{"waypoints.spacing": 5.0, "waypoints.capacity": 20}),
        "waypoints.capacity = 20",
        "21 waypoints",
        "waypoints.spacing = 5",
    )
    started = time.perf_counter()
    for spacing in (1e-3, 1e-6):
        assert_error(scenario_data(**{"waypoints.spacing": spacing}), "waypoints.capacity = 256", "waypoints.spacing")
    for spacing in (1e-300, 5e-324):  # zero in the optimiser's float32: refused as such, before the capacity
        assert_error(scenario_data(**{"waypoints.spacing": spacing}), "waypoints.spacing", "32-bit")
    assert time.perf_counter() - started < 1.0
    # On the sphere, the great-circle length counts.
    sphere = scenario_data(geometry="sphere", start=[0.0, 0.0], end=[1.0, 0.0], **{"waypoints.spacing": 1.0})
    assert_error(dict(sphere, waypoints={"spacing": 1.0, "capacity": 60}), "62 waypoints")
    scenario = parse(dict(sphere, waypoints={"spacing": 1.0, "capacity": 62}))
    with pytest.raises(ShiprouteError, match="waypoints.capacity"):
        with_overrides(scenario, spacing=0.5)
    with pytest.raises(ShiprouteError, match="waypoints.capacity"):
        with_overrides(scenario, end=(2.0, 0.0))


def test_waypoints_needed():
    assert waypoints_needed(100.0, 5.0) == 21
    assert waypoints_needed(100.0, 3.0) == 35
    assert waypoints_needed(1.0, 5.0) == 2
    assert waypoints_needed(100.0, 1e-300) is None


@pytest.mark.parametrize("seed", [0, 1, 2**32 - 1])
def test_seeds_fill_32_bits(seed):
    assert parse(scenario_data(**{"optimiser.seed": seed})).optimiser["seed"] == seed


@pytest.mark.parametrize("speed", [0.1, 100, 100.0, 14.5])
def test_speed_limits_are_inclusive(speed):
    assert parse(scenario_data(speed=speed)).speed == float(speed)


@pytest.mark.parametrize("speed", [1e-300, 0.099, 100.5, 1e6])
def test_absurd_speeds_are_refused(speed):
    assert_error(scenario_data(speed=speed), "speed =", "[0.1, 100] kn")


def test_temperatures_must_not_cross():
    assert parse(scenario_data(**{"optimiser.t_hot": 0.1, "optimiser.t_cold": 0.1})).optimiser["t_hot"] == 0.1
    assert_error(
        scenario_data(**{"optimiser.t_hot": 0.01, "optimiser.t_cold": 0.1}),
        "optimiser.t_hot = 0.01 is below optimiser.t_cold = 0.1",
    )
    assert_error(scenario_data(**{"optimiser.t_hot": 1e-6}), "optimiser.t_hot = 1e-06", "t_cold = 1e-05 (the default)")
    with pytest.raises(ShiprouteError, match="t_hot"):
        with_overrides(parse(base_data()), optimiser={"t_hot": 1e-3, "t_cold": 1e-2})


def test_a_utf8_byte_order_mark_is_ignored():
    text = to_toml(base_data())
    for variant in ("\ufeff" + text, b"\xef\xbb\xbf" + text.encode()):
        assert parse_scenario(variant, source=SOURCE) == parse_scenario(text, source=SOURCE)


@pytest.mark.parametrize(
    "changes, fragments",
    [
        ({"field.wave": [30.0, 0.1]}, ["field.wave", "30.0002 m is above 30 m"]),
        ({"field.wind": [80.0, 80.0]}, ["field.wind", "113.137 m/s is above 100 m/s"]),
        ({"field.current": [0.0, -15.5]}, ["field.current", "15.5 kn is above 15 kn"]),
        ({"field.current": [1, "a"]}, ["field.current", "'a'"]),
        (
            {"field": {"file": "field.nc", "current": [1, 0]}},
            ["field.current", "only allowed with an inline field.wave"],
        ),
        ({"currents": {"file": "nowhere.nc"}}, ["currents.file = 'nowhere.nc'", "no such file"]),
        ({"currents": {}}, ["currents.file"]),
        ({"currents": 1}, ["currents must be a table"]),
        ({"waypoints.samples_per_leg": 65}, ["waypoints.samples_per_leg = 65 is too large (at most 64)"]),
        ({"waypoints.samples_per_leg": True}, ["waypoints.samples_per_leg", "true"]),
        ({"ship.speed_loss": "Kwon"}, ["ship.speed_loss = 'Kwon'", "'none', 'kwon'"]),
        ({"ship.speed_loss": 1}, ["ship.speed_loss", "'none', 'kwon'"]),
        ({"ship.length_m": 10}, ["ship.length_m = 10 is outside (10, 500]"]),
        ({"ship.block_coefficient": -0.7}, ["ship.block_coefficient = -0.7 is outside [0.5, 0.9]"]),
        ({"ship.block_coefficient": "0.7"}, ["ship.block_coefficient", "'0.7'"]),
        ({"ship.displacement_m3": -1}, ["ship.displacement_m3", "-1"]),
        ({"ship.displacement_m3": math.inf}, ["ship.displacement_m3", "inf"]),
        ({"ship.loading": "half"}, ["ship.loading = 'half'", "'laden', 'ballast'"]),
        ({"ship.hull": "Container"}, ["ship.hull = 'Container'", "did you mean 'container'"]),
        ({"ship.beam_m": 30}, ["unknown key 'ship.beam_m'"]),
    ],
    ids=lambda v: str(v)[:40] if isinstance(v, dict) else "",
)
def test_new_key_validation(changes, fragments, files):
    assert_error(scenario_data(**changes), *fragments, base_dir=files)
