"""A long run says what it is doing within 2 s of its start, on a terminal, stage by stage; a pipe gets none of it."""

import os
import pathlib
import select
import subprocess
import sys
import time

import pytest
from test_cli import SCENARIO

from shiproute_jax.stages import announce

SHIPROUTE = pathlib.Path(sys.executable).with_name("shiproute")


def _read_terminal(master: int, proc, limit_s: float) -> list[tuple[float, str]]:
    """``(seconds since start, line)`` of what the process writes to the terminal ``master`` until it ends."""
    started, buffer, lines = time.perf_counter(), b"", []
    while time.perf_counter() - started < limit_s:
        ready, _, _ = select.select([master], [], [], 0.05)
        if ready:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # the process closed the terminal
                break
            buffer += chunk
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                lines.append((time.perf_counter() - started, line.decode(errors="replace").strip()))
        elif proc.poll() is not None:
            break
    return lines


@pytest.mark.slow  # a real solve in a subprocess on a terminal, timed: CI runs it alone (make test-timed)
@pytest.mark.timed
def test_the_first_line_comes_within_2_s_and_names_each_stage(tmp_path):
    import pty

    (tmp_path / "s.toml").write_text(SCENARIO)
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [str(SHIPROUTE), "solve", "s.toml", "--out", "r.json"],
        cwd=tmp_path,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=slave,
    )
    os.close(slave)
    try:
        lines = _read_terminal(master, proc, limit_s=240.0)
    finally:
        os.close(master)
        proc.wait(timeout=60)
    assert proc.returncode == 0, lines
    first_seconds, first = lines[0]
    assert first == "shiproute: solve: loading s.toml and jax" and first_seconds < 2.0, lines[0]
    stages = [line.split(":")[1].strip() for _, line in lines if line.startswith("shiproute: ")]
    assert [s.split()[0] for s in stages] == ["solve", "seeding", "annealing", "finishing"], stages
    assert "compiles the kernel" in stages[2]
    assert any(line.startswith("S = ") for _, line in lines)  # the summary, after the stages


def test_stage_lines_go_to_a_terminal_only(capsys):
    announce(True, "seeding: anything")  # pytest's captured standard error is not a terminal
    announce(False, "never")
    assert capsys.readouterr().err == ""
