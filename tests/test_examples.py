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
