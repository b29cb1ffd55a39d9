"""Run every benchmark (full mode) and write benchmarks/RESULTS.md.

Usage: python benchmarks/run_all.py [--out benchmarks/RESULTS.md] [--only quality,sweep] [--skip kernel,cli] [--quick]

Each benchmark runs in its own process, one after the other; its table goes
into the output under a heading that gives the exact command, the date, the
wall time and the machine (nproc, CPU model from /proc/cpuinfo, jax
version). ``--quick`` runs the quick versions (a check that they work) and,
unless ``--out`` is given, writes $TMPDIR/shiproute-RESULTS-quick.md instead.
Run it on an otherwise idle machine: the timings are wall-clock.
"""

from __future__ import annotations

import argparse
import pathlib
import shlex
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.common import machine_info  # noqa: E402

BENCHMARKS = {
    # name: (script, extra full-mode arguments, supports --quick)
    "quality": ("benchmarks/bench_quality.py", [], True),
    "sweep": ("benchmarks/bench_sweep.py", [], True),
    "theorem": ("benchmarks/bench_theorem.py", [], True),
    "scaling": ("benchmarks/bench_scaling.py", [], True),
    "kernel": ("benchmarks/bench_kernel.py", [], False),
    "kernel_aegean": ("benchmarks/bench_kernel.py", ["--aegean", "--chains", "64,256"], False),
    "field_test": ("benchmarks/bench_field_test.py", ["--seeds", "0,1,2"], False),
    "cli": ("benchmarks/bench_cli.py", [], False),
    "devices": ("benchmarks/bench_devices.py", [], False),
    "physics": ("benchmarks/bench_physics.py", [], False),
    "distributed": ("benchmarks/bench_distributed.py", [], True),
}
QUICK_EXTRA = {"kernel": ["--chains", "64,256"], "cli": ["--repeats", "1"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=None)
    parser.add_argument("--only", default=None, help="comma-separated subset of " + ",".join(BENCHMARKS))
    parser.add_argument("--skip", default="", help="comma-separated benchmarks to leave out")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    names = args.only.split(",") if args.only else list(BENCHMARKS)
    names = [n for n in names if n and n not in set(args.skip.split(","))]
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmark(s): {', '.join(unknown)}")
    out = args.out or (
        pathlib.Path(tempfile.gettempdir()) / "shiproute-RESULTS-quick.md"
        if args.quick
        else ROOT / "benchmarks" / "RESULTS.md"
    )
    info = machine_info()
    sections = []
    total0 = time.perf_counter()
    for name in names:
        script, extra, has_quick = BENCHMARKS[name]
        cmd = [sys.executable, script] + list(extra)
        if args.quick:
            cmd += ["--quick"] if has_quick else QUICK_EXTRA.get(name, [])
        shown = " ".join(shlex.quote(c) for c in (["python"] + cmd[1:]))
        print(f"== {shown}", file=sys.stderr, flush=True)
        started = machine_info()["date"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=str(ROOT), stdout=subprocess.PIPE, text=True)
        seconds = time.perf_counter() - t0
        body = proc.stdout.strip() or "(no output)"
        if proc.returncode != 0:
            body += f"\n\n**FAILED with exit status {proc.returncode}** (see its standard error)."
        sections.append(
            f"## {name}: `{shown}`\n\n"
            f"Run {started}, {seconds:.0f} s, on nproc {info['nproc']}, {info['cpu']}, jax {info['jax']} "
            f"({info['backend']}), Python {info['python']}.\n\n{body}\n"
        )
        print(f"== {name}: {seconds:.0f} s, exit {proc.returncode}", file=sys.stderr, flush=True)
        out.write_text(_document(info, sections, time.perf_counter() - total0, args.quick))  # keep partial results
    out.write_text(_document(info, sections, time.perf_counter() - total0, args.quick))
    print(f"wrote {out}", file=sys.stderr)


def _document(info, sections, seconds, quick) -> str:
    head = (
        f"# Benchmark results{' (quick versions)' if quick else ''}\n\n"
        f"Written by `python benchmarks/run_all.py{' --quick' if quick else ''}` on {info['date']} "
        f"({seconds:.0f} s in all). Machine: nproc {info['nproc']}, CPU {info['cpu']}, jax {info['jax']} "
        f"({info['backend']}), Python {info['python']}, load average at start {info['load']}.\n\n"
    )
    return head + "\n".join(sections)


if __name__ == "__main__":
    main()
