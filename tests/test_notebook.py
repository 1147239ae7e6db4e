"""The comparison notebook executes end to end on the sample episode kept in datasets/episodes/."""

from __future__ import annotations

import base64
import io
import json
import os
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest
from matplotlib.image import imread
from nbclient import NotebookClient

REPO = Path(__file__).resolve().parents[1]
NOTEBOOK = REPO / "notebooks" / "compare_methods.ipynb"
SAMPLES = REPO / "datasets" / "episodes"


def test_notebook_is_committed_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


@pytest.mark.slow
def test_notebook_executes_on_sample_episode(tmp_path, monkeypatch):
    if not sorted(SAMPLES.glob("*.mcap")):
        pytest.fail("no sample episode in datasets/episodes/ (see its README)")
    # a kernelspec for this very interpreter, so the kernel is the venv's python wherever it lives
    spec = tmp_path / "jupyter" / "kernels" / "objcomp-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "objcomp test", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.delenv("OBJCOMP_SAMPLE_DIR", raising=False)  # it must find the samples itself
    monkeypatch.delenv("OBJCOMP_EPISODE", raising=False)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    for name in ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "IPYTHONDIR"):
        monkeypatch.setenv(name, str(tmp_path / name.lower()))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    elsewhere = tmp_path / "elsewhere"  # run from a folder unrelated to the checkout
    elsewhere.mkdir()
    client = NotebookClient(nb, kernel_name="objcomp-test", timeout=300,
                            resources={"metadata": {"path": str(elsewhere)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 3  # per-step figures and the summary plots
    for o in images:  # looked at: every figure has content, not a blank canvas
        pixels = imread(io.BytesIO(base64.b64decode(o["data"]["image/png"])), format="png")
        assert pixels.std() > 0.05 and len(np.unique(pixels.reshape(-1, pixels.shape[-1]),
                                                     axis=0)) > 50
    text = "".join(o.get("text", "") for o in outputs)
    assert "executed method" in text
