"""Results of a closed-loop run, and their files.

A run is stored as two files with one stem: ``NAME.npz`` holds the arrays (NumPy's own
binary format, read back bit for bit, NaN included) and ``NAME.json`` a small strict-JSON
description of them (the format and its version, the name of the ``.npz``, each array's
shape and ``meta``: robot, controller, actuation, integrator, dt, gains, reachability and
the printed summary).  On request (``json_arrays=True``, ``--json`` on the command line)
the JSON also holds every array as nested lists, in the schema of nhmf 0.x's
``paper.json``/``run.json``, for tools that read JSON only.

:meth:`Results.read` reads either form back: from the ``.npz`` when it is there, else from
the arrays in the JSON (null is NaN).  Both files are written atomically through
:mod:`nhmf._files` (a killed run leaves the old file or the new one).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ResultsFileError, SettingError

#: ``"format"`` of the JSON description
FORMAT = "nhmf-results"
#: its version (1: arrays in ``.npz``, ``meta``, optional arrays in the JSON)
VERSION = 1
#: attribute name -> name in the files (``lambda`` is a Python keyword)
ARRAYS = {
    "t": "t",
    "q": "q",
    "q_d": "q_d",
    "qdot": "qdot",
    "y": "y",
    "y_d": "y_d",
    "u": "u",
    "u_d": "u_d",
    "z": "z",
    "eta": "eta",
    "tau": "tau",
    "V": "V",
    "V1": "V1",
    "beta_hat": "beta_hat",
    "lambda_": "lambda",
    "lambda_d": "lambda_d",
}


@dataclass(repr=False)
class Results:
    """Arrays of a closed-loop run (rows: time samples), and ``meta`` describing it.

    ``q``, ``q_d``, ``qdot`` (N×n, world frame), ``y``, ``y_d`` (N×n chained), ``u``,
    ``u_d``, ``z`` (N×2), ``eta`` (N), ``tau`` (N×n generalized force, or N×r wheel
    torques), ``lambda_``, ``lambda_d`` (N×m), ``V`` and ``V1`` (N, Lyapunov (24), (25)).
    """

    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    qdot: np.ndarray
    y: np.ndarray
    y_d: np.ndarray
    u: np.ndarray
    u_d: np.ndarray
    z: np.ndarray
    eta: np.ndarray
    tau: np.ndarray
    lambda_: np.ndarray
    lambda_d: np.ndarray
    V: np.ndarray
    V1: np.ndarray
    beta_hat: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    """N×l estimates of the adaptive law (N×0 without adaptation)."""
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        """``"ok"``, or ``"failed"`` for a run that stopped at a failure and kept what it
        computed (``meta["status"]``; results written before nhmf recorded it: ``"ok"``)."""
        return str(self.meta.get("status", "ok"))

    @property
    def failed(self) -> bool:
        """Whether the run stopped at a failure (:attr:`failure` says when and why)."""
        return self.status == "failed"

    @property
    def failure(self) -> dict[str, Any] | None:
        """``{"t": s, "kind": error class name, "message": str}`` of a failed run, else None."""
        found = self.meta.get("failure")
        return dict(found) if self.failed and isinstance(found, dict) else None

    def __repr__(self) -> str:
        """One line: the robot, the samples and horizon, each array's shape, meta's keys
        (the arrays themselves are the attributes; ``print(r.q)`` shows one)."""
        t = np.asarray(self.t)
        span = f"t = {t[0]:g} … {t[-1]:g} s" if t.size else "no samples"
        robot = self.meta.get("system") or self.meta.get("robot") or "?"
        robot = Path(str(robot)).stem if str(robot).endswith(".urdf") else robot
        groups: dict[str, list[str]] = {}
        for name in ARRAYS:
            dims = [
                "N" if i == 0 and d == t.size else str(d)
                for i, d in enumerate(np.shape(getattr(self, name)))
            ]
            groups.setdefault("×".join(dims) or "scalar", []).append(name)
        shapes = ", ".join(f"{', '.join(names)} [{shape}]" for shape, names in groups.items())
        status = ", ok" if not self.failed else ""
        if self.failed:
            f = self.failure or {}
            status = (
                f", failed at t = {float(f.get('t', float('nan'))):.4g} s ({f.get('kind', '?')})"
            )
        return (
            f"Results({robot}: N = {t.size} samples, {span}{status}; {shapes}; "
            f"meta: {len(self.meta)} keys)"
        )

    def index_at(self, t: float) -> int:
        """Index of the sample nearest to time ``t``."""
        return int(np.argmin(np.abs(self.t - t)))

    def error_at(self, t: float) -> float:
        """‖q − q_d‖∞ at the sample nearest to ``t``."""
        k = self.index_at(t)
        return float(np.max(np.abs(self.q[k] - self.q_d[k])))

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays by their names in the files (``lambda`` for :attr:`lambda_`)."""
        return {key: np.asarray(getattr(self, attr)) for attr, key in ARRAYS.items()}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: every array as nested lists, and ``meta`` (the schema of a
        full-array JSON, see :meth:`write`)."""
        out: dict[str, Any] = {key: value.tolist() for key, value in self.arrays().items()}
        out["meta"] = self.meta
        return out

    def write(self, path: str | Path, *, json_arrays: bool = False) -> list[Path]:
        """Write ``STEM.npz`` (the arrays) and ``STEM.json`` (their description and
        ``meta``; with ``json_arrays`` every array too), atomically, and return both paths.

        ``path`` is the stem or either file's name (``results/paper/paper``,
        ``…/paper.npz`` or ``…/paper.json``); its folder is created.
        """
        from . import _files

        npz, js = files(path)
        npz.parent.mkdir(parents=True, exist_ok=True)
        arrays = self.arrays()
        bad = [k for k, v in arrays.items() if v.dtype.kind not in "fiu"]
        if bad:  # never pickled objects in the archive
            raise SettingError(f"results arrays {', '.join(bad)} must hold numbers to be written")
        savez: Any = np.savez  # its stubs type **arrays as the allow_pickle flag
        with _files.atomic_file(npz) as fh:
            savez(fh, **arrays)
        doc: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "arrays": npz.name,
            "shapes": {k: list(v.shape) for k, v in arrays.items()},
            "meta": self.meta,
        }
        if json_arrays:
            doc.update(self.to_dict())
        _files.atomic_write(js, _files.dumps(doc))
        return [npz, js]

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` (every array and ``meta``) as strict JSON (NaN as null)
        to ``path`` only, atomically; :meth:`write` is the usual way to store results."""
        from . import _files

        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        return _files.atomic_write(p, _files.dumps(self.to_dict()))

    @classmethod
    def read(cls, path: str | Path) -> Results:
        """The results stored at ``path`` (a stem, its ``.npz`` or its ``.json``) by
        :meth:`write` or :meth:`write_json`: the arrays from the ``.npz`` if it exists
        (bit for bit), else from the JSON's arrays (null as NaN); ``meta`` from the JSON
        (empty if there is none next to the ``.npz``).

        Raises :class:`~nhmf.errors.ResultsFileError` naming the file if neither file
        exists, a file is not what :meth:`write` writes, or an array is missing or has
        rows that do not match ``t``.
        """
        npz, js = files(path)
        doc: dict[str, Any] = {}
        if js.is_file():
            try:
                doc = json.loads(js.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
                raise ResultsFileError(str(js), f"not readable as JSON ({exc})") from None
            if not isinstance(doc, dict):
                raise ResultsFileError(str(js), "expected a JSON object with 'meta'")
        elif not npz.is_file():
            raise ResultsFileError(str(npz), f"neither it nor {js.name} exists")
        meta = doc.get("meta", {})
        if not isinstance(meta, dict):
            raise ResultsFileError(str(js), f"'meta' must be an object, got {type(meta).__name__}")
        _check_status(meta, str(js))
        if npz.is_file():
            arrays = _read_npz(npz)
            where = str(npz)
        elif all(key in doc for key in ARRAYS.values()):
            arrays = {k: np.array(doc[k], dtype=float) for k in ARRAYS.values()}
            where = str(js)
        else:
            raise ResultsFileError(
                str(js),
                f"{npz.name} is missing and the JSON holds no arrays (written without "
                "json_arrays / --json)",
            )
        _check_arrays(arrays, where)
        kwargs = {attr: arrays[key] for attr, key in ARRAYS.items()}
        return cls(**kwargs, meta=meta)


#: ``meta["status"]`` of a run: finished, or stopped at a failure (``meta["failure"]``)
STATUSES = ("ok", "failed")


def _check_status(meta: dict[str, Any], where: str) -> None:
    """``meta["status"]`` one of :data:`STATUSES`, and a failed run's ``meta["failure"]``
    an object with ``t`` (a number), ``kind`` and ``message``."""
    status = meta.get("status", "ok")
    if status not in STATUSES:
        raise ResultsFileError(
            where, f"meta status must be one of {', '.join(STATUSES)}, got {status!r}"
        )
    if status == "failed":
        f = meta.get("failure")
        if (
            not isinstance(f, dict)
            or not {"t", "kind", "message"} <= set(f)
            or isinstance(f["t"], bool)
            or not isinstance(f["t"], (int, float))
        ):
            raise ResultsFileError(
                where, "a failed run's meta failure must be an object with t, kind and message"
            )


def coordinate_units(model: Any) -> list[str]:
    """The unit of each world coordinate of a :class:`~nhmf.model.PlanarBaseModel`, from its
    Pinocchio joints: x, y [m], θ [rad], then "m" for a prismatic joint and "rad" for a
    revolute or continuous one (what runs record as ``meta["coordinate_units"]``)."""
    units = []
    for i, c in enumerate(model.coordinates):
        if i < 3:  # the planar base: x, y, θ
            units.append("rad" if i == 2 else "m")
            continue
        short = model.model.joints[model.model.getJointId(c.name)].shortname()
        prismatic = short.startswith("JointModelP") and not short.startswith("JointModelPlanar")
        units.append("m" if prismatic else "rad")
    return units


def files(path: str | Path) -> tuple[Path, Path]:
    """(``STEM.npz``, ``STEM.json``) for ``path``: a stem or either file's name."""
    p = Path(path)
    if p.suffix in (".npz", ".json"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".npz"), p.with_name(p.name + ".json")


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ResultsFileError(str(path), f"not a NumPy .npz archive of arrays ({exc})") from None


def _check_arrays(arrays: dict[str, np.ndarray], where: str) -> None:
    missing = [k for k in ARRAYS.values() if k not in arrays]
    if missing:
        raise ResultsFileError(where, f"missing array(s) {', '.join(missing)}")
    t = arrays["t"]
    if t.ndim != 1:
        raise ResultsFileError(where, f"'t' must be one-dimensional, got shape {t.shape}")
    for key in ARRAYS.values():
        a = arrays[key]
        if a.dtype.kind not in "fiu" or a.ndim not in (1, 2) or a.shape[0] != t.size:
            raise ResultsFileError(
                where,
                f"array {key!r} must be numbers with {t.size} rows (one per sample of t), "
                f"got {a.dtype} of shape {a.shape}",
            )
