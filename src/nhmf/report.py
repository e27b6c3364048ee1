"""Text summaries of closed-loop results (what ``nhmf paper`` and ``nhmf run`` print)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .results import Results

#: times of the summary table [s]
REPORT_TIMES = (1.0, 2.0, 5.0, 10.0, 20.0, 30.0)


def number(x: Any, spec: str = ".3g", *, inf: str = "diverged", nan: str = "n/a") -> str:
    """``x`` formatted by ``spec``, or a word where a table would print ``inf`` or ``nan``:
    ``inf`` (an error or a peak of a run that diverged) and ``nan`` (nothing to measure)."""
    v = float(x)
    if np.isnan(v):
        return nan
    if np.isinf(v):
        return inf if v > 0 else "-" + inf
    return format(v, spec)


def summary(results: Results, times: tuple[float, ...] = REPORT_TIMES) -> dict[str, Any]:
    """Errors ‖q − q_d‖∞ and ‖y − y_d‖∞ at ``times``, the λ settle value, reachability."""
    ts = [t for t in times if t <= results.t[-1] + 1e-9]
    if not ts or ts[-1] < results.t[-1] - 1e-9:
        ts.append(float(results.t[-1]))
    tail = results.t >= results.t[-1] - min(1.0, 0.1 * results.t[-1])
    force_err = results.lambda_d - results.lambda_
    chained_err = np.max(np.abs(results.y - results.y_d), axis=1)
    return {
        "errors": {f"{t:g}": results.error_at(t) for t in ts},
        "chained_errors": {f"{t:g}": float(chained_err[results.index_at(t)]) for t in ts},
        "lambda_final": np.mean(results.lambda_[tail], axis=0).tolist(),
        "force_error_final": np.mean(force_err[tail], axis=0).tolist(),
        "peak_tau": np.max(np.abs(results.tau), axis=0).tolist(),
        "reachability": results.meta.get("reachability"),
        "lambda_controllable": results.meta.get("lambda_controllable"),
    }


def format_summary(results: Results, title: str) -> str:
    """A short table: errors over time, λ, what the actuation reaches, wall time."""
    s = summary(results)
    meta = results.meta
    lines = [
        f"{title}, actuation={meta['actuation']}, integrator={meta['integrator']}, "
        f"dt={meta['dt']:g} s, t_end={meta['t_end']:g} s",
        f"  {'t [s]':>6}  {'max|q - q_d|':>13}  {'max|y - y_d|':>13}",
    ]
    for t, err in s["errors"].items():
        lines.append(
            f"  {t:>6}  {number(err, '.3e'):>13}  {number(s['chained_errors'][t], '.3e'):>13}"
        )
    lam = ", ".join(number(x, ".6g") for x in s["lambda_final"])
    lam_d = ", ".join(number(x, "g") for x in results.lambda_d[0])
    ferr = ", ".join(number(x, ".6g") for x in s["force_error_final"])
    lines.append(f"  lambda -> [{lam}] N (lambda_d = [{lam_d}]); lambda_d - lambda -> [{ferr}] N")
    reach = s["reachability"] or {}
    m = reach.get("m")
    if meta["actuation"] == "generalized":
        K = np.asarray(meta["gains"]["K_lambda"]).tolist()
        lines.append(
            f"  actuation: generalized forces (the proof's assumption) reach all {m} constraint "
            f"direction(s); expected lambda_d - lambda = -lambda_free/(1 + K_lambda), K_lambda = {K}"
        )
    elif not s["lambda_controllable"]:
        asked = bool(np.any(results.lambda_d != 0))
        lines.append(
            f"  actuation: once the actuators produce the motion they reach "
            f"{reach.get('reachable')} of {m} constraint-force direction(s): lambda is fixed by "
            "the motion"
            + (" and CANNOT track lambda_d" if asked else " (no lambda_d was asked for)")
        )
    else:
        lines.append(f"  actuation: the actuators reach all {m} constraint direction(s)")
    peak = ", ".join(number(x) for x in s["peak_tau"])
    loop = f"the loop {meta['wall_time_s']:.2f} s wall"
    if "cpu_time_s" in meta:
        loop += f", {meta['cpu_time_s']:.2f} s CPU"
    lines.append(f"  peak |tau| = [{peak}]; {loop}")
    return "\n".join(lines)
