"""One file per run: ``config.toml``, the complete settings of a run or a sweep.

Every ``nhmf run`` and ``nhmf sweep`` writes ``config.toml`` next to its results:

- ``[nhmf]``: ``version`` and, when the package is in a git work tree, ``commit`` (and
  ``dirty`` if it had uncommitted changes), and ``command`` (``run`` or ``sweep``);
- ``[run]`` or ``[sweep]``: every setting, by its Python keyword (``nhmf run``: system,
  for a URDF base also its file resolved and the file's SHA-256 (``robot_path``,
  ``robot_sha256``: ``--config`` finds the robot from any folder and refuses a changed
  file), trajectory, radius, speed, λ_d, the loop's integrator, dt, t_end, actuation and force
  feedback, the URDF-base options, the loop conditions of :mod:`nhmf.conditions`
  (``control_rate`` … ``seed``; ``control_delay`` as text: ``"2"`` samples or ``"1ms"``);
  ``nhmf sweep``: the :class:`~nhmf.sweep.SweepSpec`,
  with its ``seed``);
- ``[gains]`` (``run``): the gains of eqs. (15)–(19) the run used (K_e, k₀…k₃, ρ, K_λ,
  ε), which ``--config`` passes back as they are;
- ``[versions]``: Python, NumPy, Pinocchio, SciPy, SymPy (recorded, not checked).

``nhmf run --config FILE`` and ``nhmf sweep --config FILE`` repeat it: the same numbers,
bit for bit, on the same machine.  A file naming an unknown key, or written by another
nhmf version, is refused with one line before anything runs.  Settings left out take
their defaults (TOML has no null: ``None`` settings are not written).

Read with :mod:`tomllib` (Python ≥ 3.11) or ``tomli``; written with ``tomli-w``.
"""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import SettingError

#: the file every run and sweep writes into its output folder
FILENAME = "config.toml"

#: ``[run]`` keys and their defaults (``None``: the system's own default)
RUN_KEYS: dict[str, Any] = {
    "system": None,
    "robot_path": None,
    "robot_sha256": None,
    "trajectory": "circle",
    "trajectory_sha256": None,
    "radius": None,
    "speed": None,
    "lambda_d": None,
    "t_end": None,
    "dt": 1e-3,
    "integrator": "semi-implicit",
    "actuation": None,
    "force_feedback": "exact",
    "sensor_bandwidth": 100.0,
    "wheel_model": "massless",
    "joint_friction": "model",
    "saturate": True,
    "lock": {},
    "wheels": None,
    "roles": {},
    "wheel_radius": None,
    "track_scale": 1.0,
    "package_dirs": [],
    "xacro_args": {},
    "controller": "robust",
    "offset": None,
    # a loop like a robot's (nhmf.conditions; off by default)
    "control_rate": None,
    "control_delay": None,
    "encoder_ticks": None,
    "velocity_cutoff": None,
    "state_noise": 0.0,
    "force_noise": 0.0,
    "disturbance": None,
    "seed": 0,
    "arm": [],
    "arm_trajectory": "hold",
}
#: the ``[gains]`` keys (``nhmf.controller.GAIN_NAMES``, listed here so that reading a
#: config imports nothing heavy; a test compares them)
GAIN_KEYS = ("K_e", "k0", "k1", "k2", "k3", "k_tail", "rho", "K_lambda", "eps")
SECTIONS = {"run": ("nhmf", "run", "gains", "versions"), "sweep": ("nhmf", "sweep", "versions")}
NHMF_KEYS = ("version", "commit", "dirty", "command")


#: the largest config.toml read [bytes] (nhmf writes ~2 kB)
MAX_CONFIG_BYTES = 2**20


class ConfigError(SettingError):
    """A config.toml that cannot be repeated (unreadable, unknown key, another version)."""


def _loads(text: str) -> dict[str, Any]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    return tomllib.loads(text)


def git_commit() -> tuple[str, bool] | None:
    """(commit, dirty) of the git work tree holding this package, or None (not one)."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
        status = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return (head, bool(status.strip())) if head else None


def versions() -> dict[str, str]:
    """The versions of Python and of the packages that decide the numbers."""
    import platform
    from importlib import metadata

    out = {"python": platform.python_version()}
    for dist in ("numpy", "pin", "scipy", "sympy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _plain(value: Any) -> Any:
    """``value`` as TOML can hold it: arrays as lists, tuples as lists, None dropped."""
    import numpy as np

    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def header(command: str) -> dict[str, Any]:
    """The ``[nhmf]`` table: version, commit (when known), command."""
    from . import __version__

    out: dict[str, Any] = {"version": __version__, "command": command}
    found = git_commit()
    if found is not None:
        out["commit"], out["dirty"] = found
    return out


def dumps(command: str, settings: Mapping[str, Any], gains: Any = None) -> str:
    """The text of ``config.toml`` for ``command`` (``run`` or ``sweep``) and its
    ``settings`` (and, for a run, the ``gains`` it used: a mapping or a Gains)."""
    import tomli_w

    if command not in SECTIONS:
        raise SettingError(f"command must be run or sweep, got {command!r}")
    doc: dict[str, Any] = {"nhmf": header(command), command: _plain(settings)}
    if gains is not None:
        doc["gains"] = _plain(gains.as_dict() if hasattr(gains, "as_dict") else gains)
    doc["versions"] = versions()
    for key, value in doc[command].items():
        if isinstance(value, float) and not math.isfinite(value):
            raise SettingError(f"setting {key} = {value!r} is not finite")
    return tomli_w.dumps(doc)


def write(folder: str | Path, command: str, settings: Mapping[str, Any], gains: Any = None) -> Path:
    """Write ``folder/config.toml`` atomically (see :func:`dumps`)."""
    from . import _files

    return _files.atomic_write(Path(folder) / FILENAME, dumps(command, settings, gains))


def read(path: str | Path, command: str) -> dict[str, Any]:
    """The tables of the ``command`` config at ``path``, checked: the file's command, its
    nhmf version (this one), and every key known.  Raises :class:`ConfigError` (one line)."""
    from . import __version__
    from ._files import read_text_file

    p = Path(path)
    text = read_text_file(p, "config", MAX_CONFIG_BYTES, ConfigError)
    try:
        doc = _loads(text)
    except RecursionError:
        raise ConfigError(f"config {p} nests tables or arrays too deeply") from None
    except ValueError as exc:  # tomllib.TOMLDecodeError
        raise ConfigError(f"config {p} is not valid TOML: {exc}") from None
    head = doc.get("nhmf")
    if not isinstance(head, dict) or "version" not in head:
        raise ConfigError(f"config {p} has no [nhmf] version: not written by nhmf")
    if head["version"] != __version__:
        raise ConfigError(
            f"config {p} was written by nhmf {head['version']}, this is nhmf {__version__}: "
            "its results may differ; run it with that version, or write a new config with this one"
        )
    if head.get("command", command) != command:
        raise ConfigError(
            f"config {p} is of an nhmf {head.get('command')}, not of nhmf {command}: use "
            f"nhmf {head.get('command')} --config {p}"
        )
    _known(p, doc, SECTIONS[command], "")
    _known(p, head, NHMF_KEYS, "nhmf.")
    if command == "run":
        _known(p, doc.get("run", {}), tuple(RUN_KEYS), "run.")
        _typed(p, doc.get("run", {}), "run.", bools=("saturate",))
        _known(p, doc.get("gains", {}), GAIN_KEYS, "gains.")
        if "system" not in doc.get("run", {}):
            raise ConfigError(f"config {p}: [run] has no system")
    else:
        from .sweep import SweepSpec

        fields = tuple(SweepSpec.__dataclass_fields__)
        _known(p, doc.get("sweep", {}), fields, "sweep.")
        _typed(p, doc.get("sweep", {}), "sweep.", bools=())
    _typed(p, doc.get("gains", {}), "gains.", bools=())
    return doc


def _known(path: Path, table: Any, valid: tuple[str, ...], prefix: str) -> None:
    if not isinstance(table, dict):
        raise ConfigError(f"config {path}: {prefix.rstrip('.') or 'the file'} must be a table")
    for key in table:
        if key not in valid:
            import difflib

            close = difflib.get_close_matches(key, valid, n=1)
            hint = f" (did you mean {prefix}{close[0]}?)" if close else ""
            raise ConfigError(
                f"config {path}: unknown key {prefix}{key}{hint}; valid keys: "
                f"{', '.join(prefix + v for v in valid)}"
            )


#: ``[run]`` keys that hold text (a file name, a choice) and nothing else
_TEXT_KEYS = frozenset(
    {"system", "trajectory", "integrator", "actuation", "force_feedback", "wheel_model",
     "robot_path", "robot_sha256", "trajectory_sha256", "controller", "disturbance",
     "control_delay"}
)  # fmt: skip


def _typed(path: Path, table: Mapping[str, Any], prefix: str, *, bools: tuple[str, ...]) -> None:
    """Booleans are not numbers: ``true`` where a number is expected (TOML's ``t_end =
    true``, which Python reads as 1) is refused, and so is anything but ``true``/``false``
    for the keys in ``bools``, and a number where text is expected (one line each)."""
    for key, value in table.items():
        if key in bools:
            if not isinstance(value, bool):
                raise ConfigError(f"config {path}: {prefix}{key} must be true or false")
            continue
        items = value if isinstance(value, list) else list(value.values()) if isinstance(
            value, dict
        ) else [value]  # fmt: skip
        if any(isinstance(v, bool) for v in items):
            raise ConfigError(
                f"config {path}: {prefix}{key} holds a boolean where a number or text is expected"
            )
        if prefix == "run." and key in _TEXT_KEYS and not isinstance(value, str):
            raise ConfigError(f"config {path}: {prefix}{key} must be text (a string)")


def run_settings(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[run]`` table with every key (missing ones at their defaults)."""
    return {k: doc.get("run", {}).get(k, default) for k, default in RUN_KEYS.items()}


def sweep_spec(doc: Mapping[str, Any]) -> Any:
    """The :class:`~nhmf.sweep.SweepSpec` of a sweep config (its checks apply)."""
    from .sweep import SweepSpec

    table = dict(doc.get("sweep", {}))
    for key in ("controllers", "scale", "wheels", "package_dirs"):
        if isinstance(table.get(key), list):
            table[key] = tuple(table[key])
    return SweepSpec(**table)


def gains_of(doc: Mapping[str, Any]) -> Any:
    """The :class:`~nhmf.controller.Gains` of a run config (None: no ``[gains]``)."""
    table = doc.get("gains")
    if not table:
        return None
    from .controller import Gains

    kw = dict(table)
    if "k_tail" in kw:
        kw["k_tail"] = tuple(kw["k_tail"])
    return Gains(**kw)
