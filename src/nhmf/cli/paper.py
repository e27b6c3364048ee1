"""``nhmf paper``: the paper's Sec. IV experiment."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import (
    check_conditions,
    conditions_of,
    conditions_options,
    default_out,
    finish,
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
    from .. import paper

    cond = conditions_of(args)
    check_conditions(cond, args.dt, args.t_end)
    args.out = args.out or str(default_out("paper"))
    out = preflight(args, "paper.json", args.t_end)
    with memory_budget(args):
        results = run_reporting_warnings(paper.simulate, **loop_kwargs(args), conditions=cond)
    written = write_results(
        results, out, "paper.json", figures=not args.no_figures, json_arrays=args.json, svg=args.svg
    )
    html, told = write_html(results, args)
    written += [html] if html is not None else []
    finish(args, "\n".join(filter(None, [paper.format_summary(results), told])), written)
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
        epilog="example:\n  nhmf paper --t-end 20 --html results/paper/paper.html",
    )
    loop_options(pap, t_end=20.0)
    conditions_options(pap)
    pap.set_defaults(func=_cmd_paper)
