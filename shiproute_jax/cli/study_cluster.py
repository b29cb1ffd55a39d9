"""``shiproute sweep`` beyond one process: ``--scheduler``, ``--workers``, ``--per-chunk``, ``--resume`` (docs/studies.md).

Without these flags a study runs as it always has: in this process, in one
batch (or in chunks of the memory's size), nothing kept on disk. With any
of them its chunks are kept, each whole as it finishes, in a folder beside
``--out`` (``study.nc.chunks/``), which ``--resume`` reuses and which is
removed once ``--out`` is written.
"""

from __future__ import annotations

import contextlib
from importlib.metadata import version

from ..errors import ShiprouteError

MAX_WORKERS = 512


def _whole_number(text, flag: str, what: str) -> int | None:
    """A positive whole number given to ``flag`` (None: not given); anything else is refused, naming the flag."""
    if text is None:
        return None
    item = str(text).strip()
    if not item.isdecimal():
        raise ShiprouteError(f"{flag}: {text!r} is not a whole number of {what}")
    value = int(item)
    if value < 1:
        raise ShiprouteError(f"{flag}: {value} {what} cannot run a study; give at least 1")
    return value


def check_cluster_flags(args) -> None:
    """Refuse, before any work, a bad ``--workers``, ``--per-chunk`` or ``--scheduler``, or two that clash."""
    args.workers = _whole_number(args.workers, "--workers", "workers")
    args.per_chunk = _whole_number(args.per_chunk, "--per-chunk", "combinations per chunk")
    if args.workers is not None and args.workers > MAX_WORKERS:
        raise ShiprouteError(
            f"--workers: {args.workers} local workers is more than {MAX_WORKERS}; for a larger cluster start a "
            "Dask scheduler and give --scheduler"
        )
    if args.scheduler is not None and args.workers is not None:
        raise ShiprouteError(
            "sweep: give either --scheduler (an existing cluster) or --workers (a local one), not both"
        )
    if args.scheduler is not None and not args.scheduler.strip():
        raise ShiprouteError("--scheduler: the address is empty; give one such as tcp://10.0.0.5:8786")
    if args.scheduler is not None or args.workers is not None:
        from ..distributed import require_distributed

        require_distributed("--scheduler" if args.scheduler is not None else "--workers")


def _kept(args) -> bool:
    return any((args.scheduler, args.workers, args.per_chunk, args.resume))


@contextlib.contextmanager
def study_options(args, problem, axes: dict, say):
    """``run_study``'s keyword arguments for the flags given (none without them); the chunks go once all is written."""
    if not _kept(args):
        yield {}
        return
    from ..io.outputs import check_writable
    from ..io.study_chunks import ChunkStore, chunk_folder

    store = ChunkStore(chunk_folder(args.out), study_fingerprint(args, problem, axes), resume=args.resume)
    check_writable(store.folder / "chunk-00000.json", "the study's chunks")  # before any work, as --out is
    store.check_kept()
    with _client(args, say) as client:
        yield {"chunk_size": args.per_chunk, "client": client, "chunks": store}
    if args.resume:
        chunks = store.fingerprint["chunks"]
        unreadable = f" ({len(store.unreadable)} unreadable)" if store.unreadable else ""
        say(
            f"resumed: {store.reused} of {chunks} chunks taken from {store.folder}/, {chunks - store.reused} solved{unreadable}"
        )
    store.remove()


@contextlib.contextmanager
def _client(args, say):
    if args.scheduler is not None:
        from ..distributed import connect

        client = connect(args.scheduler.strip())
        try:
            yield client
        finally:
            client.close()
    elif args.workers is not None:
        from ..distributed import local_cluster

        with local_cluster(args.workers, say) as client:
            yield client
    else:
        yield None


def study_fingerprint(args, problem, axes: dict) -> dict:
    """What makes two runs the same study: the scenario file's content, the data, every setting that changes an answer."""
    from ..io.study_chunks import arrays_digest, file_digest

    return {
        "scenario file": f"{args.scenario.name} sha256 {file_digest(args.scenario)[:16]}",
        "field and coast data": f"sha256 {arrays_digest(_data_arrays(problem))[:16]}",
        "--alpha": axes.get("alphas"),
        "--departures": axes.get("departure_hours"),
        "--members": axes.get("members"),
        "--arrival": axes.get("arrival_hours"),
        "--seed": problem.optimiser.seed if args.seed is None else int(args.seed),
        "--budget": args.budget,
        "--snap": bool(args.snap),
        "--ensemble": args.ensemble,
        "shiproute_jax version": version("shiproute_jax"),
    }


def _data_arrays(problem) -> list:
    import numpy as np

    field, arrays = problem.field, []
    while field is not None:
        arrays += [field.x, field.y, field.hours, field.values]
        field = field.current
    arrays.append(problem.member_values)
    for polygon in problem.obstacles:
        arrays.append(np.frombuffer(polygon.wkb, np.uint8))
    return arrays
