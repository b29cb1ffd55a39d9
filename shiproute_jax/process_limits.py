"""Keep a long-lived process clear of the kernel's limit on memory mappings.

Every executable that XLA compiles for the CPU keeps its machine code in a
few memory mappings of its own, held for as long as JAX caches the compiled
function. Linux caps the mappings of one process (``vm.max_map_count``,
65530 by default). A process that compiles many distinct shapes (a notebook
trying configuration after configuration, a test session, a script solving
scenario after scenario) reaches the cap after roughly 20 000 executables,
and then the next compilation fails inside LLVM with a segmentation fault
rather than an error. The test suite of this project met it at 91 %.

:func:`release_compiled_code_if_needed` counts the process's mappings and,
once they pass a share of the cap, drops JAX's caches of compiled functions
(``jax.clear_caches``), which unmaps their code. Nothing is lost but time:
a function used again is compiled again. ``solver.run_batch`` (under every
solve and study) calls it on entry.
Elsewhere than Linux (no ``/proc``) it does nothing.
"""

from __future__ import annotations

import gc
import pathlib

MAPS = pathlib.Path("/proc/self/maps")
MAP_LIMIT = pathlib.Path("/proc/sys/vm/max_map_count")
DEFAULT_SHARE = 0.5


def mapping_count() -> int | None:
    """Number of memory mappings of this process, or None where unknown."""
    try:
        with MAPS.open("rb") as lines:
            return sum(1 for _ in lines)
    except OSError:
        return None


def mapping_limit() -> int | None:
    """The system's cap on one process's mappings, or None where unknown."""
    try:
        return int(MAP_LIMIT.read_text().strip())
    except (OSError, ValueError):
        return None


def release_compiled_code_if_needed(share: float = DEFAULT_SHARE) -> bool:
    """Drop JAX's compiled-function caches once mappings pass ``share`` of the cap.

    Returns True when it released them. Cheap enough to call once per solve
    (reading ``/proc/self/maps`` takes about a millisecond per 10 000 lines).
    """
    limit = mapping_limit()
    count = mapping_count() if limit else None
    if count is None or count < share * limit:
        return False
    import jax

    jax.clear_caches()
    gc.collect()
    return True
