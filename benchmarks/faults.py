"""Rerun the faults of issue #28 as a careless or hostile user meets them, and print a table.

Each row is a shell command run in a fresh temporary folder (``nhmf`` is this checkout's,
through ``python -m nhmf.cli``), what it printed on stderr (its first line), its exit
status, and whether the fault held: the check named in the row (files kept, nothing
leaked, one line, no traceback).  Not part of the test suite (the tests check each of
these on its own: tests/test_outputs.py, test_config.py, test_sweep.py, test_hostile.py,
...); this script is the README's reliability table, rerun::

    python benchmarks/faults.py [--json FILE]

Runs are tiny (``--t-end`` of a fraction of a second); the whole table takes about a
minute on two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

PY = shlex.quote(sys.executable)
NHMF = f"{PY} -m nhmf.cli"


@dataclass
class Fault:
    name: str
    setup: str  # shell lines run first (in the folder)
    command: str  # the command a user types ({nhmf} is the nhmf command)
    held: Callable[[Path, int, str], bool]  # (folder, exit status, stderr) -> held
    expect: str  # what holding means, for the table


def _expand(text: str) -> str:
    """A row's shell text with {nhmf} and {py} replaced (nothing else: the Python in it
    keeps its braces)."""
    return text.replace("{nhmf}", NHMF).replace("{py}", PY)


def _one_line(err: str) -> bool:
    return "Traceback" not in err and len([ln for ln in err.splitlines() if ln.strip()]) == 1


def _run(cmd: str, cwd: Path, timeout: float = 120.0) -> tuple[int, str]:
    proc = subprocess.run(
        cmd, shell=True, cwd=cwd, capture_output=True, text=True, timeout=timeout,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )  # fmt: skip
    return proc.returncode, proc.stderr


def _two_writers(d: Path) -> tuple[int, str]:
    """Two commands writing one --out at once: the second is refused, naming the first."""
    first = subprocess.Popen(
        f"{NHMF} run trolley --t-end 30 --no-figures --out shared", shell=True, cwd=d,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while not (d / "shared" / ".nhmf.lock").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    try:
        return _run(f"{NHMF} run trolley --t-end 0.05 --no-figures --out shared", d)
    finally:
        os.killpg(first.pid, signal.SIGTERM)
        first.wait(timeout=60)


def _sigterm_in_figures(d: Path) -> tuple[int, str]:
    """SIGTERM while the figures are written: no temporary file is left behind."""
    proc = subprocess.Popen(
        f"exec {NHMF} paper --t-end 2 --out figs", shell=True, cwd=d,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not list((d / "figs").glob("paper.npz")) and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


FAULTS = [
    Fault(
        "user's own figure files, --no-figures",
        "mkdir d && echo mine > d/inputs.png && echo mine > d/lyapunov.svg",
        "{nhmf} paper --t-end 0.05 --no-figures --out d",
        lambda d, c, e: (
            c == 0
            and (d / "d/inputs.png").read_text() == "mine\n"
            and (d / "d/lyapunov.svg").read_text() == "mine\n"
        ),
        "exit 0, the user's files kept",
    ),
    Fault(
        "stdout closed early (| head -1)",
        "",
        "{nhmf} paper --t-end 0.05 --no-figures --out p | head -1",
        lambda d, c, e: (d / "p/paper.npz").is_file() and "Traceback" not in e,
        "results written, no traceback",
    ),
    Fault(
        "--html over the run's own results",
        "",
        "{nhmf} run trolley --t-end 0.05 --no-figures --out r --html r/run.json",
        lambda d, c, e: c == 2 and _one_line(e) and not (d / "r/run.json").exists(),
        "one line, nothing written",
    ),
    Fault(
        "two commands writing one --out at once",
        "",
        "(two_writers)",
        lambda d, c, e: c == 2 and _one_line(e) and "another nhmf command is writing" in e,
        "the second refused, naming the first",
    ),
    Fault(
        "config.toml naming /proc/self/environ",
        "{nhmf} run trolley --t-end 0.05 --no-figures --out c0 >/dev/null && "
        'sed -i \'s|^system = .*|system = "tiago"|; s|^trajectory = .*|trajectory = "/proc/self/environ"|\' c0/config.toml',
        "{nhmf} run --config c0/config.toml --out c1 --no-figures",
        lambda d, c, e: c == 2 and _one_line(e) and "PATH=" not in e and "HOME=" not in e,
        "one line, nothing of the file shown",
    ),
    Fault(
        "config.toml naming /dev/zero",
        "{nhmf} run trolley --t-end 0.05 --no-figures --out c0 >/dev/null && "
        'sed -i \'s|^system = .*|system = "tiago"|; s|^trajectory = .*|trajectory = "/dev/zero"|\' c0/config.toml',
        "{nhmf} run --config c0/config.toml --out c1 --no-figures",
        lambda d, c, e: c == 2 and _one_line(e) and "not a regular file" in e,
        "one line at once",
    ),
    Fault(
        "a FIFO as the trajectory",
        "mkfifo pipe.csv",
        "{nhmf} run tiago --trajectory pipe.csv --no-figures --out f",
        lambda d, c, e: c == 2 and _one_line(e) and "not a regular file" in e,
        "one line, no blocking",
    ),
    Fault(
        "a 2-million-row CSV",
        "{py} -c \"import sys; w=sys.stdout.write; w('t,x,y\\n'); "
        "[w(f'{k/1000},{k/1000*0.3},0\\n') for k in range(2_000_000)]\" > long.csv",
        "{nhmf} run tiago --trajectory long.csv --no-figures --out l",
        lambda d, c, e: c == 2 and _one_line(e) and "samples, more than the" in e,
        "one line, before any spline",
    ),
    Fault(
        "--workers 1000",
        "",
        "{nhmf} sweep paper --samples 2 --t-end 0.05 --controllers robust --workers 1000 "
        "--no-figures --out w",
        lambda d, c, e: c == 0 and "1000 workers for" in e,
        "capped at the CPUs, with a warning",
    ),
    Fault(
        "SIGTERM while the figures are written",
        "",
        "(sigterm_in_figures)",
        lambda d, c, e: c == 143 and not list(d.rglob("*.tmp")) and "Traceback" not in e,
        "exit 143, no .tmp left",
    ),
    Fault(
        "config.toml nested 100,000 deep",
        "{py} -c \"print('x = ' + '[' * 100000 + ']' * 100000)\" > deep.toml",
        "{nhmf} run --config deep.toml --out n",
        lambda d, c, e: c == 2 and _one_line(e),
        "one line",
    ),
    Fault(
        "a ragged K_e in config.toml",
        "{nhmf} run car --t-end 0.05 --no-figures --out k0 >/dev/null && "
        "sed -i 's|^K_e = .*|K_e = [[1.0, 2.0], [3.0]]|' k0/config.toml",
        "{nhmf} run --config k0/config.toml --out k1 --no-figures",
        lambda d, c, e: c == 2 and _one_line(e) and "K_e must be" in e,
        "one line",
    ),
    Fault(
        "a CSV of 1e300",
        "printf 't,x,y\\n0,0,0\\n1,1e300,0\\n2,2e300,0\\n3,3e300,0\\n4,4e300,0\\n5,5e300,0\\n' > big.csv",
        "{nhmf} run tiago --trajectory big.csv --no-figures --out b",
        lambda d, c, e: c == 2 and _one_line(e),
        "one line",
    ),
    Fault(
        "a CSV of binary bytes",
        "printf 't,x,y\\n\\000\\377\\376\\n' > bin.csv",
        "{nhmf} run tiago --trajectory bin.csv --no-figures --out b",
        lambda d, c, e: c == 2 and _one_line(e),
        "one line",
    ),
    Fault(
        "a corrupt mesh with --html",
        'head -c 600 /dev/urandom > bad.stl && {py} -c "import nhmf.robots as r, pathlib; '
        "t = r.bundled()['diffdrive'].read_text(); pathlib.Path('m.urdf').write_text(t.replace("
        "'<geometry><box size=\\\"0.45 0.32 0.12\\\"/></geometry>', "
        '\'<geometry><mesh filename=\\"bad.stl\\"/></geometry>\', 1))"',
        "{nhmf} run m.urdf --t-end 0.2 --no-figures --out m --html m/page.html",
        lambda d, c, e: c == 2 and _one_line(e) and not (d / "m").exists(),
        "one line before the run",
    ),
    Fault(
        'mass="1e308"',
        "{py} -c \"import nhmf.robots as r, pathlib, re; t = r.bundled()['diffdrive'].read_text(); "
        "pathlib.Path('h.urdf').write_text(re.sub(r'<mass value=\\\"[^\\\"]*\\\"', "
        '\'<mass value=\\"1e308\\"\', t))"',
        "{nhmf} run h.urdf --t-end 0.1 --no-figures --out h",
        lambda d, c, e: c == 2 and _one_line(e),
        "one line",
    ),
    Fault(
        "a 300-character --out",
        "",
        "{nhmf} paper --t-end 0.05 --no-figures --out " + "a" * 300,
        lambda d, c, e: c == 2 and _one_line(e),
        "one line",
    ),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE", help="also write the table as JSON")
    args = ap.parse_args()
    rows = []
    for f in FAULTS:
        with tempfile.TemporaryDirectory(prefix="nhmf-fault-") as tmp:
            d = Path(tmp)
            if f.setup:
                subprocess.run(_expand(f.setup), shell=True, cwd=d, check=True)
            if f.command == "(two_writers)":
                code, err = _two_writers(d)
            elif f.command == "(sigterm_in_figures)":
                code, err = _sigterm_in_figures(d)
            else:
                code, err = _run(_expand(f.command), d)
            held = bool(f.held(d, code, err))
        said = next((ln for ln in err.splitlines() if ln.strip()), "")
        rows.append({"fault": f.name, "expect": f.expect, "exit": code, "said": said,
                     "held": held, "command": f.command.replace("{nhmf}", "nhmf")})  # fmt: skip
        print(f"{'held' if held else 'FAILED':7} exit {code:3}  {f.name}: {said[:110]}", flush=True)
    print(f"{sum(r['held'] for r in rows)} of {len(rows)} held")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0 if all(r["held"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
