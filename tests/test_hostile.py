"""The command line under generated hostile arguments and files: an answer, or one line.

Every call either succeeds (exit 0), or is refused by argparse (its usage and one error
line, exit 2), or by nhmf with exactly one ``nhmf: error:`` line (exit 2, or 1 for a
failed run); never a traceback, never a hang.  The runs are kept tiny (``--dt 0.01``) so
that a valid combination costs well under a second.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from nhmf.cli import main
from nhmf.cli._common import EXIT_RUN_FAILED

#: values a careless or hostile user types where a number, a name or a path is expected
NUMBERS = ["0", "-1", "1e-300", "1e300", "nan", "inf", "-inf", "0.02", "3", "1e9", "", "x", "--"]
NAMES = ["tiago", "trolley", "car", "knife-edge", "knife_edge", "nope", "", " ", "ü", "a" * 300]
FILES = ["/dev/zero", "/proc/self/environ", "/etc", "/nonexistent/x.csv", "{fifo}", "{binary}"]
OPTIONS = {
    "--t-end": NUMBERS,
    "--dt": NUMBERS,
    "--radius": NUMBERS,
    "--speed": NUMBERS,
    "--lambda-d": NUMBERS,
    "--wheel-radius": NUMBERS,
    "--track-scale": NUMBERS,
    "--max-memory": NUMBERS,
    "--sensor-bandwidth": NUMBERS,
    "--trajectory": ["circle", "lane-change", "figure8", *FILES],
    "--wheels": ["a,b", "a", ",", "wheel_left_joint,wheel_left_joint"],
    "--role": ["x=driven", "wheel_left_joint=flying", "=", "joint_wrist_roll=none"],
    "--lock": ["torso_lift_joint=nan", "nope=1", "=", "a=b"],
    "--config": FILES,
    "--out": ["{tmp}/o", "/proc/x", "/dev/null", "{tmp}/" + "b" * 300],
    "--html": ["{tmp}/o/run.json", "{tmp}/o/page.html", "/proc/x.html"],
}


def _value(text: str, tmp: str) -> str:
    if text == "{fifo}":
        path = os.path.join(tmp, "pipe.csv")
        if not os.path.exists(path):
            os.mkfifo(path)
        return path
    if text == "{binary}":
        path = os.path.join(tmp, "bin.csv")
        with open(path, "wb") as fh:
            fh.write(b"t,x,y\n\x00\xff\xfe\x80\n")
        return path
    return text.replace("{tmp}", tmp)


@st.composite
def _argv(draw: st.DrawFn) -> list[str]:
    command = draw(st.sampled_from(["run", "run", "info", "sweep", "paper"]))
    argv = [command]
    if command != "paper":
        argv.append(draw(st.sampled_from(NAMES)))
    for option in draw(st.lists(st.sampled_from(sorted(OPTIONS)), max_size=4, unique=True)):
        argv += [option, draw(st.sampled_from(OPTIONS[option]))]
    return argv


@pytest.mark.slow
@settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(argv=_argv())
def test_hostile_command_lines_end_in_one_line_or_an_answer(argv, tmp_path_factory, capfd):
    tmp = str(tmp_path_factory.mktemp("hostile"))
    args = [_value(a, tmp) for a in argv]
    if args[0] in ("run", "paper", "sweep"):  # small runs, in a folder of the test's own
        args += ["--dt", "0.01", "--no-figures"]
        if "--out" not in args and "--config" not in args:
            args += ["--out", os.path.join(tmp, "out")]
    if args[0] == "sweep":
        args += ["--samples", "1", "--workers", "1", "--controllers", "robust"]
    try:
        code = main(args)
    except SystemExit as exc:  # argparse: its usage and one error line
        code = exc.code
        event("refused by argparse")
        err = capfd.readouterr().err
        assert code == 2 and "Traceback" not in err, (args, err)
        assert err.strip().splitlines()[-1].startswith("nhmf"), (args, err)
        return
    err = capfd.readouterr().err
    event(f"exit {code}")
    assert "Traceback" not in err, (args, err)
    assert code in (0, 1, 2, EXIT_RUN_FAILED), (args, code, err)  # 3: a run that failed, kept
    if code:
        lines = [ln for ln in err.splitlines() if ln.startswith("nhmf: error:")]
        assert len(lines) == 1, (args, err)
