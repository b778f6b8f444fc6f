"""The teaching notebooks in examples/notebooks: committed without outputs, and each runs top
to bottom in a fresh kernel of this interpreter (cwd and LAB_HOME in a temp dir, so a run
writes nothing into the checkout)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOK_DIR = Path(__file__).resolve().parents[2] / "examples" / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
LOOPBACK = "http://127.0.0.1:"


def _ids(paths: list[Path]) -> list[str]:
    return [p.stem for p in paths]


def test_the_lessons_are_there():
    assert [p.name[:3] for p in NOTEBOOKS] == ["01_", "02_", "03_", "04_"], NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_is_committed_without_outputs(path: Path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, f"{path.name} has no code cells"
    for i, cell in enumerate(code):
        assert cell.outputs == [], f"{path.name}: code cell {i} keeps outputs"
        assert cell.execution_count is None, f"{path.name}: code cell {i} keeps a count"
    assert nb.cells[0].cell_type == "markdown", f"{path.name} should open with its lesson"


def _kernel_manager(tmp_path: Path):
    """A python3 kernel of the interpreter running the tests (not whatever `python` a
    kernelspec elsewhere names)."""
    from ipykernel.kernelspec import write_kernel_spec
    from jupyter_client import KernelManager
    from jupyter_client.kernelspec import KernelSpecManager

    spec = Path(write_kernel_spec(tmp_path / "kernels" / "python3"))
    assert json.loads((spec / "kernel.json").read_text())["argv"][0] == sys.executable
    specs = KernelSpecManager(kernel_dirs=[str(spec.parent)], ensure_native_kernel=False)
    return KernelManager(kernel_name="python3", kernel_spec_manager=specs)


def _outputs(nb) -> list[dict]:
    return [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_runs_top_to_bottom(path: Path, tmp_path: Path, monkeypatch):
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.setenv("LAB_HOME", str(tmp_path / "lab-home"))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = nbformat.read(path, as_version=4)
    km = _kernel_manager(tmp_path)
    client = nbclient.NotebookClient(
        nb, km=km, timeout=600, allow_errors=False, resources={"metadata": {"path": str(work)}},
    )
    try:
        client.execute()  # raises CellExecutionError, naming the cell, on any error
    finally:  # nbclient leaves a kernel it was handed running
        if km.has_kernel:
            km.shutdown_kernel(now=True)
    outputs = _outputs(nb)
    assert any("image/png" in o.get("data", {}) for o in outputs), f"{path.name} drew nothing"
    if any("IFrame(" in c.source for c in nb.cells if c.cell_type == "code"):
        html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
        assert any("<iframe" in h and LOOPBACK in h for h in html), "no IFrame of the page"
