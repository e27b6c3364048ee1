"""The ``nhmf`` command line.  Heavy modules are imported inside the sub-commands."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def _lock_arg(text: str) -> tuple[str, float]:
    name, _, value = text.partition("=")
    try:
        return name, float(value) if value else 0.0
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"--lock expects NAME or NAME=VALUE, got {text!r}"
        ) from exc


def _cmd_info(args: argparse.Namespace) -> int:
    from .info import describe
    from .model import load

    model = load(
        args.robot,
        lock=dict(args.lock) if args.lock else None,
        keep=args.keep or None,
        base_only=args.base_only,
    )
    print(describe(model))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``nhmf`` command."""
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="nhmf",
        description="Robust motion/force tracking control of nonholonomic mechanical systems "
        "(Oya, Su & Katoh, IEEE T-RA 2003).",
    )
    parser.add_argument("--version", action="version", version=f"nhmf {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    info = sub.add_parser("info", help="summarise a URDF robot on a planar base")
    info.add_argument("robot", help="URDF path, or a robot name (trolley, diffdrive, tiago)")
    info.add_argument(
        "--lock",
        action="append",
        type=_lock_arg,
        metavar="JOINT[=VALUE]",
        help="lock a joint (at VALUE rad or m; default 0); repeatable",
    )
    info.add_argument(
        "--keep",
        action="append",
        metavar="JOINT",
        help="lock every moving joint except these; repeatable",
    )
    info.add_argument(
        "--base-only",
        action="store_true",
        help="lock every moving joint that is not a detected wheel",
    )
    info.set_defaults(func=_cmd_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nhmf`` command."""
    from .errors import NhmfError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except NhmfError as exc:
        print(f"nhmf: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
