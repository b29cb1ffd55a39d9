"""Bad ship and current input (speed loss and currents): refused in one line that names the culprit.

The same contract as ``tests/test_bad_input.py``: the command line, run in
process, exits with status 2 and one line on standard error, no traceback,
no RuntimeWarning and no result file; the message names the key, the file
or the value at fault (and, for a name that is not known, the known ones).
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from test_bad_input import assert_refused_in_one_line, plane, sphere, to_toml

X = np.linspace(-10.0, 110.0, 7)
Y = np.linspace(-40.0, 40.0, 5)


def _grid(names, x=X, y=Y, value=0.3, waves=False):
    data = {name: (("y", "x"), np.full((y.size, x.size), value)) for name in names}
    if waves:
        data.update(wave_u=(("y", "x"), np.zeros((y.size, x.size))), wave_v=(("y", "x"), np.ones((y.size, x.size))))
    return xr.Dataset(data, coords={"x": x, "y": y})


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad_physics")
    _grid(["uo"]).to_netcdf(root / "uo_only.nc")
    _grid(["current_v"]).to_netcdf(root / "current_v_only.nc")
    _grid(["uo"], waves=True).to_netcdf(root / "waves_uo_only.nc")
    _grid(["uo", "vo"], x=np.linspace(0.0, 60.0, 4)).to_netcdf(root / "west_half.nc")  # the route runs to x = 100
    _grid(["uo", "vo"], y=np.linspace(1.0, 40.0, 4)).to_netcdf(root / "north_only.nc")  # the route lies on y = 0
    lon, lat = np.linspace(9.0, 11.5, 4), np.linspace(39.0, 42.0, 4)  # the sphere route runs to lon 12
    xr.Dataset(
        {"uo": (("latitude", "longitude"), np.zeros((4, 4))), "vo": (("latitude", "longitude"), np.zeros((4, 4)))},
        coords={"longitude": lon, "latitude": lat},
    ).to_netcdf(root / "sphere_short.nc")
    return root


CASES = {
    "block-coefficient-negative": (
        plane(ship={"speed_loss": "kwon", "block_coefficient": -0.7}),
        ["ship.block_coefficient", "-0.7"],
    ),
    "block-coefficient-zero": (
        plane(ship={"speed_loss": "kwon", "block_coefficient": 0.0}),
        ["ship.block_coefficient"],
    ),
    "length-negative": (plane(ship={"speed_loss": "kwon", "length_m": -150.0}), ["ship.length_m"]),
    "displacement-zero": (plane(ship={"speed_loss": "kwon", "displacement_m3": 0.0}), ["ship.displacement_m3"]),
    "loading-unknown": (
        plane(ship={"speed_loss": "kwon", "loading": "full"}),
        ["ship.loading", "'full'", "'laden'", "'ballast'"],
    ),
    "speed-loss-unknown": (plane(ship={"speed_loss": "holtrop"}), ["ship.speed_loss", "'holtrop'", "'none'", "'kwon'"]),
    "speed-loss-not-a-name": (plane(ship={"speed_loss": 3}), ["ship.speed_loss", "'none'", "'kwon'"]),
    "current-only-uo": (plane(currents={"file": "uo_only.nc"}), ["uo_only.nc", "'uo'", "'vo'"]),
    "current-only-current-v": (plane(currents={"file": "current_v_only.nc"}), ["current_v_only.nc", "'current_u'"]),
    "field-with-only-uo": (plane(field={"file": "waves_uo_only.nc"}), ["waves_uo_only.nc", "'vo'"]),
    "inline-current-one-component": (plane(**{"field.current": [0.5]}), ["field.current"]),
    "currents-grid-misses-the-east": (plane(currents={"file": "west_half.nc"}), ["west_half.nc", "covers"]),
    "currents-grid-misses-the-route": (plane(currents={"file": "north_only.nc"}), ["north_only.nc", "covers"]),
    "currents-grid-misses-on-the-sphere": (sphere(currents={"file": "sphere_short.nc"}), ["sphere_short.nc", "covers"]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_ship_or_current_input_is_refused_in_one_line(name, folder, tmp_path, capsys):
    scenario, named = CASES[name]
    path = folder / f"case-{name}.toml"
    path.write_text(to_toml(scenario))
    out = tmp_path / "result.json"
    assert_refused_in_one_line(["solve", path, "--out", out, "-q"], capsys, named, out)
