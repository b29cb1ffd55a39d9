"""Execute every notebook in ``notebooks/`` from a clean kernel and fail on any cell error.

The notebooks run with ``SHIPROUTE_NOTEBOOK_QUICK=1`` (their small settings) and from
``notebooks/`` as working directory. The kernel is this interpreter's ipykernel, through a
throw-away kernelspec in pytest's temporary directory, so a ``python3`` kernelspec that points
at another Python (a user or system install) cannot be picked up. The saved notebooks are read,
never rewritten.
"""

from __future__ import annotations

import json
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
KERNEL_NAME = "shiproute-notebook-test"
CELL_TIMEOUT = 600

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def kernel_dir(tmp_path_factory):
    pytest.importorskip("ipykernel")
    directory = tmp_path_factory.mktemp("kernels")
    spec = directory / KERNEL_NAME
    spec.mkdir()
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "shiproute test kernel",
                "language": "python",
            }
        )
    )
    return directory


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path, kernel_dir, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    monkeypatch.setenv("SHIPROUTE_NOTEBOOK_QUICK", "1")
    notebook = nbformat.read(path, as_version=4)
    specs = KernelSpecManager(kernel_dirs=[str(kernel_dir)], ensure_native_kernel=False)
    km = KernelManager(kernel_name=KERNEL_NAME, kernel_spec_manager=specs)
    client = nbclient.NotebookClient(
        notebook,
        km=km,
        timeout=CELL_TIMEOUT,
        startup_timeout=180,
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as error:
        pytest.fail(f"{path.name}: a cell raised\n{error}", pytrace=False)
    finally:  # the client does not own a kernel manager it was given: stop the kernel (about 1 GB each) here
        if km.has_kernel:
            km.shutdown_kernel(now=True)
    errors = [
        (index, output.get("ename"), output.get("evalue"))
        for index, cell in enumerate(notebook.cells)
        if cell.cell_type == "code"
        for output in cell.get("outputs", [])
        if output.get("output_type") == "error"
    ]
    assert not errors, f"{path.name}: cells with errors (index, name, value): {errors}"
    executed = [cell for cell in notebook.cells if cell.cell_type == "code" and cell.source.strip()]
    assert executed and all(cell.get("execution_count") for cell in executed), f"{path.name}: not every code cell ran"
