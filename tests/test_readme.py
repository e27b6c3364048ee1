"""The README's two set-up commands, and CI running the test command verbatim."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [b.strip() for b in re.findall(r"```sh\n(.*?)```", quick, flags=re.S)]


def test_readme_has_exactly_two_setup_commands():
    main_job, tests = _commands()
    assert "nhmf paper" in main_job and "pip install" in main_job
    assert "pytest" in tests and "'.[test]'" in tests


def test_ci_runs_the_readme_test_command_verbatim():
    _, tests = _commands()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci


def test_readme_figure_exists():
    assert (ROOT / "docs" / "fig3_errors.png").is_file()


def test_readme_links_stay_in_the_repository():
    text = (ROOT / "README.md").read_text()
    assert "../shared" not in text
    for target in re.findall(r"\]\(([^)#:]+)\)", text):  # relative links
        assert (ROOT / target).exists(), target


def test_nothing_cites_the_authors_private_notes():
    """Users have the repository, not the authors' private notes folder: docstrings,
    benchmarks, tests and pages cite docs/ instead."""
    private = "shared/" + "notes"  # not spelled out, so that this file does not cite it
    for folder in ("src", "benchmarks", "tests", "docs"):
        for f in (ROOT / folder).rglob("*"):
            if f.suffix in {".py", ".md", ".c", ".h", ".toml"} and f.is_file():
                assert private not in f.read_text(encoding="utf-8"), f
    assert private not in (ROOT / "README.md").read_text()


def test_readme_is_a_newcomers_page():
    """What it is, the two commands, a tour, and the docs' pages: the rest is in docs/."""
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) < 200
    for page in re.findall(r"\]\((docs/[a-z-]+\.md)\)", text):
        assert (ROOT / page).is_file(), page
    listed = set(re.findall(r"\]\(docs/([a-z-]+)\.md\)", text))
    pages = {p.stem for p in (ROOT / "docs").glob("*.md")} - {"index", "api"}
    assert pages <= listed, f"pages the README does not list: {sorted(pages - listed)}"
