"""Output files: atomic writes with unique temporary names, strict JSON, path checks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nhmf import _files, errors


def _no_nan(text: str) -> object:
    def refuse(name: str) -> None:
        raise ValueError(f"bare {name} in JSON")

    return json.loads(text, parse_constant=refuse)


def test_atomic_write_replaces_and_leaves_no_temporary_file(tmp_path):
    p = tmp_path / "a.json"
    p.write_text("old")
    _files.atomic_write(p, "new")
    assert p.read_text() == "new"
    assert [x.name for x in tmp_path.iterdir()] == ["a.json"]


def test_a_full_disk_keeps_the_old_file_and_removes_the_temporary_one(tmp_path, full_disk):
    p = tmp_path / "fig.svg"
    p.write_text("good")
    with pytest.raises(OSError, match="No space"):
        _files.atomic_write(p, "x" * 10_000)
    assert p.read_text() == "good"
    assert [x.name for x in tmp_path.iterdir()] == ["fig.svg"]


def test_an_exception_inside_the_block_keeps_the_old_file(tmp_path):
    p = tmp_path / "fig.png"
    p.write_bytes(b"good")
    with pytest.raises(KeyboardInterrupt), _files.atomic_file(p) as fh:
        fh.write(b"half")
        raise KeyboardInterrupt
    assert p.read_bytes() == b"good"
    assert [x.name for x in tmp_path.iterdir()] == ["fig.png"]


def test_two_writers_of_one_file_do_not_share_a_temporary_file(tmp_path):
    p = tmp_path / "paper.json"
    with _files.atomic_file(p) as a, _files.atomic_file(p) as b:
        a.write(b"first")
        b.write(b"second")
    assert p.read_bytes() in (b"first", b"second")
    assert [x.name for x in tmp_path.iterdir()] == ["paper.json"]


def test_json_is_strict_nan_and_infinity_are_null():
    data = {
        "a": math.nan,
        "b": [math.inf, 1.5],
        "c": np.float64("nan"),
        "d": np.array([1.0, -np.inf]),
    }
    assert _no_nan(_files.dumps(data)) == {"a": None, "b": [None, 1.5], "c": None, "d": [1.0, None]}


@pytest.mark.parametrize("where", ["file", "under-a-file", "proc"])
def test_an_output_folder_that_cannot_hold_files_is_refused(tmp_path, where):
    afile = tmp_path / "f"
    afile.write_text("")
    path = {"file": afile, "under-a-file": afile / "sub", "proc": "/proc/nhmf-out"}[where]
    with pytest.raises(errors.OutputError, match="--out") as info:
        _files.prepare_dir(path, "--out")
    assert isinstance(info.value, OSError)


def test_prepare_file_refuses_a_folder_and_creates_the_parent(tmp_path):
    with pytest.raises(errors.OutputError, match="--html must be a file name"):
        _files.prepare_file(tmp_path, "--html")
    assert _files.prepare_file(tmp_path / "new" / "a.html", "--html").parent.is_dir()
