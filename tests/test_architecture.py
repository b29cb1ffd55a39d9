"""The package's shape, checked: layers (import-linter), module sizes, no private names across modules, the map of the code.

The layers live in ``pyproject.toml`` as import-linter contracts, run by
``make lint``; here they are run too, and shown to fail on an import that
climbs a layer, so the contract cannot silently stop checking anything.
"""

import ast
import pathlib
import re
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "shiproute_jax"
LINT_IMPORTS = pathlib.Path(sys.executable).with_name("lint-imports")
MAX_MODULE_LINES = 500


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _lint_imports(cwd: pathlib.Path, package_parent: pathlib.Path):
    env = {"PYTHONPATH": str(package_parent), "PATH": "/usr/bin:/bin"}
    return subprocess.run(
        [str(LINT_IMPORTS), "--config", str(cwd / "pyproject.toml"), "--no-cache"],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )


@pytest.fixture(scope="module")
def lint_imports_available():
    if not LINT_IMPORTS.exists():
        pytest.fail(f"{LINT_IMPORTS} is missing: install the dev extra (pip install -e '.[dev]')")


def test_the_layer_contracts_hold(lint_imports_available):
    done = _lint_imports(ROOT, ROOT)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "0 broken" in done.stdout


def test_an_import_that_climbs_a_layer_breaks_the_contract(lint_imports_available, tmp_path):
    shutil.copytree(PACKAGE, tmp_path / "shiproute_jax", ignore=shutil.ignore_patterns("__pycache__", "data"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    earth = tmp_path / "shiproute_jax" / "kernel" / "earth.py"
    earth.write_text(earth.read_text() + "\n\ndef _climb():\n    from ..solver import solve\n\n    return solve\n")
    done = _lint_imports(tmp_path, tmp_path)
    assert done.returncode != 0, done.stdout[-3000:]
    assert "shiproute_jax.kernel.earth -> shiproute_jax.solver" in done.stdout
    assert "BROKEN" in done.stdout


def test_no_module_of_the_package_is_over_500_lines():
    long = {
        str(p.relative_to(ROOT)): n for p in _modules() if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert not long, f"modules over {MAX_MODULE_LINES} lines (give a second job its own file): {long}"


def _private_imports(path: pathlib.Path, root: pathlib.Path = ROOT):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.level > 0 or (node.module or "").startswith("shiproute_jax")):
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    yield f"{path.relative_to(root)}:{node.lineno} imports {alias.name}"


def test_no_private_name_is_imported_across_modules_of_the_package():
    found = [line for path in _modules() for line in _private_imports(path)]
    assert not found, (
        "private names imported from another module (make them public or keep them at home):\n" + "\n".join(found)
    )


def test_the_private_import_check_can_fail(tmp_path):
    module = tmp_path / "shiproute_jax" / "m.py"
    module.parent.mkdir()
    module.write_text("from .kernel.cost import _assemble\n")
    assert list(_private_imports(module, tmp_path)) == ["shiproute_jax/m.py:1 imports _assemble"]


# --------------------------------------------------------------------------
# docs/where-things-are.md names real places


def _where_rows():
    """(module path, [names]) of every row of the table in docs/where-things-are.md that names a .py file."""
    text = (ROOT / "docs" / "where-things-are.md").read_text(encoding="utf-8")
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or cells[0] in ("to change", "---"):
            continue
        files = re.findall(r"`([\w/]+\.py)`", cells[1])
        names = [n for n in re.findall(r"`([A-Za-z_][\w.]*)`", cells[2]) if not n.endswith(".py")]
        if files:
            rows.append((files, names, line))
    return rows


def test_every_file_and_name_in_where_things_are_exists():
    import importlib

    rows = _where_rows()
    assert len(rows) >= 20, "docs/where-things-are.md's table was not found"
    missing = []
    for files, names, line in rows:
        modules = []
        for file in files:
            path = PACKAGE / file
            if not path.exists():
                missing.append(f"{file} (no such file) in: {line}")
                continue
            dotted = "shiproute_jax." + file.removesuffix(".py").replace("/", ".").removesuffix(".__init__")
            modules.append(importlib.import_module(dotted))
        for name in names:
            head = name.split(".")[0]
            if modules and not any(hasattr(m, head) for m in modules):
                missing.append(f"{name} is in none of {files}")
    assert not missing, "docs/where-things-are.md names what is not there:\n" + "\n".join(missing)
