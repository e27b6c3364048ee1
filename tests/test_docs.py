"""Every code block of the README and of docs/*.md runs as written (at a short horizon).

The rules, which docs/development.md states for the writers of those pages:

- A fenced block's language says what it is: ``python`` blocks are executed, in order,
  in one namespace per page; ``sh`` blocks are run line by line, in order, in the same
  working directory (a fresh folder per page holding links to the repository's
  ``examples/``, ``experiments/`` and ``robots/``); ``text`` (printed output, a command
  line for another program) and ``toml``/``csv`` (file contents) are not run. Any other
  language, or none, fails the test: nothing that looks like code escapes it.
- ``.venv/bin/nhmf ARGS`` runs ``nhmf ARGS`` in this process, with the short-horizon
  override appended (the last value of an option wins): ``--t-end 0.2 --no-figures`` for
  ``paper``, ``run`` and ``sweep`` (not beside ``--config``, which allows neither:
  there ``--no-figures`` only), ``--samples 2 --workers 1`` for ``sweep``, ``--fps 2``
  with ``--html``, ``--no-packages`` for ``robots``.  It must exit 0.
- Set-up steps of an ``&&`` chain (``python3 -m venv``, ``pip install``) are not repeated
  (the test runs in the installed environment) and ``python -m pytest`` is the suite
  itself; a block left with nothing to run counts as set-up.
- A block preceded by ``<!-- test: skip: REASON -->`` is not run; REASON must be given.

A failing block names its file and line.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shlex
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUN = {"python", "sh"}
NOT_RUN = {"text", "toml", "csv"}
SKIP = re.compile(r"<!--\s*test:\s*skip:\s*(?P<reason>[^-].*?)\s*-->")
SETUP = re.compile(r"^(python3? -m venv\b|\S*pip install\b)")
OVERRIDE_LOOP = ["--t-end", "0.2", "--no-figures"]


@dataclass(frozen=True)
class Block:
    path: Path
    line: int  # of the opening fence, 1-based
    lang: str
    text: str
    skip: str | None  # the reason given, or None

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown page (MyST directives such as ``{toctree}`` are
    not code and are left out)."""
    out: list[Block] = []
    lines = path.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^(```+)\s*(\S*)", lines[i])
        if not m:
            i += 1
            continue
        fence, lang = m.group(1), m.group(2)
        end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith(fence)), len(lines))
        if not lang.startswith("{"):
            before = next((lines[k] for k in range(i - 1, -1, -1) if lines[k].strip()), "")
            s = SKIP.search(before)
            out.append(Block(path, i + 1, lang, "\n".join(lines[i + 1 : end]), s and s["reason"]))
        i = end + 1
    return out


def short(argv: list[str]) -> list[str]:
    """``argv`` (after ``nhmf``) with the short-horizon override of the module docstring."""
    command = argv[0] if argv else ""
    extra: list[str] = []
    if command in ("paper", "run", "sweep"):
        extra += ["--no-figures"] if "--config" in argv else OVERRIDE_LOOP
        if command == "sweep" and "--config" not in argv:
            extra += ["--samples", "2", "--workers", "1"]
        if "--html" in argv:
            extra += ["--fps", "2"]
    elif command == "robots":
        extra += ["--no-packages"]
    return argv + extra


def steps(block: Block) -> list[tuple[int, list[str]]]:
    """(line, argv after ``nhmf``) of each command a ``sh`` block runs."""
    out = []
    for k, raw in enumerate(block.text.splitlines()):
        words = shlex.split(raw, comments=True)
        if not words:
            continue
        chain: list[list[str]] = [[]]
        for w in words:
            if w == "&&":
                chain.append([])
            else:
                chain[-1].append(w)
        for part in chain:
            text = " ".join(part)
            if SETUP.match(text) or re.search(r"\bpython3? -m pytest\b", text):
                continue
            exe = Path(part[0]).name
            assert exe == "nhmf", (
                f"{block.where}+{k + 1}: only nhmf commands run here, got {text!r}: "
                "mark the block <!-- test: skip: REASON --> or make it an nhmf command"
            )
            out.append((block.line + 1 + k, part[1:]))
    return out


def run_nhmf(argv: list[str], where: str) -> str:
    from nhmf.cli import main

    out, err = io.StringIO(), io.StringIO()
    with (
        warnings.catch_warnings(),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        warnings.simplefilter("ignore")
        try:
            code = main(short(argv))
        except SystemExit as exc:  # argparse refusing the command line
            code = int(exc.code or 0)
    assert code == 0, (
        f"{where}: `nhmf {' '.join(argv)}` (run as `nhmf {' '.join(short(argv))}`) exited "
        f"{code}:\n{err.getvalue()[-1500:]}"
    )
    return out.getvalue()


@pytest.fixture
def page_dir(tmp_path, monkeypatch):
    for name in ("examples", "experiments", "robots"):
        (tmp_path / name).symlink_to(ROOT / name)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    return tmp_path


def test_every_block_says_what_it_is_and_every_skip_says_why():
    for page in PAGES:
        for b in blocks(page):
            assert b.lang in RUN | NOT_RUN, (
                f"{b.where}: a fenced block of language {b.lang or '(none)'!r}: give it one "
                f"of {sorted(RUN | NOT_RUN)} (``text`` for output)"
            )
            if b.skip is not None:
                assert len(b.skip) > 10, f"{b.where}: a skipped block needs its reason"


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_code_blocks_of_a_page_run(page, page_dir):
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for b in blocks(page):
        if b.skip is not None or b.lang not in RUN:
            continue
        if b.lang == "sh":
            for line, argv in steps(b):
                run_nhmf(argv, f"{b.path.relative_to(ROOT)}:{line}")
            continue
        code = compile(b.text, b.where, "exec")
        try:
            with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
                warnings.simplefilter("ignore")
                exec(code, namespace)
        except Exception as exc:
            raise AssertionError(f"{b.where}: the python block failed: {exc!r}") from exc


@pytest.mark.slow
def test_each_help_example_runs_as_printed_after_the_quick_start(page_dir):
    """The ``example:`` lines of every ``nhmf CMD --help`` run (at the short horizon)
    in a folder where the README's quick start has just written ``results/paper``."""
    from nhmf.cli import build_parser

    run_nhmf(["paper"], "README.md quick start")
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    examples = []
    for name, p in sub.choices.items():
        for ln in (p.epilog or "").splitlines():
            if ln.strip().startswith("nhmf "):
                examples.append((name, shlex.split(ln.strip())[1:]))
    assert {n for n, _ in examples} >= {"paper", "run", "info", "robots"}
    for name, argv in examples:
        run_nhmf(argv, f"nhmf {name} --help")


def test_the_override_shortens_and_keeps_the_command():
    assert short(["sweep", "tiago", "--samples", "20"]) == [
        "sweep", "tiago", "--samples", "20", *OVERRIDE_LOOP, "--samples", "2", "--workers", "1"
    ]  # fmt: skip
    assert short(["run", "--config", "c.toml"]) == ["run", "--config", "c.toml", "--no-figures"]
    b = Block(ROOT / "README.md", 1, "sh", "python3 -m venv .venv && .venv/bin/pip install "
              "-e '.[test]' && .venv/bin/python -m pytest\n.venv/bin/nhmf paper  # note", None)  # fmt: skip
    assert steps(b) == [(3, ["paper"])]
    bad = Block(ROOT / "README.md", 1, "sh", "rm -rf results", None)
    with pytest.raises(AssertionError, match=r"README.md:1\+1: only nhmf commands"):
        steps(bad)
    assert os.sep not in short(["robots"])[-1]
