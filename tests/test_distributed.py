"""Studies on a Dask cluster (docs/studies.md): the same dataset on any layout, a worker lost mid-chunk, resume.

The cluster tests share one LocalCluster of two worker processes (one
thread each). The in-process reference runs first and keeps its kernels in
an on-disk compilation cache of this module's own, which the workers then
read (the executables are the same), so that each worker does not spend a
minute compiling them again on two shared cores. The flag checks at the
end need no cluster.
"""

import os
import pathlib
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
from test_sweep_cli import SCENARIO, write_growing_sea  # the same study scenario: a beam sea growing over two days

from shiproute_jax.cli import main

pytestmark = pytest.mark.xdist_group("dask-cluster")  # one cluster per test process

ALPHAS, DEPARTURES = [0.5, 0.7, 0.9], [0.0, 12.0]
STUDY = ["--alpha", "0.5,0.7,0.9", "--departures", "0,12", "--per-chunk", "1"]  # six chunks of one problem
CHUNKS = len(ALPHAS) * len(DEPARTURES)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    folder = tmp_path_factory.mktemp("distributed")
    write_growing_sea(folder)
    (folder / "xla-cache").mkdir()
    return folder


def _cli(workspace, *args, timeout=300):
    """``shiproute ARGS`` as a program, with this module's compilation cache."""
    env = dict(os.environ, SHIPROUTE_CACHE=str(workspace / "xla-cache"))
    command = [sys.executable, "-m", "shiproute_jax.cli", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=timeout, cwd=workspace)


def _load(path):
    import xarray as xr

    return xr.load_dataset(path)


REFERENCE = """
import pathlib, sys
import jax
jax.config.update("jax_compilation_cache_dir", sys.argv[2])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # every kernel, for the workers to read
sys.path.insert(0, sys.argv[3])
from test_distributed import _study_on
_study_on(pathlib.Path(sys.argv[1]), None)[1].to_netcdf(pathlib.Path(sys.argv[1]) / "reference.nc")
"""


@pytest.fixture(scope="module")
def reference(workspace):
    """The study in one process, in the same chunks: the dataset every layout must give.

    It runs in a process of its own that keeps every kernel it compiles in
    this module's cache, which the workers read.
    """
    command = [sys.executable, "-c", REFERENCE, workspace, workspace / "xla-cache", pathlib.Path(__file__).parent]
    done = subprocess.run(list(map(str, command)), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return _load(workspace / "reference.nc")


@pytest.fixture(scope="module")
def client(workspace, reference):
    distributed = pytest.importorskip("distributed")
    from shiproute_jax.distributed import compilation_cache_env

    assert compilation_cache_env() == {}  # the test process compiles nothing to disk itself
    env = {
        "JAX_COMPILATION_CACHE_DIR": str(workspace / "xla-cache"),
        "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0.5",
    }
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50, env=env
    )
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def _assert_same_study(dataset, reference):
    """Value for value: every variable and coordinate, and every attribute but the wall time, the date and the path."""
    import xarray as xr

    xr.testing.assert_identical(dataset.drop_attrs(), reference.drop_attrs())
    moment = {"wall_seconds", "created", "scenario"}  # "scenario": the path the study was read from
    assert {k: v for k, v in dataset.attrs.items() if k not in moment} == {
        k: v for k, v in reference.attrs.items() if k not in moment
    }


def _study_on(workspace, client):
    from shiproute_jax.io.study_dataset import study_dataset
    from shiproute_jax.loading import load_problem
    from shiproute_jax.studies import run_study

    problem = load_problem(workspace / "scenario.toml")
    study = run_study(problem, alphas=ALPHAS, departure_hours=DEPARTURES, chunk_size=1, client=client)
    seed = problem.optimiser.seed
    return study, study_dataset(study, problem, seed, reported_route=problem.reported_route)


@pytest.mark.slow  # a cluster and a study: about a minute on two shared cores, CI runs it (make test-slow)
def test_an_alpha_by_departure_study_on_two_workers_equals_the_in_process_one(workspace, reference, client):
    study, dataset = _study_on(workspace, client)
    _assert_same_study(dataset, reference)
    assert sorted(t.chunk for t in study.timings) == list(range(CHUNKS))
    by_worker = {}
    for timing in sorted(study.timings, key=lambda t: t.began):
        by_worker.setdefault(timing.worker_pid, []).append(timing)
    assert max(len(chunks) for chunks in by_worker.values()) > 1
    for chunks in by_worker.values():
        # Same functions, same shapes: a worker's later chunks reuse its compiled kernels.
        assert [t.compiles for t in chunks[1:]] == [0] * (len(chunks) - 1), chunks


def _executing_chunks(dask_worker):
    return [str(task.key) for task in dask_worker.state.executing if "-chunk-" in str(task.key)]


@pytest.mark.slow  # a worker restarts and loads its kernels again: CI runs it
def test_a_worker_killed_while_its_chunk_runs_costs_that_chunk_only(workspace, reference, client):
    pids = client.run(os.getpid)
    killed = []

    def kill_one_at_work():
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            for address, keys in client.run(_executing_chunks).items():
                if keys:
                    os.kill(pids[address], signal.SIGKILL)
                    killed.append((address, keys[0]))
                    return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_one_at_work, daemon=True)
    killer.start()
    study, dataset = _study_on(workspace, client)
    killer.join()
    assert killed, "no chunk was seen running"
    _assert_same_study(dataset, reference)
    assert sorted(t.chunk for t in study.timings) == list(range(CHUNKS))  # the lost chunk came back once, rerun
    client.wait_for_workers(2, timeout=120)  # the nanny started a new worker in its place
    assert pids[killed[0][0]] not in client.run(os.getpid).values()


@pytest.fixture(scope="module")
def interrupted(workspace, client):
    """A study sent to the cluster by a program that Ctrl-C stops after its first chunks: its folder of chunks."""
    folder = workspace / "interrupted"
    folder.mkdir()
    write_growing_sea(folder)
    env = dict(os.environ, SHIPROUTE_CACHE=str(workspace / "xla-cache"))
    command = [sys.executable, "-m", "shiproute_jax.cli", "sweep", "scenario.toml", *STUDY]
    command += ["--scheduler", client.scheduler.address, "--out", "study.nc", "-q"]
    program = subprocess.Popen(command, cwd=folder, env=env, stderr=subprocess.PIPE, text=True)
    chunks = folder / "study.nc.chunks"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and program.poll() is None and not list(chunks.glob("chunk-*.json")):
        time.sleep(0.02)
    program.send_signal(signal.SIGINT)
    _, err = program.communicate(timeout=60)
    assert program.returncode == 130, err
    return folder


@pytest.mark.slow  # a study on the cluster, stopped, then resumed: CI runs it
def test_resume_refuses_the_chunks_of_a_changed_scenario_or_setting(interrupted, workspace, capsys):
    import shutil

    other = workspace / "changed"
    shutil.copytree(interrupted, other)
    scenario = other / "scenario.toml"
    changed = SCENARIO.replace("rounds = 4", "rounds = 5")
    for text, extra, named in ((changed, [], "scenario file"), (SCENARIO, ["--seed", "7"], "--seed")):
        scenario.write_text(text)
        code = main(["sweep", str(scenario), *STUDY, "--out", str(other / "study.nc"), "--resume", "-q", *extra])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1, err
        assert f"--resume: {other / 'study.nc.chunks'}/ holds chunks of another study: {named} differs" in err, err
    assert (other / "study.nc.chunks").is_dir() and not (other / "study.nc").exists()


@pytest.mark.slow  # a study on the cluster, stopped, then resumed: CI runs it
def test_an_interrupted_study_resumes_solving_only_its_missing_chunks(interrupted, workspace, reference, client):
    kept = sorted(path.name for path in (interrupted / "study.nc.chunks").glob("chunk-*.json"))
    assert 1 <= len(kept) < CHUNKS, kept
    done = subprocess.run(
        [sys.executable, "-m", "shiproute_jax.cli", "sweep", "scenario.toml", *STUDY, "--resume"]
        + ["--scheduler", client.scheduler.address, "--out", "study.nc"],
        cwd=interrupted,
        env=dict(os.environ, SHIPROUTE_CACHE=str(workspace / "xla-cache")),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    counts = re.search(r"resumed: (\d+) of (\d+) chunks taken from .*, (\d+) solved", done.stderr)
    assert counts, done.stderr
    assert [int(n) for n in counts.groups()] == [len(kept), CHUNKS, CHUNKS - len(kept)]
    _assert_same_study(_load(interrupted / "study.nc"), reference)
    assert not (interrupted / "study.nc.chunks").exists()  # the study.nc holds them all now


@pytest.mark.slow  # waits for the connection to time out
def test_a_scheduler_that_does_not_answer_is_one_line_within_30_s(workspace, capsys):
    with socket.socket() as probe:  # a port on which nothing listens
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    began = time.monotonic()
    scenario = workspace / "scenario.toml"
    code = main(["sweep", str(scenario), *STUDY, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", "x.nc", "-q"])
    err = capsys.readouterr().err
    assert code == 2 and time.monotonic() - began < 30
    assert err.count("\n") == 1 and "--scheduler" in err and f"127.0.0.1:{port}" in err, err


@pytest.mark.slow  # a local cluster of one worker: CI runs it
def test_one_local_worker_runs_the_study_and_equals_the_in_process_one(workspace, reference):
    done = _cli(workspace, "sweep", "scenario.toml", *STUDY, "--workers", "1", "--out", "one.nc")
    assert done.returncode == 0, done.stderr
    assert re.search(r"Dask dashboard: http://\S+", done.stderr), done.stderr
    _assert_same_study(_load(workspace / "one.nc"), reference)


BAD_FLAGS = [
    (["--workers", "0"], "--workers: 0 workers"),
    (["--workers", "abc"], "--workers: 'abc' is not a whole number"),
    (["--workers", "-2"], "--workers"),
    (["--workers", "1.5"], "--workers: '1.5'"),
    (["--workers", "100000"], "--workers: 100000 local workers is more than"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "either --scheduler"),
    (["--scheduler", " "], "--scheduler: the address is empty"),
    (["--per-chunk", "0"], "--per-chunk: 0"),
    (["--per-chunk", "many"], "--per-chunk: 'many'"),
]


@pytest.mark.parametrize("flags, named", BAD_FLAGS, ids=[" ".join(f) for f, _ in BAD_FLAGS])
def test_bad_values_of_the_cluster_flags_are_one_line_naming_the_flag(tmp_path, capsys, flags, named):
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(SCENARIO)  # refused before the scenario is read
    code = main(["sweep", str(scenario), "--alpha", "0.5", "--out", str(tmp_path / "s.nc"), *flags])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and named in err, err
    assert not (tmp_path / "s.nc.chunks").exists()


def test_resume_without_out_is_refused_naming_out(tmp_path, capsys):
    code = main(["sweep", str(tmp_path / "scenario.toml"), "--alpha", "0.5", "--resume"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--out" in err, err


@pytest.mark.slow  # it loads the scenario (seconds): the quick suite has no time for it
def test_a_chunk_folder_that_cannot_be_made_is_refused_before_any_work(tmp_path, capsys):
    scenario = write_growing_sea(tmp_path)
    (tmp_path / "s.nc.chunks").write_text("a file where the chunks' folder would go")
    code = main(["sweep", str(scenario), "--alpha", "0.5", "--per-chunk", "1", "--out", str(tmp_path / "s.nc")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "the study's chunks" in err and "s.nc.chunks" in err, err


def test_without_dask_the_cluster_flags_name_the_extra_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if it were not installed: importing it fails
    for flag, value in (("--workers", "2"), ("--scheduler", "tcp://127.0.0.1:8786")):
        code = main(["sweep", str(tmp_path / "s.toml"), "--alpha", "0.5", flag, value, "--out", str(tmp_path / "s.nc")])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1, err
        assert f"{flag}: Dask's distributed scheduler is not installed; pip install '.[distributed]'" in err, err


@pytest.mark.slow  # a fresh interpreter imports the package: about two seconds
def test_the_plain_package_and_command_line_do_not_import_dask():
    script = "import sys, shiproute_jax, shiproute_jax.cli, shiproute_jax.studies; print(sorted(m for m in sys.modules"
    script += " if m.split('.')[0] in ('dask', 'distributed')))"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "[]", (done.stdout, done.stderr)


def test_one_bar_counts_the_studys_problems_and_chunks(capsys):
    from shiproute_jax.distributed import StudyBar

    bar = StudyBar([2, 2, 1], {0: None}, True, None)  # chunk 0 kept from an earlier run
    for index in (2, 1):
        time.sleep(0.15)  # past the bar's shortest redraw interval
        bar.update(index)
    bar.close()
    err = capsys.readouterr().err
    assert "2/5" in err and "3/5" in err and "5/5" in err, err  # problems
    assert "chunks 1/3, this process" in err and "chunks 2/3" in err and "chunks 3/3" in err, err


def test_a_study_in_chunks_does_not_compact_its_lanes_by_the_clock():
    from shiproute_jax.studies import ChunkLayout

    # "auto" times the rounds to decide: the batch shapes would depend on the machine's speed and load.
    assert ChunkLayout().compaction("auto") == "auto"  # the study as it always ran
    for layout in (ChunkLayout(chunk_size=2), ChunkLayout(client=object()), ChunkLayout(store=object())):
        assert layout.compaction("auto") == "never"
        assert [layout.compaction(mode) for mode in ("always", "never")] == ["always", "never"]
