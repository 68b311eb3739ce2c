"""The CI regression comparison (benchmark/regression.py): what fails and what is only noted."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from benchmark.regression import compare, in_scope, parse_run_id, read_reference


def _frame(rows: list[tuple[str, str, str, float]], rep: int = 0) -> pd.DataFrame:
    return pd.DataFrame([{"run_id": f"ci/{t}/{m}/rep{rep}", "task_id": t, "method": m,
                          "rep": rep, "metric": x, "value": v} for t, m, x, v in rows])


REF = _frame([
    ("hz3/trajectory-v0", "CFM-RS", "rmse_position", 30.0),    # lower is better
    ("hz3/reward-recovery-v0", "BC", "mean_reward", -0.10),    # higher is better
    ("hz3/trajectory-v0", "CFM-RS", "red_light_violations", 0.0),
])


def test_identical_and_within_tolerance_pass() -> None:
    assert compare(REF, REF) == ([], [])
    near = REF.copy()
    near.loc[0, "value"] = 30.0 * 1.019  # inside 2 %
    assert compare(near, REF) == ([], [])


def test_worse_beyond_tolerance_fails_in_the_metrics_direction() -> None:
    worse = REF.copy()
    worse.loc[0, "value"] = 31.0          # RMSE up 3.3 %
    worse.loc[1, "value"] = -0.11         # reward down 10 %
    worse.loc[2, "value"] = 1.0           # a red-light violation appeared (atol only)
    bad, notes = compare(worse, REF)
    assert len(bad) == 3 and not notes
    assert any(b.startswith("hz3/trajectory-v0/CFM-RS/rep0/rmse_position: 31 vs reference 30")
               and "min is better" in b for b in bad)
    assert any(b.startswith("hz3/reward-recovery-v0/BC/rep0/mean_reward: -0.11 vs reference -0.1")
               and "max is better" in b for b in bad)


def test_better_is_noted_not_failed() -> None:
    better = REF.copy()
    better.loc[0, "value"] = 20.0
    better.loc[1, "value"] = -0.05
    bad, notes = compare(better, REF)
    assert bad == [] and len(notes) == 2


def test_new_and_vanished_cells_are_noted() -> None:
    cur = pd.concat([REF.iloc[1:], _frame([("tiny/trajectory-v0", "BC", "rmse_position", 5.0)])])
    bad, notes = compare(cur, REF)
    assert bad == []
    assert any(n.startswith("missing now: hz3/trajectory-v0/CFM-RS/rep0/rmse_position") for n in notes)
    assert any(n.startswith("new: tiny/trajectory-v0/BC/rep0/rmse_position") for n in notes)


def test_a_metric_that_became_nan_fails() -> None:
    cur = REF.copy()
    cur.loc[1, "value"] = math.nan
    bad, _ = compare(cur, REF)
    assert bad == ["hz3/reward-recovery-v0/BC/rep0/mean_reward: NaN vs reference -0.1"]
    both = REF.copy()
    both.loc[1, "value"] = math.nan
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


def test_each_repetition_is_its_own_value() -> None:
    # Two seeds that move in opposite directions keep their mean and still fail (rep 1).
    ref = pd.concat([_frame([("hz3/trajectory-v0", "BC", "rmse_position", 10.0)], 0),
                     _frame([("hz3/trajectory-v0", "BC", "rmse_position", 20.0)], 1)])
    cur = pd.concat([_frame([("hz3/trajectory-v0", "BC", "rmse_position", 5.0)], 0),
                     _frame([("hz3/trajectory-v0", "BC", "rmse_position", 25.0)], 1)])
    bad, notes = compare(cur, ref)
    assert bad == ["hz3/trajectory-v0/BC/rep1/rmse_position: 25 vs reference 20 (tolerance "
                   "0.4, min is better)"]
    assert notes == ["hz3/trajectory-v0/BC/rep0/rmse_position: 5 vs reference 10 (tolerance "
                     "0.2, min is better)"]


def test_run_ids_and_the_scope_of_a_partial_sweep() -> None:
    assert parse_run_id("ci/tiny/trajectory-v0/BC (D)/rep12") == (
        "ci", "tiny/trajectory-v0", "BC (D)", 12)
    with pytest.raises(ValueError, match="not a run id"):
        parse_run_id("ci/tiny__trajectory-v0/BC")
    rid = "ci/tiny/trajectory-v0/BC/rep1"
    assert in_scope(rid, None, None, None)
    assert in_scope(rid, ["tiny/*"], ["BC", "MA-GAIL"], 2)
    assert not in_scope(rid, ["tiny/*"], None, 1)        # --reps 1: rep 0 only
    assert not in_scope(rid, ["hz3/*"], None, None)
    assert not in_scope(rid, None, ["PS-AIRL"], None)
    # A damaged store entry (listed under its folder) stays in scope, so it is reported.
    assert in_scope("ci/tiny__trajectory-v0/BC", ["hz3/*"], None, 1)


def test_a_reference_of_means_is_refused_with_what_to_do(tmp_path: Path) -> None:
    old = tmp_path / "ci.csv"
    old.write_text("task_id,method,metric,mean,n\nhz3/trajectory-v0,BC,rmse_position,3.0,2\n")
    with pytest.raises(ValueError, match="per-cell means .* --update"):
        read_reference(old)
    new = tmp_path / "new.csv"
    _frame([("hz3/trajectory-v0", "BC", "rmse_position", 3.0)]).to_csv(new, index=False)
    assert read_reference(new)["value"].tolist() == [3.0]
