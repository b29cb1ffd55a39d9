"""``[field] builtin = "aegean"``: the shipped forecast by name, read exactly as ``file = <its path>`` is."""

import json
import re

import numpy as np
import pytest

from shiproute_jax.cli import main
from shiproute_jax.errors import ShiprouteError
from shiproute_jax.io.scenario import parse_scenario
from shiproute_jax.io.shipped import BUILTIN_FORECASTS, forecast_path
from shiproute_jax.loading import problem_from_scenario

SHIPPED = forecast_path("aegean")

# A short voyage in the central Aegean, well inside the forecast's box.
HEAD = """
geometry = "sphere"
start = [24.0, 38.0]
end = [24.6, 37.4]
speed = 12.0
departure = "{departure}"
{extra}
[comfort]
Zw = [[0.25, 0.0], [0.0, 0.25]]
Zv = [[0.02, 0.0], [0.0, 0.02]]

[field]
{field}
"""


def _scenario(field: str, departure: str = "2026-01-15T06:00:00", extra: str = "") -> str:
    return HEAD.format(field=field, departure=departure, extra=extra)


def _shipped_times():
    import xarray as xr

    with xr.open_dataset(SHIPPED) as dataset:
        return dataset["time"].values.astype("datetime64[s]")


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _evaluate(scenario, route, capsys):
    code = main(["evaluate", str(scenario), str(route)])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_builtin_prices_a_route_exactly_as_the_shipped_file_does(tmp_path, capsys):
    route = _write(tmp_path, "route.json", json.dumps({"route": [[24.0, 38.0], [24.25, 37.8], [24.6, 37.4]]}))
    builtin = _write(tmp_path, "builtin.toml", _scenario('builtin = "aegean"'))
    by_file = _write(tmp_path, "file.toml", _scenario(f"file = {json.dumps(str(SHIPPED))}"))
    priced_builtin = _evaluate(builtin, route, capsys)
    priced_file = _evaluate(by_file, route, capsys)
    assert priced_builtin["feasible"] is True and priced_builtin["T"] > 0
    assert priced_builtin == priced_file
    assert parse_scenario(_scenario('builtin = "aegean"')).field.file == SHIPPED


def test_builtin_keeps_the_ensemble_keys_of_a_file():
    spec = parse_scenario(_scenario('builtin = "aegean"\nensemble = "worst"')).field
    assert spec.builtin == "aegean" and spec.ensemble == "worst" and spec.file == SHIPPED


def test_an_unknown_builtin_is_refused_in_one_line_naming_the_key_and_the_known_names():
    with pytest.raises(ShiprouteError) as caught:
        parse_scenario(_scenario('builtin = "aegaen"'))
    message = str(caught.value)
    assert "\n" not in message and "field.builtin" in message
    assert all(repr(name) in message for name in BUILTIN_FORECASTS)
    assert "did you mean 'aegean'" in message


@pytest.mark.parametrize("other", [f"file = {json.dumps(str(SHIPPED))}", "wave = [0.0, 1.0]"])
def test_builtin_with_a_file_or_an_inline_wave_is_refused(other):
    with pytest.raises(ShiprouteError) as caught:
        parse_scenario(_scenario(f'builtin = "aegean"\n{other}'))
    message = str(caught.value)
    assert "exactly one of field.file, field.builtin or field.wave, got both" in message
    assert "field.builtin" in message.split("got both")[1] and other.split()[0] in message.split("got both")[1]


def test_builtin_refuses_an_inline_wind():
    with pytest.raises(ShiprouteError, match="field.wind"):
        parse_scenario(_scenario('builtin = "aegean"\nwind = [1.0, 0.0]'))


def _problem(departure, extra=""):
    return problem_from_scenario(parse_scenario(_scenario('builtin = "aegean"', departure, extra)))


def _iso(moment) -> str:
    return str(moment.astype("datetime64[s]"))


def test_the_first_and_last_departures_of_the_forecast_are_accepted():
    times = _shipped_times()
    for moment in (times[0], times[-1]):
        assert _problem(_iso(moment)).departure == moment


@pytest.mark.parametrize("end", ["first", "last"])
def test_a_departure_a_second_outside_the_forecast_is_refused_naming_its_range(end):
    times = _shipped_times()
    outside = times[0] - np.timedelta64(1, "s") if end == "first" else times[-1] + np.timedelta64(1, "s")
    with pytest.raises(ShiprouteError) as caught:
        _problem(_iso(outside))
    message = str(caught.value)
    assert _iso(times[0]) in message and _iso(times[-1]) in message and _iso(outside) in message


def test_an_arrival_beyond_the_forecast_is_refused_naming_its_range():
    times = _shipped_times()
    departure = times[-1] - np.timedelta64(24, "h")
    last = f'arrival = "{_iso(times[-1])}"'
    assert _problem(_iso(departure), last).arrival_hours == pytest.approx(24.0)
    late = f'arrival = "{_iso(times[-1] + np.timedelta64(60, "s"))}"'
    with pytest.raises(ShiprouteError) as caught:
        _problem(_iso(departure), late)
    shown = [str(t.astype("datetime64[m]")) for t in (times[0], times[-1])]
    assert re.search(rf"time range: {shown[0]} to {shown[1]}", str(caught.value))


def test_an_output_may_not_overwrite_the_shipped_forecast(tmp_path, capsys):
    scenario = _write(tmp_path, "builtin.toml", _scenario('builtin = "aegean"'))
    code = main(["solve", str(scenario), "--out", str(SHIPPED)])
    assert code == 2
    assert "would overwrite an input" in capsys.readouterr().err


def test_the_data_page_states_the_shipped_forecasts_box_and_times():
    import pathlib

    import xarray as xr

    page = (pathlib.Path(__file__).resolve().parents[1] / "docs" / "data.md").read_text(encoding="utf-8")
    with xr.open_dataset(SHIPPED) as dataset:
        lon, lat, times = (dataset[name].values for name in ("longitude", "latitude", "time"))
    box = f"longitude {lon.min():.1f} to {lon.max():.1f} E, latitude {lat.min():.1f} to {lat.max():.1f} N"
    span = f"{times[0].astype('datetime64[m]')} to {times[-1].astype('datetime64[m]')}, every 3 h ({times.size} steps)"
    assert box in page and f"({lon.size} x {lat.size} points)" in page and span in page
    assert np.all(np.diff(times) == np.timedelta64(3, "h"))
