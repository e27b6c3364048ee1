"""Output files: atomic writes through unique temporary names, strict JSON, and output
paths checked before anything is simulated.

Every file nhmf writes goes through :func:`atomic_write` or :func:`atomic_file`: the
data go to a temporary file of a unique name in the target's folder, which is then
renamed over the target, so a killed process leaves either the old file or the new one
(never a torn one), two writers of one folder never share a temporary file, and the
temporary file is removed on every failure (a full disk, an exception, Ctrl-C).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import uuid
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import CacheWarning, OutputError

#: folders of the kernel's pseudo file systems: never an output
_PSEUDO = ("/proc", "/sys", "/dev")


def _temp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp")


@contextlib.contextmanager
def atomic_file(path: str | Path, *, mode: int = 0o644) -> Iterator[IO[bytes]]:
    """A binary file object whose contents replace ``path`` when the block ends normally.

    The temporary file is created exclusively with ``mode`` (the umask applies) and
    removed if the block or the write fails.
    """
    target = Path(path)
    tmp = _temp_name(target)
    fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, mode)
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write(path: str | Path, data: str | bytes, *, mode: int = 0o644) -> Path:
    """Write ``data`` (text is UTF-8) to ``path`` atomically; see :func:`atomic_file`."""
    raw = data.encode() if isinstance(data, str) else data
    with atomic_file(path, mode=mode) as fh:
        fh.write(raw)
    return Path(path)


def strict(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None and NumPy values made plain
    (what :func:`dumps` writes)."""
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON (RFC 8259): NaN and ±inf are written as null, never as bare ``NaN``."""
    return json.dumps(strict(obj), allow_nan=False, **kwargs)


def prepare_dir(path: str | Path, what: str) -> Path:
    """Create the folder ``path`` (and its parents) and check that files can be created in
    it, or raise :class:`~nhmf.errors.OutputError` naming ``what`` (e.g. ``--out``)."""
    p = Path(path)
    try:
        resolved = p.resolve()
        for pseudo in _PSEUDO:
            if resolved == Path(pseudo) or Path(pseudo) in resolved.parents:
                raise OutputError(str(p), f"{what} is under {pseudo}, a kernel file system")
        if p.exists() and not p.is_dir():
            raise OutputError(str(p), f"{what} must be a folder, and this is a file")
        p.mkdir(parents=True, exist_ok=True)
        probe = _temp_name(p / "probe")
        os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
        probe.unlink()
    except OSError as exc:  # a name too long, no permission, a full disk
        if isinstance(exc, OutputError):
            raise
        raise OutputError(
            _short(str(p)), f"{what} cannot be created or written ({exc.strerror or exc})"
        ) from None
    return p


def _short(text: str, n: int = 80) -> str:
    """``text`` for a one-line message: at most ``n`` characters (the middle elided)."""
    return text if len(text) <= n else text[: n // 2 - 2] + "..." + text[-(n // 2 - 1) :]


def prepare_file(path: str | Path, what: str) -> Path:
    """Check that the file ``path`` can be written (its folder is created), or raise
    :class:`~nhmf.errors.OutputError` naming ``what`` (e.g. ``--html``)."""
    p = Path(path)
    if p.is_dir() or not p.name:
        raise OutputError(str(p), f"{what} must be a file name, and this is a folder")
    prepare_dir(p.parent, f"the folder of {what}")
    return p


def untrusted(st: os.stat_result) -> str:
    """Why a cache folder or file of this ``os.stat`` result must not be used ("" if it
    may): owned by another user, or writable by its group or by others."""
    if not hasattr(os, "getuid"):  # Windows: no owners and modes of this kind
        return ""
    uid = os.getuid()
    if st.st_uid != uid:
        return f"owned by user id {st.st_uid}, not by you ({uid})"
    who = {0o022: "its group and others", 0o020: "its group", 0o002: "others"}
    bits = st.st_mode & 0o022
    return f"writable by {who[bits]} (mode {st.st_mode & 0o777:o})" if bits else ""


def read_trusted(path: Path) -> tuple[bytes | None, str]:
    """(the bytes of the cache file ``path``, "") if it can be read and is trusted (see
    :func:`untrusted`, checked on the open file), else (None, why not; "" if missing or
    unreadable)."""
    try:
        with open(path, "rb") as fh:
            why = untrusted(os.fstat(fh.fileno()))
            return (None, why) if why else (fh.read(), "")
    except OSError:
        return None, ""


def warn_untrusted(path: Path, why: str) -> None:
    """A :class:`~nhmf.errors.CacheWarning` that the cache file ``path`` is ``why`` (it is
    rebuilt and replaced, never executed or loaded)."""
    warnings.warn(
        f"the nhmf cache file {path} is {why}: it is not used, and is replaced",
        CacheWarning,
        stacklevel=3,
    )


def read_text_file(p: str | Path, what: str, limit: int, error: type[Exception]) -> str:
    """The UTF-8 text of the regular file ``p``, at most ``limit`` bytes, or one
    ``error`` line (an NhmfError class taking the message): a device, FIFO or folder is never opened for reading
    (it could block or never end), and nothing of a file that is not text is shown."""
    import stat

    try:
        st = os.stat(p)
    except OSError as exc:
        raise error(f"cannot read {what} {str(p)!r}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} {str(p)!r} is not a regular file")
    if st.st_size > limit:
        raise error(
            f"{what} {str(p)!r} is {st.st_size / 2**20:.0f} MiB, more than the "
            f"{limit / 2**20:.0f} MiB nhmf reads: thin its samples"
        )
    try:
        with open(p, "rb") as fh:
            raw = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {str(p)!r}: {exc.strerror}") from None
    if len(raw) > limit:  # grew while read (a file the kernel makes up as it goes)
        raise error(f"{what} {str(p)!r} is larger than the {limit} bytes nhmf reads")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{what} {str(p)!r} is not a UTF-8 text file") from None
    if "\x00" in text:
        raise error(f"{what} {str(p)!r} is not a text file (it holds NUL bytes)")
    return text


@functools.cache
def source_digest(path: str) -> str:
    """The digest of the source file at ``path`` as this process first read it (the cache
    keys of generated code, :mod:`nhmf.fused`, :mod:`nhmf.friction`): a source edited while
    the process runs keeps the key of the code the process has loaded (a key read afresh
    would file the old code's output under the new code's name)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
