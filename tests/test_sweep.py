"""Robustness sweeps: the Sec. IV claim, local processes vs Dask, bad input."""

from __future__ import annotations

import csv
import io
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from nhmf import cli, config, errors, paper, sweep


def _comparable(rows):
    """The CSV of ``rows`` without the wall time (the only field that may differ)."""
    return sweep.to_csv([{**r, "wall_time": 0.0} for r in rows])


def test_sec4_robustness_200_inertia_sets_all_converge(tmp_path):
    """Sec. IV: one ρ = 1 for every (m, I_o) in the box it covers; all 200 runs converge.
    5 s suffice: every run has settled by 2.6 s and ends at the step's floor (1.1e-3)."""
    spec = sweep.SweepSpec(samples=200, seed=2003, controllers=("robust",), t_end=5.0, dt=2e-3)
    prob = sweep.build_problem(spec)
    assert prob.rho == 1.0 and prob.rho_bound <= 1.0
    P = paper.paper_basis(prob.model)
    for beta, drawn in sweep.samples(spec):
        assert np.linalg.norm(P.T @ beta) <= 1.0  # inside the box rho = 1 covers
        assert 0.05 <= drawn["base_link.mass"] <= 0.7
    rows = sweep.run_sweep(spec, workers=2)
    assert len(rows) == 200
    bad = [r for r in rows if not r["converged"]]
    assert not bad, bad[:3]
    assert max(r["final_error"] for r in rows) <= 2e-3
    assert max(r["settling_time"] for r in rows) <= 3.0
    written = sweep.write_outputs(spec, rows, tmp_path)
    names = {p.name for p in written}
    assert {"sweep.csv", "sweep.json", "summary.md", "sweep_error.png"} <= names
    assert "sweep_error.svg" not in names  # PNG by default, SVG on request (every command)
    table = list(csv.DictReader(io.StringIO((tmp_path / "sweep.csv").read_text())))
    assert len(table) == 200 and all(r["converged"] == "True" for r in table)
    assert "| robust | 200/200 |" in (tmp_path / "summary.md").read_text()


def test_local_processes_and_dask_give_identical_rows():
    distributed = pytest.importorskip("distributed")
    spec = sweep.SweepSpec(
        samples=3, seed=7, controllers=("robust", "kinematic-pd"), t_end=1.0, dt=2e-3
    )
    local = sweep.run_sweep(spec, workers=2)
    inproc = sweep.run_sweep(spec, workers=1)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        seen = []
        dask_rows = sweep.run_sweep(
            spec, scheduler=cluster.scheduler_address, progress=lambda d, n: seen.append((d, n))
        )
    assert seen[-1] == (6, 6)
    assert _comparable(local) == _comparable(dask_rows) == _comparable(inproc)
    assert [(r["sample"], r["controller"]) for r in local] == [
        (i, k) for i in range(3) for k in ("robust", "kinematic-pd")
    ]


def test_same_seed_same_samples_other_seed_other_samples():
    a = sweep.samples(sweep.SweepSpec(samples=5, seed=1))
    b = sweep.samples(sweep.SweepSpec(samples=5, seed=1))
    c = sweep.samples(sweep.SweepSpec(samples=5, seed=2))
    np.testing.assert_array_equal(np.array([x[0] for x in a]), np.array([x[0] for x in b]))
    assert not np.allclose(np.array([x[0] for x in a]), np.array([x[0] for x in c]))


def test_unreachable_scheduler_is_a_clear_error_and_writes_nothing(tmp_path, capsys):
    pytest.importorskip("distributed")
    spec = sweep.SweepSpec(samples=1, t_end=0.1)
    with pytest.raises(errors.SchedulerError, match=r"tcp://127\.0\.0\.1:9.*dask scheduler"):
        sweep.run_sweep(spec, scheduler="tcp://127.0.0.1:9", connect_timeout=1.0)
    out = tmp_path / "never"
    code = cli.main(["sweep", "paper", "--scheduler", "tcp://127.0.0.1:9", "--out", str(out)])
    assert code == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert not out.exists()


def test_cli_sweep_writes_the_table_and_figures(tmp_path, capsys):
    out = tmp_path / "sw"
    code = cli.main(
        ["sweep", "paper", "--samples", "2", "--workers", "1", "--t-end", "0.5", "--out", str(out)]
    )
    assert code == 0
    text = capsys.readouterr().out
    for kind in sweep.ALL_CONTROLLERS:
        assert f"| {kind} |" in text
    rows = list(csv.DictReader(io.StringIO((out / "sweep.csv").read_text())))
    assert len(rows) == 2 * len(sweep.ALL_CONTROLLERS)
    assert {"base_link.mass", "base_link.inertia.Izz", "chattering", "converged"} <= set(rows[0])
    assert (out / "sweep_error.png").stat().st_size > 0
    import json

    info = json.loads(
        (out / "sweep.json").read_text(), parse_constant=lambda c: pytest.fail(f"bare {c}")
    )
    robust = next(r for r in info["summary"] if r["controller"] == "robust")
    assert robust["beta_hat_error_median"] is None  # NaN (no estimate) as null
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [
            "sweep.csv",
            "sweep.json",
            "summary.md",
            "sweep_error.png",
            "nhmf-manifest.json",
            "config.toml",
        ]
    )  # no temporary or partial file left; PNG only without --svg


def test_cli_sweep_svg_on_request_and_not_with_no_figures(tmp_path, capsys):
    base = ["sweep", "paper", "--samples", "1", "--workers", "1", "--t-end", "0.2"]
    assert cli.main([*base, "--svg", "--out", str(tmp_path / "a")]) == 0
    assert {"sweep_error.png", "sweep_error.svg"} <= {p.name for p in (tmp_path / "a").iterdir()}
    assert cli.main([*base, "--svg", "--no-figures", "--out", str(tmp_path / "b")]) == 2
    assert "--svg writes the figure as SVG too: drop --no-figures" in capsys.readouterr().err


def test_urdf_base_sweep_bounds_rho_from_the_ranges():
    spec = sweep.SweepSpec(
        system="diffdrive", samples=1, controllers=("robust", "adaptive"), t_end=1.0
    )
    prob = sweep.build_problem(spec)
    assert prob.rho == pytest.approx(prob.rho_bound)
    lo, hi = prob.ranges.box()
    for beta, _ in sweep.samples(sweep.SweepSpec(system="diffdrive", samples=20)):
        assert np.all(beta >= lo - 1e-12) and np.all(beta <= hi + 1e-12)
        assert np.linalg.norm(beta - prob.model.beta) <= prob.rho + 1e-12
    rows = sweep.run_sweep(spec, workers=1)
    assert [r["controller"] for r in rows] == ["robust", "adaptive"]
    assert np.isnan(rows[0]["beta_hat_error"]) and np.isfinite(rows[1]["beta_hat_error"])


def test_a_rho_that_does_not_bound_the_ranges_warns_with_the_bound():
    with pytest.warns(errors.RhoBoundWarning, match=r"guaranteed bound is 0\.98994") as rec:
        sweep.build_problem(sweep.SweepSpec(rho=0.5))
    (w,) = [w for w in rec if issubclass(w.category, errors.RhoBoundWarning)]
    assert w.message.rho == 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("error", errors.RhoBoundWarning)
        sweep.build_problem(sweep.SweepSpec(rho=1.0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"samples": 0}, "samples must be an integer >= 1"),
        ({"seed": -1}, "seed"),
        (
            {"controllers": ("robust", "pid")},
            "unknown controller .pid. .did you mean pd.*robust, adaptive",
        ),
        ({"controllers": ()}, "must not be empty"),
        ({"controllers": ("robust", "robust")}, "repeat"),
        ({"gamma": -1.0}, "gamma must be > 0"),
        ({"system": "diffdrive", "scale": (1.3, 0.7)}, "lower 1.3 > upper 0.7"),
        ({"system": "diffdrive", "scale": (1.0,)}, "scale must be a"),
        ({"scale": (0.5, 1.5)}, "scale applies to URDF bases"),
        ({"trajectory": "lane-change"}, "circle, exciting"),
        ({"integrator": "euler"}, "integrator must be one of"),
    ],
)
def test_bad_sweep_settings(kwargs, match):
    with pytest.raises(errors.SettingError, match=match):
        sweep.SweepSpec(**kwargs)


def test_bad_run_options():
    spec = sweep.SweepSpec(samples=1, t_end=0.1)
    with pytest.raises(errors.SettingError, match="not both"):
        sweep.run_sweep(spec, workers=2, scheduler="tcp://127.0.0.1:9")
    for bad in (0, 2.0, float("nan"), True):
        with pytest.raises(errors.SettingError, match="workers must be an integer >= 1"):
            sweep.run_sweep(spec, workers=bad)
    with pytest.raises(errors.SettingError, match="cannot sweep 'no-such-robot'"):
        sweep.build_problem(sweep.SweepSpec(system="no-such-robot"))


def test_an_interrupted_sweep_keeps_the_finished_runs(tmp_path, monkeypatch, capsys):
    spec = sweep.SweepSpec(samples=2, t_end=0.2, dt=2e-3)

    def stop_after_three(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(errors.SweepInterrupted, match="after 3 of 8 runs") as info:
        sweep.run_sweep(spec, workers=1, progress=stop_after_three)
    assert len(info.value.rows) == 3 and "base_link.mass" in info.value.rows[0]
    monkeypatch.setattr(sweep, "progress_bar", lambda: stop_after_three)
    out = tmp_path / "sw"
    argv = [
        "sweep",
        "paper",
        "--samples",
        "2",
        "--workers",
        "1",
        "--t-end",
        "0.2",
        "--out",
        str(out),
    ]
    assert cli.main(argv) == 130
    err = capsys.readouterr().err
    assert "the 3 finished runs are in" in err and f"--resume {out}" in err
    assert len((out / "sweep.partial.csv").read_text().splitlines()) == 1 + 3
    assert not (out / "sweep.csv").exists()


def test_a_run_that_fails_numerically_is_a_failed_row_not_an_aborted_sweep():
    """dt = 50 ms makes the Sec. IV loop blow up (non-finite inputs, overflow)."""
    spec = sweep.SweepSpec(samples=1, controllers=("robust", "kinematic-pd"), t_end=2.0, dt=0.05)
    rows = sweep.run_sweep(spec, workers=1)
    assert len(rows) == 2
    failed = [r for r in rows if not r["converged"]]
    assert failed and all(r["error"] for r in failed)
    assert "error" in sweep.to_csv(rows).splitlines()[0]


def test_controllers_as_one_string_and_the_cli_list_matches():
    assert sweep.SweepSpec(controllers="robust,adaptive").controllers == ("robust", "adaptive")
    assert cli.CONTROLLERS == sweep.ALL_CONTROLLERS


def test_adaptive_start_and_box_respect_the_ranges():
    """β̂(0) = β₀ is projected into the β box when the nominal lies outside the ranges."""
    spec = sweep.SweepSpec(system="diffdrive", samples=1, scale=(1.1, 1.3), t_end=1.0)
    prob = sweep.build_problem(spec)
    ctrl = sweep.make_controller(prob, "adaptive")
    lo, hi = prob.ranges.box()
    start = ctrl.initial_beta_hat()
    assert np.all(start >= lo - 1e-12) and np.all(start <= hi + 1e-12)
    assert not np.allclose(start, prob.model.beta)  # the nominal (scale 1) is outside


def test_the_estimate_error_is_relative_in_base_parameters():
    from types import SimpleNamespace

    prob = sweep.build_problem(sweep.SweepSpec())
    beta = prob.model.beta.copy()
    beta[[0, 9]] = [0.6, 0.2]
    exact = SimpleNamespace(beta_hat=np.array([[0.6, 0.2]]))  # β̂ = the plant's [m, I_o]
    assert sweep._estimate_error(prob, exact, beta) == pytest.approx(0.0, abs=1e-12)
    off = SimpleNamespace(beta_hat=np.array([[0.6 * 1.1, 0.2]]))
    assert sweep._estimate_error(prob, off, beta) == pytest.approx(
        0.06 / np.hypot(0.6, 0.2), rel=1e-9
    )


def test_spec_takes_the_urdf_base_options():
    from nhmf.sweep import SweepSpec

    s = SweepSpec(
        system="diffdrive", wheels=["wheel_left_joint", "wheel_right_joint"], track_scale=1.2
    )
    assert s.wheels == ("wheel_left_joint", "wheel_right_joint") and s.track_scale == 1.2
    with pytest.raises(errors.SettingError, match="wheels must be two joint names"):
        SweepSpec(system="diffdrive", wheels="left,right")
    with pytest.raises(errors.SettingError, match="track_scale"):
        SweepSpec(system="diffdrive", track_scale=0.0)


# ------------------------------------------------------------ nothing lost, nothing leaked
#: a sweep of 24 runs of ~0.2 s each: long enough to be stopped half way
SLOW = ["paper", "--samples", "6", "--t-end", "5", "--no-figures"]


#: half of SLOW (12 runs), for the test that runs a sweep three times over
RESUMED = ["paper", "--samples", "3", "--t-end", "5", "--no-figures"]


def _start(out, *extra, sweep_args=SLOW):
    """``nhmf sweep`` in its own process group (as a terminal runs it)."""
    import subprocess
    import sys

    argv = [sys.executable, "-m", "nhmf.cli", "sweep", *sweep_args, "--out", str(out), *extra]
    return subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )


def _rows(out):
    path = out / "sweep.partial.csv"
    return len(path.read_text().splitlines()) - 1 if path.exists() else -1


def _wait_for_rows(proc, out, n=2, timeout=120.0):
    import time

    deadline = time.monotonic() + timeout
    while _rows(out) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no rows"
        time.sleep(0.02)


def _workers(proc):
    psutil = pytest.importorskip("psutil")
    return psutil.Process(proc.pid).children(recursive=True)


def _all_gone(procs):
    psutil = pytest.importorskip("psutil")
    _, alive = psutil.wait_procs(procs, timeout=30)
    return not alive


@pytest.mark.parametrize(
    ("how", "code", "reason"), [("ctrl-c", 130, "Ctrl-C"), ("sigterm", 143, "SIGTERM")]
)
def test_signals_stop_the_sweep_keep_its_rows_and_end_its_workers(tmp_path, how, code, reason):
    """Ctrl-C (to the terminal's process group), SIGTERM (to the parent only): the process
    exits (the timeout only detects a hang), queued runs are cancelled, no worker outlives
    it, and every finished row is in the partial CSV."""
    import os
    import signal

    out = tmp_path / "sw"
    proc = _start(out, "--workers", "2")
    _wait_for_rows(proc, out)
    workers = _workers(proc)
    assert len(workers) >= 2
    if how == "sigterm":
        os.kill(proc.pid, signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err
    assert _all_gone(workers)
    kept = _rows(out)
    assert 2 <= kept < 24  # the queued runs did not run
    assert f"stopped after {kept} of 24 runs: {reason}" in err
    assert f"the {kept} finished runs are in" in err and "--resume" in err


def _stderr_until(proc, text, timeout=60.0):
    """Read ``proc``'s stderr (in a thread) until ``text`` has appeared; returns the
    thread and the list of chunks read so far (the thread keeps reading to EOF)."""
    import threading
    import time

    chunks: list[str] = []

    def pump() -> None:
        for line in iter(proc.stderr.readline, ""):
            chunks.append(line)

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    deadline = time.monotonic() + timeout
    while text not in "".join(chunks):
        assert reader.is_alive() or text in "".join(chunks), "".join(chunks)
        assert time.monotonic() < deadline, "".join(chunks)
        time.sleep(0.01)
    return reader, chunks


def test_a_second_ctrl_c_after_the_report_ends_the_process_without_a_traceback(tmp_path):
    """The second Ctrl-C sent at a known point, not after a guessed sleep: once the sweep
    has reported its stop (its rows are on disk), whatever the process is doing then (the
    interpreter's shutdown included) ends at once: status 130, or death by SIGINT in the
    last part of the shutdown where Python has put the default handlers back; never a
    traceback.  (A second signal *while* stopping is the unit test below.)"""
    import os
    import signal

    out = tmp_path / "sw"
    proc = _start(out, "--workers", "2")
    _wait_for_rows(proc, out)
    workers = _workers(proc)
    os.killpg(proc.pid, signal.SIGINT)
    reader, chunks = _stderr_until(proc, "finished runs are in")
    try:
        os.killpg(proc.pid, signal.SIGINT)
    except ProcessLookupError:  # the whole group had already exited
        pass
    proc.wait(timeout=60)
    reader.join(timeout=60)
    err = "".join(chunks)
    assert proc.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert _all_gone(workers)
    kept = _rows(out)
    assert 2 <= kept < 24 and f"stopped after {kept} of 24 runs: Ctrl-C" in err


@pytest.mark.parametrize(
    ("first", "second", "code"),
    [
        ("SIGINT", "SIGINT", 130),
        ("SIGINT", "SIGTERM", 143),
        ("SIGTERM", "SIGINT", 130),
        (None, "SIGINT", 130),
    ],
)
def test_a_second_signal_while_stopping_exits_at_once(monkeypatch, first, second, code):
    """The sweep's handlers, called as the interpreter calls them: the first signal raises
    (KeyboardInterrupt, or _Stopped for SIGTERM), any later one, or any one after
    :meth:`stopping` (``first`` None), exits at once with 128 + its number, and the
    caller's handlers come back.  Deterministic: no process, no timing."""
    import signal

    exits: list[int] = []

    class Exited(BaseException):
        pass

    def fake_exit(status: int) -> None:
        exits.append(status)
        raise Exited

    writes: list[bytes] = []
    monkeypatch.setattr(sweep.os, "_exit", fake_exit)
    monkeypatch.setattr(sweep.os, "write", lambda fd, data: writes.append(data) or len(data))
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    sig = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM}
    handlers = sweep._Signals()
    try:
        assert signal.getsignal(signal.SIGINT) == handlers._handle
        assert signal.getsignal(signal.SIGTERM) == handlers._handle
        if first is None:
            handlers.stopping()
        else:
            want = sweep._Stopped if first == "SIGTERM" else KeyboardInterrupt
            with pytest.raises(want) as info:
                signal.getsignal(sig[first])(sig[first], None)
            assert (type(info.value) is sweep._Stopped) == (first == "SIGTERM")
            assert exits == []
        with pytest.raises(Exited):
            signal.getsignal(sig[second])(sig[second], None)
        assert exits == [code]
        assert writes == [b"\nnhmf: stopped at once; the finished runs are kept\n"]
    finally:
        handlers.restore()
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_workers_die_with_their_parent(tmp_path):
    """SIGKILL cannot be handled: the workers notice their parent is gone and exit."""
    import os
    import signal

    out = tmp_path / "sw"
    proc = _start(out, "--workers", "2")
    _wait_for_rows(proc, out)
    workers = _workers(proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert _all_gone(workers)


def test_a_resumed_sweep_runs_the_missing_cells_and_equals_an_uninterrupted_one(tmp_path, capsys):
    import os
    import signal

    out = tmp_path / "sw"
    proc = _start(out, "--workers", "2", sweep_args=RESUMED)
    _wait_for_rows(proc, out)
    os.killpg(proc.pid, signal.SIGINT)
    proc.communicate(timeout=60)
    kept = _rows(out)
    assert 2 <= kept < 12  # stopped half way: there is something left to resume
    before = (out / "sweep.partial.csv").read_text()
    # rerun without --resume: refused, nothing truncated
    assert cli.main(["sweep", *RESUMED, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "already holds results (sweep.partial.csv" in err
    assert f"--resume {out}" in err and "--force" in err
    assert (out / "sweep.partial.csv").read_text() == before
    # other settings: refused in command-line words
    assert cli.main(["sweep", *RESUMED, "--seed", "1", "--resume", str(out)]) == 2
    assert "--seed 0 there, 1 here" in capsys.readouterr().err
    # resume: only the missing cells run
    ran = []
    real = sweep.run_one
    sweep.run_one = lambda *a, **kw: ran.append(a[1:3]) or real(*a, **kw)
    try:
        assert cli.main(["sweep", *RESUMED, "--workers", "1", "--resume", str(out)]) == 0
    finally:
        sweep.run_one = real
    assert len(ran) == 12 - kept
    assert not (out / "sweep.partial.csv").exists() and not (out / "sweep.partial.json").exists()
    ref = tmp_path / "ref"
    assert cli.main(["sweep", *RESUMED, "--workers", "2", "--out", str(ref)]) == 0

    def table(folder):
        rows = list(csv.DictReader(io.StringIO((folder / "sweep.csv").read_text())))
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]

    assert table(out) == table(ref) and len(table(ref)) == 12
    # --force starts again
    again = ["sweep", "paper", "--samples", "1", "--t-end", "0.2", "--no-figures"]
    assert cli.main([*again, "--workers", "1", "--out", str(out), "--force"]) == 0
    assert len(table(out)) == 4


def test_a_torn_last_row_is_dropped_on_resume(tmp_path):
    spec = sweep.SweepSpec(samples=2, t_end=0.2, controllers=("robust", "kinematic-pd"))
    partial = tmp_path / "sweep.partial.csv"

    def stop_after_three(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(errors.SweepInterrupted):
        sweep.run_sweep(spec, workers=1, progress=stop_after_three, partial=partial)
    text = partial.read_text()
    partial.write_text(text[: len(text) - 20])  # killed while writing the third row
    rows = sweep.finished_rows(spec, tmp_path)
    assert [(r["sample"], r["controller"]) for r in rows] == [(0, "robust"), (0, "kinematic-pd")]
    assert isinstance(rows[0]["converged"], bool) and isinstance(rows[0]["sample"], int)
    with pytest.raises(errors.ResumeMismatchError, match="samples = 2 there, 3 here"):
        sweep.finished_rows(replace(spec, samples=3), tmp_path)
    with pytest.raises(errors.SettingError, match="holds no sweep"):
        sweep.finished_rows(spec, tmp_path / "empty")


def test_samples_are_drawn_lazily(monkeypatch):
    from nhmf.uncertainty import ParameterRanges

    draws = []
    real = ParameterRanges.sample
    monkeypatch.setattr(
        ParameterRanges, "sample", lambda self, rng: draws.append(1) or real(self, rng)
    )
    spec = sweep.SweepSpec(samples=100_000, t_end=0.1, controllers=("robust",))

    def stop(done, total):
        raise KeyboardInterrupt

    with pytest.raises(errors.SweepInterrupted, match="after 1 of 100000 runs"):
        sweep.run_sweep(spec, workers=1, progress=stop)
    assert len(draws) <= 3


def test_a_run_beyond_the_memory_budget_is_refused_before_the_sweep():
    with pytest.raises(errors.MemoryBudgetError):
        sweep.run_sweep(sweep.SweepSpec(samples=1, t_end=1e9), workers=1)


def _serve(kind):
    """A service on 127.0.0.1 that is not Dask: a web server, a silent one, or garbage
    (eight 0xff bytes: a frame length of exabytes)."""
    import http.server
    import socket
    import threading

    if kind == "http":
        srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
        threading.Thread(target=srv.serve_forever, daemon=True).start()
        return srv.server_address[1], srv.shutdown
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    held = []

    def loop():
        while True:
            try:
                conn, _ = sock.accept()
            except OSError:
                return
            held.append(conn)
            if kind == "garbage":
                conn.sendall(b"\xff" * 64)

    threading.Thread(target=loop, daemon=True).start()
    return sock.getsockname()[1], sock.close


@pytest.mark.parametrize("kind", ["http", "silent", "garbage"])
def test_a_service_that_is_not_dask_is_a_scheduler_error(kind):
    """A 3 EiB allocation traceback, or a hang of minutes, before."""
    import threading

    pytest.importorskip("distributed")
    port, stop = _serve(kind)
    got = []
    spec = sweep.SweepSpec(samples=1, t_end=0.1)

    def go():
        try:
            sweep.run_sweep(spec, scheduler=f"tcp://127.0.0.1:{port}", connect_timeout=1.0)
        except BaseException as exc:
            got.append(exc)

    worker = threading.Thread(target=go, daemon=True)
    worker.start()
    worker.join(60)  # only detects a hang
    stop()
    assert not worker.is_alive(), "the handshake hangs"
    assert len(got) == 1 and isinstance(got[0], errors.SchedulerError), got
    assert f"127.0.0.1:{port}" in str(got[0])


@pytest.mark.parametrize(("how", "code"), [("ctrl-c", 130), ("sigterm", 143)])
def test_stopping_a_sweep_on_a_dask_cluster_cancels_the_queued_runs(tmp_path, how, code):
    import os
    import signal
    import time

    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        out = tmp_path / "sw"
        proc = _start(out, "--scheduler", cluster.scheduler_address)
        _wait_for_rows(proc, out, n=1)
        if how == "sigterm":
            os.kill(proc.pid, signal.SIGTERM)
        else:
            os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == code, err
        assert "stopped after" in err and ("Ctrl-C" if code == 130 else "SIGTERM") in err
        kept = _rows(out)
        assert 1 <= kept < 24
        deadline = time.monotonic() + 30
        while cluster.scheduler.tasks and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not cluster.scheduler.tasks  # cancelled and released, none left queued


def _boom(*_a, **_kw):
    raise RuntimeError("a bug in a run")


def test_a_failing_run_leaves_no_worker_running(monkeypatch):
    psutil = pytest.importorskip("psutil")
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    monkeypatch.setattr(sweep, "run_one", _boom)
    with pytest.raises(RuntimeError, match="a bug in a run"):
        sweep.run_sweep(sweep.SweepSpec(samples=3, t_end=0.1), workers=2)
    new = [p for p in psutil.Process().children(recursive=True) if p.pid not in before]
    _, alive = psutil.wait_procs(new, timeout=30)
    assert not alive


def test_cli_sweep_checks_memory_and_settings_before_anything(tmp_path, capsys):
    out = tmp_path / "sw"
    assert cli.main(["sweep", "paper", "--t-end", "1e9", "--out", str(out)]) == 2
    assert "raise --max-memory" in capsys.readouterr().err
    assert cli.main(["sweep", "paper", "--resume", str(out)]) == 2
    assert f"--resume {out}: no such folder" in capsys.readouterr().err
    assert not out.exists()
    assert cli.main(["sweep", "paper", "--max-memory", "1e-4", "--out", str(out)]) == 2
    assert "more than --max-memory 0.0001 GB" in capsys.readouterr().err


def test_an_interrupted_sweep_restores_the_callers_signal_handlers():
    import signal

    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))

    def stop(done, total):
        raise KeyboardInterrupt

    with pytest.raises(errors.SweepInterrupted, match="Ctrl-C"):
        sweep.run_sweep(sweep.SweepSpec(samples=1, t_end=0.1), workers=1, progress=stop)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


# ------------------------------------------------------------------ every built-in system
def test_trolley_and_paper_are_one_sweep():
    """``sweep trolley`` is the paper's sweep (the trolley's run set-up is Sec. IV's)."""
    kw = {"samples": 2, "seed": 3, "controllers": ("robust", "kinematic-pd"), "t_end": 0.5}
    a, b = sweep.SweepSpec(system="paper", **kw), sweep.SweepSpec(system="trolley", **kw)
    pa, pb = sweep.build_problem(a), sweep.build_problem(b)
    np.testing.assert_array_equal(pa.q0, pb.q0)
    assert pa.rho == pb.rho == 1.0 and pa.ranges.describe() == pb.ranges.describe()
    assert _comparable(sweep.run_sweep(a, workers=1)) == _comparable(sweep.run_sweep(b, workers=1))
    with pytest.raises(errors.SettingError, match="scale applies to URDF bases"):
        sweep.SweepSpec(system="trolley", scale=(0.9, 1.1))


@pytest.mark.parametrize("system", [s for s in sweep.BUILTIN_SYSTEMS if s != "trolley"])
def test_every_builtin_system_is_sweepable(system):
    """Every built-in system: its bodies scaled, rho the guaranteed bound, the start of
    ``nhmf run``; a row of the sweep is ``run.simulate`` of that plant with the same gains
    (same controller, same metrics)."""
    from nhmf import metrics, run

    spec = sweep.SweepSpec(system=system, samples=1, seed=5, controllers=("robust",), t_end=0.2)
    prob = sweep.build_problem(spec)
    assert prob.rho == pytest.approx(prob.rho_bound) and prob.rho > 0
    lo, hi = prob.ranges.box()
    ((beta, drawn),) = sweep.samples(spec)
    assert np.all(beta >= lo - 1e-12) and np.all(beta <= hi + 1e-12)
    assert all(0.7 <= v <= 1.3 for k, v in drawn.items() if k.endswith(".scale"))
    if system not in ("knife-edge", "car", "tractor-trailer", "chain-5"):
        return  # the closed loop of one of each kind keeps the suite short
    (row,) = sweep.run_sweep(spec, workers=1)
    res = run.simulate(system, t_end=0.2, plant_beta=beta, gains=prob.gains)
    np.testing.assert_array_equal(res.q[0], prob.q0)
    assert row["final_error"] == metrics.compute(res).final_error
    assert row["error"] == ""


def test_builtin_sweep_checks_its_trajectory_and_scale():
    with pytest.raises(errors.SettingError, match="circle, lane-change"):
        sweep.build_problem(sweep.SweepSpec(system="car", trajectory="exciting"))
    spec = sweep.SweepSpec(system="car", samples=3, scale=(0.9, 1.1))
    for _, drawn in sweep.samples(spec):
        assert all(0.9 <= v <= 1.1 for v in drawn.values())


def _finished(tmp_path, name):
    out = tmp_path / name
    argv = ["sweep", "paper", "--samples", "2", "--t-end", "0.3", "--controllers", "robust"]
    assert cli.main([*argv, "--workers", "1", "--no-figures", "--out", str(out)]) == 0
    return argv, out


def _edit_row(out, sample, **values):
    import csv
    import io

    text = (out / "sweep.csv").read_text()
    rows = list(csv.DictReader(io.StringIO(text)))
    header = list(rows[0])
    for r in rows:
        if int(r["sample"]) == sample:
            r.update({k: str(v) for k, v in values.items()})
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    (out / "sweep.csv").write_text(buf.getvalue())
    return rows


def test_resume_refuses_rows_whose_drawn_parameters_the_seed_does_not_draw(tmp_path, capsys):
    argv, out = _finished(tmp_path, "mixed")
    rows = sweep.finished_rows(cli_sweep_spec(argv), out)
    (param, *_) = sweep.parameter_columns(rows)
    _edit_row(out, 1, **{param: rows[1][param] * 1.5})  # a row of another draw
    capsys.readouterr()
    assert cli.main([*argv, "--workers", "1", "--no-figures", "--resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"its row of sample 1 (robust) has {param} = " in err and "seed 0 draws" in err
    assert err.count("\n") == 1


def test_resume_runs_again_a_row_of_non_finite_metrics_without_an_error(tmp_path):
    argv, out = _finished(tmp_path, "torn")
    good = sweep.finished_rows(cli_sweep_spec(argv), out)
    _edit_row(out, 0, final_error="nan", rms_error="inf")
    kept = sweep.finished_rows(cli_sweep_spec(argv), out)
    assert [r["sample"] for r in kept] == [1]  # the torn row is not kept
    assert cli.main([*argv, "--workers", "1", "--no-figures", "--resume", str(out)]) == 0
    again = sweep.finished_rows(cli_sweep_spec(argv), out)
    assert again[0]["final_error"] == good[0]["final_error"]  # run again, the same numbers


def cli_sweep_spec(argv):
    from nhmf.cli import sweep as cli_sweep

    return cli_sweep._sweep_spec(cli.build_parser().parse_args([*argv, "--no-figures"]))


def test_more_workers_than_cpus_are_capped_with_a_warning_unless_insisted(monkeypatch):
    from nhmf.errors import PerformanceWarning

    spec = sweep.SweepSpec(system="paper", samples=3, t_end=0.05, controllers=("robust",))
    monkeypatch.setattr(sweep, "_cpus", lambda: 2)
    started = []
    real = sweep._run_processes

    def counted(spec_, tasks, workers, *a, **k):
        started.append(workers)
        return real(spec_, tasks, workers, *a, **k)

    monkeypatch.setattr(sweep, "_run_processes", counted)
    with pytest.warns(PerformanceWarning, match="1000 workers for 2 CPUs: using 2"):
        sweep.run_sweep(spec, workers=1000)
    assert started == [2]  # three runs on two processes, not a thousand


def test_a_partial_sweep_nested_too_deeply_is_one_line(tmp_path):
    spec = sweep.SweepSpec(system="paper", samples=1, t_end=0.05, controllers=("robust",))
    (tmp_path / "sweep.partial.csv").write_text("sample,controller\n")
    (tmp_path / "sweep.partial.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(errors.SettingError, match="nests too deeply") as info:
        sweep.finished_rows(spec, tmp_path)
    assert "\n" not in str(info.value)


def _crash(*a, **k):
    import os

    os._exit(3)  # a worker dying without a word


def test_a_crashed_worker_is_a_failure_not_a_ctrl_c(tmp_path, monkeypatch, capsys):
    """A worker that dies (a crash, the OOM killer) ends the sweep with exit status 1 and
    the finished rows kept, not with Ctrl-C's 130."""
    monkeypatch.setattr(sweep, "run_one", _crash)
    argv = ["sweep", "paper", "--samples", "2", "--workers", "2", "--t-end", "0.05"]
    assert cli.main([*argv, "--no-figures", "--out", str(tmp_path / "sw")]) == 1
    err = capsys.readouterr().err
    assert "stopped after 0 of 8 runs: BrokenProcessPool" in err and "Traceback" not in err


def test_a_sweep_takes_role_overrides_and_its_config_repeats_them(tmp_path, capsys):
    argv = ["sweep", "diffdrive", "--samples", "1", "--controllers", "robust", "--t-end", "0.2"]
    roles = ["--role", "wheel_left_joint=driven", "--role", "wheel_right_joint=driven"]
    assert (
        cli.main([*argv, *roles, "--workers", "1", "--no-figures", "--out", str(tmp_path / "a")])
        == 0
    )
    cfg = tmp_path / "a" / "config.toml"
    spec = config.sweep_spec(config.read(cfg, "sweep"))
    assert spec.roles == (("wheel_left_joint", "driven"), ("wheel_right_joint", "driven"))
    out = tmp_path / "b"
    assert (
        cli.main(
            ["sweep", "--config", str(cfg), "--workers", "1", "--no-figures", "--out", str(out)]
        )
        == 0
    )
    assert (out / "sweep.csv").read_text().split("\n")[1].split(",")[:4] == (
        (tmp_path / "a" / "sweep.csv").read_text().split("\n")[1].split(",")[:4]
    )
    capsys.readouterr()
    bad = ["--role", "nope=driven", "--workers", "1", "--out", str(tmp_path / "c")]
    assert cli.main([*argv, *bad]) == 2
    errs = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("nhmf: error")]
    assert len(errs) == 1 and "no joint 'nope'" in errs[0] and "cannot sweep" not in errs[0]


def test_a_sweep_takes_a_csv_path_as_nhmf_run_does(tmp_path, capsys):
    """`nhmf sweep BASE --trajectory FILE.csv`: the path's spline on every sampled plant,
    the horizon its last sample's time, the file by its absolute path in config.toml."""
    import shutil

    from nhmf.trajectory import PathSamples

    src = Path(__file__).parents[1] / "examples" / "s_curve.csv"
    shutil.copy(src, tmp_path / "s.csv")
    argv = ["sweep", "diffdrive", "--samples", "1", "--controllers", "robust", "--workers", "1"]
    out = tmp_path / "a"
    assert (
        cli.main(
            [*argv, "--trajectory", str(tmp_path / "s.csv"), "--no-figures", "--out", str(out)]
        )
        == 0
    )
    spec = config.sweep_spec(config.read(out / "config.toml", "sweep"))
    assert spec.trajectory == str((tmp_path / "s.csv").resolve())
    assert spec.horizon == PathSamples.read_csv(src).duration
    rows = sweep.finished_rows(spec, out)
    assert len(rows) == 1 and rows[0]["converged"] and rows[0]["final_error"] < 1e-3
    capsys.readouterr()
    assert cli.main([*argv, "--trajectory", "figure8", "--out", str(tmp_path / "b")]) == 2
    errs = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("nhmf: error")]
    assert (
        len(errs) == 1
        and "must be one of circle, lane-change, figure-eight, or a CSV file" in errs[0]
    )
    assert not (tmp_path / "b").exists()


def test_a_csv_path_on_paper_and_trolley(tmp_path):
    """The trolley's sweep takes a CSV path (issue #25): its horizon is the last sample and
    it starts at q_d(0) + the paper's offset."""
    t = np.linspace(0.0, 4.0, 161)
    path = tmp_path / "turn.csv"
    path.write_text(
        "t,x,y\n" + "".join(f"{a:.6f},{2 * np.cos(a):.9f},{2 * np.sin(a):.9f}\n" for a in t)
    )
    for system in ("paper", "trolley"):
        spec = sweep.SweepSpec(system=system, samples=1, trajectory=str(path), controllers="robust")
        assert spec.horizon == pytest.approx(4.0)
        prob = sweep.build_problem(spec)
        des0 = prob.trajectory.at(0.0)
        np.testing.assert_allclose(prob.q0 - des0.q, paper.OFFSET, atol=1e-12)
    ((beta, drawn),) = sweep.samples(spec)
    row = sweep.run_one(spec, 0, "robust", beta, drawn)
    assert row["error"] == "" and row["final_error"] < 0.05


def test_gains_and_offset_of_a_sweep_change_only_what_they_name():
    base = sweep.build_problem(sweep.SweepSpec(system="car", samples=1, t_end=1.0))
    spec = sweep.SweepSpec(
        system="car", samples=1, t_end=1.0, gains={"k1": 2.0}, offset=(0.0, 0.1, 0.0, 0.0)
    )
    assert spec.gains == (("k1", 2.0),)
    prob = sweep.build_problem(spec)
    assert prob.gains.k1 == 2.0 and prob.gains.rho == base.gains.rho
    assert prob.gains.k2 == base.gains.k2 and prob.gains.eps == base.gains.eps
    np.testing.assert_allclose(prob.q0 - prob.trajectory.at(0.0).q, [0.0, 0.1, 0.0, 0.0])
    with pytest.raises(errors.SettingError, match="did you mean k1"):
        sweep.SweepSpec(system="car", gains={"kl": 2.0})
    with pytest.raises(errors.SettingError, match="rho"):
        sweep.SweepSpec(system="car", gains={"rho": 2.0})


def test_a_diverged_row_says_it_rounded():
    spec = sweep.SweepSpec(samples=1, dt=0.1, t_end=2.0, controllers="robust")
    ((beta, drawn),) = sweep.samples(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        row = sweep.run_one(spec, 0, "robust", beta, drawn)
    assert row["error"].startswith("simulation diverged at t = ")
    assert "last finite state" in row["error"] and "smaller dt" in row["error"]
    assert not __import__("re").search(r"\d\.\d{6,}", row["error"])  # 4 significant digits


def test_a_sweep_written_before_gains_and_offset_still_resumes(tmp_path):
    import json

    spec = sweep.SweepSpec(samples=1, controllers="robust", t_end=0.05)
    old = {k: v for k, v in sweep.spec_dict(spec).items() if k not in ("gains", "offset")}
    (tmp_path / "sweep.partial.json").write_text(json.dumps({"spec": old}))
    (tmp_path / "sweep.partial.csv").write_text("sample,controller\n")
    assert sweep.finished_rows(spec, tmp_path) == []
    changed = replace(spec, gains=(("k1", 2.0),))
    with pytest.raises(errors.ResumeMismatchError):
        sweep.finished_rows(changed, tmp_path)


# ------------------------------------------------ a loop like a robot's (issue #26)
def test_condition_sweep_runs_the_nominal_plant_at_each_value():
    spec = sweep.SweepSpec(
        system="paper",
        t_end=1.0,
        controllers=("robust", "kinematic-pd"),
        conditions=(("encoder_ticks", 4096),),
        sweep_condition="control_rate",
        sweep_values=(1000.0, 100.0, 20.0),
    )
    assert spec.samples == 3
    drawn = sweep.samples(spec)
    assert [d for _, d in drawn] == [{"control_rate": v} for v in (1000.0, 100.0, 20.0)]
    cond = spec.loop_conditions({"control_rate": 100.0})
    assert cond.control_rate == 100.0 and cond.encoder_ticks == 4096 and cond.seed == 0
    row = sweep.run_one(spec, 1, "robust", drawn[1][0], drawn[1][1])
    ref = paper.build()  # the same run by hand: the nominal plant under those conditions
    from nhmf.metrics import compute
    from nhmf.simulate import SimOptions, simulate

    prob = sweep._cached_problem(spec)
    res = simulate(
        prob.model.with_parameters(drawn[1][0]),
        sweep.make_controller(prob, "robust"),
        ref["trajectory"],
        q0=prob.q0,
        qdot0=prob.qdot0,
        lambda_d=prob.lambda_d,
        options=SimOptions(t_end=1.0, a1_threshold=0.0, conditions=cond),
    )
    assert row["final_error"] == compute(res).final_error and row["control_rate"] == 100.0
    table = sweep.condition_table(
        "control_rate",
        [row, {**row, "controller": "kinematic-pd", "error": "diverged at t = 0.3 s"}],
    )
    assert "| 100 | " in table and "diverged" in table and "robust | kinematic-pd" in table


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sweep_condition": "gain", "sweep_values": (1.0,)}, "sweep_condition must be one of"),
        ({"sweep_condition": "control_rate", "sweep_values": ()}, "one or more numbers"),
        ({"sweep_condition": "control_rate", "sweep_values": (300.0,)}, "does not divide"),
        ({"sweep_values": (1.0,)}, "need a sweep_condition"),
        ({"conditions": (("state_noise", -1.0),)}, "state_noise must be >= 0"),
        ({"sweep_condition": "state_noise", "sweep_values": (0.1,), "plant": "mujoco"}, "nhmf"),
    ],
)
def test_bad_condition_sweeps(kwargs, match):
    with pytest.raises(errors.SettingError, match=match):
        sweep.SweepSpec(**{"system": "paper", "t_end": 1.0, **kwargs})


def test_cli_condition_sweep_writes_its_table_figure_and_config(tmp_path, capsys):
    out = tmp_path / "sw"
    argv = ["sweep", "paper", "--t-end", "0.5", "--workers", "1", "--out", str(out)]
    argv += ["--controllers", "robust,computed-torque", "--sweep", "state-noise=0,1e-3"]
    argv += ["--disturbance", "sine:0.2@1"]
    assert cli.main(argv) == 0
    for name in ("conditions.md", "sweep_state_noise.png"):
        assert (out / name).is_file()
    text = (out / "conditions.md").read_text()
    assert text.startswith("| state_noise | robust | computed-torque |")
    doc = config.read(out / "config.toml", "sweep")
    spec = config.sweep_spec(doc)
    assert spec.sweep_condition == "state_noise" and spec.sweep_values == (0.0, 1e-3)
    assert dict(spec.conditions) == {"disturbance": "sine:0.2@1"}
    capsys.readouterr()
    assert cli.main(["sweep", "paper", "--sweep", "rate=1,2", "--out", str(tmp_path / "x")]) == 2
    assert "--sweep 'rate=1,2' must be NAME=V1,V2,... with NAME one of" in capsys.readouterr().err


# ------------------------------------------------ a mobile manipulator (issue #27)
ARM3 = ("torso_lift_joint", "arm_1_joint", "arm_2_joint")


def test_an_arm_sweep_bounds_rho_in_the_laws_relative_basis_with_the_payload():
    """With an arm: every body scaled and a payload on the last arm body; ρ is the
    guaranteed bound on ‖(β − β₀)/s‖ (nhmf.arm.relative_basis' units) over the box, which
    holds every sample; the payload is a point mass at that body's centre of mass."""
    spec = sweep.SweepSpec(
        system="tiago", arm=",".join(ARM3), arm_trajectory="sine", payload=2.0, samples=6,
        t_end=0.2, seed=3,
    )  # fmt: skip
    prob = sweep.build_problem(spec)
    assert spec.arm == ARM3 and spec.gamma == pytest.approx(0.1)  # ARM_GAMMA
    s = np.diag(prob.basis)
    lo, hi = prob.ranges.box()
    assert prob.ranges.payload.body == "arm_2_joint"
    k = prob.model.body_names.index("arm_2_joint")
    nominal = prob.model.beta[10 * k : 10 * k + 10]
    np.testing.assert_allclose(prob.ranges.payload.point, nominal[1:4] / nominal[0])
    norms = []
    for beta, drawn in sweep.samples(spec):
        assert 0.0 <= drawn["payload.mass"] <= 2.0
        assert np.all(beta >= lo - 1e-12) and np.all(beta <= hi + 1e-12)
        norms.append(np.linalg.norm(sweep.in_basis(beta - prob.model.beta, s)))
    assert max(norms) <= prob.rho == pytest.approx(prob.rho_bound)
    assert max(norms) > 0.5 * prob.rho  # a bound the samples come near, not a loose one
    heavy = prob.model.beta.copy()  # the box's top corner: every body 1.3×, 2 kg on the hand
    heavy[: 10 * len(prob.model.body_names)] *= 1.3
    heavy[10 * k : 10 * k + 10] += sweep.arm_payload(
        prob.model, prob.setup.robot.arm, 2.0
    ).parameters(2.0)
    assert np.all(heavy <= hi + 1e-9)


def test_cli_arm_sweep_writes_the_arms_error_and_repeats_from_its_config(tmp_path, capsys):
    """nhmf sweep tiago --arm … --payload KG: the table's arm column, the arm's figure
    beside the base's, config.toml records arm, arm_trajectory, payload and --config
    repeats the same rows."""
    argv = [
        "sweep", "tiago", "--arm", ",".join(ARM3), "--arm-trajectory", "sine", "--payload",
        "1", "--samples", "2", "--workers", "1", "--t-end", "0.2",
    ]  # fmt: skip
    out = tmp_path / "a"
    assert cli.main([*argv, "--out", str(out)]) == 0
    table = (out / "summary.md").read_text()
    assert "arm final error median / max" in table
    assert (out / "sweep_error.png").is_file() and (out / "sweep_arm_error.png").is_file()
    with (out / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8 and {r["controller"] for r in rows} == set(sweep.ALL_CONTROLLERS)
    assert all(0 <= float(r["payload.mass"]) <= 1 for r in rows)
    assert all(0 < float(r["arm_final_error"]) < 1 for r in rows)
    # the base's final error excludes the arm: the start's 0.2 m offset, not a joint's error
    assert all(0.15 < float(r["final_error"]) < 0.25 for r in rows)
    doc = config.read(out / "config.toml", "sweep")
    assert doc["sweep"]["arm"] == list(ARM3) and doc["sweep"]["payload"] == 1.0
    assert doc["sweep"]["arm_trajectory"] == "sine"
    again = tmp_path / "b"
    cfg = str(out / "config.toml")
    assert cli.main(["sweep", "--config", cfg, "--workers", "1", "--out", str(again)]) == 0

    def comparable(path):
        with path.open() as fh:
            return [{**r, "wall_time": ""} for r in csv.DictReader(fh)]

    assert comparable(again / "sweep.csv") == comparable(out / "sweep.csv")
    capsys.readouterr()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"system": "tiago", "payload": 1.0}, "payload needs an arm"),
        ({"system": "tiago", "arm_trajectory": "sine"}, "arm_trajectory needs an arm"),
        ({"arm": ("arm_1_joint",)}, "arm applies to URDF bases"),
        ({"system": "tiago", "arm": ("arm_1_joint",), "payload": -1.0}, "payload"),
        ({"system": "tiago", "arm": ("arm_1_joint",), "arm_trajectory": "wave"}, "hold, sine"),
        ({"system": "tiago", "arm": ("arm_1_joint",), "plant": "mujoco"}, "plant='nhmf'"),
    ],
)
def test_bad_arm_sweep_settings(kwargs, match):
    with pytest.raises(errors.SettingError, match=match):
        sweep.SweepSpec(**kwargs)


def test_an_arm_joint_that_is_not_in_the_file_is_one_line_before_the_sweep(tmp_path, capsys):
    argv = ["sweep", "tiago", "--arm", "arm_9_joint", "--samples", "1", "--workers", "1"]
    assert cli.main([*argv, "--out", str(tmp_path / "x")]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("nhmf: error")]
    assert len(err) == 1 and "arm_9_joint" in err[0]
    assert not (tmp_path / "x" / "sweep.csv").exists()
