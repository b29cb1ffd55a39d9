"""List the functions longer than a limit (60 lines by default) in Python source trees.

A function's length is counted from its ``def`` line (decorators excluded)
to its last line, as the code is formatted (``ruff format``), docstring and
comments included. ``python scripts/check_function_length.py shiproute_jax``
prints ``path:line name length`` for each one over the limit and exits 1
when there is any; ``tests/test_function_length.py`` keeps the package
within the limit.
"""

from __future__ import annotations

import argparse
import ast
import pathlib
import sys

LIMIT = 60


def long_functions(root, limit: int = LIMIT) -> list[tuple[pathlib.Path, int, str, int]]:
    """``(path, line, qualified name, lines)`` of each function over ``limit`` lines in file or folder ``root``."""
    root = pathlib.Path(root)
    paths = sorted(root.rglob("*.py")) if root.is_dir() else [root]
    found = []
    for path in paths:
        for line, name, length in _function_lengths(ast.parse(path.read_text(encoding="utf-8"))):
            if length > limit:
                found.append((path, line, name, length))
    return found


def _function_lengths(tree: ast.AST, prefix: str = ""):
    """``(line, qualified name, lines)`` of every function in ``tree``, nested ones included."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            yield node.lineno, prefix + node.name, node.end_lineno - node.lineno + 1
            yield from _function_lengths(node, f"{prefix}{node.name}.")
        elif isinstance(node, ast.ClassDef):
            yield from _function_lengths(node, f"{prefix}{node.name}.")
        else:
            yield from _function_lengths(node, prefix)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="+", type=pathlib.Path)
    parser.add_argument("--limit", type=int, default=LIMIT, help=f"most lines a function may have (default {LIMIT})")
    args = parser.parse_args(argv)
    found = [row for path in args.paths for row in long_functions(path, args.limit)]
    for path, line, name, length in found:
        print(f"{path}:{line} {name} {length}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
