"""Behaviour unchanged: the same seeds give the same routes as when ``tests/data/golden_routes.json`` was written.

Three small scenarios (tests/builders.py, ``GOLDEN_SCENARIOS``): beam comfort
in a uniform sea (the closed-form case), an island with a sheltered side
(corridor and family seeds, the exact-coast finish), and a time-dependent
field with wind. A refactor must leave their routes, S, T and C equal to
1e-6. They are solved in a subprocess with the compiled code held to AVX2
(``scripts/make_golden_routes.py``), so the records do not depend on the
vector width of the machine. A change that is meant to alter what the
solver finds regenerates the file with ``python scripts/make_golden_routes.py``
and says in its commit message why the routes changed.
"""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from builders import GOLDEN_SCENARIOS

ROOT = pathlib.Path(__file__).resolve().parents[1]
GOLDEN = json.loads((ROOT / "tests" / "data" / "golden_routes.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def solved():
    """Every golden scenario solved now, in a fresh process with the instruction set the file was written with."""
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "make_golden_routes.py"), "--print"],
        capture_output=True,
        text=True,
        timeout=900,
        env={**os.environ, "JAX_PLATFORMS": "cpu"},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow  # over 20 s on 2 cores: CI runs it (make test-slow)
@pytest.mark.parametrize("name", sorted(GOLDEN_SCENARIOS))
def test_same_seed_gives_the_golden_route(solved, name):
    expected = GOLDEN[name]
    got = solved[name]
    assert got["seed"] == expected["seed"]
    assert len(got["route"]) == len(expected["route"])
    np.testing.assert_allclose(got["route"], expected["route"], rtol=0, atol=1e-6)
    for key in ("S", "T", "C"):
        assert got[key] == pytest.approx(expected[key], rel=1e-6, abs=1e-9), key


def test_every_golden_scenario_has_a_record():
    assert set(GOLDEN) == set(GOLDEN_SCENARIOS)
