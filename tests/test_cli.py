"""The command line: ``nhmf info`` and error reporting."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from nhmf.cli import main
from nhmf.plots import FIGURES

FIGURE_FILES = [f"{stem}.png" for stem in FIGURES]


def test_info_tiago_lists_wheels_masses_and_locked_joints(capsys):
    assert main(["info", "tiago", "--base-only"]) == 0
    out = capsys.readouterr().out
    assert "wheel_left_joint" in out and "wheel_right_joint" in out
    assert "0.0985  collision cylinder of 'wheel_left_link'     yes (h 0.0985)" in out  # table
    assert "locked joints (46)" in out and "arm_1_joint = 0" in out
    assert "base_footprint" in out and "65.89" in out  # total mass, kg


def test_info_trolley(capsys):
    assert main(["info", "trolley"]) == 0
    out = capsys.readouterr().out
    assert "coordinates q (n = 3 as loaded here" in out and ": x, y, theta " in out
    assert "nhmf run trolley uses the built-in system 'trolley': n = 3, 1 constraint(s)" in out
    assert out.rstrip().endswith("n = 3, 1 constraint(s)")  # the last line: what run uses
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
        "bad = [m for m in ('pinocchio', 'matplotlib', 'meshcat', 'trimesh', 'sympy') if m in sys.modules];"
        "print(bad)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_the_program_skips_the_final_collection_and_a_call_from_python_does_not():
    """The nhmf program (main() of sys.argv) freezes the garbage collector's objects at
    exit (cli._no_collection_at_exit: the final collections would walk every figure
    artist); main(argv) called from Python leaves the caller's collector alone."""
    import atexit

    assert main(["info", "trolley"]) == 0  # (modules that register at first import)
    before = atexit._ncallbacks()
    assert main(["info", "trolley"]) == 0
    assert atexit._ncallbacks() == before
    code = (
        "import atexit, gc, sys; from nhmf.cli import main; sys.argv = ['nhmf', 'info', "
        "'trolley']; assert gc.get_freeze_count() == 0; code = main(); "
        "atexit._run_exitfuncs(); print(code, gc.get_freeze_count() > 0)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split()[-2:] == ["0", "True"]


def test_the_program_freezes_the_collector_before_its_figures_only(tmp_path):
    """Before drawing figures the program moves its objects into the collector's
    permanent generation (cli._common.write_results: the full collection that importing
    matplotlib triggers would walk them all); without figures, or from Python, no."""
    import gc

    frozen = gc.get_freeze_count()
    assert main(["paper", "--t-end", "0.05", "--out", str(tmp_path / "py")]) == 0
    assert gc.get_freeze_count() == frozen  # a call from Python: the caller's collector
    code = (
        "import gc, sys; from nhmf.cli import main; sys.argv = ['nhmf', 'paper', '--t-end', "
        "'0.05', '--out', sys.argv[1], *sys.argv[2:]]; code = main(); "
        "print(code, gc.get_freeze_count() > 0, gc.isenabled())"
    )
    for extra, frozen_after in (([], "True"), (["--no-figures"], "False")):
        run = [sys.executable, "-c", code, str(tmp_path / f"p{len(extra)}"), *extra]
        out = subprocess.run(run, capture_output=True, text=True, check=True).stdout
        assert out.split()[-3:] == ["0", frozen_after, "True"], out  # collecting again
    broken = (  # the collector is on again when drawing fails (it is off while drawing)
        "import gc, sys; import nhmf.plots as p; from nhmf.cli import main\n"
        "def boom(): raise RuntimeError('no figures today')\n"
        "p.lean_matplotlib_import = boom\n"
        "sys.argv = ['nhmf', 'paper', '--t-end', '0.05', '--out', sys.argv[1]]\n"
        "try:\n    main()\nexcept RuntimeError as exc:\n    print(exc, gc.isenabled())\n"
    )
    run = [sys.executable, "-c", broken, str(tmp_path / "broken")]
    out = subprocess.run(run, capture_output=True, text=True, check=True).stdout
    assert out.split()[-1] == "True" and "no figures today" in out, out


def test_paper_writes_figures_and_json(tmp_path, capsys):
    import json

    assert main(["paper", "--t-end", "1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "max|q - q_d|" in out and "lambda ->" in out and "generalized" in out
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted([*FIGURE_FILES, "paper.npz", "paper.json", "nhmf-manifest.json"])
    data = json.loads((tmp_path / "paper.json").read_text())
    assert data["meta"]["integrator"] == "semi-implicit" and data["meta"]["dt"] == 1e-3
    assert "summary" in data["meta"] and "q" not in data  # the arrays are in the .npz
    assert data["arrays"] == "paper.npz" and data["shapes"]["q"] == [1001, 3]


def test_a_forced_rerun_without_figures_leaves_no_old_figures(tmp_path, capsys):
    """--force --no-figures into a folder with figures: the earlier figures are removed
    (they would show another run beside these results); other files stay."""
    assert main(["paper", "--t-end", "0.2", "--svg", "--out", str(tmp_path)]) == 0
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["paper", "--t-end", "0.2", "--no-figures", "--force", "--out", str(tmp_path)]) == 0
    assert "removed the earlier run's files" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "nhmf-manifest.json",
        "notes.txt",
        "paper.json",
        "paper.npz",
    ]
    assert main(["paper", "--t-end", "0.2", "--force", "--out", str(tmp_path)]) == 0  # PNG only
    assert not list(tmp_path.glob("*.svg")) and len(list(tmp_path.glob("*.png"))) == 6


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
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "nhmf-manifest.json",
        "paper.json",
        "paper.npz",
    ]


def test_paper_bad_option_is_a_clean_error(tmp_path, capsys):
    assert main(["paper", "--dt", "-1", "--out", str(tmp_path)]) == 2
    assert "dt must be > 0" in capsys.readouterr().err


# ------------------------------------------- outputs checked before anything is simulated
def _never_simulate(monkeypatch):
    from nhmf import paper, run

    def fail(*_a, **_kw):
        raise AssertionError("simulated before the outputs were checked")

    for mod, name in ((paper, "simulate"), (run, "simulate"), (run, "simulate_urdf_base")):
        monkeypatch.setattr(mod, name, fail)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--out", "{file}"], "--out must be a folder, and this is a file"),
        (["--out", "{file}/sub"], "--out cannot be created or written"),
        (["--out", "/proc/nhmf-test"], "--out is under /proc"),
        (["--html", "{tmp}"], "--html must be a file name"),
        (["--html", "{file}/a.html"], "the folder of --html must be a folder"),
        (["--fps", "0"], "--fps must be > 0"),
        (["--speed-factor", "nan"], "--speed-factor must be finite"),
        (["--t-end", "1e9"], r"1000000000000 steps, about .* GB .* raise --max-memory"),
        (["--max-memory", "0.001"], "more than --max-memory 0.001 GB"),
    ],
)
@pytest.mark.parametrize("command", [["paper"], ["run", "car"], ["run", "diffdrive"]])
def test_bad_outputs_and_options_fail_at_once_with_a_message(
    tmp_path, monkeypatch, capsys, command, argv, match
):
    _never_simulate(monkeypatch)
    afile = tmp_path / "f"
    afile.write_text("")
    argv = [a.format(file=afile, tmp=tmp_path) for a in argv]
    out = [] if "--out" in argv else ["--out", str(tmp_path / "out")]
    assert main([*command, *out, *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhmf: error:") and "Traceback" not in err
    assert re.search(match, err), err


@pytest.mark.parametrize(
    ("command", "match"),
    [
        (["run", "car", "--radius", "1"], "need radius > speed"),
        (["run", "car", "--radius", "-1"], "--radius must be > 0"),
        (["run", "diffdrive", "--speed", "0"], "--speed must be > 0"),
        (["run", "diffdrive", "--wheel-radius", "-1"], "--wheel-radius must be > 0"),
    ],
)
def test_trajectory_numbers_fail_before_the_run(tmp_path, monkeypatch, capsys, command, match):
    _never_simulate(monkeypatch)
    assert main([*command, "--out", str(tmp_path)]) == 2
    assert match in capsys.readouterr().err


def test_existing_results_need_force(tmp_path, monkeypatch, capsys):
    argv = ["paper", "--t-end", "0.2", "--no-figures", "--out", str(tmp_path)]
    assert main(argv) == 0
    first = (tmp_path / "paper.json").read_bytes()
    capsys.readouterr()
    with monkeypatch.context() as m:
        _never_simulate(m)
        assert main(argv) == 2
    err = capsys.readouterr().err
    assert "already holds results (paper.npz, paper.json)" in err and "--force" in err
    assert (tmp_path / "paper.json").read_bytes() == first
    assert main([*argv, "--force"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "nhmf-manifest.json",
        "paper.json",
        "paper.npz",
    ]


def test_a_refused_run_leaves_no_empty_output_folder(tmp_path, capsys):
    """A path that stops (it turns back at x = 4 m) is refused after --out was checked:
    the folder that check made is gone again, a folder that was there before stays."""
    import numpy as np

    t = np.linspace(0.0, 4.0, 81)
    path = tmp_path / "back.csv"
    path.write_text("t,x,y\n" + "".join(f"{a},{a * (4 - a)},{0.1 * a}\n" for a in t))
    s_curve = str(path)
    out = tmp_path / "results" / "run-trolley"
    assert main(["run", "trolley", "--trajectory", s_curve, "--out", str(out)]) == 2
    assert "the path stops at t = " in capsys.readouterr().err
    assert not out.exists()
    out.mkdir(parents=True)
    assert main(["run", "trolley", "--trajectory", s_curve, "--out", str(out)]) == 2
    assert out.is_dir()


def test_run_joint_friction_is_written_and_repeated(tmp_path, capsys):
    # --joint-friction: stated in the summary and config.toml, repeated by --config;
    # refused for the built-in systems (whose robots have no <dynamics>)
    import json
    from pathlib import Path

    fixture = Path(__file__).parent / "data" / "diffdrive_friction.urdf"
    out = tmp_path / "a"
    argv = ["run", str(fixture), "--t-end", "0.1", "--no-figures"]
    assert main([*argv, "--joint-friction", "hide", "--out", str(out)]) == 0
    assert "hidden from the controller" in capsys.readouterr().out
    assert 'joint_friction = "hide"' in (out / "config.toml").read_text()
    again = tmp_path / "b"
    cfg = ["run", "--config", str(out / "config.toml")]
    assert main([*cfg, "--no-figures", "--out", str(again)]) == 0
    meta = json.loads((again / "run.json").read_text())["meta"]
    assert meta["joint_friction"]["mode"] == "hide"
    bad = ["run", "trolley", "--joint-friction", "ignore", "--out", str(tmp_path / "c")]
    assert main(bad) == 2
    assert "--joint-friction" in capsys.readouterr().err
