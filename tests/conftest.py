"""Shared pytest setup: make the repository root importable so that tests can
use the independent reference in ``benchmarks/baselines/reference_cost.py``."""

import os
import sys

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO_ROOT not in sys.path:
    sys.path.insert(0, REPO_ROOT)

# A compile cache of the test session's own. The command-line entry points
# (run in-process and as subprocesses) enable JAX's persistent compilation
# cache; shared with a user's ``~/.cache/shiproute_jax`` or with another test
# run at the same time, one run can read an entry another is still writing, and
# XLA aborts the process on a truncated executable (seen when two suites ran at
# once). Subprocesses inherit the variable, so they still share the session's
# cache with each other. An explicit SHIPROUTE_CACHE (e.g. "off") is kept.
if "SHIPROUTE_CACHE" not in os.environ:
    import atexit
    import shutil
    import tempfile

    os.environ["SHIPROUTE_CACHE"] = tempfile.mkdtemp(prefix="shiproute-test-cache-")
    atexit.register(shutil.rmtree, os.environ["SHIPROUTE_CACHE"], True)
