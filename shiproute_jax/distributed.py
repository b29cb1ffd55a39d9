"""A study's chunks as tasks: in this process or on a Dask cluster, each finished chunk kept (docs/studies.md).

:func:`run_chunks` runs the chunks that a study's store does not already
hold. With a ``dask.distributed.Client`` the shared work (problem, initial
routes, combinations) is scattered once to every worker and each chunk is
one task, so a worker compiles its kernels once per batch shape and reuses
them for every later chunk. Each chunk comes back to this process and is
written to the store at once; a worker lost mid-chunk costs that chunk only
(Dask runs it again elsewhere). Dask is imported only here and only when a
client is used or made: the plain install does not need it.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import uuid
from typing import NamedTuple

from .errors import ShiprouteError

INSTALL_HINT = "pip install '.[distributed]'"
CONNECT_TIMEOUT_SECONDS = 20


def require_distributed(flag: str):
    """The ``distributed`` module, or a one-line error naming ``flag`` and the extra to install."""
    try:
        import distributed
    except ImportError:
        raise ShiprouteError(f"{flag}: Dask's distributed scheduler is not installed; {INSTALL_HINT}") from None
    return distributed


def connect(address: str, timeout: float = CONNECT_TIMEOUT_SECONDS):
    """A client of the Dask scheduler at ``address``; one that does not answer within ``timeout`` s is refused."""
    distributed = require_distributed("--scheduler")
    try:
        return distributed.Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ShiprouteError(
            f"--scheduler: no Dask scheduler answered at {address} within {timeout:g} s ({reason})"
        ) from None


@contextlib.contextmanager
def local_cluster(workers: int, say=None):
    """A client of a new local cluster of ``workers`` processes, one thread each, closed on leaving.

    ``say(text)`` is told the dashboard's address (or why there is none).
    """
    distributed = require_distributed("--workers")
    cluster = distributed.LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=40,
        env=compilation_cache_env(),
    )
    try:
        client = distributed.Client(cluster)
        if say is not None:
            say(_dashboard_note(client))
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def compilation_cache_env() -> dict:
    """The environment that gives workers this process's on-disk compilation cache (empty: it has none).

    A worker then loads the kernels this process (or another worker) compiled
    instead of compiling them again; the executables are the same.
    """
    jax = sys.modules.get("jax")
    folder = None if jax is None else jax.config.jax_compilation_cache_dir
    if not folder:
        return {}
    seconds = jax.config.jax_persistent_cache_min_compile_time_secs
    return {"JAX_COMPILATION_CACHE_DIR": str(folder), "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": str(seconds)}


def _dashboard_note(client) -> str:
    import importlib.util

    plots = "" if importlib.util.find_spec("bokeh") else " (its plots need bokeh: pip install 'bokeh>=3.1')"
    return f"Dask dashboard: {client.dashboard_link}{plots}"


class TaskTiming(NamedTuple):
    """One chunk's task as seen from both sides (``time.time()`` seconds; compute measured inside the task).

    ``compiles``: executables the chunk's jitted functions had to build in its worker, compiled or loaded
    from an on-disk compilation cache (0 once the worker holds them in memory: its jit caches hit).
    """

    chunk: int
    worker_pid: int
    began: float
    ended: float
    compute_seconds: float
    compiles: int
    submitted: float = 0.0
    received: float = 0.0


_compiles = [0]  # this process's jit cache misses, once _count_compilations has run
_listening = []


def _count_compilations() -> None:
    """Count the executables this process builds (once per process), from JAX's backend-compile events.

    The event marks every jit cache miss: an XLA compilation, or a load from the on-disk cache.
    """
    if _listening:
        return
    import jax

    def listener(event: str, duration: float, **kwargs) -> None:
        if event == "/jax/core/compile/backend_compile_duration":
            _compiles[0] += 1

    jax.monitoring.register_event_duration_secs_listener(listener)
    _listening.append(listener)


def timed_chunk(solve, work, start: int, chunk: int):
    """``solve(work, start)`` with its :class:`TaskTiming` (the task each worker runs)."""
    _count_compilations()
    before, began, clock = _compiles[0], time.time(), time.perf_counter()
    outcome = solve(work, start)
    seconds = time.perf_counter() - clock
    return outcome, TaskTiming(chunk, os.getpid(), began, time.time(), seconds, _compiles[0] - before)


def run_chunks(solve, work, layout, decode, progress: bool) -> list:
    """Every chunk's outcome in chunk order: those the store holds (``decode``-d), the rest solved.

    ``solve(work, start)`` solves one chunk; ``layout`` carries the client
    (None: this process), the store (None: nothing kept) and a list for the
    tasks' timings. Each outcome solved is written to the store at once.
    """
    starts = work.starts()
    store = layout.store
    kept = {} if store is None else store.finished({"chunk size": work.size, "chunks": len(starts)})
    outcomes = {index: decode(record) for index, record in kept.items()}
    bar = StudyBar([work.problems(s) for s in starts], outcomes, progress, layout.client)

    def finished(index: int, outcome, timing=None) -> None:
        if store is not None:
            store.write(index, outcome.record())
        outcomes[index] = outcome
        if timing is not None:
            layout.timings.append(timing)
        bar.update(index)

    missing = {index: start for index, start in enumerate(starts) if index not in outcomes}
    try:
        if layout.client is None:
            for index, start in missing.items():
                finished(index, *timed_chunk(solve, work, start, index))
        else:
            _on_client(layout.client, solve, work, missing, finished)
    finally:
        bar.close()
    return [outcomes[index] for index in range(len(starts))]


def _on_client(client, solve, work, missing: dict, finished) -> None:
    """Solve the ``missing`` chunks (index: start) as tasks on ``client``, passing each to ``finished`` as it ends."""
    distributed = require_distributed("client")
    if not missing:
        return
    shared = client.scatter(work, broadcast=True, hash=False)
    futures, submitted, run = {}, time.time(), uuid.uuid4().hex[:8]  # keys of their own on a shared scheduler
    for index, start in missing.items():
        future = client.submit(timed_chunk, solve, shared, start, index, pure=False, key=f"study-{run}-chunk-{index}")
        futures[future] = index
    try:
        for future in distributed.as_completed(futures):
            try:
                outcome, timing = future.result()
            except distributed.KilledWorker as error:
                raise ShiprouteError(
                    f"study: chunk {futures[future]} ended its worker every time it ran ({error}); "
                    "a worker short of memory dies so: try a smaller --per-chunk"
                ) from None
            finished(futures[future], outcome, timing._replace(submitted=submitted, received=time.time()))
    finally:
        for future in futures:
            future.cancel()
        del shared


class StudyBar:
    """One bar for the study: problems done of all, chunks done of all, and the workers at work."""

    def __init__(self, problems: list, done: dict, progress: bool, client):
        self.problems, self.done, self.client = problems, set(done), client
        self.bar = None
        if progress:
            from tqdm.auto import tqdm

            finished = sum(problems[index] for index in self.done)
            self.bar = tqdm(
                total=sum(problems), initial=finished, desc="study", unit="problem", file=sys.stderr, leave=False
            )
            self._describe()

    def _describe(self, refresh: bool = True) -> None:
        workers = "this process" if self.client is None else f"{len(self.client.nthreads())} workers"
        self.bar.set_postfix_str(f"chunks {len(self.done)}/{len(self.problems)}, {workers}", refresh=refresh)

    def update(self, index: int) -> None:
        self.done.add(index)
        if self.bar is not None:
            self._describe(refresh=False)  # problems and chunks change in one redraw
            self.bar.update(self.problems[index])

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
