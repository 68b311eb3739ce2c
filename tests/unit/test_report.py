"""Tests of benchmark.report: exact statistics, escaping, determinism and golden outputs.

Golden files live in ``tests/golden/`` (a rendered ``tasks/x.html`` is ``tasks__x.html``
there). After an intended change of the output, regenerate them with::

    LEARNSIM_UPDATE_GOLDEN=1 python -m pytest tests/unit/test_report.py -q
    # or: python tests/unit/test_report.py

and review the diff before committing. Without the variable, a mismatch fails the test.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

if __name__ == "__main__":  # pragma: no cover - only when regenerating goldens by hand
    # The repository (benchmark) and tests/ (helpers) on the path, as pytest sets them.
    sys.path[:0] = [str(Path(__file__).resolve().parents[2]), str(Path(__file__).resolve().parents[1])]


from helpers import TESTS

from benchmark.paper import PAPER_TABLES, TABLE1_IMPROVEMENT  # noqa: E402
from benchmark.report import aggregate, latex_escape, render_all  # noqa: E402
from benchmark.report.aggregate import AGG_COLUMNS  # noqa: E402
from benchmark.report.render import FigureRef, TaskFigures, format_value  # noqa: E402

GOLDEN_DIR = TESTS / "golden"
#: Rendered files compared byte for byte with tests/golden/ (a "/" in the rendered path is
#: "__" in the golden file's name).
GOLDEN_FILES = (
    "table1_trajectory.tex",
    "table2_reward_recovery.tex",
    "table3_dynamics_transfer.tex",
    "paper_vs_ours_table1.tex",
    "paper_vs_ours_table2.tex",
    "paper_vs_ours_table3.tex",
    "paper_claims.txt",
    "index.html",
    "paper.html",
    "tasks/hz1-trajectory.html",
)

#: Every file the golden input renders (without a figure callback).
RENDERED_FILES = sorted([
    *GOLDEN_FILES, ".report-files",
    *(f"tasks/{t}.html" for t in (
        "gd-trajectory", "la-trajectory", "hz1-sanity", "hz1-reward", "hz2-reward",
        "hz1-transfer", "gd-transfer",
    )),
])


def _update_golden() -> bool:
    return os.environ.get("LEARNSIM_UPDATE_GOLDEN") == "1"


# --------------------------------------------------------------------------------------------
# Fixtures
# --------------------------------------------------------------------------------------------


def metric_rows(spec: dict[tuple[str, str, str], list[float]]) -> pd.DataFrame:
    """Build tidy metric rows from {(task, method, metric): [value per rep]}.

    Runs are keyed by (task, method, rep), so metrics of one rep share a run_id as the
    harness emits them.
    """
    rows = []
    for (task, method, metric), values in spec.items():
        for rep, v in enumerate(values):
            rows.append({
                "run_id": f"{task}/{method}/{rep}", "task_id": task, "method": method,
                "rep": rep, "seed": 1000 + rep, "metric": metric, "value": v,
            })
    return pd.DataFrame(rows)


def agg_frame(records: list[tuple[str, str, str, int, float, float, float, float]]) -> pd.DataFrame:
    """A hand-written aggregate, so golden files do not depend on numpy's random streams."""
    return pd.DataFrame.from_records(records, columns=list(AGG_COLUMNS))


#: The golden input's tasks are all ceiling control (the paper's semantics), so they make the
#: paper's tables; direct-control tasks are added by the tests that need them.
TASKS_META: dict[str, dict[str, Any]] = {
    "hz1-trajectory": {
        "dataset": "hz1", "paper_name": "HZ-1", "protocol": "trajectory",
        "primary": ["rmse_position", "rmse_speed"], "secondary": ["collisions"],
        "description": "One 4-way intersection; 1 h of real flow (bc_tyc & more).",
        "available": True, "unavailable_reason": "", "paper_table": 1, "control": "ceiling",
    },
    "gd-trajectory": {
        "dataset": "gd", "paper_name": "GD", "protocol": "trajectory",
        "primary": ["rmse_position", "rmse_speed"], "secondary": [],
        "description": "4x4 grid, Gudang.", "available": True, "unavailable_reason": "",
        "paper_table": 1, "control": "ceiling",
    },
    "la-trajectory": {
        "dataset": "la", "paper_name": "LA", "protocol": "trajectory",
        "primary": ["rmse_position", "rmse_speed"], "secondary": [],
        "description": "Lankershim arterial.", "available": False,
        "unavailable_reason": "expert_demos missing: 100% of LA routes need #fix {v2}",
        "paper_table": 1, "control": "ceiling",
    },
    "hz1-reward": {
        "dataset": "hz1", "paper_name": "HZ-1", "protocol": "reward-recovery",
        "primary": ["mean_reward"], "secondary": [],
        "description": "Reward recovery on HZ-1.", "available": True, "unavailable_reason": "",
        "paper_table": 2, "control": "ceiling",
    },
    "hz2-reward": {
        "dataset": "hz2", "paper_name": "HZ-2", "protocol": "reward-recovery",
        "primary": ["mean_reward"], "secondary": [],
        "description": "Reward recovery on HZ-2.", "available": True, "unavailable_reason": "",
        "paper_table": 2, "control": "ceiling",
    },
    "hz1-transfer": {
        "dataset": "hz1", "paper_name": "HZ-1", "protocol": "dynamics-transfer",
        "primary": ["mean_reward"], "secondary": [],
        "description": "Max accel/decel 2/4 -> 5/5 m/s^2.", "available": True,
        "unavailable_reason": "", "paper_table": 3, "control": "ceiling",
    },
    "gd-transfer": {
        "dataset": "gd", "paper_name": "GD", "protocol": "dynamics-transfer",
        "primary": ["mean_reward"], "secondary": [],
        "description": "", "available": False, "unavailable_reason": "GD transfer not ported",
        "paper_table": 3, "control": "ceiling",
    },
    # A sanity task of the trajectory protocol on HZ-1 without a paper table: it must never
    # stand in for the paper's HZ-1 column.
    "hz1-sanity": {
        "dataset": "hz1", "paper_name": "HZ-1", "protocol": "trajectory",
        "primary": ["rmse_position"], "secondary": [],
        "description": "Calibration sanity check.", "available": True, "unavailable_reason": "",
        "paper_table": None, "control": "ceiling",
    },
}

METHODS_META: dict[str, dict[str, Any]] = {
    "PS-AIRL": {
        "description": "Parameter-sharing AIRL <the paper's method> & friends.",
        "cite": "@inproceedings{zheng2021objective,\n  title={Objective-aware Traffic "
                "Simulation via Inverse Reinforcement Learning},\n  year={2021}\n}",
        "notes": "Uses 5% of the budget for warm-up.",
        "params": {"lr": 0.001, "batch_size": 64, "net": {"hidden": [32, 32]}},
        "reference": False,
    },
    "CFM-RS": {
        "description": "Krauss car-following model, random search calibration.",
        "cite": "", "notes": "", "params": {"n_trials": 50}, "reference": False,
        "protocols": ["trajectory"],
    },
    "BC": {
        "description": "Behavioural cloning.", "cite": "", "notes": "", "params": {},
        "reference": False,
        "protocols": ["trajectory", "reward-recovery", "dynamics-transfer"],
    },
    "Expert": {
        "description": "The demonstrations themselves.", "cite": "", "notes": "",
        "params": {}, "reference": True,
    },
}

# Expert is better than every method everywhere, so the tests can check that reference
# rows are never bold.
GOLDEN_AGG = agg_frame([
    ("hz1-trajectory", "PS-AIRL", "rmse_position", 3, 120.94, 3.21, 117.5, 124.2),
    ("hz1-trajectory", "PS-AIRL", "rmse_speed", 3, 4.512, 0.104, 4.41, 4.63),
    ("hz1-trajectory", "PS-AIRL", "collisions", 3, 0.0, 0.0, 0.0, 0.0),
    ("hz1-trajectory", "CFM-RS", "rmse_position", 3, 173.0, 5.55, 168.0, 179.1),
    ("hz1-trajectory", "CFM-RS", "rmse_speed", 3, 4.512, 0.2, 4.3, 4.7),
    ("hz1-trajectory", "CFM-RS", "collisions", 3, 1.333, 0.577, 1.0, 2.0),
    ("hz1-trajectory", "Expert", "rmse_position", 1, 0.0, 0.0, 0.0, 0.0),
    ("hz1-trajectory", "Expert", "rmse_speed", 1, 0.0, 0.0, 0.0, 0.0),
    ("gd-trajectory", "PS-AIRL", "rmse_position", 2, 45.6, 1.25, 44.7, 46.5),
    ("gd-trajectory", "PS-AIRL", "rmse_speed", 2, 1.04, 0.05, 1.0, 1.08),
    ("gd-trajectory", "BC", "rmse_position", 3, 286.0, 10.0, 276.0, 296.0),
    ("hz1-reward", "PS-AIRL", "mean_reward", 3, -0.173, 0.012, -0.185, -0.161),
    ("hz1-reward", "BC", "mean_reward", 3, -0.345, 0.02, -0.366, -0.325),
    ("hz1-reward", "Expert", "mean_reward", 3, -0.0004, 0.001, -0.0012, 0.0003),
    ("hz2-reward", "PS-AIRL", "mean_reward", 3, -0.203, 0.01, -0.213, -0.193),
    ("hz1-transfer", "PS-AIRL", "mean_reward", 3, -0.384, 0.03, -0.41, -0.36),
    ("hz1-transfer", "BC", "mean_reward", 3, -0.406, 0.04, -0.44, -0.37),
])


def golden_values(agg: pd.DataFrame = GOLDEN_AGG) -> dict[tuple[str, str, str], dict[int, float]]:
    """Per-seed values consistent with a hand-written aggregate (the paired claims need
    them): seeds ``1000 + rep``, evenly spaced around the mean with the aggregate's sample
    std (three seeds: ``mean - std, mean, mean + std``), so their mean and std are exact."""
    out: dict[tuple[str, str, str], dict[int, float]] = {}
    for t, m, x, n, mean, std, *_ in agg.itertuples(index=False):
        z = np.arange(n) - (n - 1) / 2
        offsets = z * (std / z.std(ddof=1)) if n > 1 else z
        out[(t, m, x)] = {1000 + i: float(mean + o) for i, o in enumerate(offsets)}
    return out


def runs_frame() -> pd.DataFrame:
    """Run metadata matching GOLDEN_AGG, plus failed runs (BC on HZ-1 failed both reps)."""
    rows = []
    n_per = {(t, m): n for t, m, _x, n, *_ in GOLDEN_AGG.itertuples(index=False)}
    for (task, method), n in sorted(n_per.items()):
        for rep in range(n):
            rows.append({
                "run_id": f"{task}-{method}-{rep}", "task_id": task, "method": method,
                "rep": rep, "status": "finished", "wall_time": 100.0 + 10 * rep,
                "sim_steps": 3600, "vehicle_steps": 360000 + 1000 * rep,
                "manifest_path": f"runs/{task}/{method}/rep{rep}/manifest.json",
                "command": f"python -m benchmark run --task {task} --method {method} "
                           f"--rep {rep}",
            })
    for task, method, rep in [
        ("hz1-trajectory", "BC", 0), ("hz1-trajectory", "BC", 1), ("hz1-trajectory", "PS-AIRL", 3),
    ]:
        rows.append({
            "run_id": f"{task}-{method}-{rep}", "task_id": task, "method": method, "rep": rep,
            "status": "failed", "wall_time": float("nan"), "sim_steps": float("nan"),
            "vehicle_steps": float("nan"),
            "manifest_path": f"runs/{task}/{method}/rep{rep}/manifest.json",
            "command": f"python -m benchmark run --task {task} --method {method} --rep {rep}",
        })
    return pd.DataFrame(rows)


def render(out: Path, **kwargs: Any) -> dict[str, bytes]:
    """Render the golden input (overridable by ``kwargs``) into ``out``; return every file
    in it by POSIX path relative to ``out`` (listing and all)."""
    args: dict[str, Any] = {
        "agg": GOLDEN_AGG, "runs": runs_frame(), "methods_meta": METHODS_META,
        "tasks_meta": TASKS_META, "out_dir": out, "values": golden_values(),
    }
    args.update(kwargs)
    if "agg" in kwargs and "values" not in kwargs:  # per-seed values that match the aggregate
        args["values"] = golden_values(kwargs["agg"])
    render_all(**args)
    return {p.relative_to(out).as_posix(): p.read_bytes()
            for p in sorted(Path(out).rglob("*")) if p.is_file()}


def golden_name(rel: str) -> str:
    return rel.replace("/", "__")


def assert_matches_golden(name: str, actual: bytes) -> None:
    """Compare bytes with ``tests/golden/<name>``; rewrite it when LEARNSIM_UPDATE_GOLDEN=1."""
    golden = GOLDEN_DIR / golden_name(name)
    if _update_golden():
        GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
        golden.write_bytes(actual)
        return
    if not golden.is_file():
        pytest.fail(f"golden file {golden} is missing; create it with "
                    f"LEARNSIM_UPDATE_GOLDEN=1 python -m pytest tests/unit/test_report.py")
    expected = golden.read_bytes()
    if actual != expected:
        diff = "\n".join(list(difflib.unified_diff(
            expected.decode("utf-8").splitlines(), actual.decode("utf-8").splitlines(),
            fromfile=f"golden/{golden.name}", tofile="rendered", lineterm="",
        ))[:80])
        pytest.fail(f"{name} differs from its golden file (regenerate with "
                    f"LEARNSIM_UPDATE_GOLDEN=1 if the change is intended):\n{diff}")


# --------------------------------------------------------------------------------------------
# aggregate()
# --------------------------------------------------------------------------------------------


def _row(agg: pd.DataFrame, task: str, method: str, metric: str) -> pd.Series:
    sel = agg[(agg.task_id == task) & (agg.method == method) & (agg.metric == metric)]
    assert len(sel) == 1
    return sel.iloc[0]


def test_aggregate_mean_std_exact() -> None:
    agg = aggregate(metric_rows({
        ("t", "A", "rmse_position"): [1.0, 2.0, 3.0],
        ("t", "B", "rmse_position"): [0.5, 1.5],
    }))
    a = _row(agg, "t", "A", "rmse_position")
    assert (a.n, a["mean"], a["std"]) == (3, 2.0, 1.0)
    b = _row(agg, "t", "B", "rmse_position")
    assert (b.n, b["mean"], b["std"]) == (2, 1.0, math.sqrt(0.5))


def test_aggregate_columns_types_and_order() -> None:
    agg = aggregate(metric_rows({
        ("t2", "B", "rmse_speed"): [1.0, 2.0],
        ("t1", "B", "rmse_speed"): [1.0, 2.0],
        ("t1", "A", "rmse_speed"): [1.0, 2.0],
        ("t1", "A", "rmse_position"): [1.0, 2.0],
    }))
    assert list(agg.columns) == list(AGG_COLUMNS)
    assert list(zip(agg.task_id, agg.method, agg.metric, strict=True)) == [
        ("t1", "A", "rmse_position"), ("t1", "A", "rmse_speed"), ("t1", "B", "rmse_speed"),
        ("t2", "B", "rmse_speed"),
    ]
    assert agg["n"].dtype == np.int64
    assert list(agg.index) == [0, 1, 2, 3]


def test_aggregate_single_seed() -> None:
    agg = aggregate(metric_rows({("t", "A", "mean_reward"): [-0.173]}))
    r = _row(agg, "t", "A", "mean_reward")
    assert (r.n, r["mean"], r["std"], r.ci_low, r.ci_high) == (1, -0.173, 0.0, -0.173, -0.173)


def test_aggregate_two_seeds_interval_is_the_range() -> None:
    # With two seeds the bootstrap means are a, (a+b)/2 or b with probabilities 1/4, 1/2,
    # 1/4, so the 2.5% and 97.5% quantiles of 2000 resamples are exactly a and b.
    agg = aggregate(metric_rows({("t", "A", "rmse_speed"): [4.0, 6.0]}))
    r = _row(agg, "t", "A", "rmse_speed")
    assert (r.ci_low, r.ci_high) == (4.0, 6.0)


def test_aggregate_constant_values_have_a_point_interval() -> None:
    agg = aggregate(metric_rows({("t", "A", "rmse_speed"): [0.1, 0.1, 0.1]}))
    r = _row(agg, "t", "A", "rmse_speed")
    assert (r["mean"], r["std"], r.ci_low, r.ci_high) == (0.1, 0.0, 0.1, 0.1)


def test_aggregate_interval_contains_mean_and_lies_in_range() -> None:
    values = [3.0, 7.0, 1.0, 9.0, 4.0]
    agg = aggregate(metric_rows({("t", "A", "rmse_position"): values}))
    r = _row(agg, "t", "A", "rmse_position")
    assert r["mean"] == 4.8
    assert min(values) <= r.ci_low < r["mean"] < r.ci_high <= max(values)
    narrow = _row(aggregate(metric_rows({("t", "A", "rmse_position"): values}), ci=0.5),
                  "t", "A", "rmse_position")
    assert r.ci_low < narrow.ci_low < narrow.ci_high < r.ci_high


def test_aggregate_is_deterministic_and_order_independent() -> None:
    rows = metric_rows({
        ("t", "A", "rmse_position"): [3.0, 7.0, 1.0, 9.0],
        ("t", "B", "rmse_position"): [2.0, 2.5, 8.0],
        ("u", "A", "mean_reward"): [-0.2, -0.3, -0.1],
    })
    first = aggregate(rows)
    pd.testing.assert_frame_equal(first, aggregate(rows))
    shuffled = rows.sample(frac=1.0, random_state=7).reset_index(drop=True)
    pd.testing.assert_frame_equal(first, aggregate(shuffled))


def test_aggregate_group_interval_independent_of_other_methods() -> None:
    base = {("t", "A", "rmse_position"): [3.0, 7.0, 1.0, 9.0]}
    more = {**base, ("t", "B", "rmse_position"): [2.0, 2.5, 8.0],
            ("t", "C", "rmse_position"): [5.0, 6.0]}
    alone = _row(aggregate(metric_rows(base)), "t", "A", "rmse_position")
    crowded = _row(aggregate(metric_rows(more)), "t", "A", "rmse_position")
    pd.testing.assert_series_equal(alone, crowded)


def test_aggregate_bootstrap_seed_changes_interval() -> None:
    rows = metric_rows({("t", "A", "rmse_position"): [3.1, 7.7, 1.3, 9.9, 4.2, 2.6, 5.05, 8.8]})
    a = _row(aggregate(rows, bootstrap_seed=0), "t", "A", "rmse_position")
    b = _row(aggregate(rows, bootstrap_seed=1), "t", "A", "rmse_position")
    assert a["mean"] == b["mean"]
    assert (a.ci_low, a.ci_high) != (b.ci_low, b.ci_high)


def test_aggregate_drops_nan_values() -> None:
    agg = aggregate(metric_rows({("t", "A", "rmse_speed"): [1.0, float("nan"), 3.0]}))
    r = _row(agg, "t", "A", "rmse_speed")
    assert (r.n, r["mean"]) == (2, 2.0)


def test_aggregate_empty_input() -> None:
    agg = aggregate(metric_rows({}).reindex(columns=[
        "run_id", "task_id", "method", "rep", "seed", "metric", "value"]))
    assert list(agg.columns) == list(AGG_COLUMNS) and len(agg) == 0


def test_aggregate_rejects_bad_input() -> None:
    rows = metric_rows({("t", "A", "rmse_speed"): [1.0, 2.0]})
    with pytest.raises(ValueError, match="missing column"):
        aggregate(rows.drop(columns=["seed"]))
    with pytest.raises(ValueError, match="duplicate"):
        aggregate(pd.concat([rows, rows.iloc[:1]]))
    with pytest.raises(ValueError, match="ci"):
        aggregate(rows, ci=1.0)
    with pytest.raises(ValueError, match="n_boot"):
        aggregate(rows, n_boot=0)


# --------------------------------------------------------------------------------------------
# Escaping and formatting
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("raw", "escaped"), [
    ("_", r"\_"),
    ("&", r"\&"),
    ("%", r"\%"),
    ("$", r"\$"),
    ("#", r"\#"),
    ("{", r"\{"),
    ("}", r"\}"),
    ("~", r"\textasciitilde{}"),
    ("^", r"\textasciicircum{}"),
    ("\\", r"\textbackslash{}"),
    ("<>", r"\textless{}\textgreater{}"),
    ("a\nb", "a b"),
    ("PS-AIRL (D)", "PS-AIRL (D)"),
])
def test_latex_escape_each_special(raw: str, escaped: str) -> None:
    assert latex_escape(raw) == escaped


def test_latex_escape_combined_is_single_pass() -> None:
    assert latex_escape(r"MA_GAIL & 5% $x$ #1 {a} ~b ^c \d") == (
        r"MA\_GAIL \& 5\% \$x\$ \#1 \{a\} \textasciitilde{}b \textasciicircum{}c "
        r"\textbackslash{}d"
    )
    # The backslash of "\&" produced for "&" must not be escaped again.
    assert latex_escape("\\&") == r"\textbackslash{}\&"
    assert latex_escape(None) == ""
    assert latex_escape(3) == "3"


def test_format_value_has_no_negative_zero() -> None:
    assert format_value(-0.0004, ".3f") == "0.000"
    assert format_value(-0.173, ".3f") == "-0.173"
    assert format_value(120.94, ".1f") == "120.9"


# --------------------------------------------------------------------------------------------
# render_all(): files, goldens, determinism
# --------------------------------------------------------------------------------------------


def test_golden_outputs(tmp_path: Path) -> None:
    files = render(tmp_path / "out")
    assert sorted(files) == RENDERED_FILES
    for name in GOLDEN_FILES:
        assert_matches_golden(name, files[name])


def test_render_is_byte_identical(tmp_path: Path) -> None:
    a = render(tmp_path / "a")
    # Reversed dict insertion order and shuffled rows must not change a single byte.
    b = render(
        tmp_path / "b",
        agg=GOLDEN_AGG.iloc[::-1].reset_index(drop=True),
        runs=runs_frame().sample(frac=1.0, random_state=3),
        methods_meta=dict(reversed(list(METHODS_META.items()))),
        tasks_meta=dict(reversed(list(TASKS_META.items()))),
    )
    assert a == b
    # Rendering again into the same folder is a no-op too.
    assert render(tmp_path / "a") == a


def test_render_all_returns_written_paths_in_order(tmp_path: Path) -> None:
    paths = render_all(GOLDEN_AGG, runs_frame(), METHODS_META, TASKS_META, tmp_path,
                       values=golden_values())
    names = [p.relative_to(tmp_path).as_posix() for p in paths]
    assert names[:9] == [
        "table1_trajectory.tex", "table2_reward_recovery.tex", "table3_dynamics_transfer.tex",
        "paper_vs_ours_table1.tex", "paper_vs_ours_table2.tex", "paper_vs_ours_table3.tex",
        "paper_claims.txt", "index.html", "paper.html",
    ]
    # Task pages follow in protocol, then paper dataset order, then id.
    assert names[9:12] == ["tasks/hz1-sanity.html", "tasks/hz1-trajectory.html",
                           "tasks/gd-trajectory.html"]
    assert sorted(names) == [n for n in RENDERED_FILES if n != ".report-files"]


def test_end_to_end_from_metric_rows_is_deterministic(tmp_path: Path) -> None:
    rows = metric_rows({
        ("hz1-trajectory", "PS-AIRL", "rmse_position"): [120.0, 125.0, 118.0],
        ("hz1-trajectory", "PS-AIRL", "rmse_speed"): [4.4, 4.6, 4.5],
    })
    runs = rows.drop_duplicates("run_id")[["run_id", "task_id", "method", "rep"]].assign(
        status="finished")
    outs = []
    for i in range(2):
        render_all(aggregate(rows, n_boot=500), runs, {}, TASKS_META, tmp_path / str(i))
        outs.append({p.relative_to(tmp_path / str(i)).as_posix(): p.read_bytes()
                     for p in sorted((tmp_path / str(i)).rglob("*")) if p.is_file()})
    assert outs[0] == outs[1]
    assert "table1_trajectory.tex" in outs[0] and "table2_reward_recovery.tex" not in outs[0]


def test_stale_files_are_removed_and_foreign_files_kept(tmp_path: Path) -> None:
    render(tmp_path)
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "tasks" / "mine.html").write_text("mine")
    less = {k: v for k, v in TASKS_META.items() if k != "gd-transfer"}
    files = render(tmp_path, tasks_meta=less)
    assert "tasks/gd-transfer.html" not in files
    assert files["notes.txt"] == b"mine" and files["tasks/mine.html"] == b"mine"
    assert "tasks/gd-transfer.html" not in files[".report-files"].decode()


# --------------------------------------------------------------------------------------------
# LaTeX results tables
# --------------------------------------------------------------------------------------------


def test_table1_layout(tmp_path: Path) -> None:
    tex = render(tmp_path)["table1_trajectory.tex"].decode()
    assert r"\toprule" in tex and r"\midrule" in tex and r"\bottomrule" in tex
    # Column groups in the paper's dataset order; unavailable LA is not a column, and the
    # sanity task of HZ-1 (no paper table) is not in the paper's layout.
    assert r"Method & \multicolumn{2}{c}{HZ-1} & \multicolumn{2}{c}{GD} \\" in tex
    assert r" & Pos & Speed & Pos & Speed \\" in tex
    lines = tex.splitlines()
    row = {m: ln for ln in lines for m in METHODS_META if ln.startswith(m + " & ")}
    # Best per column, ties included; Expert beats all but is a reference row, never bold.
    assert row["PS-AIRL"] == (r"PS-AIRL & \textbf{120.9 $\pm$ 3.2} & \textbf{4.51 $\pm$ 0.10} "
                              r"& \textbf{45.6 $\pm$ 1.2} & \textbf{1.04 $\pm$ 0.05} \\")
    assert row["CFM-RS"] == r"CFM-RS & 173.0 $\pm$ 5.5 & \textbf{4.51 $\pm$ 0.20} & -- & -- \\"
    assert row["BC"] == r"BC & -- & -- & 286.0 $\pm$ 10.0 & -- \\"
    # Expert has one seed on HZ-1: a single value has no sample sd, so none is printed.
    assert row["Expert"] == r"Expert & 0.0 & 0.00 & -- & -- \\"
    # Ranked rows in name order, then the reference rows after a rule.
    order = [lines.index(row[m]) for m in ("BC", "CFM-RS", "PS-AIRL", "Expert")]
    assert order == sorted(order) and order[3] == order[2] + 2
    assert lines[lines.index(row["Expert"]) - 1] == r"\midrule"
    assert "over 1--3 seeds (a cell from a single seed has no deviation" in tex
    assert "sample standard deviation" in tex
    assert r"LA (la-trajectory) is not available: expert\_demos missing: 100\% of LA routes " \
           r"need \#fix \{v2\}." in tex
    assert r"\begin{table*}" in tex


def test_table2_and_3_conventions(tmp_path: Path) -> None:
    files = render(tmp_path)
    t2 = files["table2_reward_recovery.tex"].decode()
    assert r"Method & HZ-1 & HZ-2 \\" in t2
    assert r"PS-AIRL & \textbf{-0.173 $\pm$ 0.012} & \textbf{-0.203 $\pm$ 0.010} \\" in t2
    assert r"Expert & 0.000 $\pm$ 0.001 & -- \\" in t2
    # CFM-RS declares trajectory only; methods without a "protocols" key are not listed.
    assert r"\textit{not applicable:} CFM-RS." in t2
    # ... and why, as the paper gives it (the issue: "say so in the table").
    assert "As in the paper, calibrated car-following models are not scored here" in t2
    assert "a maximum acceleration of 10 m/s per s" in t2
    page = files["tasks/hz1-reward.html"].decode()
    assert "Not applicable to this protocol: CFM-RS. As in the paper, calibrated" in page
    t3 = files["table3_dynamics_transfer.tex"].decode()
    assert "nor do they learn a reward to retrain a policy on." in t3
    assert r"Method & HZ-1 \\" in t3 and "GD" not in t3.split(r"\caption")[0]
    assert "GD (gd-transfer) is not available: GD transfer not ported." in t3


def test_tables_only_for_present_protocols(tmp_path: Path) -> None:
    agg = GOLDEN_AGG[GOLDEN_AGG.task_id.str.endswith("trajectory")]
    files = render(tmp_path, agg=agg, methods_meta={})
    assert [f for f in files if f.startswith("table")] == ["table1_trajectory.tex"]
    assert b"not applicable" not in files["table1_trajectory.tex"]
    # The paper comparison is always written: it shows the published numbers regardless.
    assert {"paper_vs_ours_table2.tex", "paper_vs_ours_table3.tex", "paper.html"} <= set(files)


# --------------------------------------------------------------------------------------------
# The paper's numbers and the comparison with ours
# --------------------------------------------------------------------------------------------


def test_paper_tables_are_complete() -> None:
    t1, t2, t3 = (PAPER_TABLES[k] for k in (1, 2, 3))
    assert (t1.label, t2.label, t3.label) == ("tab:Exp1", "tab:Exp2", "tab:Exp3")
    assert t1.methods == ("CFM-RS", "CFM-TS", "PS-AIRL")
    assert t2.methods == ("BC", "DeepIRL", "MA-GAIL", "PS-AIRL", "Expert")
    assert t3.methods == ("BC (D)", "DeepIRL", "MA-GAIL", "PS-AIRL (D)", "PS-AIRL")
    assert len(t1.values) == 3 * 5 * 2 and len(t2.values) == 5 * 4 and len(t3.values) == 5 * 4
    # Spot checks against the LaTeX source.
    assert t1.value("HZ-1", "PS-AIRL", "rmse_position") == 120.9
    assert t1.value("LA", "CFM-TS", "rmse_speed") == 10.8
    assert t2.value("GD", "Expert", "mean_reward") == -0.065
    assert t3.value("GD", "BC (D)", "mean_reward") == -0.681
    assert t3.text("HZ-2", "PS-AIRL", "mean_reward") == "-0.192"


def test_paper_table1_improvement_row_matches_its_rows() -> None:
    # The published "Improvement" row is 1 - PS-AIRL / best CFM; checking it catches a typo
    # in any of the three rows typed in by hand. The paper's own HZ-2 Speed cell does not
    # follow from its rows (1 - 2.1 / 5.6 = 62.5%, printed 47.6%): a known inconsistency of
    # the source, kept as published.
    t1 = PAPER_TABLES[1]
    mismatched = []
    for (d, m), pct in TABLE1_IMPROVEMENT.items():
        best_cfm = min(t1.values[(d, "CFM-RS", m)], t1.values[(d, "CFM-TS", m)])
        derived = 100.0 * (1.0 - t1.values[(d, "PS-AIRL", m)] / best_cfm)
        if abs(derived - pct) > 0.1 + 1e-9:
            mismatched.append((d, m))
    assert mismatched == [("HZ-2", "rmse_speed")]


def test_paper_bold_is_the_best_non_expert_value() -> None:
    for table in PAPER_TABLES.values():
        for d in table.datasets:
            for metric in table.metrics:
                vals = {m: table.value(d, m, metric) for m in table.methods if m != "Expert"}
                pick = min if metric.startswith("rmse") else max
                best = pick(vals, key=lambda m: vals[m])  # type: ignore[arg-type]
                assert (d, best, metric) in table.bold, (table.number, d, metric)


def _claims(files: dict[str, bytes]) -> list[str]:
    return [ln for ln in files["paper_claims.txt"].decode().splitlines()
            if ln.startswith("Table ")]


def test_claim_lines(tmp_path: Path) -> None:
    claims = _claims(render(tmp_path))
    assert len(claims) == 30 + 40 + 40
    # Three paired seeds: even a win on every seed is p = 1/8, so the claim cannot hold; the
    # line says how many seeds it would need (Holm over the table's 2 measured claims).
    assert ("Table 1: PS-AIRL < CFM-RS on HZ-1 Pos: paper yes (120.9 vs 173.0); ours: "
            "inconclusive (paired diff 52.1 [49.7, 54.4], p better/worse 0.125/1 (Holm "
            "0.25/1), P(better)=1.00, n=3; PS-AIRL 120.9 vs CFM-RS 173.0; needs >= 6 seeds; "
            "safety: PS-AIRL 0 collisions; CFM-RS 1 collisions)") in claims
    assert ("Table 1: PS-AIRL < CFM-RS on HZ-1 Speed: paper yes (4.5 vs 5.3); ours: "
            "inconclusive (paired diff 0.00 [-0.10, 0.10], p better/worse 0.75/0.75 (Holm "
            "0.75/1), P(better)=0.50, n=3; PS-AIRL 4.51 vs CFM-RS 4.51; no difference "
            "observed; safety: PS-AIRL 0 collisions; CFM-RS 1 collisions)"
            ) in claims
    assert ("Table 1: PS-AIRL < CFM-TS on HZ-1 Pos: paper yes (120.9 vs 188.3); ours: "
            "not measured (no result for CFM-TS)") in claims
    # Paper order, not row order: on HZ-2, CFM-TS (147.0) beats CFM-RS (153.0); an ordering
    # among baselines is information, not a claim.
    assert ("Table 1: [information] CFM-TS < CFM-RS on HZ-2 Pos: paper yes (147.0 vs 153.0); "
            "ours: not measured (no task for HZ-2 in paper Table 1)") in claims
    assert ("Table 1: PS-AIRL < CFM-RS on LA Pos: paper yes (681.5 vs 1280.9); ours: "
            "not measured (la-trajectory is not available)") in claims
    # Higher is better for rewards; the Expert is the bound, never a claim.
    assert ("Table 2: PS-AIRL > BC on HZ-1 Reward: paper yes (-0.173 vs -0.345); ours: "
            "inconclusive (paired diff 0.172 [0.164, 0.180], p better/worse 0.125/1 (Holm "
            "0.125/1), P(better)=1.00, n=3; PS-AIRL -0.173 vs BC -0.345; needs >= 5 seeds)"
            ) in claims
    assert any(c.startswith("Table 2: [information] Expert > PS-AIRL on HZ-1 Reward") for c in claims)
    # Our BC stands for the paper's directly transferred BC (D).
    assert ("Table 3: PS-AIRL > BC (D) on HZ-1 Reward: paper yes (-0.384 vs -0.406); ours: "
            "inconclusive (paired diff 0.022 [0.012, 0.032], p better/worse 0.125/1 (Holm "
            "0.125/1), P(better)=1.00, n=3; PS-AIRL -0.384 vs BC (D) -0.406; needs >= 5 seeds)"
            ) in claims


def test_six_seeds_decide_claims_both_ways_and_label_unsafe_wins(tmp_path: Path) -> None:
    rows = [
        ("PS-AIRL", "rmse_position", 12.1, 1.0), ("CFM-RS", "rmse_position", 8.3, 0.5),
        ("PS-AIRL", "rmse_speed", 1.0, 0.1), ("CFM-RS", "rmse_speed", 2.0, 0.1),
        ("PS-AIRL", "red_light_violations", 620.0, 10.0),
        ("CFM-RS", "red_light_violations", 0.0, 0.0),
    ]

    def agg_of(n: int) -> pd.DataFrame:
        return agg_frame([("hz1-trajectory", m, x, n, v, sd, v - sd, v + sd)
                          for m, x, v, sd in rows]
                         # The sanity task has no paper table: its PS-AIRL never counts.
                         + [("hz1-sanity", "PS-AIRL", "rmse_position", n, 1.0, 0.1, 0.9, 1.1)])

    runs = pd.DataFrame(columns=["run_id", "task_id", "method", "rep", "status"])
    files = render(tmp_path / "6", agg=agg_of(6), runs=runs)
    claims = _claims(files)
    # Six seeds, all one way: exact p = 1/64 each, Holm over the table's 2 measured claims
    # 2/64 = 0.031 < 0.05: the position claim is reversed and the speed claim holds.
    pos = [c for c in claims if "PS-AIRL < CFM-RS on HZ-1 Pos" in c][0]
    assert "ours: reversed (paired diff -3.8 [" in pos
    assert "p better/worse 1/0.0156 (Holm 1/0.0312)" in pos and "P(better)=0.00, n=6" in pos
    speed = [c for c in claims if "PS-AIRL < CFM-RS on HZ-1 Speed" in c][0]
    # A win bought with red lights is labelled as such.
    assert "ours: holds, won with 620 red lights (paired diff 1.00 [" in speed
    assert "safety: PS-AIRL 620 red lights; CFM-RS 0 red lights" in speed
    counts = files["paper_claims.txt"].decode()
    assert "## Table 1 (tab:Exp1): 1 holds, 1 reversed, 0 inconclusive, 18 not measured" in counts
    # Five seeds: 1/32 each, 2/32 = 0.0625 after Holm: neither decides, and each says so.
    claims5 = _claims(render(tmp_path / "5", agg=agg_of(5), runs=runs))
    pos5 = [c for c in claims5 if "PS-AIRL < CFM-RS on HZ-1 Pos" in c][0]
    assert "ours: inconclusive (" in pos5 and "(Holm 1/0.0625)" in pos5
    assert "the observed difference is the other way" in pos5


def test_single_seed_cells_print_no_deviation(tmp_path: Path) -> None:
    """One seed has no sample sd: every table shows the value and n=1, never "± 0.000"."""
    agg = agg_frame([
        ("hz1-transfer", "PS-AIRL", "mean_reward", 1, -0.2, 0.0, -0.2, -0.2),
        ("hz1-transfer", "BC", "mean_reward", 1, -0.3, 0.0, -0.3, -0.3),
    ])
    runs = pd.DataFrame(columns=["run_id", "task_id", "method", "rep", "status"])
    files = render(tmp_path, agg=agg, runs=runs)
    t3 = files["table3_dynamics_transfer.tex"].decode()
    assert r"PS-AIRL & \textbf{-0.200} \\" in t3 and r"BC & -0.300 \\" in t3
    assert "Each cell is the value of a single seed;" in t3 and r"$\pm$" not in t3.split(
        r"\caption")[0]
    compare = files["paper_vs_ours_table3.tex"].decode()
    assert r"HZ-1 & Reward & -0.406 & -0.300 (1) & -0.586 & --" in compare
    assert r"\textbf{-0.384} & -0.200 (1) \\" in compare
    html = files["paper.html"].decode()
    assert '-0.200 <span class="n">n=1</span>' in html and "&plusmn; 0.000" not in html


def test_a_second_row_of_a_run_names_the_runs_it_comes_from(tmp_path: Path) -> None:
    """Dynamics transfer's "BC (D)" row comes from BC's runs: its status says so, not "0 finished"."""
    agg = agg_frame([
        ("hz1-transfer", "BC", "mean_reward", 2, -0.3, 0.01, -0.31, -0.29),
        ("hz1-transfer", "BC (D)", "mean_reward", 2, -0.4, 0.01, -0.41, -0.39),
    ])
    runs = pd.DataFrame([{
        "run_id": f"bc{rep}", "task_id": "hz1-transfer", "method": "BC", "rep": rep,
        "status": "finished", "wall_time": 10.0, "sim_steps": 100, "vehicle_steps": 1000,
        "manifest_path": f"runs/bc{rep}/manifest.json", "command": "python -m benchmark run",
    } for rep in range(2)])
    page = render(tmp_path, agg=agg, runs=runs)["tasks/hz1-transfer.html"].decode()
    assert "from BC&#39;s runs (2 finished, 0 failed)" in page
    assert page.count(">2 finished, 0 failed<") == 1  # BC's own row
    assert "0 finished" not in page


def test_reward_protocol_pages_say_why_vehicle_steps_are_missing(tmp_path: Path) -> None:
    """Reward-protocol runs record no evaluation vehicle-steps: the page says so, not a bare --."""
    agg = agg_frame([
        ("hz1-transfer", "BC", "mean_reward", 1, -0.3, 0.0, -0.3, -0.3),
        ("hz1-reward", "BC", "mean_reward", 1, -0.3, 0.0, -0.3, -0.3),
        ("hz1-trajectory", "BC", "rmse_position", 1, 12.0, 0.0, 12.0, 12.0),
    ])
    runs = pd.DataFrame([{
        "run_id": f"bc-{task}", "task_id": task, "method": "BC", "rep": 0,
        "status": "finished", "wall_time": 10.0, "sim_steps": 100,
        "vehicle_steps": 1000 if task == "hz1-trajectory" else None,
        "manifest_path": f"runs/bc-{task}/manifest.json", "command": "python -m benchmark run",
    } for task in ("hz1-transfer", "hz1-reward", "hz1-trajectory")])
    files = render(tmp_path, agg=agg, runs=runs)
    why = "does not count vehicle-steps (only the trajectory protocol's does)"
    transfer = files["tasks/hz1-transfer.html"].decode()
    assert why in transfer and "includes retraining the policy under the new dynamics" in transfer
    reward = files["tasks/hz1-reward.html"].decode()
    assert why in reward and "retraining" not in reward
    trajectory = files["tasks/hz1-trajectory.html"].decode()
    assert "does not count vehicle-steps" not in trajectory
    assert "100 veh-steps/s" in trajectory  # 1000 vehicle-steps over 10 s of wall time


def test_realism_tables_show_the_expert_row_as_the_noise_floor(tmp_path: Path) -> None:
    """Trajectory pages get one realism table per distance; the expert's row (role "expert")
    is labelled as the noise floor, and the best ranked method is marked per column."""
    agg = agg_frame([
        ("hz1-trajectory", "BC", "rmse_position", 1, 12.0, 0.0, 12.0, 12.0),
        ("hz1-trajectory", "BC", "realism_score", 1, 1.75, 0.0, 1.75, 1.75),
        ("hz1-trajectory", "BC", "realism_w1_speed", 1, 2.5, 0.0, 2.5, 2.5),
        ("hz1-trajectory", "BC", "realism_ks_speed", 1, 0.625, 0.0, 0.625, 0.625),
        ("hz1-trajectory", "PS-AIRL", "realism_score", 1, 0.875, 0.0, 0.875, 0.875),
        ("hz1-trajectory", "Expert", "realism_score", 1, 0.0625, 0.0, 0.0625, 0.0625),
        ("hz1-trajectory", "Expert", "realism_ks_speed", 1, 0.03125, 0.0, 0.03125, 0.03125),
        ("hz1-reward", "BC", "mean_reward", 1, -0.3, 0.0, -0.3, -0.3),
    ])
    meta = {**METHODS_META, "Expert": {**METHODS_META["Expert"], "role": "expert"}}
    files = render(tmp_path, agg=agg, methods_meta=meta)
    page = files["tasks/hz1-trajectory.html"].decode()
    assert '<h3 id="realism">Distributional realism</h3>' in page
    assert page.count("<strong>Wasserstein-1 distance to the expert") == 1
    assert page.count("<strong>Kolmogorov-Smirnov statistic against the expert") == 1
    assert '<td data-value="Expert (noise floor)">Expert (noise floor)</td>' in page
    # PS-AIRL beats BC on the composite; the expert is a reference row, never marked best.
    assert '<strong class="best">0.88</strong>' in page
    assert 'data-value="0.0625"' in page and 'class="num best" data-value="0.0625"' not in page
    assert 'id="realism"' not in files["tasks/hz1-reward.html"].decode()


def test_comparison_tables(tmp_path: Path) -> None:
    files = render(tmp_path)
    tex = files["paper_vs_ours_table1.tex"].decode()
    assert r"Dataset & Metric & \multicolumn{2}{c}{CFM-RS} & \multicolumn{2}{c}{CFM-TS} & " \
           r"\multicolumn{2}{c}{PS-AIRL} & \multicolumn{2}{c}{Improvement} \\" in tex
    assert (r"HZ-1 & Pos & 173.0 & 173.0 $\pm$ 5.5 (3) & 188.3 & -- & \textbf{120.9} & "
            r"120.9 $\pm$ 3.2 (3) & 30.1\% & -- \\") in tex
    assert r"\label{tab:learnsim-paper-vs-ours-1}" in tex and r"(\texttt{tab:Exp1})" in tex
    assert "Also measured, not in the paper's table: BC, Expert." in tex
    t3 = files["paper_vs_ours_table3.tex"].decode()
    assert "Our BC stands for the paper's BC (D)." in t3
    html = files["paper.html"].decode()
    assert 'id="paper-table-1"' in html and 'id="paper-table-3"' in html
    assert '<a href="tasks/hz1-trajectory.html">HZ-1</a>' in html
    assert ('<span class="verdict inconclusive">inconclusive</span> PS-AIRL &lt; CFM-RS on '
            'HZ-1 Pos') in html
    index = files["index.html"].decode()
    assert ('<a href="paper.html#paper-table-1">Table 1: trajectory simulation</a>: 0 holds, '
            '0 reversed, 2 inconclusive, 18 not measured (paired tests, Holm-corrected over 2 '
            'measured claims); 10 other orderings as information.') in index


def test_improvement_row_from_our_means(tmp_path: Path) -> None:
    agg = agg_frame([
        ("hz1-trajectory", m, "rmse_position", 2, v, 1.0, v - 1, v + 1)
        for m, v in (("PS-AIRL", 50.0), ("CFM-RS", 110.0), ("CFM-TS", 100.0))
    ])
    runs = pd.DataFrame(columns=["run_id", "task_id", "method", "rep", "status"])
    tex = render(tmp_path, agg=agg, runs=runs)["paper_vs_ours_table1.tex"].decode()
    assert r"& 30.1\% & 50.0\% \\" in tex


# --------------------------------------------------------------------------------------------
# HTML site
# --------------------------------------------------------------------------------------------


def _pages(files: dict[str, bytes]) -> dict[str, str]:
    return {k: v.decode() for k, v in files.items() if k.endswith(".html")}


def test_html_escapes_data(tmp_path: Path) -> None:
    evil = "<script>alert(1)</script>"
    agg = agg_frame([("hz1-reward", evil, "mean_reward", 2, -0.2, 0.01, -0.21, -0.19)])
    runs = pd.DataFrame([{
        "run_id": "r1", "task_id": "hz1-reward", "method": evil, "rep": 0,
        "status": "finished", "wall_time": 1.0, "sim_steps": 10, "vehicle_steps": 100,
        "manifest_path": "javascript:alert(1)", "command": "echo '<b>' && rm -rf \"$X\"",
    }, {
        "run_id": "r2", "task_id": "hz1-reward", "method": evil, "rep": 1, "status": "failed",
        "error": f"ValueError: {evil}", "manifest_path": "r2/manifest.json", "command": "",
    }])
    meta = {evil: {"description": evil, "cite": "@a{b, title={<i>}}", "notes": evil,
                   "params": {"<k>": "<v>"}, "reference": False, "protocols": [evil]}}
    tasks = {**TASKS_META, "hz1-reward": {**TASKS_META["hz1-reward"], "description": evil},
             "la-trajectory": {**TASKS_META["la-trajectory"], "unavailable_reason": evil}}

    def figures(task_id: str, folder: Path) -> TaskFigures:
        return TaskFigures((FigureRef("k", evil, evil, "a b<c>.svg"),), (evil,))

    files = render(tmp_path, agg=agg, runs=runs, methods_meta=meta, tasks_meta=tasks,
                   figures=figures)
    pages = _pages(files)
    for name, html in pages.items():
        assert evil not in html, name
        assert "<i>" not in html and "<b>" not in html and "<k>" not in html, name
        assert 'href="javascript:' not in html, name
    index, task = pages["index.html"], pages["tasks/hz1-reward.html"]
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in index and "&lt;k&gt;" in index
    # The run index shows a failed run's error, as text.
    assert '<span class="n">ValueError: &lt;script&gt;alert(1)&lt;/script&gt;</span>' in index
    assert 'href="javascript%3Aalert%281%29"' in index
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in task
    assert "Not available: &lt;script&gt;" in pages["tasks/la-trajectory.html"]
    assert "la-trajectory is not available (&lt;script&gt;" in pages["paper.html"]
    assert "echo &#39;&lt;b&gt;&#39; &amp;&amp; rm -rf &#34;$X&#34;" in task
    assert 'href="javascript:' not in task
    assert 'href="../javascript%3Aalert%281%29"' in task
    # Figure file names are percent-quoted in src/href.
    assert 'src="hz1-reward/a%20b%3Cc%3E.svg"' in task
    tex = files["table2_reward_recovery.tex"].decode()
    assert r"\textless{}script\textgreater{}alert(1)\textless{}/script\textgreater{}" in tex
    # Our methods beside the paper's are named in the comparison's caption: escaped too.
    compare = files["paper_vs_ours_table2.tex"].decode()
    assert "<script>" not in compare
    assert (r"Also measured, not in the paper's table: \textless{}script\textgreater{}"
            r"alert(1)\textless{}/script\textgreater{}.") in compare


def test_figure_paths_must_stay_in_their_folder(tmp_path: Path) -> None:
    def figures(task_id: str, folder: Path) -> TaskFigures:
        return TaskFigures((FigureRef("k", "t", "c", "../../escape.svg"),))

    with pytest.raises(ValueError, match="relative to its folder"):
        render(tmp_path, figures=figures)


def test_figures_are_embedded_beside_the_task_page(tmp_path: Path) -> None:
    calls: list[tuple[str, Path]] = []

    def figures(task_id: str, folder: Path) -> TaskFigures:
        calls.append((task_id, folder))
        if task_id != "hz1-trajectory":
            return TaskFigures()
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "rmse_time.svg").write_text("<svg/>")
        return TaskFigures((FigureRef("rmse_time", "RMSE over time", "Per-step RMSE.",
                                      "rmse_time.svg"),), ("Training curves omitted: none.",))

    files = render(tmp_path, figures=figures)
    assert [t for t, _ in calls][:3] == ["hz1-sanity", "hz1-trajectory", "gd-trajectory"]
    assert calls[1][1] == tmp_path / "tasks" / "hz1-trajectory"
    task = files["tasks/hz1-trajectory.html"].decode()
    assert '<img src="hz1-trajectory/rmse_time.svg" alt="RMSE over time">' in task
    assert "<li>Training curves omitted: none.</li>" in task
    assert "tasks/hz1-trajectory/rmse_time.svg" in files[".report-files"].decode()
    assert 'id="figures"' not in files["tasks/gd-trajectory.html"].decode()


def test_html_is_self_contained(tmp_path: Path) -> None:
    for name, html in _pages(render(tmp_path)).items():
        assert "<link" not in html and "@import" not in html, name
        assert not re.search(r"""(href|src)=["']?([a-z]+:|//)""", html), name
        assert "<script>" in html and "<style>" in html, name
        if name in ("index.html", "paper.html", "tasks/hz1-trajectory.html"):
            assert 'class="sortable' in html and "data-value=" in html, name


def test_relative_links_resolve(tmp_path: Path) -> None:
    files = render(tmp_path)
    for name, html in _pages(files).items():
        base = Path(name).parent
        for href in re.findall(r'(?:href|src)="([^"#]+)(?:#[^"]*)?"', html):
            if "manifest.json" in href:
                continue  # the fake run folders of the golden input do not exist
            target = os.path.normpath(base / href)
            assert target in files, f"{name} links to missing {href}"


def test_html_content(tmp_path: Path) -> None:
    pages = _pages(render(tmp_path, link_prefix="../", generated_at="2021-08-19"))
    index, task = pages["index.html"], pages["tasks/hz1-trajectory.html"]
    # Failed runs are counted per site, per task and per method.
    assert "runs: 30 finished, 3 failed." in index
    assert "runs: 7 finished, 3 failed." in task and "0 finished, 2 failed" in task
    # The overview links each task's page; each task page links back and to the cards.
    assert '<a href="tasks/hz1-trajectory.html">HZ-1</a>' in index
    assert '<a href="../index.html">Overview</a>' in task
    assert '<a href="../index.html#method-ps-airl">PS-AIRL</a>' in task
    # Metric cells: mean [ci_low, ci_high] with n seeds; best in <strong class="best">.
    assert ('<strong class="best">120.9</strong> <span class="ci">[117.5, 124.2]</span> '
            '<span class="n">n=3</span>') in task
    # Unavailable tasks keep their page and show the reason.
    assert "Not available: expert_demos missing: 100% of LA routes need #fix {v2}" in \
        pages["tasks/la-trajectory.html"]
    # Manifests are linked relative to the page (tasks/ is one level below the site root),
    # commands shown verbatim, once per method.
    assert 'href="../../runs/hz1-trajectory/PS-AIRL/rep0/manifest.json"' in task
    assert task.count("<code>python -m benchmark run --task hz1-trajectory --method PS-AIRL "
                      "--rep 0</code>") == 1
    # Compute cost per run and per method.
    assert "100.0 s, 3,600 steps, 3,600 veh-steps/s" in task
    # PS-AIRL: (360000 + 361000 + 362000) vehicle-steps in (100 + 110 + 120) s.
    assert '<td class="num" data-value="3281.818181818182">3,282</td>' in task
    # Method cards: citation in <pre>, params with stable JSON.
    # The run index lists every run with its manifest, relative to the site root.
    assert index.count('>manifest.json</a>') == 33
    assert '<a href="../runs/hz1-trajectory/BC/rep1/manifest.json">manifest.json</a>' in index
    assert "<pre>@inproceedings{zheng2021objective," in index
    assert '<code>{&#34;hidden&#34;: [32, 32]}</code>' in index
    assert "2021-08-19" in index and "2021-08-19" in task
    # Not-applicable methods read n/a in the overview rather than a missing result.
    assert ">n/a</td>" in index


def test_throughput_uses_evaluation_time(tmp_path: Path) -> None:
    runs = runs_frame().assign(eval_time=2.0)
    task = render(tmp_path, runs=runs)["tasks/hz1-trajectory.html"].decode()
    # 360000 vehicle-steps in 2 s of evaluation, not in the 100 s the whole run took.
    assert "100.0 s, 3,600 steps, 180,000 veh-steps/s" in task


def test_html_has_no_timestamp_by_default(tmp_path: Path) -> None:
    for name, html in _pages(render(tmp_path)).items():
        assert not re.search(r"\b20\d\d-\d\d-\d\d\b", html), name


_SORT_MOCK_JS = r"""
// A five-row table in a minimal DOM mock; prints the row order after each header click.
function cell(v) { return { a: v, getAttribute() { return this.a; } }; }
function th() {
  return { attrs: {}, on: {}, classList: { contains: (c) => c === "sortable" },
    getAttribute(k) { return k in this.attrs ? this.attrs[k] : null; },
    setAttribute(k, v) { this.attrs[k] = v; }, removeAttribute(k) { delete this.attrs[k]; },
    addEventListener(t, f) { this.on[t] = f; } };
}
const headers = [th(), th()];
const mk = (name, v) => ({ name, cells: [cell(name), cell(v)] });
let rows = [mk("a", "3.5"), mk("b", ""), mk("c", "-1"), mk("d", "10"), mk("e", "Infinity")];
const body = { get rows() { return rows.slice(); },
  appendChild(r) { rows = rows.filter((x) => x !== r); rows.push(r); } };
const table = { tHead: { rows: [{ cells: headers }] }, tBodies: [body] };
global.document = { querySelectorAll: () => [table] };
eval(require("fs").readFileSync(process.argv[2], "utf8"));
const show = () => console.log(rows.map((r) => r.name).join(","));
headers[1].on.click(); show();
headers[1].on.click(); show();
headers[0].on.click(); show();
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
def test_sort_script_sorts_numerically_and_toggles(tmp_path: Path) -> None:
    html = render(tmp_path / "out")["index.html"].decode()
    script = re.search(r"<script>\n(.*?)</script>", html, re.S)
    assert script is not None
    (tmp_path / "sort.js").write_text(script.group(1), encoding="utf-8")
    (tmp_path / "mock.js").write_text(_SORT_MOCK_JS, encoding="utf-8")
    done = subprocess.run(
        ["node", str(tmp_path / "mock.js"), str(tmp_path / "sort.js")],
        capture_output=True, text=True, timeout=60, check=True,
    )
    # Numeric ascending, then descending; the empty cell stays last both times.
    assert done.stdout.splitlines() == ["c,a,d,e,b", "e,d,a,c,b", "a,b,c,d,e"]


def test_render_tolerates_sparse_metadata(tmp_path: Path) -> None:
    # A task without metadata, a method without metadata, runs without optional columns.
    agg = agg_frame([("mystery", "A", "rmse_speed", 2, 1.0, 0.1, 0.9, 1.1)])
    runs = pd.DataFrame([{"run_id": "r", "task_id": "mystery", "method": "A", "rep": 0,
                          "status": "finished"}])
    files = render(tmp_path, agg=agg, runs=runs, methods_meta={}, tasks_meta={})
    assert not [f for f in files if f.startswith("table")]
    html = files["tasks/mystery.html"].decode()
    assert "unknown protocol" in html and "1 finished, 0 failed" in html
    assert "unknown protocol" in files["index.html"].decode()


def test_render_rejects_missing_columns(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="agg"):
        render(tmp_path, agg=GOLDEN_AGG.drop(columns=["ci_low"]))
    with pytest.raises(ValueError, match="runs"):
        render(tmp_path, runs=runs_frame().drop(columns=["status"]))


# --------------------------------------------------------------------------------------------
# Control (ceiling vs direct) and the Const-Vmax marker
# --------------------------------------------------------------------------------------------

#: The HZ-1 trajectory task twice: under ceiling control (the paper's semantics) and under
#: direct control, both naming paper Table 1 (as the -v1 and -v0 tasks do).
CONTROL_TASKS: dict[str, dict[str, Any]] = {
    "hz1-trajectory": TASKS_META["hz1-trajectory"],
    "hz1-trajectory-direct": {**TASKS_META["hz1-trajectory"], "control": "direct",
                              "description": "HZ-1 under direct control."},
}

#: Ceiling and direct values differ in every cell, so a test sees which task a table used.
CONTROL_AGG = agg_frame([
    ("hz1-trajectory", "PS-AIRL", "rmse_position", 3, 11.0, 1.0, 10.0, 12.0),
    ("hz1-trajectory", "CFM-RS", "rmse_position", 3, 22.0, 1.0, 21.0, 23.0),
    ("hz1-trajectory-direct", "PS-AIRL", "rmse_position", 3, 333.0, 1.0, 332.0, 334.0),
    ("hz1-trajectory-direct", "CFM-RS", "rmse_position", 3, 444.0, 1.0, 443.0, 445.0),
])

NO_RUNS = pd.DataFrame(columns=["run_id", "task_id", "method", "rep", "status"])


def test_ceiling_and_direct_tasks_of_one_table_make_two_files(tmp_path: Path) -> None:
    files = render(tmp_path, agg=CONTROL_AGG, runs=NO_RUNS, tasks_meta=CONTROL_TASKS)
    tex = files["table1_trajectory.tex"].decode()
    direct = files["table1_trajectory_direct.tex"].decode()
    # The paper's table holds the ceiling task only; the direct one has its own file, in the
    # same layout, captioned as beyond the paper.
    assert "11.0" in tex and "333.0" not in tex and "Direct control" not in tex
    assert r"\label{tab:learnsim-trajectory}" in tex
    assert "333.0" in direct and "11.0" not in direct
    assert r"Method & \multicolumn{2}{c}{HZ-1} \\" in direct
    assert ("RMSE between the expert trajectories and the simulated ones. Direct control: the "
            "policy's speed is applied as is, SUMO's safety checks off; beyond the paper.") \
        in direct
    assert r"\label{tab:learnsim-trajectory-direct}" in direct
    assert "table2_reward_recovery_direct.tex" not in files
    # The paper comparison and its claims use the ceiling task; the direct comparison is its
    # own file, and says what its numbers are.
    compare = files["paper_vs_ours_table1.tex"].decode()
    assert r"HZ-1 & Pos & 173.0 & 22.0 $\pm$ 1.0 (3)" in compare and "444.0" not in compare
    assert "direct-control" not in compare
    compare_direct = files["paper_vs_ours_table1_direct.tex"].decode()
    assert r"HZ-1 & Pos & 173.0 & 444.0 $\pm$ 1.0 (3)" in compare_direct
    assert "Ours here are direct-control results" in compare_direct
    assert r"\label{tab:learnsim-paper-vs-ours-1-direct}" in compare_direct
    assert "paper_vs_ours_table2_direct.tex" not in files  # no direct task of Table 2 has data
    claims = files["paper_claims.txt"].decode()
    line = [c for c in claims.splitlines()
            if c.startswith("Table 1: PS-AIRL < CFM-RS on HZ-1 Pos: paper yes (120.9 vs 173.0)")]
    assert len(line) == 1 and "; PS-AIRL 11.0 vs CFM-RS 22.0; " in line[0]  # the ceiling task
    assert "333.0" not in claims
    paper = files["paper.html"].decode()
    assert paper.index('id="paper-table-3"') < paper.index('id="paper-direct"') \
        < paper.index('id="paper-table-1-direct"')
    assert '<a href="paper_vs_ours_table1_direct.tex">' in paper
    assert 'id="paper-table-2-direct"' not in paper


def test_index_groups_ceiling_before_direct(tmp_path: Path) -> None:
    files = render(tmp_path, agg=CONTROL_AGG, runs=NO_RUNS, tasks_meta=CONTROL_TASKS)
    index = files["index.html"].decode()
    ceiling = index.index('<h3 id="control-ceiling">Ceiling control (the paper&#39;s '
                          'semantics)</h3>')
    direct = index.index('<h3 id="control-direct">Direct control (learned safety; beyond '
                         'the paper)</h3>')
    assert ceiling < index.index('id="overview-ceiling"') < direct \
        < index.index('id="overview-direct"')
    # Each task sits in its control's table.
    assert ceiling < index.index('<span class="n">hz1-trajectory</span>') < direct
    assert index.index('<span class="n">hz1-trajectory-direct</span>') > direct
    # The task list is grouped the same way.
    tasks = index[index.index('<section id="tasks">'):]
    assert tasks.index("<h3>Ceiling control") < tasks.index('hz1-trajectory.html') \
        < tasks.index("<h3>Direct control") < tasks.index('hz1-trajectory-direct.html')
    assert ('<a href="paper.html#paper-table-1-direct">Table 1: trajectory simulation (direct '
            'control)</a> (beyond the paper)') in index
    # Task pages say their control in the header.
    page = files["tasks/hz1-trajectory-direct.html"].decode()
    assert ('<span class="n">hz1-trajectory-direct</span> <span class="badge control direct">'
            'direct control</span></h2>') in page
    assert "SUMO&#39;s safety checks off" in page
    # ... and a direct task is set beside the paper's table (its direct comparison), not said
    # to reproduce it.
    assert ('set beside <a href="../paper.html#paper-table-1-direct">paper Table 1</a> (direct '
            'control: beyond the paper, not a reproduction of it)') in page
    assert 'reproduces <a href="../paper.html#paper-table-1">paper Table 1</a>' in \
        files["tasks/hz1-trajectory.html"].decode()
    assert '<span class="badge control ceiling">ceiling control</span>' in \
        files["tasks/hz1-trajectory.html"].decode()
    # Every link of the new pages and files resolves.
    for name, html in _pages(files).items():
        for href in re.findall(r'(?:href|src)="([^"#]+)(?:#[^"]*)?"', html):
            assert os.path.normpath(Path(name).parent / href) in files, (name, href)


def test_written_paths_put_each_direct_file_after_its_ceiling_twin(tmp_path: Path) -> None:
    paths = render_all(CONTROL_AGG, NO_RUNS, METHODS_META, CONTROL_TASKS, tmp_path)
    names = [p.relative_to(tmp_path).as_posix() for p in paths]
    assert names[:7] == [
        "table1_trajectory.tex", "table1_trajectory_direct.tex",
        "paper_vs_ours_table1.tex", "paper_vs_ours_table1_direct.tex",
        "paper_vs_ours_table2.tex", "paper_vs_ours_table3.tex", "paper_claims.txt",
    ]
    # Task pages: ceiling tasks first.
    assert names[-2:] == ["tasks/hz1-trajectory.html", "tasks/hz1-trajectory-direct.html"]


def test_direct_results_never_become_the_paper_table(tmp_path: Path) -> None:
    """No ceiling task has data (today's results/paper): the direct ones stay in _direct."""
    agg = CONTROL_AGG[CONTROL_AGG.task_id == "hz1-trajectory-direct"]
    files = render(tmp_path, agg=agg, runs=NO_RUNS, tasks_meta=CONTROL_TASKS)
    assert [f for f in files if f.startswith("table")] == ["table1_trajectory_direct.tex"]
    compare = files["paper_vs_ours_table1.tex"].decode()
    assert "333.0" not in compare and "444.0" not in compare
    assert r"HZ-1 & Pos & 173.0 & -- & 188.3 & -- & \textbf{120.9} & -- " in compare
    assert ("## Table 1 (tab:Exp1): 0 holds, 0 reversed, 0 inconclusive, 20 not measured "
            "(paired tests, Holm-corrected over 0 measured claims); 10 other orderings as "
            "information") in files["paper_claims.txt"].decode()
    assert "444.0" in files["paper_vs_ours_table1_direct.tex"].decode()


def test_a_task_without_control_is_direct(tmp_path: Path) -> None:
    """Old stored metadata has no "control" key: those tasks were direct control."""
    legacy = {"hz1-trajectory": {k: v for k, v in TASKS_META["hz1-trajectory"].items()
                                 if k != "control"}}
    agg = agg_frame([("hz1-trajectory", "PS-AIRL", "rmse_position", 2, 7.0, 1.0, 6.0, 8.0)])
    files = render(tmp_path, agg=agg, runs=NO_RUNS, tasks_meta=legacy)
    assert [f for f in files if f.startswith("table")] == ["table1_trajectory_direct.tex"]
    assert "paper_vs_ours_table1_direct.tex" in files
    index = files["index.html"].decode()
    assert 'id="control-direct"' in index and 'id="control-ceiling"' not in index
    assert 'badge control direct' in files["tasks/hz1-trajectory.html"].decode()


def test_render_with_both_controls_is_byte_identical(tmp_path: Path) -> None:
    a = render(tmp_path / "a", agg=CONTROL_AGG, runs=NO_RUNS, tasks_meta=CONTROL_TASKS)
    b = render(tmp_path / "b", agg=CONTROL_AGG.iloc[::-1].reset_index(drop=True), runs=NO_RUNS,
               tasks_meta=dict(reversed(list(CONTROL_TASKS.items()))))
    assert a == b


VMAX_METHODS: dict[str, dict[str, Any]] = {
    **METHODS_META,
    "Const-Vmax": {"description": "Always the maximum speed.", "cite": "", "notes": "",
                   "params": {}, "reference": True},
}

#: On HZ-1 (rmse_position first): PS-AIRL beats Const-Vmax, BC does not, CFM-RS ties it (a
#: tie does not beat it), Expert is worse but a reference row. rmse_speed is the other way
#: round for PS-AIRL, and is not the metric compared.
VMAX_AGG = agg_frame([
    ("hz1-trajectory", "Const-Vmax", "rmse_position", 3, 50.0, 1.0, 49.0, 51.0),
    ("hz1-trajectory", "Const-Vmax", "rmse_speed", 3, 1.0, 0.1, 0.9, 1.1),
    ("hz1-trajectory", "PS-AIRL", "rmse_position", 3, 40.0, 1.0, 39.0, 41.0),
    ("hz1-trajectory", "PS-AIRL", "rmse_speed", 3, 2.0, 0.1, 1.9, 2.1),
    ("hz1-trajectory", "BC", "rmse_position", 3, 60.0, 1.0, 59.0, 61.0),
    ("hz1-trajectory", "BC", "rmse_speed", 3, 0.5, 0.1, 0.4, 0.6),
    ("hz1-trajectory", "CFM-RS", "rmse_position", 3, 50.0, 1.0, 49.0, 51.0),
    ("hz1-trajectory", "Expert", "rmse_position", 3, 70.0, 1.0, 69.0, 71.0),
    # A trajectory task without a Const-Vmax row, and a reward task with one.
    ("gd-trajectory", "BC", "rmse_position", 3, 999.0, 1.0, 998.0, 1000.0),
    ("hz1-reward", "Const-Vmax", "mean_reward", 3, 0.5, 0.01, 0.49, 0.51),
    ("hz1-reward", "BC", "mean_reward", 3, -0.3, 0.01, -0.31, -0.29),
])

VMAX_BADGE = ('<span class="badge vmax" title="does not beat the constant max-speed policy '
              '(Const-Vmax)">\u2264 Const-Vmax</span>')


def _method_cell(page: str, method: str) -> str:
    """The first cell (method name and badges) of ``method``'s row on a task page."""
    m = re.search(rf'<td data-value="{re.escape(method)}">.*?</td>', page)
    assert m is not None, method
    return m.group(0)


def test_task_page_flags_methods_that_do_not_beat_const_vmax(tmp_path: Path) -> None:
    files = render(tmp_path, agg=VMAX_AGG, runs=NO_RUNS, methods_meta=VMAX_METHODS)
    page = files["tasks/hz1-trajectory.html"].decode()
    assert VMAX_BADGE in _method_cell(page, "BC")
    assert VMAX_BADGE in _method_cell(page, "CFM-RS")  # a tie does not beat it
    assert "Const-Vmax</span>" not in _method_cell(page, "PS-AIRL")
    assert "badge vmax" not in _method_cell(page, "Expert")  # reference rows are not judged
    assert "badge vmax" not in _method_cell(page, "Const-Vmax")
    assert page.count(VMAX_BADGE) == 2 + 1  # two rows and the legend
    assert ("the method does not beat the Const-Vmax reference row (always the maximum speed) "
            "on Pos, the task&#39;s first primary metric; a learned method that does not beat "
            "the constant max-speed policy has learned nothing the safety layer does not give."
            ) in page
    # No Const-Vmax row with data: no marker and no legend, however bad a method is.
    gd = files["tasks/gd-trajectory.html"].decode()
    assert "badge vmax" not in gd and "Const-Vmax:" not in gd
    # Only trajectory tasks are judged.
    assert "badge vmax" not in files["tasks/hz1-reward.html"].decode()


def test_index_flags_the_primary_metric_cell_that_does_not_beat_const_vmax(
        tmp_path: Path) -> None:
    files = render(tmp_path, agg=VMAX_AGG, runs=NO_RUNS, methods_meta=VMAX_METHODS)
    index = files["index.html"].decode()
    rows = {m.group(1): m.group(0) for m in re.finditer(
        r'<tr><td data-value="HZ-1"><a href="tasks/hz1-trajectory.html">.*?'
        r'<td data-value="(\w+)" title=.*?</tr>', index)}
    assert set(rows) == {"Pos", "Speed"}
    # Columns: BC, CFM-RS, PS-AIRL, Const-Vmax, Expert.
    pos = re.findall(r'<td class="num[^"]*" data-value="[^"]*"[^>]*>(.*?)</td>', rows["Pos"])
    assert pos == [f"60.0 {VMAX_BADGE}", f"50.0 {VMAX_BADGE}", '<strong class="best">40.0'
                   '</strong>', "50.0", "70.0"]
    # Only the first primary metric is compared: BC's better speed carries no marker either.
    assert "badge vmax" not in rows["Speed"]
    assert "badge vmax" not in index.split('<span class="n">gd-trajectory</span>')[1].split(
        "</tr>")[0]
    assert (f'<p class="legend">{VMAX_BADGE} \u2264 Const-Vmax: the method does not beat the '
            "Const-Vmax reference row") in index


def test_no_const_vmax_marker_without_its_row(tmp_path: Path) -> None:
    for name, html in _pages(render(tmp_path)).items():
        assert "badge vmax" not in html and "Const-Vmax:" not in html, name


def regenerate_goldens(out_dir: Path) -> list[Path]:
    """Render the golden input into ``out_dir`` and copy it to ``tests/golden/``."""
    files = render(out_dir)
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    written = []
    for name in GOLDEN_FILES:
        (GOLDEN_DIR / golden_name(name)).write_bytes(files[name])
        written.append(GOLDEN_DIR / golden_name(name))
    return written


if __name__ == "__main__":  # pragma: no cover
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for p in regenerate_goldens(Path(tmp)):
            print(f"wrote {p}")


def test_aggregate_keeps_row_labels_of_one_run_apart() -> None:
    """A dynamics-transfer run reports "<method>" and "<method> (D)" rows under one run id."""
    rows = pd.DataFrame([
        {"run_id": "r0", "task_id": "t", "method": "PS-AIRL", "rep": 0, "seed": 1,
         "metric": "mean_reward", "value": -0.1},
        {"run_id": "r0", "task_id": "t", "method": "PS-AIRL (D)", "rep": 0, "seed": 1,
         "metric": "mean_reward", "value": -0.3},
    ])
    agg = aggregate(rows)
    got = dict(zip(agg["method"], agg["mean"], strict=True))
    assert got == {"PS-AIRL": -0.1, "PS-AIRL (D)": -0.3}
    with pytest.raises(ValueError, match="duplicate"):
        aggregate(pd.concat([rows, rows.iloc[:1]]))


def test_tuned_methods_are_a_group_of_their_own_and_never_best(tmp_path: Path) -> None:
    """A tuned method (``Method.tuned``) sits below the paper's methods, above the reference
    rows, and is not bold even where its value is the best; the task page badges it."""
    agg = agg_frame([
        ("hz1-trajectory", "BC", "rmse_position", 2, 12.0, 1.0, 11.0, 13.0),
        ("hz1-trajectory", "BC-DAgger", "rmse_position", 2, 5.0, 1.0, 4.0, 6.0),
        ("hz1-trajectory", "Expert", "rmse_position", 2, 0.0, 0.0, 0.0, 0.0),
        ("hz1-trajectory", "BC", "onestep_mae_signal", 2, 0.3, 0.0, 0.3, 0.3),
        ("hz1-trajectory", "BC-DAgger", "onestep_mae", 2, 0.04, 0.0, 0.04, 0.04),
    ])
    meta = {"BC": {"reference": False}, "BC-DAgger": {"reference": False, "tuned": True},
            "Expert": {"reference": True}}
    runs = pd.DataFrame(columns=["run_id", "task_id", "method", "rep", "status"])
    files = render(tmp_path, agg=agg, runs=runs, methods_meta=meta)
    t1 = files["table1_trajectory.tex"].decode()
    body = t1.split(r"\midrule", 1)[1]
    assert body.index("BC &") < body.index("BC-DAgger &") < body.index("Expert &")
    assert r"BC & \textbf{12.0 " in t1 and r"BC-DAgger & 5.0 " in t1
    assert "tuned variants below the first rule (BC-DAgger" in t1
    page = files["tasks/hz1-trajectory.html"].decode()
    assert '<span class="badge" title="A tuned variant' in page
    # The one-step diagnostic by state class has its own table, with every method that has one.
    one_step = page.split('id="one-step"', 1)[1].split("</table>", 1)[0]
    assert "BC-DAgger" in one_step and ">BC<" in one_step and "Expert" not in one_step
    assert "0.300" in one_step and "0.040" in one_step
