"""docs/data.md's cutting recipe runs as written on files shaped like the downloads, made from the shipped forecast.

The waves file has Copernicus Marine's names; the wind file ERA5's (``u10``,
``v10``, a ``valid_time`` axis and descending latitudes). The recipe's
Python block (the one that merges them) is taken from the page itself and
run in the folder; the file it writes must load as a scenario's field and
hold the shipped values inside the recipe's box and window.
"""

from __future__ import annotations

import pathlib
import re

import numpy as np
import xarray as xr

from shiproute_jax.io.shipped import demo_scenario_path
from shiproute_jax.loading import load_problem

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "shiproute_jax" / "data" / "aegean_forecast.nc"


def _recipe_block() -> str:
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "data.md").read_text(encoding="utf-8"), re.S)
    (merge,) = [block for block in blocks if "xr.merge" in block]
    return merge


def test_the_cutting_recipe_of_the_data_page_gives_a_field_the_scenario_reads(tmp_path, monkeypatch):
    shipped = xr.open_dataset(SHIPPED)
    shipped[["VHM0", "VMDR"]].to_netcdf(tmp_path / "waves.nc")
    era5 = shipped[["u10", "v10"]].rename(time="valid_time").isel(latitude=slice(None, None, -1))
    era5.to_netcdf(tmp_path / "wind.nc")
    monkeypatch.chdir(tmp_path)
    exec(compile(_recipe_block(), "docs/data.md", "exec"), {})

    cut = xr.open_dataset(tmp_path / "field.nc")
    window = shipped.sel(time=slice("2026-01-15", "2026-01-17T23:00"))
    assert cut.sizes["time"] == window.sizes["time"] > 1
    for name in ("VHM0", "VMDR", "u10", "v10"):
        np.testing.assert_allclose(cut[name].values, window[name].values, rtol=1e-6, atol=1e-6)

    scenario = (
        demo_scenario_path()
        .read_text(encoding="utf-8")
        .replace('file = "aegean_forecast.nc"', f'file = "{(tmp_path / "field.nc").as_posix()}"')
    )
    assert str(tmp_path / "field.nc") in scenario
    path = tmp_path / "voyage.toml"
    path.write_text(scenario, encoding="utf-8")
    problem = load_problem(path)
    assert problem.field_origin.endswith("field.nc")
