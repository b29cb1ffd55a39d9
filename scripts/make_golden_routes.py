"""Write ``tests/data/golden_routes.json``: the routes the golden scenarios give today.

Run from the repository root (``python scripts/make_golden_routes.py``)
only when a change is meant to alter what the solver finds, and say in the
commit message why the routes changed; ``tests/test_golden_routes.py``
then checks that later changes keep them (it runs ``--print``, which writes
the records to standard output instead).

The compiled code is held to the AVX2 instruction set (``GOLDEN_XLA_FLAGS``):
XLA otherwise compiles for the host's widest vectors, and an AVX-512 machine
rounds float32 sums in another order than an AVX2 one, which sends the
annealing down another path. With the cap, the records do not depend on
which x86 machine writes or checks them.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import sys

TESTS = pathlib.Path(__file__).resolve().parent.parent / "tests"
GOLDEN_FILE = TESTS / "data" / "golden_routes.json"
GOLDEN_XLA_FLAGS = "--xla_cpu_max_isa=AVX2"


def records() -> dict:
    """Every golden scenario's record, solved in this process with the capped instruction set."""
    if "jax" in sys.modules:
        raise RuntimeError("the golden routes must be solved in a fresh process (XLA_FLAGS is read when jax starts)")
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + GOLDEN_XLA_FLAGS).strip()
    sys.path.insert(0, str(TESTS))
    import builders

    return {name: builders.golden_record(name) for name in builders.GOLDEN_SCENARIOS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--print", action="store_true", help="write the records to standard output, not the file")
    args = parser.parse_args()
    found = records()
    if args.print:
        print(json.dumps(found))
        return
    for name, record in found.items():
        print(f"{name}: S = {record['S']!r}, {len(record['route'])} points", flush=True)
    GOLDEN_FILE.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN_FILE.write_text(_one_point_a_line(found), encoding="utf-8")
    print(f"wrote {GOLDEN_FILE}")


def _one_point_a_line(records: dict) -> str:
    """``records`` as indented JSON with each ``[x, y]`` on one line (floats in their shortest exact repr)."""

    def one_line(match: re.Match) -> str:
        return "[" + ", ".join(part.strip() for part in match.group(1).split(",")) + "]"

    return re.sub(r"\[\s+([^\[\]]+?)\s+\]", one_line, json.dumps(records, indent=1)) + "\n"


if __name__ == "__main__":
    main()
