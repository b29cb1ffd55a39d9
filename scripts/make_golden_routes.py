"""Write ``tests/data/golden_routes.json``: the routes the golden scenarios give today.

Run from the repository root (``python scripts/make_golden_routes.py``)
only when a change is meant to alter what the solver finds, and say in the
commit message why the routes changed; ``tests/test_golden_routes.py``
then checks that later changes keep them.
"""

from __future__ import annotations

import json
import pathlib
import re
import sys

TESTS = pathlib.Path(__file__).resolve().parent.parent / "tests"
GOLDEN_FILE = TESTS / "data" / "golden_routes.json"


def main() -> None:
    sys.path.insert(0, str(TESTS))
    import builders

    records = {}
    for name in builders.GOLDEN_SCENARIOS:
        records[name] = builders.golden_record(name)
        print(f"{name}: S = {records[name]['S']!r}, {len(records[name]['route'])} points", flush=True)
    GOLDEN_FILE.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN_FILE.write_text(_one_point_a_line(records), encoding="utf-8")
    print(f"wrote {GOLDEN_FILE}")


def _one_point_a_line(records: dict) -> str:
    """``records`` as indented JSON with each ``[x, y]`` on one line (floats in their shortest exact repr)."""

    def one_line(match: re.Match) -> str:
        return "[" + ", ".join(part.strip() for part in match.group(1).split(",")) + "]"

    return re.sub(r"\[\s+([^\[\]]+?)\s+\]", one_line, json.dumps(records, indent=1)) + "\n"


if __name__ == "__main__":
    main()
