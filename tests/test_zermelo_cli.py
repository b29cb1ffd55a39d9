"""Known optima of Zermelo's navigation problem, each from a cold command-line solve.

alpha = 1 (time only), no waves, speed 1 kn on the plane, currents in knots
from a gridded NetCDF file written here: the three linear flows on grids where
bilinear (and, for Techy's flow, linear-in-time) sampling is exact, the
four-vortex field on a 0.05 grid. The optima are derived in
``tests/zermelo.py`` from the formulas alone (``tests/test_zermelo_reference.py``
checks the derivations); here the solver, started as a user starts it
(``shiproute solve scenario.toml --out r.json`` in a fresh process, the
package of this checkout, no compilation cache), must come
within 0.3 % of them, or for the four vortices reach 8.96 h or better. Each
run's wall time is printed (``pytest -s``), not asserted: numbers belong in
benchmarks, and a timed assertion fails on a loaded machine.

Spacing and quadrature are chosen as a user would: about twenty legs over
the route, and more pieces per leg where the flow turns with time (Techy's),
because each piece is sampled at its first point, an error of first order in
the piece's length (e.g. +0.28 % on the analytic Techy path with 20 legs and
4 pieces a leg, +0.08 % with 16 pieces).

"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr
import zermelo as z

ROOT = pathlib.Path(__file__).resolve().parents[1]
TOLERANCE = 3e-3
FOUR_VORTEX_TARGET_HOURS = 8.96

# name: (grid, start, end, waypoint spacing nm, pieces per leg, analytic T* or None)
CASES = {
    "rigid_vortex": (z.grid_rigid_vortex, z.START_ON_CIRCLE, z.END_ON_CIRCLE, 0.05, 4, z.rigid_vortex_optimum),
    "linear_shear": (z.grid_linear_shear, (0.0, 0.0), (0.0, 1.0), 0.05, 4, z.linear_shear_optimum),
    "techy": (z.grid_techy, z.START_ON_CIRCLE, z.END_ON_CIRCLE, 0.05, 8, z.techy_optimum),
    "four_vortex": (z.grid_four_vortices, z.FOUR_VORTEX_START, z.FOUR_VORTEX_END, 0.2, 4, None),
}


def write_currents(grid: z.GriddedCurrent, path: pathlib.Path) -> None:
    """``current_u``/``current_v`` in knots with zero waves; a ``time`` axis (float hours) when the flow changes."""
    dims = ("time", "y", "x") if grid.hours.size > 1 else ("y", "x")
    coords = {"x": grid.x, "y": grid.y}
    values = grid.values if grid.hours.size > 1 else grid.values[0]
    if grid.hours.size > 1:
        coords["time"] = grid.hours
    zero = np.zeros(values.shape[:-1])
    xr.Dataset(
        {
            "current_u": (dims, values[..., 0]),
            "current_v": (dims, values[..., 1]),
            "wave_u": (dims, zero),
            "wave_v": (dims, zero),
        },
        coords=coords,
    ).to_netcdf(path)


def write_scenario(folder: pathlib.Path, start, end, spacing: float, pieces: int) -> pathlib.Path:
    path = folder / "scenario.toml"
    path.write_text(
        'geometry = "plane"\n'
        f"start = [{start[0]!r}, {start[1]!r}]\n"
        f"end = [{end[0]!r}, {end[1]!r}]\n"
        "speed = 1.0\nalpha = 1.0\n"
        '[field]\nfile = "currents.nc"\n'
        f"[waypoints]\nspacing = {spacing!r}\nsamples_per_leg = {pieces}\n"
    )
    return path


def cold_solve(name: str, folder: pathlib.Path):
    grid, start, end, spacing, pieces, _ = CASES[name]
    write_currents(grid(), folder / "currents.nc")
    scenario = write_scenario(folder, start, end, spacing, pieces)
    out = folder / "r.json"
    began = time.perf_counter()
    # The checkout under test, not whichever copy the environment installed; cold: no compilation cache.
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    env = dict(os.environ, PYTHONPATH=path, SHIPROUTE_CACHE="off")
    command = [sys.executable, "-m", "shiproute_jax.cli", "solve", str(scenario), "--out", str(out), "-q"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)
    wall = time.perf_counter() - began
    assert done.returncode == 0, done.stderr
    result = json.loads(out.read_text())
    print(f"{name}: T = {result['cost']['T']:.6f} h, wall {wall:.1f} s (solver {result['wall_seconds']:.1f} s)")
    return result, wall


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rigid_vortex", "linear_shear", "techy"])
def test_a_cold_solve_comes_within_three_per_mille_of_the_analytic_optimum(name, tmp_path):
    optimum = CASES[name][5]().time
    result, wall = cold_solve(name, tmp_path)
    assert result["feasible"] is True
    assert np.allclose(result["route"][0], CASES[name][1], atol=1e-9) and np.allclose(
        result["route"][-1], CASES[name][2], atol=1e-9
    )
    assert abs(result["cost"]["T"] / optimum - 1.0) < TOLERANCE, (result["cost"]["T"], optimum, wall)


@pytest.mark.slow
def test_a_cold_solve_of_the_four_vortices_reaches_the_best_known_time(tmp_path):
    result, wall = cold_solve("four_vortex", tmp_path)
    assert result["feasible"] is True
    assert result["cost"]["T"] <= FOUR_VORTEX_TARGET_HOURS, (result["cost"]["T"], wall)
