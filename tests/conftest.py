"""Shared pytest setup: make the repository root importable so that tests can
use the independent reference in ``benchmarks/baselines/reference_cost.py``."""

import os
import sys

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO_ROOT not in sys.path:
    sys.path.insert(0, REPO_ROOT)

# No persistent compile cache in the test session. The command-line entry
# points (run in-process here, and as subprocesses) enable JAX's on-disk
# compilation cache; in the full suite, writing or reading one executable of
# the per-problem-budget batch then crashed the process inside XLA
# (compilation_cache.put/get_executable_and_time: abort or segfault), with a
# shared and with a fresh private cache alike, while the same test passes with
# the cache alone. Until that is understood the suite runs without it;
# subprocesses inherit the setting. An explicit SHIPROUTE_CACHE is kept.
os.environ.setdefault("SHIPROUTE_CACHE", "off")
