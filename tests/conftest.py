"""Shared pytest setup: make the repository root importable so that tests can
use the independent reference in ``benchmarks/baselines/reference_cost.py``."""

import os
import sys

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO_ROOT not in sys.path:
    sys.path.insert(0, REPO_ROOT)

# No persistent compile cache in the test session: the tests then do not
# depend on what earlier runs left on disk. The command-line entry points
# (run in-process here, and as subprocesses) would otherwise enable JAX's
# on-disk compilation cache; subprocesses inherit the setting. An explicit
# SHIPROUTE_CACHE is kept.
os.environ.setdefault("SHIPROUTE_CACHE", "off")


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):
    """Free compiled code before the process runs out of memory mappings.

    The suite compiles thousands of distinct executables in one process; each
    holds a few mappings, and at Linux's default cap (65530) the next XLA
    compilation segfaulted (at 91 % of the run, in whichever test was there).
    See :mod:`shiproute_jax.process_limits`.
    """
    from shiproute_jax.process_limits import release_compiled_code_if_needed

    release_compiled_code_if_needed(share=0.4)
