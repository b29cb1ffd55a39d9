"""Memory: what the system can still give this process, and what a study's batch will take (estimates).

The estimates are calibrated on measured runs (benchmarks/RESULTS.md); the
checks that use them refuse, before any array is made, what would not fit.
"""

from __future__ import annotations

import os

import numpy as np


def available_memory_bytes(physical_fallback: bool = False) -> int | None:
    """Memory the system can still give this process: Linux MemAvailable.

    Where that is unknown: the physical memory with ``physical_fallback``, else None.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    if not physical_fallback:
        return None
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


# Floats held per waypoint slot of one chain: its route, its best route and
# per-leg facts (lengths, tangents, times, shortfall), plus the working copies
# of a round (proposal, pieces, samples), which scale with Q pieces x M members.
# Calibrated on the beam study (benchmarks/RESULTS.md): 1024 problems of 64
# waypoints at 8 levels peaked at 1171 MiB, about 0.56 MiB per problem.
FLOATS_PER_WAYPOINT = 72
FLOATS_PER_PIECE = 48
# The JAX runtime, compiled rounds and host-side results, measured (bytes).
BASELINE_BYTES = 600 * 2**20


def study_memory_bytes(problem, problems: int, capacity: int) -> int:
    """Estimated peak memory (bytes) of annealing ``problems`` batch problems of ``capacity`` waypoints."""
    return fixed_bytes(problem) + problems * problem_bytes(problem, capacity)


def fixed_bytes(problem) -> int:
    """The runtime, the compiled rounds and the field (held twice: host and device)."""
    return int(BASELINE_BYTES + 8 * np.asarray(problem.field.values).size * max(problem.members, 1))


def problem_bytes(problem, capacity: int) -> int:
    """One batch problem: its replicas' ladders of chains."""
    opt = problem.optimiser
    per_waypoint = FLOATS_PER_WAYPOINT + FLOATS_PER_PIECE * problem.samples_per_leg * max(problem.members, 1)
    return int(4 * opt.replicas * opt.temperatures * capacity * per_waypoint)


def format_bytes(count: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(count) < 1024 or unit == "TiB":
            return f"{count:.0f} {unit}" if unit == "B" else f"{count:.1f} {unit}"
        count /= 1024.0
    return f"{count:.1f} TiB"
