"""The walkthrough notebook runs, every cell, in a small setting."""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "walkthrough.ipynb"


def test_walkthrough_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCH_EXPLORE_NOTEBOOK_SMALL", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the notebook's own (inline) backend
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()  # raises CellExecutionError naming the cell if any cell fails
    outputs = "".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    assert "small run" in outputs and "oracle best" in outputs and "terminated by" in outputs
    assert os.environ["TORCH_EXPLORE_NOTEBOOK_SMALL"] == "1"
    images = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
                 for o in c.get("outputs", []))  # fmt: skip
    figures = sum("plot_" in "".join(c.source) for c in nb.cells if c.cell_type == "code")
    assert images >= figures >= 2  # every cell that draws shows its figure
