"""Aggregate per-run metric rows into per-(task, method, metric) statistics.

The statistics follow the conventions of rliable (Agarwal et al., 2021) for small numbers of
seeds: the point estimate is the mean over seeds, the spread is the sample standard deviation
(``ddof=1``) and the uncertainty of the mean is a percentile bootstrap interval over seeds.

Every group is bootstrapped with its own random stream, derived from ``bootstrap_seed`` and the
group key only, so the interval of one (task, method, metric) never depends on which other
methods or tasks happen to be in the same table, nor on the order of the input rows.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pandas as pd

from benchmark.run.store import METRIC_COLUMNS

#: Columns the input of :func:`aggregate` must have (one row per run and metric).
ROW_COLUMNS: tuple[str, ...] = tuple(METRIC_COLUMNS)

#: Columns of the frame :func:`aggregate` returns, in order.
AGG_COLUMNS: tuple[str, ...] = (
    "task_id", "method", "metric", "n", "mean", "std", "ci_low", "ci_high",
)

_GROUP_KEYS: list[str] = ["task_id", "method", "metric"]


def group_rng(bootstrap_seed: int, task_id: str, method: str, metric: str) -> np.random.Generator:
    """Return the bootstrap random generator of one (task, method, metric) group.

    The group key is hashed with sha256 (not Python's ``hash``, which is salted per process)
    and mixed with ``bootstrap_seed`` through a :class:`numpy.random.SeedSequence`, so the
    stream is the same on every machine and every call.

    Args:
        bootstrap_seed: Non-negative base seed shared by all groups.
        task_id: Task of the group.
        method: Method of the group.
        metric: Metric of the group.

    Returns:
        A fresh ``Generator(PCG64(...))`` for this group.
    """
    # A unit-separator joins the fields so ("a_b", "c") and ("a", "b_c") cannot collide.
    key = "\x1f".join((task_id, method, metric)).encode("utf-8")
    digest = hashlib.sha256(key).digest()
    words = [int.from_bytes(digest[i:i + 4], "little") for i in range(0, 16, 4)]
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([bootstrap_seed, *words])))


def bootstrap_ci(
    values: np.ndarray, rng: np.random.Generator, *, n_boot: int, ci: float
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean of ``values``.

    Args:
        values: 1-D array of per-seed values (at least one).
        rng: Random generator; consumed.
        n_boot: Number of bootstrap resamples.
        ci: Confidence level in (0, 1), e.g. 0.95.

    Returns:
        ``(low, high)``; ``(v, v)`` when there is a single value or all values are equal,
        because resampling cannot create spread that the data does not have.
    """
    n = values.shape[0]
    if n == 1 or bool(np.all(values == values[0])):
        v = float(values[0])
        return v, v
    idx = rng.integers(0, n, size=(n_boot, n))
    means = values[idx].mean(axis=1)
    alpha = 1.0 - ci
    low, high = np.quantile(means, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(low), float(high)


def aggregate(
    rows: pd.DataFrame,
    *,
    n_boot: int = 2000,
    ci: float = 0.95,
    bootstrap_seed: int = 0,
) -> pd.DataFrame:
    """Aggregate metric rows over seeds.

    Rows whose ``value`` is NaN (a metric that could not be computed for a run) are dropped
    before aggregation, so ``n`` counts the seeds that actually contribute to the statistics.

    Args:
        rows: Tidy frame with the columns of :data:`ROW_COLUMNS`, one row per finished run
            and metric.
        n_boot: Number of bootstrap resamples per group (>= 1).
        ci: Confidence level of the interval, in (0, 1).
        bootstrap_seed: Non-negative base seed; see :func:`group_rng`.

    Returns:
        Frame with the columns of :data:`AGG_COLUMNS`, one row per (task, method, metric),
        sorted by ``task_id, method, metric`` with a fresh ``RangeIndex``. ``std`` uses
        ``ddof=1`` and is 0.0 for a single seed; ``ci_low``/``ci_high`` bound the percentile
        bootstrap interval of the mean (equal to the value for a single seed).

    Raises:
        ValueError: on missing columns, invalid parameters, or a (run_id, metric) pair that
            occurs twice (it would silently count one seed twice).
    """
    missing = [c for c in ROW_COLUMNS if c not in rows.columns]
    if missing:
        raise ValueError(
            f"aggregate(): input is missing column(s) {', '.join(missing)}; expected columns "
            f"{', '.join(ROW_COLUMNS)}."
        )
    if n_boot < 1:
        raise ValueError(f"aggregate(): n_boot must be >= 1, got {n_boot}.")
    if not 0.0 < ci < 1.0:
        raise ValueError(f"aggregate(): ci must be in (0, 1), got {ci}.")
    if bootstrap_seed < 0:
        raise ValueError(f"aggregate(): bootstrap_seed must be >= 0, got {bootstrap_seed}.")

    # A run may report several rows (dynamics transfer: "<method>" and "<method> (D)"), each
    # under its own method label; within one label every metric appears once.
    dup = rows.duplicated(subset=["run_id", "method", "metric"], keep=False)
    if bool(dup.any()):
        pairs = rows.loc[dup, ["run_id", "method", "metric"]].drop_duplicates().head(5)
        shown = ", ".join(f"({r.run_id}, {r.method}, {r.metric})" for r in pairs.itertuples())
        raise ValueError(
            f"aggregate(): duplicate (run_id, method, metric) rows, e.g. {shown}; each run must "
            f"report each metric once per row label."
        )

    data = rows.loc[rows["value"].notna(), list(ROW_COLUMNS)].copy()
    for col in ("run_id", "task_id", "method", "metric"):
        data[col] = data[col].astype(str)
    data["value"] = data["value"].astype(float)
    # Sorting inside each group fixes which value each bootstrap index picks, so the interval
    # does not depend on the order the harness happened to emit the rows in.
    data = data.sort_values([*_GROUP_KEYS, "rep", "seed", "run_id"], kind="mergesort")

    records: list[dict[str, object]] = []
    for (task_id, method, metric), group in data.groupby(_GROUP_KEYS, sort=True):
        values = group["value"].to_numpy(dtype=float)
        n = int(values.shape[0])
        # Equal values get an exact mean and a zero std: floating-point summation would
        # otherwise report e.g. 0.10000000000000002 and 1.7e-17 for three seeds of 0.1.
        constant = bool(np.all(values == values[0]))
        mean = float(values[0]) if constant else float(values.mean())
        std = 0.0 if constant else float(values.std(ddof=1))
        rng = group_rng(bootstrap_seed, str(task_id), str(method), str(metric))
        low, high = bootstrap_ci(values, rng, n_boot=n_boot, ci=ci)
        records.append({
            "task_id": task_id, "method": method, "metric": metric, "n": n,
            "mean": mean, "std": std, "ci_low": low, "ci_high": high,
        })

    out = pd.DataFrame.from_records(records, columns=list(AGG_COLUMNS))
    out = out.astype({
        "task_id": object, "method": object, "metric": object, "n": "int64",
        "mean": float, "std": float, "ci_low": float, "ci_high": float,
    })
    return out.sort_values(_GROUP_KEYS, kind="mergesort").reset_index(drop=True)


def seed_values(rows: pd.DataFrame) -> dict[tuple[str, str, str], dict[int, float]]:
    """Per-seed results for paired comparisons: ``(task, method, metric) -> {evaluation seed:
    value}`` (finite values only). Every method of a task shares the evaluation seeds, so two
    methods' dicts pair up by key (``benchmark.report.paired``)."""
    out: dict[tuple[str, str, str], dict[int, float]] = {}
    if not len(rows):
        return out
    data = rows.loc[np.isfinite(rows["value"].astype(float)), ["task_id", "method", "metric",
                                                                "seed", "value"]]
    for r in data.itertuples(index=False):
        out.setdefault((str(r.task_id), str(r.method), str(r.metric)), {})[int(r.seed)] = \
            float(r.value)
    return out

