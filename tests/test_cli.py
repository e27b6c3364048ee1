"""The command line: ``nhmf info`` and error reporting."""

from __future__ import annotations

import subprocess
import sys

from nhmf.cli import main
from nhmf.plots import FIGURES

FIGURE_FILES = [f"{stem}.{fmt}" for stem in FIGURES for fmt in ("png", "svg")]


def test_info_tiago_lists_wheels_masses_and_locked_joints(capsys):
    assert main(["info", "tiago", "--base-only"]) == 0
    out = capsys.readouterr().out
    assert "wheel_left_joint" in out and "wheel_right_joint" in out
    assert "r = 0.0985 m (cylinder)" in out
    assert "locked joints (46)" in out and "arm_1_joint = 0" in out
    assert "base_footprint" in out and "65.89" in out  # total mass, kg


def test_info_trolley(capsys):
    assert main(["info", "trolley"]) == 0
    out = capsys.readouterr().out
    assert "coordinates q (n = 3): x, y, theta" in out
    assert "locked joints: none" in out


def test_info_lock_values(capsys):
    assert (
        main(
            [
                "info",
                "tiago",
                "--keep",
                "wheel_left_joint",
                "--keep",
                "wheel_right_joint",
                "--lock",
                "arm_1_joint=0.5",
            ]
        )
        == 0
    )
    assert "arm_1_joint = 0.5" in capsys.readouterr().out


def test_bad_input_exits_2_with_message(capsys):
    assert main(["info", "no_such_robot"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhmf: error:") and "known robot names" in err


def test_help_is_fast_and_light():
    """`nhmf --help` must not import Pinocchio, matplotlib or meshcat."""
    code = (
        "import sys; from nhmf.cli import build_parser; build_parser().format_help(); "
        "bad = [m for m in ('pinocchio', 'matplotlib', 'meshcat', 'yourdfpy', 'sympy') if m in sys.modules];"
        "print(bad)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_paper_writes_figures_and_json(tmp_path, capsys):
    import json

    assert main(["paper", "--t-end", "1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "max|q - q_d|" in out and "lambda ->" in out and "generalized" in out
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted([*FIGURE_FILES, "paper.json"])
    data = json.loads((tmp_path / "paper.json").read_text())
    assert data["meta"]["integrator"] == "semi-implicit" and data["meta"]["dt"] == 1e-3
    assert "summary" in data["meta"]


def test_paper_wheels_says_lambda_cannot_track(tmp_path, capsys):
    assert (
        main(
            [
                "paper",
                "--actuation",
                "wheels",
                "--t-end",
                "0.5",
                "--no-figures",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    cap = capsys.readouterr()
    assert "CANNOT track lambda_d" in cap.out
    assert "warning:" in cap.err and "cannot track" in cap.err
    assert [p.name for p in tmp_path.iterdir()] == ["paper.json"]


def test_paper_bad_option_is_a_clean_error(tmp_path, capsys):
    assert main(["paper", "--dt", "-1", "--out", str(tmp_path)]) == 2
    assert "dt must be > 0" in capsys.readouterr().err
