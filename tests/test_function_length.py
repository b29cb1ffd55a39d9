"""No function in the package runs over 60 lines (scripts/check_function_length.py), so each reads as named steps."""

import pathlib

from scripts.check_function_length import LIMIT, long_functions

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / "shiproute_jax"

# Functions allowed over the limit, as "path inside the package:qualified name" (none now: the solver's
# phases and the tempering step were cut into stages with the per-problem budgets).
ALLOWED: set[str] = set()


def test_no_function_in_the_package_is_over_the_limit():
    found = {
        f"{path.relative_to(PACKAGE).as_posix()}:{name}": length for path, _, name, length in long_functions(PACKAGE)
    }
    over = {key: length for key, length in found.items() if key not in ALLOWED}
    assert not over, f"functions over {LIMIT} lines (cut them into named steps): {over}"


def test_the_allowed_exceptions_are_still_needed():
    found = {f"{path.relative_to(PACKAGE).as_posix()}:{name}" for path, _, name, _ in long_functions(PACKAGE)}
    assert not ALLOWED - found, f"no longer over {LIMIT} lines: remove {sorted(ALLOWED - found)} from ALLOWED"


def test_the_checker_counts_a_function_from_def_to_its_last_line(tmp_path):
    source = tmp_path / "sample.py"
    body = "\n".join(f"        x{i} = {i}" for i in range(LIMIT))
    source.write_text(f"def short():\n    return 1\n\n\nclass Holder:\n    def long(self):\n{body}\n", encoding="utf-8")
    assert long_functions(source) == [(source, 6, "Holder.long", LIMIT + 1)]
