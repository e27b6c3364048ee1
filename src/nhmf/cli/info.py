"""``nhmf info``: a robot as ``nhmf run`` would use it."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ._common import (
    SYSTEMS,
    base_kwargs,
    base_options,
    lock_arg,
    wrap,
    xacro_args,
)


def _cmd_info(args: argparse.Namespace) -> int:
    """``nhmf info``: the file read once (its model as --lock/--keep/--base-only make it,
    and every wheel's role); exit status 1 when ``nhmf run`` would refuse the base."""
    from ..info import report
    from ..model import load
    from ..robots import resolve, spelled
    from ..urdf import read_urdf

    args.robot = spelled(args.robot)  # knife_edge and knife-edge: one name, printed once
    desc = read_urdf(resolve(args.robot), xacro_args=xacro_args(args) or None)
    model = load(
        desc,
        lock=dict(args.lock) if args.lock else None,
        keep=args.keep or None,
        base_only=args.base_only,
    )
    text, status = report(model, **base_kwargs(args))
    builtin = str(args.robot).replace("_", "-")
    if builtin in SYSTEMS and not Path(args.robot).exists():  # `run` takes the built-in
        from .. import systems

        sysm = systems.get(builtin)
        c = sysm.constraints
        text += (
            f"\nnhmf run {builtin} uses the built-in system {builtin!r}: n = {c.n}, "
            f"{c.m} constraint(s)"
        )
        status = 0  # `nhmf run` takes the built-in system
    print(text)
    return status


def add_parser(sub: Any, fmt: Any) -> None:
    """The ``info`` sub-command of ``sub`` (argparse sub-parsers; ``fmt``: the help formatter)."""
    info = sub.add_parser(
        "info",
        help="summarise a URDF robot on a planar base",
        formatter_class=fmt,
        description=wrap(
            "Summarise a robot as `nhmf run` would use it: the coordinates q and n, "
            "the bodies and their masses, the locked joints, every wheel's role, the base's "
            "kind and its constraints."
        ),
        epilog="example:\n  nhmf info tiago --base-only",
    )
    info.add_argument("robot", help="URDF path, or a robot name (trolley, diffdrive, tiago)")
    info.add_argument(
        "--lock",
        action="append",
        type=lock_arg,
        metavar="JOINT[=VALUE]",
        help="lock a joint (at VALUE rad or m; default 0); repeatable",
    )
    info.add_argument(
        "--keep", action="append", metavar="JOINT", help="lock every moving joint except these"
    )
    info.add_argument(
        "--base-only", action="store_true", help="lock every moving joint that is not a wheel"
    )
    base_options(info)
    info.set_defaults(func=_cmd_info)
