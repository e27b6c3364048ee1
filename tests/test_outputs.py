"""An output folder written as one transaction (:mod:`nhmf.outputs`)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from nhmf import errors
from nhmf.cli import main
from nhmf.outputs import LOCK, MANIFEST, OutputBusyError, OutputFolder

PAPER = ["paper", "--t-end", "0.05", "--no-figures"]


def test_a_run_records_what_it_wrote_and_nothing_else(tmp_path):
    out = tmp_path / "o"
    assert main([*PAPER, "--out", str(out)]) == 0
    doc = json.loads((out / MANIFEST).read_text())
    assert sorted(doc["files"]) == ["paper.json", "paper.npz"]
    entry = doc["files"]["paper.npz"]
    assert entry["bytes"] == (out / "paper.npz").stat().st_size and len(entry["sha256"]) == 64
    assert not (out / LOCK).exists()  # the lock goes with the command


def test_the_users_own_files_are_never_removed(tmp_path, capsys):
    """`nhmf paper --no-figures --out DIR` into a folder of the user's own figures (no
    manifest): they stay, with and without --force."""
    (tmp_path / "inputs.png").write_bytes(b"mine")
    (tmp_path / "lyapunov.svg").write_bytes(b"mine too")
    assert main([*PAPER, "--out", str(tmp_path)]) == 0
    assert main([*PAPER, "--force", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "inputs.png").read_bytes() == b"mine"
    assert (tmp_path / "lyapunov.svg").read_bytes() == b"mine too"
    assert "removed" not in capsys.readouterr().out


def test_a_file_nhmf_did_not_write_is_not_replaced_even_with_force(tmp_path, capsys):
    assert main([*PAPER, "--out", str(tmp_path)]) == 0  # a manifest now lists nhmf's files
    (tmp_path / "inputs.png").write_bytes(b"mine")
    capsys.readouterr()
    argv = ["paper", "--t-end", "0.05", "--force", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "files nhmf did not write (inputs.png)" in err and err.count("\n") == 1
    assert (tmp_path / "inputs.png").read_bytes() == b"mine"


@pytest.mark.parametrize("own", ["paper.json", "paper.npz", MANIFEST])
def test_html_over_the_runs_own_files_is_refused(tmp_path, capsys, own):
    assert main([*PAPER, "--out", str(tmp_path), "--html", str(tmp_path / own)]) == 2
    err = capsys.readouterr().err
    assert "--html names one of the run's own files" in err and err.count("\n") == 1
    assert not (tmp_path / "paper.npz").exists()


def test_a_second_writer_is_refused_at_once_naming_the_first(tmp_path, capsys):
    with OutputFolder(tmp_path, "--out"):
        assert main([*PAPER, "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert f"another nhmf command is writing --out now (pid {os.getpid()}" in err
        assert err.count("\n") == 1
    assert not (tmp_path / "paper.npz").exists()
    assert main([*PAPER, "--out", str(tmp_path)]) == 0  # released: the next one may


def test_the_lock_is_exclusive_between_processes(tmp_path):
    code = (
        "import sys, time; from nhmf.outputs import OutputFolder\n"
        f"with OutputFolder({str(tmp_path)!r}):\n"
        "    print('held', flush=True); sys.stdin.readline()\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(OutputBusyError, match=rf"pid {holder.pid}"):
            OutputFolder(tmp_path).__enter__()
    finally:
        holder.communicate("\n", timeout=30)
    with OutputFolder(tmp_path):
        pass


def test_results_are_on_disk_before_anything_is_printed(tmp_path):
    """`nhmf paper | head -1`: the reader leaves at once; the results are there anyway."""
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "nhmf.cli", *PAPER, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # the reader is gone before the command prints a line
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 141, err
    assert b"Traceback" not in err
    assert (out / "paper.npz").is_file() and (out / MANIFEST).is_file()


def test_a_refused_command_leaves_no_folder_and_no_lock(tmp_path, capsys):
    out = tmp_path / "new"
    # refused after --out was taken: the trolley's chart cannot hold the lane change
    argv = ["run", "trolley", "--trajectory", "lane-change", "--no-figures", "--out", str(out)]
    assert main(argv) == 2
    assert not out.exists()
    assert "Traceback" not in capsys.readouterr().err


def test_an_unreadable_manifest_is_refused_in_one_line(tmp_path):
    (tmp_path / MANIFEST).write_text("{not json")
    with pytest.raises(errors.OutputError, match="not a manifest nhmf can read") as info:
        OutputFolder(tmp_path).__enter__()
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_end_a_command_as_ctrl_c_does(tmp_path, sig):
    import signal
    import time

    out = tmp_path / "o"
    argv = [sys.executable, "-m", "nhmf.cli", "run", "trolley", "--t-end", "600"]
    proc = subprocess.Popen(
        [*argv, "--no-figures", "--out", str(out)], stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while not (out / LOCK).exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.5)  # into the simulation
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + getattr(signal, sig), err
    assert err.strip().splitlines() == [f"nhmf: stopped by {sig}"]
    assert not out.exists()  # nothing written: the new folder and its lock are gone


def test_an_out_name_too_long_for_the_file_system_is_one_line(tmp_path, capsys):
    out = tmp_path / ("a" * 300)
    assert main([*PAPER, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--out cannot be created or written (File name too long)" in err
    assert err.count("\n") == 1 and len(err) < 300


def test_an_os_error_while_writing_is_one_line(tmp_path, capsys, monkeypatch):
    """A full disk (ENOSPC) while the results are written: one line, no traceback."""
    import errno

    from nhmf import results

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "paper.npz"))

    monkeypatch.setattr(results.Results, "write", full)
    assert main([*PAPER, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhmf: error: No space left on device (") and err.count("\n") == 1


def test_a_command_stopped_while_drawing_records_the_files_it_finished(tmp_path, monkeypatch):
    """Ctrl-C (or SIGTERM) after the results and one figure were written: those files
    are nhmf's in the manifest, marked incomplete, and the next run with --force
    replaces them all (the half-drawn run leaves nothing of its own behind)."""
    from nhmf import plots
    from nhmf._files import atomic_write

    def stopped(results, out, **_kw):
        atomic_write(out / "fig3_errors.png", b"png")
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "write_figures", stopped)
    out = tmp_path / "o"
    argv = ["paper", "--t-end", "0.05", "--out", str(out)]
    assert main(argv) == 130
    doc = json.loads((out / MANIFEST).read_text())
    assert doc["complete"] is False
    assert sorted(doc["files"]) == ["fig3_errors.png", "paper.json", "paper.npz"]
    assert not (out / LOCK).exists()
    assert main(argv) == 2  # a run is there: refused without --force, as after a whole run
    assert main([*PAPER, "--out", str(out), "--force"]) == 0
    doc = json.loads((out / MANIFEST).read_text())
    assert "complete" not in doc and sorted(doc["files"]) == ["paper.json", "paper.npz"]
    assert not (out / "fig3_errors.png").exists()
