"""``nhmf paper``: the paper's Sec. IV experiment."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ._common import (
    EXIT_RUN_FAILED,
    check_offset,
    default_out,
    failed_line,
    finish,
    gains_arg,
    law_options,
    loop_kwargs,
    loop_options,
    memory_budget,
    preflight,
    run_reporting_warnings,
    view,
    wrap,
    write_html,
    write_results,
)


def _cmd_paper(args: argparse.Namespace) -> int:
    """``nhmf paper``; a run that fails on the way keeps its results up to the failure
    and exits with :data:`EXIT_RUN_FAILED`."""
    from .. import paper

    gains = gains_arg(args)
    check_offset(args.offset, 3, "X,Y,THETA (m, m, rad)")
    args.out = args.out or str(default_out("paper"))
    out = preflight(args, "paper.json", args.t_end)
    with memory_budget(args):
        results = run_reporting_warnings(
            paper.simulate,
            gains=gains,
            offset=args.offset,
            controller=args.controller,
            on_failure="keep",
            **loop_kwargs(args),
        )
    written = write_results(
        results, out, "paper.json", figures=not args.no_figures, json_arrays=args.json, svg=args.svg
    )
    html, told = write_html(results, args)
    written += [html] if html is not None else []
    finish(args, "\n".join(filter(None, [paper.format_summary(results), told])), written)
    if results.failed:
        print(failed_line(results, out), file=sys.stderr)
        return EXIT_RUN_FAILED
    view(results, args)
    return 0


def add_parser(sub: Any, fmt: Any) -> None:
    """The ``paper`` sub-command of ``sub`` (argparse sub-parsers; ``fmt``: the help formatter)."""
    pap = sub.add_parser(
        "paper",
        help="run the paper's Sec. IV experiment (Figs. 3-5)",
        formatter_class=fmt,
        description=wrap(
            "Run the paper's Sec. IV experiment (the trolley on a circle, lambda_d = "
            "10 N), print the error table and write paper.npz (the arrays), paper.json (meta "
            "and summary) and Figs. 3-5 with three more figures as PNG (--svg: SVG too) into "
            "--out (default: results/paper)."
        ),
        epilog="example (a folder of its own, so that it runs after the quick start):\n"
        "  nhmf paper --out results/paper-html --html results/paper-html/paper.html",
    )
    law_options(pap)
    loop_options(pap, t_end=20.0)
    pap.set_defaults(func=_cmd_paper)
