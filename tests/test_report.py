"""Printed summaries: numbers, or a word where a table would print inf or nan."""

from __future__ import annotations

import dataclasses
import functools
import warnings

import numpy as np
import pytest

from nhmf import errors, paper, report, sweep


@functools.cache
def short_run():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ForceNotControllableWarning)
        return paper.simulate(t_end=1.2)


@pytest.mark.parametrize(
    ("x", "spec", "text"),
    [(1.23456e-4, ".3e", "1.235e-04"), (np.inf, ".3g", "diverged"), (-np.inf, ".2e", "-diverged"),
     (np.nan, ".3g", "n/a"), (7, "g", "7")],
)  # fmt: skip
def test_number_says_a_word_for_inf_and_nan(x, spec, text):
    assert report.number(x, spec) == text


def test_a_diverged_run_summary_prints_no_inf():
    r = short_run()
    bad = dataclasses.replace(r, q=r.q.copy(), tau=r.tau.copy())
    bad.q[r.index_at(1.0) :] = np.inf  # the state left the finite numbers after 1 s
    bad.tau[-1] = np.inf
    text = report.format_summary(bad, "test")
    assert "inf" not in text and "nan" not in text.lower().replace("n/a", "")
    assert "diverged" in text
    good = report.format_summary(r, "test")
    assert "diverged" not in good and f"{r.error_at(1.0):.3e}" in good


def test_the_sweep_table_says_diverged_and_n_a_never_inf():
    row = {
        "controller": "robust", "runs": 2, "converged": 1, "final_error_median": 1e-3,
        "final_error_max": float("inf"), "settling_time_median": float("nan"),
        "rms_error_median": 0.1, "rms_force_error_median": 0.2, "peak_tau_max": float("inf"),
        "rms_tau_median": 1.0, "chattering_median": 2.0, "wall_time_median": 0.5,
    }  # fmt: skip
    line = sweep.format_table([row]).splitlines()[-1]
    assert "inf" not in line and "nan" not in line
    assert line == (
        "| robust | 1/2 | 1.00e-03 / diverged | n/a | 0.1 | 0.2 | diverged | 1 | 2 | 0.50 |"
    )
