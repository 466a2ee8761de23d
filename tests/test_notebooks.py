"""The notebooks run top to bottom on the venv's kernel, and are committed without outputs."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

# The [notebooks] extra: the kernel tools, and the viewer and figures the notebooks show.
nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("meshcat")
pytest.importorskip("matplotlib")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
# Each notebook runs in well under a minute at Res 1; this catches a hang, not a slow machine.
TIMEOUT_S = 240


def test_the_three_notebooks_are_there_and_stripped():
    assert [p.name for p in NOTEBOOKS] == ["01_quickstart.ipynb", "02_your_own_hand.ipynb",
                                           "03_compare_designs.ipynb"]
    for path in NOTEBOOKS:
        assert '"output_type"' not in path.read_text(encoding="utf-8"), f"{path.name} has outputs"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    # The first cell reports which interpreter the kernel runs: it must be this venv's.
    nb.cells.insert(0, nbformat.v4.new_code_cell("import sys; print(sys.executable)"))
    client = nbclient.NotebookClient(nb, kernel_name="python3", timeout=TIMEOUT_S,
                                     resources={"metadata": {"path": str(tmp_path)}})
    start = time.perf_counter()
    client.execute()
    seconds = time.perf_counter() - start
    assert nb.cells[0].outputs[0]["text"].strip() == sys.executable
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    html = [o for c in nb.cells for o in c.get("outputs", []) if "text/html" in o.get("data", {})]
    assert any("handpinch-legend" in o["data"]["text/html"] for o in html), "no 3D scene embedded"
    assert seconds < TIMEOUT_S
