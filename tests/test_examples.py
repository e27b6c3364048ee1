"""examples/*.py run as a user runs them (a short horizon)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from nhmf import config

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_own_path_example_runs_and_writes_figures_page_and_config(tmp_path):
    pytest.importorskip("meshcat")
    pytest.importorskip("matplotlib")
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "own_path.py"), "--out", str(tmp_path),
         "--t-end", "1.0", "--fps", "5"],
        capture_output=True, text=True, env=env, timeout=600, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "A1 holds" in proc.stdout
    start, final = (
        float(w.split()[0])
        for w in proc.stdout.split("position error: start ", 1)[1].split(", final ")
    )
    assert start == pytest.approx(0.05) and final < start  # converging onto the S-curve
    for name in ("fig3_errors.png", "fig5_path.png", "own_path.html", "s_curve.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert "<html" in (tmp_path / "own_path.html").read_text()[:2000].lower()
    doc = config.read(tmp_path / "config.toml", "run")
    assert doc["run"]["system"] == "tiago" and doc["gains"]["eps"] >= 20


@pytest.mark.slow
def test_tour_notebook_runs_cell_by_cell_with_its_figures_and_page_inline(tmp_path):
    """examples/tour.ipynb in a fresh kernel, as a user runs it: every cell runs (a
    failing one fails the test naming it), the figures are inline PNGs, the Meshcat page
    is an IFrame of a self-contained file, the sweep's table is Markdown."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("meshcat")
    source = ROOT / "examples" / "tour.ipynb"
    nb = nbformat.read(source, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        "commit the notebook without outputs"
    )
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}  # the kernel's inline
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")])
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    old = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)  # the kernel process inherits this environment
    try:
        with client.setup_kernel():
            for index, cell in enumerate(nb.cells):
                if cell.cell_type != "code":
                    continue
                try:
                    client.execute_cell(cell, index)
                except nbclient.exceptions.CellExecutionError as exc:
                    first = cell.source.splitlines()[0]
                    raise AssertionError(
                        f"examples/tour.ipynb cell {index} ({first!r}) failed:\n{str(exc)[-1500:]}"
                    ) from None
    finally:
        os.environ.clear()
        os.environ.update(old)
    kinds = [
        {k for o in c.outputs for k in o.get("data", {})} | {o.output_type for o in c.outputs}
        for c in nb.cells
        if c.cell_type == "code"
    ]
    assert not any("error" in k for k in kinds)
    assert sum("image/png" in k for k in kinds) >= 4  # Figs. 3, 4, 5 and the sweep's
    assert any("text/markdown" in k for k in kinds)  # the sweep's table
    (page,) = tmp_path.glob("*.html")
    html_out = [
        o["data"]["text/html"]
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.outputs
        if "text/html" in o.get("data", {})
    ]
    assert any("<iframe" in h and page.name in h for h in html_out)
    assert "<html" in page.read_text()[:2000].lower() and page.stat().st_size > 1_000_000
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "Sec. IV: trolley on the circle" in text and "inf" not in text
