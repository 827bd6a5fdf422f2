"""examples/resolution_sweep.ipynb executes (at small sizes), so it cannot rot."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

pytestmark = [pytest.mark.gl, pytest.mark.slow]  # starts a Jupyter kernel and draws three figures
NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "resolution_sweep.ipynb"


def test_resolution_sweep_notebook_runs(gl_context, tmp_path, monkeypatch) -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("IZBSHADOW_NOTEBOOK_QUICK", "1")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.get("output_type") == "error"
    ]
    assert not errors
    images = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if "image/png" in o.get("data", {})
    ]
    assert len(images) >= 3, "the three figures were drawn"
    assert os.environ["IZBSHADOW_NOTEBOOK_QUICK"] == "1"
