"""The ``nhmf`` command line, one module per command (:mod:`.info`, :mod:`.robots`,
:mod:`.paper`, :mod:`.run`, :mod:`.sweep`); what they share is in :mod:`._common`.  Heavy modules are
imported inside the commands, so ``nhmf --help`` stays light."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ._common import CONTROLLERS, PROGRAM, SYSTEMS, TRAJECTORIES, default_out

__all__ = ["CONTROLLERS", "SYSTEMS", "TRAJECTORIES", "build_parser", "default_out", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``nhmf`` command."""
    from .. import __version__
    from . import info, paper, robots, run, sweep

    parser = argparse.ArgumentParser(
        prog="nhmf",
        description="Robust motion/force tracking control of nonholonomic mechanical systems "
        "(Oya, Su & Katoh, IEEE T-RA 2003).",
    )
    parser.add_argument("--version", action="version", version=f"nhmf {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    fmt = argparse.RawDescriptionHelpFormatter
    for command in (info, robots, paper, run, sweep):
        command.add_parser(sub, fmt)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nhmf`` command (``argv`` None: ``sys.argv``, and this is the
    program: after an interrupted sweep a second Ctrl-C ends the process at once)."""
    from ..errors import OFFERED, PROGRESS, SURFACE, MemoryBudgetError, NhmfError

    parser = build_parser()
    args = parser.parse_args(argv)
    args.as_program = argv is None  # the nhmf command itself (not a call from Python)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    import contextlib

    args.cleanup = contextlib.ExitStack()  # what a command holds until it ends (its --out)
    if args.as_program:
        _stop_on_signals()
        _no_collection_at_exit()
    token = SURFACE.set("cli")  # hints name command-line options, not Python keywords
    offered = OFFERED.set(frozenset(vars(args)))  # ... and only this command's
    program = PROGRAM.set(args.as_program)
    shown = PROGRESS.set(lambda m: print(f"nhmf: {m}", file=sys.stderr, flush=True))
    from ..urdf import XACRO_ARGS

    xacro_token = XACRO_ARGS.set(None)
    try:
        if getattr(args, "xacro_arg", None):  # this command's .xacro files, wherever read
            from ..urdf import parse_xacro_args

            XACRO_ARGS.set(parse_xacro_args(args.xacro_arg))
        code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, where it is handled
        return code
    except MemoryBudgetError as exc:
        print(
            f"nhmf: error: --t-end and --dt give {exc.steps} steps, about "
            f"{exc.estimate / 1e9:.3g} GB of recorded samples, more than --max-memory "
            f"{exc.budget / 1e9:g} GB: shorten --t-end, lengthen --dt, or raise --max-memory",
            file=sys.stderr,
        )
        return 2
    except NhmfError as exc:
        print(f"nhmf: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `nhmf info tiago | head`: the reader left, not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # the machine's, not the input's: a full disk, a lost folder
        if isinstance(exc, BrokenPipeError):
            raise
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"nhmf: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM or SIGHUP outside a sweep (which
        # keeps its rows itself): the files being written are removed, nothing is left half
        signum = getattr(exc, "signum", None)
        if signum is None:
            print("\nnhmf: interrupted", file=sys.stderr)
            return 130
        import signal

        print(f"\nnhmf: stopped by {signal.Signals(signum).name}", file=sys.stderr)
        return 128 + signum
    finally:
        args.cleanup.close()
        XACRO_ARGS.reset(xacro_token)
        PROGRESS.reset(shown)
        OFFERED.reset(offered)
        SURFACE.reset(token)
        PROGRAM.reset(program)


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP, handled as Ctrl-C is (exit status 128 + the signal's number)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _stop_on_signals() -> None:
    """SIGTERM and SIGHUP end the command as Ctrl-C does (temporary files removed, an
    output folder released); a sweep installs its own handlers while it runs."""
    import signal

    def stop(signum: int, frame: object) -> None:
        raise Stopped(signum)

    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, stop)


def _no_collection_at_exit() -> None:
    """At the program's exit, first move every object into the cyclic garbage
    collector's permanent generation (``gc.freeze``, an ``atexit`` handler: the last to
    run), so that the interpreter's final collections do not walk them: with figures
    drawn (matplotlib's modules and the figures' artists, in reference cycles) they cost
    0.2 s CPU, a fifth of the figures' cost (issue #30).  The memory goes back to the
    operating system as it does anyway; the other exit handlers, the closing of files
    and the flushing of the streams are unchanged (nhmf's own files are closed by then)."""
    import atexit
    import gc

    atexit.register(gc.freeze)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
