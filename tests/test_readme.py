"""The README and docs are true: their Python blocks run, their command lines parse, the quick start works.

Every ```python block of README.md and docs/*.md compiles (quick) and runs
(slow), unless an HTML comment right above it says ``<!-- not run: why -->``
(a block that needs an account or a file from the network). Every
``shiproute`` line of a ```sh block is parsed by the real parser. The
README's quick start is written out from the README's own text and run as
it says, cold.
"""

import json
import os
import pathlib
import re
import shlex
import subprocess
import sys
import time

import pytest

from shiproute_jax.cli.parser import build_parser

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHIPROUTE = pathlib.Path(sys.executable).with_name("shiproute")
FENCE = re.compile(r"^( *)```(\w*)\s*$")
NOT_RUN = re.compile(r"<!--\s*not run:\s*(\S.*?)\s*-->")
# The README's quick start must finish within this, cold (no compile cache), on two cores.
QUICK_START_SECONDS = 60.0


def code_blocks(path: pathlib.Path) -> list[dict]:
    """The fenced blocks of a Markdown file: language, text, line and the HTML comment right above (or None)."""
    blocks, lines, k = [], path.read_text(encoding="utf-8").splitlines(), 0
    while k < len(lines):
        opening = FENCE.match(lines[k])
        if not opening:
            k += 1
            continue
        indent, start = len(opening.group(1)), k
        k += 1
        body = []
        while k < len(lines) and lines[k].strip() != "```":
            body.append(lines[k][indent:])
            k += 1
        above = lines[start - 1].strip() if start > 0 else ""
        comment = above if above.startswith("<!--") else None
        blocks.append(
            {"language": opening.group(2), "text": "\n".join(body) + "\n", "line": start + 1, "note": comment}
        )
        k += 1
    return blocks


def _blocks(language: str) -> list[tuple[str, dict]]:
    return [
        (f"{p.relative_to(ROOT)}:{b['line']}", b) for p in PAGES for b in code_blocks(p) if b["language"] == language
    ]


def command_lines(text: str) -> list[list[str]]:
    """Each ``shiproute`` command of a shell block as argv (continuations joined, comments dropped)."""
    joined = text.replace("\\\n", " ")
    commands = []
    for line in joined.splitlines():
        words = shlex.split(line, comments=True)
        if words and pathlib.Path(words[0]).name == "shiproute":
            commands.append(words[1:])
    return commands


PYTHON_BLOCKS = _blocks("python")
SHELL_COMMANDS = [
    (f"{where} {' '.join(argv[:2])}", argv) for where, b in _blocks("sh") for argv in command_lines(b["text"])
]


def test_the_pages_have_blocks_to_check():
    assert len(PYTHON_BLOCKS) >= 4 and len(SHELL_COMMANDS) >= 8
    assert any(where.startswith("README.md") for where, _ in PYTHON_BLOCKS)


@pytest.mark.parametrize("where, block", PYTHON_BLOCKS, ids=[w for w, _ in PYTHON_BLOCKS])
def test_every_python_block_compiles(where, block):
    compile(block["text"], where, "exec")


@pytest.mark.parametrize("where, argv", SHELL_COMMANDS, ids=[w for w, _ in SHELL_COMMANDS])
def test_every_shiproute_command_line_parses(where, argv):
    args = build_parser().parse_args(argv)
    assert args.command == argv[0]


RUNNABLE = [(where, b) for where, b in PYTHON_BLOCKS if not (b["note"] and NOT_RUN.search(b["note"]))]


def test_a_block_left_unrun_says_why():
    for where, block in PYTHON_BLOCKS:
        if block["note"] and "not run" in block["note"]:
            assert NOT_RUN.search(block["note"]), f"{where}: say why it is not run: <!-- not run: reason -->"
    assert len(RUNNABLE) >= 2


@pytest.mark.slow  # each block in its own cold process, some of them solving: CI runs them (make test-slow)
@pytest.mark.parametrize("where, block", RUNNABLE, ids=[w for w, _ in RUNNABLE])
def test_every_python_block_runs(where, block, tmp_path):
    for name in ("examples", "shiproute_jax"):  # the paths the blocks name, relative to the repository
        (tmp_path / name).symlink_to(ROOT / name)
    done = subprocess.run(
        [sys.executable, "-c", block["text"]], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, f"{where}:\n{done.stderr[-2000:]}"


def _quick_start() -> tuple[str, str, list[list[str]]]:
    """The README's quick-start scenario (file name, text) and its commands, as the README writes them."""
    blocks = code_blocks(ROOT / "README.md")
    scenario = next(b for b in blocks if b["note"] and "quick-start scenario" in b["note"])
    name = re.search(r"quick-start scenario:\s*(\S+)\s*-->", scenario["note"]).group(1)
    commands = next(b for b in blocks if b["note"] and "quick-start commands" in b["note"])
    return name, scenario["text"], command_lines(commands["text"])


def _run_timed(argv, folder, environment) -> float:
    started = time.perf_counter()
    done = subprocess.run([str(SHIPROUTE), *argv], cwd=folder, capture_output=True, text=True, env=environment)
    assert done.returncode == 0, f"shiproute {' '.join(argv)}:\n{done.stderr[-2000:]}"
    return time.perf_counter() - started, done


@pytest.mark.slow  # a cold solve of an Aegean voyage, timed: CI runs it alone (make test-timed)
@pytest.mark.timed
def test_the_quick_start_runs_as_the_readme_says_within_a_minute_cold(tmp_path):
    """The README's scenario and commands as written; the solve, cold, within a minute.

    A neighbour on a shared machine can slow one run, so a solve over the
    minute is tried once more, cold again; the check is that one of two cold
    runs makes it (both times are in the message).
    """
    name, text, commands = _quick_start()
    (tmp_path / name).write_text(text)
    environment = {**os.environ, "SHIPROUTE_CACHE": "off"}
    solve, evaluate = commands
    assert solve[0] == "solve" and "quick" in solve and evaluate[0] == "evaluate" and "--legs" in evaluate
    walls = [_run_timed(solve, tmp_path, environment)[0]]
    if walls[0] >= QUICK_START_SECONDS:
        walls.append(_run_timed(solve, tmp_path, environment)[0])
    _, done = _run_timed(evaluate, tmp_path, environment)
    result = json.loads((tmp_path / solve[solve.index("--out") + 1]).read_text())
    assert result["feasible"] is True and result["cost"]["T"] <= 16.0 + 1e-6
    assert result["baseline"]["feasible"] is True and result["baseline"]["S_vs_baseline"] < 0
    legs = json.loads(done.stdout)["legs"]  # the GPX read back prices as the JSON says
    assert sum(leg["energy_MWh"] for leg in legs) == pytest.approx(result["cost"]["energy_MWh"], rel=1e-6)
    assert min(walls) < QUICK_START_SECONDS, (
        f"the quick start's solve took {', '.join(f'{w:.1f}' for w in walls)} s cold"
    )
