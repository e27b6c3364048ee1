"""An output folder written as one transaction.

Every command that writes into a folder (``nhmf paper``, ``nhmf run``, ``nhmf sweep``)
holds it through an :class:`OutputFolder` for the whole command:

- **one writer at a time**: an exclusive lock (``flock``) on ``.nhmf.lock`` in the
  folder, taken before any work; a second command writing the same folder is refused at
  once with one line naming the first (its process id and command line);
- **a manifest**: ``nhmf-manifest.json`` lists the files nhmf wrote there (name, size,
  SHA-256, the command).  Only files that an earlier manifest lists are ever replaced or
  removed, and only with ``--force``; a file of the user's own (not in the manifest) is
  never touched: a run that would write over it is refused.  A folder without a manifest
  (an earlier nhmf, or a folder of the user's) keeps the older rule: ``--force`` replaces
  the files a command writes, and nothing else is removed;
- **nothing left behind** by a command that fails before it wrote anything: the lock
  file is removed, and the folder too when the command created it and it is empty;
- **nothing lost** by a command stopped (Ctrl-C, SIGTERM) or failing after it wrote some of
  its files: those it finished are recorded in the manifest (marked ``"complete": false``),
  so that they stay nhmf's files (``--force`` replaces or removes them) and the user can
  tell a whole run from a part of one.

The files themselves are written atomically (:func:`nhmf._files.atomic_write`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType
from typing import Any

from ._files import atomic_write, prepare_dir
from .errors import ExistingResultsError, OutputError

MANIFEST = "nhmf-manifest.json"
LOCK = ".nhmf.lock"


class OutputBusyError(OutputError):
    """Another nhmf command is writing the same output folder."""


class OutputFolder:
    """The output folder ``path`` (named ``what`` in messages, e.g. ``--out``) held as
    one transaction (module docstring); a context manager.

    :meth:`claim` checks the files a command will write before any work;
    :meth:`commit` records what it wrote and removes what an earlier run of nhmf wrote
    that this one replaced by nothing.
    """

    def __init__(self, path: str | Path, what: str = "--out", *, force: bool = False) -> None:
        self.path = Path(path)
        self.what = what
        self.force = bool(force)
        self.created = False
        self.committed = False
        self._fd: int | None = None
        self._previous: dict[str, Any] = {}
        self.removed: list[str] = []
        """The files :meth:`commit` removed (an earlier run's, not written again)."""
        self._claimed: dict[str, tuple[int, int] | None] = {}
        """The targets of :meth:`claim` and what was at their path then (inode, mtime)."""

    # -- the lock ---------------------------------------------------------------------
    def __enter__(self) -> OutputFolder:
        try:
            self.created = not self.path.exists()
        except OSError:  # a name too long: prepare_dir says so in one line
            self.created = False
        prepare_dir(self.path, self.what)
        self._lock()
        try:
            self._previous = self._read_manifest()
        except BaseException:
            self.release()
            raise
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()

    def _lock(self) -> None:
        import fcntl

        lock = self.path / LOCK
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise OutputBusyError(
                    str(self.path),
                    f"another nhmf command is writing {self.what} now ({holder}); wait for it "
                    f"to end, or give another {self.what}",
                ) from None
            try:  # the file we locked is still the one at the path (not one just removed)
                same = os.fstat(fd).st_ino == os.stat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()}: {' '.join(sys.argv) or 'nhmf'}\n".encode())
        self._fd = fd

    def release(self) -> None:
        """Unlock (and remove the lock file); a folder this command created and left
        empty is removed too."""
        if self._fd is None:
            return
        if not self.committed:
            with contextlib.suppress(OSError):  # keep a record of what was finished
                done = self.finished()
                if done:
                    self.commit([self.path / n for n in done], complete=False)
        with contextlib.suppress(OSError):
            (self.path / LOCK).unlink()
        os.close(self._fd)  # closing releases the flock
        self._fd = None
        if self.created and not self.committed:
            with contextlib.suppress(OSError):  # only if nothing was written into it
                self.path.rmdir()

    # -- the manifest -----------------------------------------------------------------
    def _read_manifest(self) -> dict[str, Any]:
        p = self.path / MANIFEST
        if not p.is_file():
            return {}
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
            files = doc["files"]
            if not isinstance(files, dict):
                raise TypeError
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
            raise OutputError(
                str(p), "not a manifest nhmf can read: remove it, or give another " + self.what
            ) from None
        return {str(k): v for k, v in files.items()}

    @property
    def has_manifest(self) -> bool:
        return (self.path / MANIFEST).is_file()

    def nhmf_wrote(self, name: str) -> bool:
        """Whether an earlier manifest lists ``name`` (a file nhmf wrote here)."""
        return name in self._previous

    def claim(
        self, targets: Iterable[str | Path], hint: str = "pass --force to overwrite them"
    ) -> None:
        """Refuse, before any work, to write over a file of ``targets`` that exists:
        always when it is the user's own (not in a manifest), without ``force`` when nhmf
        wrote it (:class:`~nhmf.errors.ExistingResultsError`, one line)."""
        names = [Path(t).name for t in targets]
        for n in names:
            self._claimed[n] = _identity(self.path / n)
        found = [n for n in dict.fromkeys(names) if (self.path / n).exists()]
        if self.has_manifest:
            theirs = [n for n in found if not self.nhmf_wrote(n)]
            if theirs:
                shown = ", ".join(theirs[:4]) + (", ..." if len(theirs) > 4 else "")
                raise OutputError(
                    str(self.path),
                    f"it holds files nhmf did not write ({shown}), which this command would "
                    f"replace; move them, or give another {self.what}",
                )
        if found and not self.force:
            raise ExistingResultsError(str(self.path), found, hint)

    def finished(self) -> list[str]:
        """The claimed targets this command has written (each file is written whole and
        renamed into place, so a new file at a target's path is a finished one)."""
        return [
            n
            for n, before in self._claimed.items()
            if (now := _identity(self.path / n)) is not None and now != before
        ]

    def commit(
        self,
        written: Iterable[str | Path],
        replaceable: Iterable[str | Path] = (),
        *,
        complete: bool = True,
    ) -> Path:
        """Record ``written`` in the manifest (with the files an earlier manifest lists
        that are still here), after removing the files of ``replaceable`` (those this
        command could have written) that an earlier manifest lists and this command did
        not write again: a folder reused with ``--force`` keeps nothing of an earlier run
        beside the new results.  ``complete=False``: the command ended before it wrote
        everything (:meth:`release` records what it finished).  Returns the manifest's
        path."""
        here = self.path.resolve()
        names = {Path(w).name for w in written if Path(w).resolve().parent == here}
        self.removed = []
        for name in dict.fromkeys(Path(r).name for r in replaceable):
            if name not in names and self.nhmf_wrote(name) and (self.path / name).is_file():
                (self.path / name).unlink()
                self.removed.append(name)
        files = {k: v for k, v in self._previous.items() if (self.path / k).is_file()}
        command = " ".join(sys.argv[1:2]) or "nhmf"
        for name in sorted(names):
            p = self.path / name
            files[name] = {
                "bytes": p.stat().st_size,
                "sha256": hashlib.sha256(p.read_bytes()).hexdigest(),
                "command": command,
            }
        doc: dict[str, Any] = {"format": "nhmf-manifest", "version": 1, "files": files}
        if not complete:
            doc["complete"] = False
        out = atomic_write(self.path / MANIFEST, json.dumps(doc, indent=1, sort_keys=True) + "\n")
        self.committed = True
        return out


def _identity(path: Path) -> tuple[int, int] | None:
    """(inode, mtime in ns) of the file at ``path``, or None when there is none."""
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_ino, st.st_mtime_ns)


def _holder(fd: int) -> str:
    """What the lock file says of the command that holds it."""
    try:
        text = os.pread(fd, 300, 0).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return text.splitlines()[0] if text else "its process id is unknown"
