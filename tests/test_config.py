"""config.toml: every run and sweep writes one, --config repeats it bit for bit, and a
file that cannot be repeated (unknown key, other version) is refused with one line."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from nhmf import __version__, cli, config, errors, run, sweep
from nhmf.cli import run as cli_run
from nhmf.cli import sweep as cli_sweep

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
ARRAYS = ("t", "q", "q_d", "qdot", "y", "y_d", "u", "u_d", "tau", "lam")


def _capture(monkeypatch, name):
    """Wrap run.<name> so that every Results it returns is kept (compared in memory)."""
    kept = []
    real = getattr(run, name)

    def wrapped(*a, **kw):
        kept.append(real(*a, **kw))
        return kept[-1]

    monkeypatch.setattr(run, name, wrapped)
    return kept


@pytest.mark.parametrize(
    ("argv", "fn"),
    [
        (["run", "car", "--trajectory", "lane-change", "--t-end", "0.3"], "simulate"),
        (
            ["run", "diffdrive", "--t-end", "0.3", "--speed", "0.4", "--integrator", "rk4"],
            "simulate_urdf_base",
        ),
    ],
)
def test_a_written_config_repeats_the_run_bit_for_bit(tmp_path, monkeypatch, capsys, argv, fn):
    kept = _capture(monkeypatch, fn)
    first, again = tmp_path / "a", tmp_path / "b"
    assert cli.main([*argv, "--out", str(first), "--no-figures"]) == 0
    cfg = first / "config.toml"
    doc = tomllib.loads(cfg.read_text())
    assert doc["nhmf"]["version"] == __version__ and doc["nhmf"]["command"] == "run"
    assert doc["run"]["system"] == argv[1] and doc["run"]["t_end"] == 0.3
    assert {"K_e", "rho", "eps", "K_lambda"} <= set(doc["gains"])
    assert {"python", "numpy", "pin", "scipy", "sympy"} <= set(doc["versions"])
    assert f"repeat the run with: nhmf run --config {cfg}" in capsys.readouterr().out
    assert cli.main(["run", "--config", str(cfg), "--out", str(again), "--no-figures"]) == 0
    a, b = kept
    assert a is not b
    for name in ARRAYS:
        x, y = getattr(a, name, None), getattr(b, name, None)
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert (again / "config.toml").read_text() == cfg.read_text()


def test_a_sampled_trajectory_is_repeated_and_its_file_checked(tmp_path, monkeypatch):
    kept = _capture(monkeypatch, "simulate")
    t = np.linspace(0.0, 6.0, 61)
    csv = tmp_path / "s.csv"
    np.savetxt(
        csv, np.c_[t, 0.3 * t, 0.2 * np.sin(0.5 * t)], delimiter=",", header="t,x,y", comments=""
    )
    argv = ["run", "car", "--trajectory", str(csv), "--t-end", "0.2", "--no-figures"]
    assert cli.main([*argv, "--out", str(tmp_path / "a")]) == 0
    cfg = tmp_path / "a" / "config.toml"
    assert (
        cli.main(["run", "--config", str(cfg), "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    )
    np.testing.assert_array_equal(kept[0].q, kept[1].q)
    csv.write_text(csv.read_text().replace("0.000000", "0.000001", 1))
    with pytest.raises(errors.SettingError, match="changed since the run"):
        cli_run._apply_run_config(cli.build_parser().parse_args(["run", "--config", str(cfg)]))


def test_sweep_config_repeats_the_sweep(tmp_path, capsys):
    argv = ["sweep", "paper", "--samples", "2", "--seed", "9", "--t-end", "0.2", "--no-figures"]
    assert (
        cli.main([*argv, "--controllers", "robust", "--workers", "1", "--out", str(tmp_path / "a")])
        == 0
    )
    cfg = tmp_path / "a" / "config.toml"
    doc = config.read(cfg, "sweep")
    assert doc["sweep"]["seed"] == 9 and doc["sweep"]["samples"] == 2
    assert (
        cli.main(["sweep", "--config", str(cfg), "--workers", "1", "--out", str(tmp_path / "b")])
        == 0
    )

    def rows(folder):  # the CSV without the wall times (NaN compares unequal in a dict)
        found = sweep.finished_rows(config.sweep_spec(doc), folder)
        return sweep.to_csv([{**r, "wall_time": 0.0} for r in found])

    assert rows(tmp_path / "a") == rows(tmp_path / "b")


def _edit(tmp_path, text, old, new):
    p = tmp_path / "edited.toml"
    assert old in text
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.fixture(scope="module")
def run_config():
    """A run's config.toml, as written."""
    return config.dumps("run", {"system": "car", "t_end": 1.0, "dt": 1e-3}, {"rho": 1.0})


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            "t_end = 1.0",
            "t_ned = 1.0",
            r"unknown key run\.t_ned \(did you mean run\.t_end\?\); valid keys: run\.system",
        ),
        ("rho = 1.0", "rhoo = 1.0", r"unknown key gains\.rhoo"),
        ("[versions]", "[extras]\nx = 1\n[versions]", r"unknown key extras"),
        (
            f'version = "{__version__}"',
            'version = "0.0.1"',
            r"written by nhmf 0\.0\.1, this is nhmf " + __version__.replace(".", r"\."),
        ),
        ('command = "run"', 'command = "sweep"', r"is of an nhmf sweep, not of nhmf run"),
        ('system = "car"', 'system = "car', r"not valid TOML"),
    ],
)
def test_a_config_that_cannot_be_repeated_is_one_line(
    tmp_path, capsys, run_config, old, new, match
):
    bad = _edit(tmp_path, run_config, old, new)
    with pytest.raises(errors.SettingError, match=match):
        config.read(bad, "run")
    assert cli.main(["run", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nhmf: error: config ") and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def test_settings_beside_config_and_missing_system_are_refused(tmp_path, capsys, run_config):
    p = tmp_path / "c.toml"
    p.write_text(run_config)
    assert cli.main(["run", "--config", str(p), "--dt", "0.01", "car"]) == 2
    assert "drop SYSTEM, --dt (or edit the file)" in capsys.readouterr().err
    assert cli.main(["run"]) == 2
    assert "give a SYSTEM, or --config FILE" in capsys.readouterr().err
    assert cli.main(["sweep", "--config", str(p)]) == 2
    assert "not of nhmf sweep" in capsys.readouterr().err
    car = EXPERIMENTS / "sweep-car.toml"
    assert cli.main(["sweep", "--config", str(car), "--samples", "3", "--seed", "1"]) == 2
    assert "drop --samples, --seed (or edit the file)" in capsys.readouterr().err
    assert cli.main(["sweep"]) == 2
    assert "give a SYSTEM, or --config FILE to repeat a sweep" in capsys.readouterr().err


def test_experiment_configs_are_the_readme_commands():
    """experiments/*.toml are what the README's commands write (the same SweepSpec), and
    each command is in the README with the config that regenerates its table."""
    readme = (EXPERIMENTS.parent / "README.md").read_text()
    paths = sorted(EXPERIMENTS.glob("*.toml"))
    assert {p.stem for p in paths} >= {"sweep-paper", "sweep-car", "sweep-tractor-trailer"}
    for path in paths:
        spec = config.sweep_spec(config.read(path, "sweep"))
        command = path.read_text().split("`", 2)[1]
        argv = command.split()
        assert argv[:2] == ["nhmf", "sweep"], path.name
        assert cli_sweep._sweep_spec(cli.build_parser().parse_args(argv[1:])) == spec, path.name
        assert command.replace("nhmf", ".venv/bin/nhmf", 1) in readme or command in readme
        assert f"nhmf sweep --config experiments/{path.name}" in readme, path.name


def _hostile_file(tmp_path, kind):
    """A path a careless or hostile config may name: (path, what must never be shown)."""
    import os

    if kind == "environ":
        return "/proc/self/environ", os.environ.get("PATH", "PATH=")
    if kind == "zero":
        return "/dev/zero", None
    if kind == "fifo":
        p = tmp_path / "pipe.csv"
        os.mkfifo(p)
        return str(p), None
    if kind == "binary":
        p = tmp_path / "bin.csv"
        p.write_bytes(b"t,x,y\n\x00\xff\xfe secret \x00\n")
        return str(p), "secret"
    if kind == "huge":
        p = tmp_path / "huge.csv"
        with open(p, "wb") as fh:  # sparse: nothing is written, the size says 65 MiB
            fh.truncate(65 * 2**20)
        return str(p), None
    p = tmp_path / "shadow.csv"  # a file of another format: its first line stays private
    p.write_text("root:$6$hash:19000:0:99999:7:::\n1,2,3\n")
    return str(p), "root:"


@pytest.mark.parametrize("kind", ["environ", "zero", "fifo", "binary", "huge", "shadow"])
def test_a_file_named_in_a_config_gets_the_command_lines_checks(tmp_path, capsys, kind):
    """Never opened unless it is a regular file of bounded size, never echoed (no
    blocking on a FIFO, no reading /dev/zero without end, no secrets in the error)."""
    path, secret = _hostile_file(tmp_path, kind)
    doc = config.dumps("run", {"system": "tiago", "trajectory": path, "t_end": 1.0})
    cfg = tmp_path / "c.toml"
    cfg.write_text(doc.replace("trajectory_sha256 = ", "# "))
    # (a FIFO or /dev/zero read would block or never end: the test would hang)
    assert cli.main(["run", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    if secret:
        assert secret not in err
    assert not (tmp_path / "o").exists()
    # the command line gives the same file the same checks (or argparse's refusal)
    try:
        code = cli.main(["run", "tiago", "--trajectory", path, "--out", str(tmp_path / "p")])
    except SystemExit as exc:  # not a name nor a file: the usage and one error line
        code = exc.code
    assert code == 2
    err2 = capsys.readouterr().err
    assert "Traceback" not in err2 and (not secret or secret not in err2), err2


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("t_end = 1.0", "t_end = true", r"run\.t_end holds a boolean where a number"),
        ("dt = 0.001", "dt = false", r"run\.dt holds a boolean"),
        ("t_end = 1.0", "t_end = 1.0\nsaturate = 1", r"run\.saturate must be true or false"),
        ("rho = 1.0", "rho = true", r"gains\.rho holds a boolean"),
        ('system = "car"', "system = 3", r"run\.system must be text"),
    ],
)
def test_booleans_are_not_numbers_in_a_config(tmp_path, run_config, old, new, match):
    with pytest.raises(errors.SettingError, match=match):
        config.read(_edit(tmp_path, run_config, old, new), "run")


def test_a_config_nested_too_deeply_or_too_large_is_one_line(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(errors.SettingError, match="nests tables or arrays too deeply|not valid"):
        config.read(deep, "run")
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(2 * 2**20)
    with pytest.raises(errors.SettingError, match="MiB, more than the 1 MiB nhmf reads"):
        config.read(big, "run")
    with pytest.raises(errors.SettingError, match="is not a regular file"):
        config.read("/dev/zero", "run")


def test_gain_keys_are_the_gains_fields():
    from nhmf.controller import GAIN_NAMES, Gains

    assert config.GAIN_KEYS == GAIN_NAMES == tuple(Gains().as_dict())


def test_controller_offset_and_gains_are_recorded_and_replayed(tmp_path, monkeypatch, capsys):
    kept = _capture(monkeypatch, "simulate")
    first, again = tmp_path / "a", tmp_path / "b"
    argv = ["run", "car", "--t-end", "0.2", "--controller", "pd", "--gain", "k1=2"]
    argv += ["--offset", "0,0.1,0.05,0", "--no-figures"]
    assert cli.main([*argv, "--out", str(first)]) == 0
    doc = tomllib.loads((first / "config.toml").read_text())
    assert doc["run"]["controller"] == "pd" and doc["run"]["offset"] == [0.0, 0.1, 0.05, 0.0]
    assert doc["gains"]["k1"] == 2.0
    assert kept[0].meta["controller_kind"] == "kinematic-pd"
    cfg = str(first / "config.toml")
    assert cli.main(["run", "--config", cfg, "--out", str(again), "--no-figures"]) == 0
    a, b = kept
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert b.meta["controller_kind"] == "kinematic-pd" and b.meta["gains"] == a.meta["gains"]
    capsys.readouterr()
    bad = ["run", "--config", cfg, "--gain", "k0=3", "--out", str(tmp_path / "c")]
    assert cli.main(bad) == 2
    assert "drop --gain" in capsys.readouterr().err


def test_a_sweep_config_records_its_gains_and_offset(tmp_path):
    spec = sweep.SweepSpec(
        system="car",
        samples=1,
        gains={"k1": 2.0, "K_e": [[2.0, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0],
                                  [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]},
        offset=(0.0, 0.1, 0.0, 0.0),
    )  # fmt: skip
    path = config.write(tmp_path, "sweep", sweep.spec_dict(spec))
    back = config.sweep_spec(config.read(path, "sweep"))
    assert back == spec and hash(back) == hash(spec)
    assert dict(back.gains)["k1"] == 2.0 and back.offset == (0.0, 0.1, 0.0, 0.0)
