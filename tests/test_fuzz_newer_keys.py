"""Fuzzing the voyage keys and the sweep's flags: never a traceback, an internal error, a RuntimeWarning or NaN in JSON.

The first property mutates a scenario that uses every newer key at once (a
field file with ensemble members and ``member_weights``, a ``[currents]``
file, Kwon's speed loss, the SWOPP3 power model with a speed range, an
arrival, ``[limits]`` and ``[objective]``) and prices a fixed route with
``evaluate``, which never solves. The others give ``sweep`` random flags; a
study that passes every check is stopped where the optimiser would begin
(``_seeded``, the corridor search of ``studies._study``), so that only the
command line's own checks run.
"""

from __future__ import annotations

import datetime
import json
import pathlib
import warnings
from unittest import mock

import numpy as np
import pytest
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_bad_input import junk, junk_text, to_toml

from shiproute_jax.cli import EXIT_INTERNAL_ERROR, EXIT_USER_ERROR, main

FUZZ = settings(
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

# --------------------------------------------------------------------------
# Files and scenarios

HOURS = np.array(["2026-01-01T00", "2026-01-01T12", "2026-01-02T00"], dtype="datetime64[ns]")


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> pathlib.Path:
    root = tmp_path_factory.mktemp("fuzz_newer_keys")
    x, y = np.linspace(-10.0, 110.0, 7), np.linspace(-40.0, 40.0, 5)
    rng = np.random.default_rng(0)
    shape = (3, HOURS.size, y.size, x.size)
    dims = ("member", "time", "y", "x")
    xr.Dataset(
        {
            "wave_u": (dims, 0.3 * rng.standard_normal(shape)),
            "wave_v": (dims, 1.0 + 0.2 * rng.standard_normal(shape)),
            "wind_u": (dims, 3.0 + rng.standard_normal(shape)),
            "wind_v": (dims, rng.standard_normal(shape)),
        },
        coords={"member": np.arange(3), "time": HOURS, "y": y, "x": x},
    ).to_netcdf(root / "members.nc")
    xr.Dataset(
        {"wave_u": (("time", "y", "x"), np.zeros(shape[1:])), "wave_v": (("time", "y", "x"), np.ones(shape[1:]))},
        coords={"time": HOURS, "y": y, "x": x},
    ).to_netcdf(root / "day.nc")
    xr.Dataset(
        {"uo": (("y", "x"), np.full((5, 7), 0.2)), "vo": (("y", "x"), np.zeros((5, 7)))}, coords={"x": x, "y": y}
    ).to_netcdf(root / "currents.nc")
    xr.Dataset(
        {"uo": (("y", "x"), np.zeros((3, 3))), "vo": (("y", "x"), np.zeros((3, 3)))},
        coords={"x": [0.0, 25.0, 50.0], "y": [-10.0, 0.0, 10.0]},
    ).to_netcdf(root / "small_currents.nc")
    (root / "text.nc").write_text("not NetCDF\n")
    for name, scenario in SWEEP_SCENARIOS.items():
        (root / name).write_text(to_toml(scenario))
    return root


def voyage_scenario() -> dict:
    """Every newer key at once: members and their weights, currents, Kwon, SWOPP3 power, speeds, arrival, limits."""
    return {
        "geometry": "plane",
        "start": [0.0, 0.0],
        "end": [100.0, 0.0],
        "speed": 10.0,
        "departure": "2026-01-01T00:00:00",
        "arrival": "2026-01-01T20:00:00",
        "comfort": {"model": "beam"},
        "field": {"file": "members.nc", "ensemble": "mean", "member_weights": [0.5, 0.3, 0.2]},
        "currents": {"file": "currents.nc"},
        "waypoints": {"spacing": 5.0, "capacity": 64, "samples_per_leg": 4},
        "ship": {
            "speed_loss": "kwon",
            "length_m": 120.0,
            "block_coefficient": 0.7,
            "displacement_m3": 15000.0,
            "loading": "laden",
            "hull": "general",
            "power": "swopp3",
            "sfoc": 180.0,
            "fuel": "MDO",
            "speed_range": [8.0, 12.0],
        },
        "objective": {"time": 0.1, "comfort": 0.0, "energy": 1.0},
        "limits": {"max_wave_height": 6.0, "max_wind": 25.0},
        "optimiser": {"seed": 0, "rounds": 1},
    }


def _dotted_keys(data: dict) -> list[str]:
    return [k for k, v in data.items() if not isinstance(v, dict)] + [
        f"{table}.{key}" for table, keys in data.items() if isinstance(keys, dict) for key in keys
    ]


VOYAGE_KEYS = _dotted_keys(voyage_scenario()) + [
    "alpha",
    "field.wave",
    "field.wind",
    "field.current",
    "ship.power.model",
    "ship.power.K_h",
    "ship.power.K_a",
    "ship.power.A_w",
    "ship.power.K_w",
]

# Values near the edges of the newer keys' ranges, and the shapes a careless file gives them.
voyage_junk = st.one_of(
    junk,
    st.sampled_from(
        [
            "2026-01-01T20:00:00",
            "2026-01-02T00:00:01",
            "2025-12-31",
            "2026-01-01T00:00:00+14:00",
            "9999-12-31T23:59:59",
            "nan",
            "inf",
            "-inf",
            "1e400",
            "swopp3",
            "mean",
            "worst",
            "HFO",
            "LNG",
            "kwon",
            "ballast",
            "container",
            "members.nc",
            "day.nc",
            "currents.nc",
            "small_currents.nc",
            "text.nc",
        ]
    ),
    st.sampled_from([1e-9, 1e-300, 5e-324, 0.1, 8.0, 12.0, 20.0, 24.0, 24.000001, 30.0, 100.0, 1e6, 1e6 + 1, 3.5e38]),
    st.sampled_from([[], [0.0, 0.0, 0.0], [1e308, 1e308, 1.0], [-0.0, 1.0, 1.0], [1.0], [1.0] * 4, [True, 1, 1]]),
    st.sampled_from([[0.0, 0.0], [1e-300, 12.0], [10.0, 10.0], [8.0, 1e300], [12.0, 8.0], [5e-324, 100.0]]),
    st.lists(st.floats(min_value=-1e3, max_value=1e3) | st.integers(-5, 5), min_size=0, max_size=4),
    st.datetimes(min_value=datetime.datetime(2025, 12, 31), max_value=datetime.datetime(2026, 1, 3)),
    st.fixed_dictionaries({"model": st.just("swopp3")}, optional={"K_h": junk, "K_w": junk, "A_w": junk}),
    st.dictionaries(junk_text, junk, max_size=2),
)


moment = st.datetimes(min_value=datetime.datetime(2026, 1, 1, 4), max_value=datetime.datetime(2026, 1, 2))
# Values a sensible file could hold, so that many mutations reach the evaluation and combine there.
PLAUSIBLE = {
    "speed": st.floats(8.0, 12.0),
    "arrival": st.one_of(moment, moment.map(datetime.datetime.isoformat), st.floats(5.0, 30.0)),
    "departure": st.sampled_from(["2026-01-01T00:00:00", "2026-01-01T06:00:00Z", "2026-01-01"]),
    "field.ensemble": st.sampled_from(["mean", "worst", 0, 2, 3]),
    "field.member_weights": st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3),
    "ship.speed_loss": st.sampled_from(["none", "kwon"]),
    "ship.length_m": st.floats(10.0, 500.0, exclude_min=True),
    "ship.block_coefficient": st.floats(0.5, 0.9),
    "ship.displacement_m3": st.floats(1e-3, 1e7),
    "ship.loading": st.sampled_from(["laden", "ballast"]),
    "ship.hull": st.sampled_from(["general", "container"]),
    "ship.power": st.fixed_dictionaries(
        {}, optional={name: st.floats(0.0, 1e6) for name in ("K_h", "K_a", "A_w", "K_w")}
    ),
    "ship.sfoc": st.floats(0.0, 1000.0, exclude_min=True),
    "ship.fuel": st.sampled_from(["HFO", "LFO", "MDO", "LNG", "methanol"]),
    "ship.speed_range": st.lists(st.floats(0.0, 20.0), min_size=2, max_size=2).map(sorted),
    "objective.time": st.floats(0.0, 1e6),
    "objective.comfort": st.floats(0.0, 1e6),
    "objective.energy": st.floats(0.0, 1e6),
    "limits.max_wave_height": st.floats(0.0, 30.0),
    "limits.max_wind": st.floats(0.0, 100.0),
    "field.wind": st.lists(st.floats(-50.0, 50.0), min_size=2, max_size=2),
}


# Other ways to combine the same keys: arrival in hours with the worst member and the paper's alpha beside the
# power model; one member alone at a constant speed.
VARIANTS = {
    "all": {},
    "worst": {"arrival": 20.0, "field.ensemble": "worst", "objective": None, "alpha": 0.3},
    "member": {"field.ensemble": 1, "field.member_weights": None, "ship.speed_range": None, "limits.max_wind": None},
}


@st.composite
def mutated_voyage(draw) -> dict:
    data = json.loads(json.dumps(voyage_scenario()))
    for dotted, value in VARIANTS[draw(st.sampled_from(sorted(VARIANTS)))].items():
        *tables, key = dotted.split(".")
        target = data[tables[0]] if tables else data
        if value is None:
            target.pop(key)
        else:
            target[key] = value
    for _ in range(draw(st.integers(1, 3))):
        dotted = draw(st.sampled_from(VOYAGE_KEYS))
        *tables, key = dotted.split(".")
        target = data
        for table in tables:
            if not isinstance(target.get(table), dict):
                target[table] = {}
            target = target[table]
        kind = draw(st.sampled_from(["plausible", "plausible", "junk", "junk", "drop"]))
        if kind == "drop":
            target.pop(key, None)
        else:
            target[key] = draw(PLAUSIBLE[dotted] if kind == "plausible" and dotted in PLAUSIBLE else voyage_junk)
    return data


# The middle of a route the scenario's ends accept: inside the field, or beyond its y in [-40, 40].
middle = st.tuples(st.floats(0.0, 100.0), st.one_of(st.floats(-30.0, 30.0), st.floats(-60.0, 60.0)))
# Its two legs' speeds, or none.
route_speeds = st.one_of(
    st.none(),
    st.just([10.0, 10.0]),
    st.lists(st.floats(min_value=7.0, max_value=13.0), min_size=2, max_size=2),
    st.sampled_from([[1e-300, 10.0], [1e300, 10.0], [0.0, 10.0], [10.0], [10.0, 10.0, 10.0], "fast", [True, 10.0]]),
)


# --------------------------------------------------------------------------
# Running the command line


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def run_cli(argv, capsys) -> tuple[int, str, str, list]:
    """``(exit status, stdout, stderr, RuntimeWarnings)``: warnings numpy raises are recorded, not only printed."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err, [w for w in caught if issubclass(w.category, RuntimeWarning)]


def assert_clean_exit(code: int, err: str, runtime_warnings: list) -> None:
    """No internal error, no traceback, no RuntimeWarning; a refusal is one line, the last."""
    assert code != EXIT_INTERNAL_ERROR and "Traceback" not in err and "internal error" not in err, err
    assert not runtime_warnings, [str(w.message) for w in runtime_warnings]
    # Besides the one error, only warnings and the notes a sweep prints before it starts.
    assert all(line.startswith(("shiproute: ", "note: ")) for line in err.splitlines()), err
    if code == EXIT_USER_ERROR:
        assert err.count("shiproute: error: ") == 1 and err.endswith("\n"), err
        assert err.splitlines()[-1].startswith("shiproute: error: "), err


# --------------------------------------------------------------------------
# Property: a mutated voyage is refused in one line or priced, never an internal error


@pytest.mark.slow  # over 20 s: each cost model the mutations reach compiles the exact evaluation once
@settings(FUZZ, max_examples=150)
@given(data=mutated_voyage(), point=middle, speeds=route_speeds)
def test_mutated_voyages_are_refused_in_one_line_or_priced_as_strict_json(data, point, speeds, folder, capsys):
    try:
        text = to_toml(data)
    except TypeError:  # a value TOML cannot hold
        return
    scenario = folder / "mutated.toml"
    scenario.write_text(text, encoding="utf-8")
    route = folder / "route.json"
    payload = {"route": [[0.0, 0.0], list(point), [100.0, 0.0]]}
    if speeds is not None:
        payload["speeds_kn"] = speeds
    route.write_text(json.dumps(payload))
    code, out, err, runtime_warnings = run_cli(["evaluate", scenario, route], capsys)
    assert_clean_exit(code, err, runtime_warnings)
    if code == EXIT_USER_ERROR:
        assert str(folder) in err, err  # the scenario, the route or a data file, by its path
        assert out == "", out
    else:
        assert code == 0, (code, err)
        cost = json.loads(out, parse_constant=_refuse_constant)
        assert isinstance(cost["feasible"], bool) and cost["feasible"] == ("reasons" not in cost), cost


# --------------------------------------------------------------------------
# Property: sweep flags are refused in one line, or the study they ask for is the one that would run


class StudyWouldRun(BaseException):  # not an Exception: the command line's last line of defence lets it through
    def __init__(self, combos):
        super().__init__(len(combos))
        self.combos = combos


def _stop_before_seeding(problem, combos, progress):
    raise StudyWouldRun(combos)


SWEEP_SCENARIOS = {
    # The paper's alpha on a timed field with a departure date: every axis but members applies.
    "timed.toml": {
        "start": [0.0, 0.0],
        "end": [100.0, 0.0],
        "alpha": 0.5,
        "departure": "2026-01-01T00:00:00",
        "field": {"file": "day.nc"},
        "waypoints": {"spacing": 10.0},
        "optimiser": {"rounds": 1, "steps_per_round": 1},
    },
    # A steady inline sea: departures all meet the same sea, no date-times.
    "steady.toml": {
        "start": [0.0, 0.0],
        "end": [100.0, 0.0],
        "field": {"wave": [0.0, 1.0]},
        "waypoints": {"spacing": 10.0},
        "optimiser": {"rounds": 1, "steps_per_round": 1},
    },
    # A voyage with members: energy against time, no alpha axis.
    "voyage.toml": {
        "start": [0.0, 0.0],
        "end": [100.0, 0.0],
        "departure": "2026-01-01T00:00:00",
        "field": {"file": "members.nc"},
        "waypoints": {"spacing": 10.0},
        "ship": {"power": "swopp3", "speed_range": [8.0, 12.0]},
        "objective": {"energy": 1.0, "time": 0.5},
        "optimiser": {"rounds": 1, "steps_per_round": 1},
    },
}

flag_text = st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=6)
junk_item = st.one_of(
    st.integers(-30, 60).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["0", "-0", "1e-400", "1e400", "nan", "inf", "-inf", "h", "", " ", "1_0", "0x10", "1e3h", "2m"]),
    st.sampled_from(["2025-12-31T00:00", "2026-01-03", "2026-13-01", "2026-01-01T06:00+25:00", "\u00b3", "\u2460"]),
    st.sampled_from(["\u0663", "\uff11", "\u2167", "\u00bd", "\u202e1", "1\u00a0"]),
    flag_text,
)


def mostly(valid, junk_values=None) -> st.SearchStrategy[str]:
    """``valid`` seven times in eight, else junk: many flag sets then reach the checks that come after parsing."""
    junk_values = junk_item if junk_values is None else junk_values
    # sampled_from, not integers: Hypothesis favours an integer's bounds; it shrinks towards the first, valid, item.
    return st.sampled_from(range(8)).flatmap(lambda i: junk_values if i == 7 else valid)


def axis(valid) -> st.SearchStrategy[str]:
    """A comma-separated axis of mostly valid items (repeats are possible), now and then junk or nothing."""
    return mostly(st.lists(mostly(valid), min_size=1, max_size=4).map(",".join), st.sampled_from(["", ",", " , "]))


alpha_item = mostly(st.integers(0, 20).map(lambda i: f"{i / 20:g}"), st.floats(-0.5, 1.5).map(lambda a: f"{a:.3g}"))
hour_item = st.one_of(
    st.integers(0, 24).map(str),
    st.sampled_from(["0.5", "1e-3", "6h", "90min", "0.25d", "2026-01-01T06:00", "2026-01-01T12:00:00Z", "2026-01-01"]),
)
arrival_item = st.one_of(
    st.integers(9, 30).map(str),
    st.sampled_from(["12h", "1d", "20.5", "600min", "2026-01-01T20:00", "2026-01-01T23:00:00+00:00", "2026-01-02"]),
)
step_item = mostly(st.sampled_from(["1h", "3h", "90min", "0.25d", "6", "1e-3h", "12h"]))
count_item = mostly(
    st.integers(1, 5).map(str), st.sampled_from(["100000", "100001", "99999999999999999999"]) | junk_item
)
OPTIONS = {
    "--max-memory": mostly(
        st.sampled_from(["8GiB", "64GB", "1e12", "1TiB"]),
        st.sampled_from(["1b", "10kib", "0", "-1GB", "nanGB", "infb", "1e400", "", "GiB"]),
    ),
    "--ensemble": mostly(
        st.sampled_from(["mean", "worst", "0", "2", " 1 ", "\u0661"]),
        st.sampled_from(["7", "-1", "\u00b3", "\u2460", "", "bogus"]),
    ),
    "--seed": mostly(st.sampled_from(["0", "4294967295", "\u0663"]), st.sampled_from(["4294967296", "-1", "1.0", ""])),
}


@st.composite
def sweep_flags(draw) -> list[str]:
    """Flags for ``sweep``: some of its axes (values mostly valid), other options, now and then a flag that is none."""
    chosen = {}
    for name, values in (("--alpha", axis(alpha_item)), ("--arrival", axis(arrival_item))):
        if draw(st.booleans()):
            chosen[name] = draw(values)
    departures = draw(st.sampled_from(["none", "list", "list", "every", "every", "every"] * 3 + ["step", "count"]))
    if departures == "list":
        chosen["--departures"] = draw(axis(hour_item))
    if departures in ("every", "step"):
        chosen["--departure-every"] = draw(step_item)
    if departures in ("every", "count"):
        chosen["--count"] = draw(count_item)
    if draw(st.sampled_from(range(4))) == 3:
        chosen["--members"] = draw(
            mostly(st.sampled_from(["all", "0,1,2", "2", "2,0"]), st.sampled_from(["0,0", "3", "-1", "", "\u00b3"]))
        )
    for name in draw(st.lists(st.sampled_from(sorted(OPTIONS)), max_size=2, unique=True)):
        chosen[name] = draw(OPTIONS[name])
    if draw(st.sampled_from(range(20))) == 19:
        chosen[draw(st.sampled_from(["--alphas", "--chunk", "--departure", "--arrivals"]))] = draw(junk_item)
    argv = []
    for name, value in draw(st.permutations(list(chosen.items()))):
        # "--flag=value" lets a value that starts with "-" reach the flag's own check.
        argv += [f"{name}={value}"] if draw(st.booleans()) else [name, value]
    if draw(st.booleans()):
        argv.append("-q")
    return argv


def given_flags(argv: list[str]) -> dict[str, str]:
    """``{flag: value}`` of a sweep's flags, whether written ``--flag value`` or ``--flag=value``."""
    flags, items = {}, iter(argv)
    for item in items:
        if item == "-q":
            continue
        name, equals, value = item.partition("=")
        flags[name] = value if equals else next(items)
    return flags


def _run_sweep(scenario: str, flags: list[str], folder: pathlib.Path, capsys):
    """``(exit status, None, stderr)`` when the command ends, ``(None, combinations, stderr)`` when a study would run."""
    argv = ["sweep", folder / scenario, *flags, "--out", folder / "sweep.json"]
    with mock.patch("shiproute_jax.studies._seeded", _stop_before_seeding):
        try:
            code, _, err, runtime_warnings = run_cli(argv, capsys)
        except StudyWouldRun as stopped:
            return None, stopped.combos, capsys.readouterr().err
    assert_clean_exit(code, err, runtime_warnings)
    assert not (folder / "sweep.json").exists()
    return code, None, err


@settings(FUZZ, max_examples=300)
@given(scenario=st.sampled_from(sorted(SWEEP_SCENARIOS)), argv=sweep_flags())
def test_sweep_flags_are_refused_in_one_line_or_give_the_study_they_describe(scenario, argv, folder, capsys):
    code, combos, err = _run_sweep(scenario, argv, folder, capsys)
    if combos is None:
        assert code == EXIT_USER_ERROR, (code, err)
        return
    # Accepted: one problem per combination of the axes given, each alpha in [0, 1], each hour finite.
    flags = given_flags(argv)
    expected = int(flags.get("--count", 1))
    for flag in ("--alpha", "--departures", "--arrival"):
        expected *= len(flags[flag].split(",")) if flag in flags else 1
    if "--members" in flags:
        expected *= 3 if flags["--members"].strip() == "all" else len(flags["--members"].split(","))
    assert len(combos) == expected, (flags, combos)
    for alpha, departure, _, arrival in combos:
        assert alpha is None or 0.0 <= alpha <= 1.0, combos
        assert np.isfinite(departure), combos
        assert arrival is None or (np.isfinite(arrival) and arrival > 0), combos


# Flags that each break one rule; the refusal must name the flag (or, for a check after loading, what it gave).
BROKEN_FLAG = st.one_of(
    st.tuples(st.just("--alpha"), st.sampled_from(["", ",", "0.5,0.5", "2", "-0.1", "nan", "inf", "a", "\u00b3"])),
    st.tuples(st.just("--departures"), st.sampled_from(["", "nan", "inf", "-1e400", "0,0", "0,0.0", "30", "x"])),
    st.tuples(st.just("--departure-every"), st.sampled_from(["0h", "-3h", "nan", "inf", "h", "\u00b3", "1e400"])),
    st.tuples(st.just("--count"), st.sampled_from(["0", "-1", "1.5", "\u00b3", "\u2460", "100001", "x", "26"])),
    st.tuples(
        st.just("--arrival"), st.sampled_from(["", "0", "-1", "nan", "inf", "1e400", "5,5", "300", "2025-12-31"])
    ),
    st.tuples(st.just("--max-memory"), st.sampled_from(["0", "-1GB", "nanGB", "infb", "GiB", "lots"])),
    st.tuples(st.just("--ensemble"), st.sampled_from(["bogus", "-1", "7", "\u00b3", "\u0663", "", " "])),
    st.tuples(st.just("--members"), st.sampled_from(["", "-1", "7", "0,0", "\u00b3", "\u0663", "x"])),
    st.tuples(st.sampled_from(["--alphas", "--chunk", "--arrivals"]), junk_item),
)
# What a refusal may name instead of the flag: what the flag gave, for the checks that run on the loaded problem.
NAMED = {
    "--departures": ("--departures", "departure"),
    "--count": ("--count", "departure"),
    "--arrival": ("--arrival", "arrival"),
    "--ensemble": ("--ensemble", "ensemble", "member"),
    "--members": ("--members", "member"),
}


@settings(FUZZ, max_examples=100)
@given(broken=BROKEN_FLAG, equals=st.booleans())
def test_a_broken_sweep_flag_is_refused_in_one_line_naming_it(broken, equals, folder, capsys):
    flag, value = broken
    # A departure step needs its count and a count its step; an axis keeps the flag from being the only one.
    partner = {"--departure-every": ["--count", "2"], "--count": ["--departure-every", "1h"]}.get(flag, [])
    other_axis = ["--alpha", "0.5"] if flag == "--arrival" else ["--arrival", "20"]
    argv = ([f"{flag}={value}"] if equals else [flag, value]) + partner + other_axis
    code, combos, err = _run_sweep("voyage.toml" if flag == "--members" else "timed.toml", argv, folder, capsys)
    assert combos is None and code == EXIT_USER_ERROR, (argv, code, err)
    assert any(name in err for name in NAMED.get(flag, (flag,))), err
