"""The CI regression comparison (benchmark/regression.py): what fails and what is only noted."""

from __future__ import annotations

import math

import pandas as pd

from benchmark.regression import compare


def _frame(rows: list[tuple[str, str, str, float]]) -> pd.DataFrame:
    return pd.DataFrame([{"task_id": t, "method": m, "metric": x, "mean": v, "n": 2}
                         for t, m, x, v in rows])


REF = _frame([
    ("hz3/trajectory-v0", "CFM-RS", "rmse_position", 30.0),    # lower is better
    ("hz3/reward-recovery-v0", "BC", "mean_reward", -0.10),    # higher is better
    ("hz3/trajectory-v0", "CFM-RS", "red_light_violations", 0.0),
])


def test_identical_and_within_tolerance_pass() -> None:
    assert compare(REF, REF) == ([], [])
    near = REF.copy()
    near.loc[0, "mean"] = 30.0 * 1.019  # inside 2 %
    assert compare(near, REF) == ([], [])


def test_worse_beyond_tolerance_fails_in_the_metrics_direction() -> None:
    worse = REF.copy()
    worse.loc[0, "mean"] = 31.0          # RMSE up 3.3 %
    worse.loc[1, "mean"] = -0.11         # reward down 10 %
    worse.loc[2, "mean"] = 1.0           # a red-light violation appeared (atol only)
    bad, notes = compare(worse, REF)
    assert len(bad) == 3 and not notes
    assert any(b.startswith("hz3/trajectory-v0/CFM-RS/rmse_position: 31 vs reference 30")
               and "min is better" in b for b in bad)
    assert any(b.startswith("hz3/reward-recovery-v0/BC/mean_reward: -0.11 vs reference -0.1")
               and "max is better" in b for b in bad)


def test_better_is_noted_not_failed() -> None:
    better = REF.copy()
    better.loc[0, "mean"] = 20.0
    better.loc[1, "mean"] = -0.05
    bad, notes = compare(better, REF)
    assert bad == [] and len(notes) == 2


def test_new_and_vanished_cells_are_noted() -> None:
    cur = pd.concat([REF.iloc[1:], _frame([("tiny/trajectory-v0", "BC", "rmse_position", 5.0)])])
    bad, notes = compare(cur, REF)
    assert bad == []
    assert any(n.startswith("missing now: hz3/trajectory-v0/CFM-RS/rmse_position") for n in notes)
    assert any(n.startswith("new: tiny/trajectory-v0/BC/rmse_position") for n in notes)


def test_a_metric_that_became_nan_fails() -> None:
    cur = REF.copy()
    cur.loc[1, "mean"] = math.nan
    bad, _ = compare(cur, REF)
    assert bad == ["hz3/reward-recovery-v0/BC/mean_reward: NaN vs reference -0.1"]
    both = REF.copy()
    both.loc[1, "mean"] = math.nan
    assert compare(both, both) == ([], [])


def test_a_timed_out_run_is_slower_not_a_regression() -> None:
    from benchmark.regression import failed_runs

    failed = pd.DataFrame([
        {"run_id": "ci/hz3/trajectory-v1/DeepIRL/rep0", "status": "timeout",
         "error": "wall-time budget exceeded (180 s)"},
        {"run_id": "ci/hz3/trajectory-v1/BC/rep1", "status": "failed",
         "error": "RuntimeError: boom"},
    ])
    bad, slower = failed_runs(failed)
    assert bad == ["run ci/hz3/trajectory-v1/BC/rep1 failed: RuntimeError: boom"]
    assert slower == ["run ci/hz3/trajectory-v1/DeepIRL/rep0 hit its wall-time cap: wall-time "
                      "budget exceeded (180 s); rerun with a larger --wall-time-scale or on a "
                      "quieter machine (its values are not compared)"]
    assert failed_runs(failed.iloc[:0]) == ([], [])
