"""Shared pytest setup: make the repository root importable so that tests can
use the independent reference in ``benchmarks/baselines/reference_cost.py``."""

import os
import sys

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO_ROOT not in sys.path:
    sys.path.insert(0, REPO_ROOT)
