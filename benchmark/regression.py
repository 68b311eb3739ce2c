"""The CI regression run: the ``ci`` profile, compared with committed reference results.

    python -m benchmark.regression                         # every ci task, run and compare
    python -m benchmark.regression --tasks 'tiny/*' --reps 1   # what .ci/run checks
    python -m benchmark.regression --update                # accept the results as the reference

What it compares: for every run (task, method, repetition) of the sweep, each of the task's
primary metrics and ``collisions`` and ``red_light_violations``, against
``tests/reference/ci.csv``, which holds one value per run and metric. Per run, not a mean over
seeds: a mean can hide two changes that cancel, and a check of a subset (``--tasks``,
``--methods``, ``--reps``) compares exactly the reference values of the runs it made; the
reference's other runs are out of its scope and only counted. Tolerance: a value may be worse
than the reference by at most ``rtol`` x |reference| + ``atol`` (defaults 2 % and 1e-6; the
runs are deterministic on one machine, the slack absorbs floating-point differences between
library builds). Worse beyond that is a regression (exit 1). Better beyond it, a new value,
or a value of an in-scope run that vanished is reported and does not fail; accept it with
``--update`` (which rewrites the reference values of the runs in scope and keeps the rest).
Failed runs are regressions.

Slower is not worse: the runs are deterministic and their correctness budgets count work
(simulator steps), so a run that hit its wall-time cap is reported as SLOWER, apart from the
regressions, with its cap and what to do (a larger ``--wall-time-scale``, or a quieter
machine); it has no values to compare, so the check cannot pass (exit 3 when nothing else is
wrong). Runs that took more than half their cap are listed as notes, so a cap that is
getting tight shows before it fails.
"""

from __future__ import annotations

import argparse
import fnmatch
import sys
import time
from pathlib import Path
from typing import Any

import pandas as pd

from benchmark.atomicio import atomic_write
from benchmark.cli import main as cli
from benchmark.metric_registry import get_metric
from benchmark.results import collect
from benchmark.run.paths import REFERENCE
from benchmark.tasks import load_tasks

EXTRA_METRICS = ("collisions", "red_light_violations")


#: The reference file's columns: one value per run and metric (the row label ``method`` is
#: the table's: a dynamics-transfer run has rows for the method and its ``(D)`` retraining).
COLUMNS = ["run_id", "task_id", "method", "rep", "metric", "value"]


def summarise(results: Path, registry, profile: str = "ci") -> pd.DataFrame:
    """Per finished run and compared metric, its value (:data:`COLUMNS`)."""
    rows, _ = collect(results, profile)
    keep = []
    for t in registry.tasks.values():
        names = list(t.metrics.primary) + [m for m in EXTRA_METRICS if m not in t.metrics.primary]
        keep += [(t.id, m) for m in names]
    if rows.empty:
        return pd.DataFrame(columns=COLUMNS)
    rows = rows[[(a, b) in set(keep) for a, b in zip(rows["task_id"], rows["metric"], strict=True)]]
    out = rows[COLUMNS].copy()
    out["rep"] = out["rep"].astype(int)
    return out.sort_values(["task_id", "method", "rep", "metric"]).reset_index(drop=True)


def parse_run_id(run_id: str) -> tuple[str, str, str, int]:
    """``(profile, task_id, method, rep)`` of ``"ci/tiny/trajectory-v0/BC/rep0"`` (a task id
    holds one ``/``; method names hold none, ``plugins.check_name``)."""
    parts = run_id.split("/")
    if len(parts) < 4 or not parts[-1].startswith("rep") or not parts[-1][3:].isdigit():
        raise ValueError(f"not a run id: {run_id!r}")
    return parts[0], "/".join(parts[1:-2]), parts[-2], int(parts[-1][3:])


def in_scope(run_id: str, tasks: list[str] | None, methods: list[str] | None,
             reps: int | None) -> bool:
    """Whether a sweep over these ``--tasks`` globs, ``--methods`` and ``--reps`` makes the
    run ``run_id`` (None: no filter). A store entry that is not a run id (a damaged folder,
    listed by ``collect`` under its path) is in scope, so that it is reported."""
    try:
        _, task_id, method, rep = parse_run_id(run_id)
    except ValueError:
        return True
    return ((tasks is None or any(fnmatch.fnmatchcase(task_id, g) for g in tasks))
            and (methods is None or method in methods)
            and (reps is None or rep < reps))


def compare(current: pd.DataFrame, reference: pd.DataFrame, *, rtol: float = 0.02,
            atol: float = 1e-6) -> tuple[list[str], list[str]]:
    """Return (regressions, other changes) as printable lines; both frames have
    :data:`COLUMNS` (restrict ``reference`` to the runs in scope first)."""
    ref = {(r.run_id, r.method, r.metric): r for r in reference.itertuples()}
    cur = {(r.run_id, r.method, r.metric): r for r in current.itertuples()}
    bad, notes = [], []
    for key in sorted(set(ref) | set(cur)):
        run_id, method, metric = key
        _, task_id, _, rep = parse_run_id(run_id)
        where = f"{task_id}/{method}/rep{rep}/{metric}"
        if key not in cur:
            notes.append(f"missing now: {where} (reference {ref[key].value:.6g})")
            continue
        if key not in ref:
            notes.append(f"new: {where} = {cur[key].value:.6g}")
            continue
        r, c = float(ref[key].value), float(cur[key].value)
        tol = rtol * abs(r) + atol
        if abs(c - r) <= tol or (pd.isna(r) and pd.isna(c)):
            continue
        if pd.isna(c):  # a metric that stopped being a number is never an improvement
            bad.append(f"{where}: NaN vs reference {r:.6g}")
            continue
        direction = get_metric(metric).direction
        worse = (c > r + tol) if direction == "min" else (c < r - tol) if direction == "max" else False
        line = f"{where}: {c:.6g} vs reference {r:.6g} (tolerance {tol:.3g}, {direction} is better)"
        (bad if worse else notes).append(line)
    return bad, notes


def read_reference(path: Path) -> pd.DataFrame:
    """The reference values; an error that says what to do for a file in another format."""
    ref = pd.read_csv(path)
    missing = [c for c in COLUMNS if c not in ref.columns]
    if missing:
        raise ValueError(
            f"{path}: columns {missing} are missing (it has {list(ref.columns)}): a reference "
            "of per-cell means from before per-run values; write a new one with "
            "`python -m benchmark.regression --update` on a machine you trust")
    return ref[COLUMNS]


def main(argv: list[str] | None = None) -> int:
    """Run the ci profile and compare (see the module docstring)."""
    ap = argparse.ArgumentParser(prog="python -m benchmark.regression", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", default="results", help="results folder (resumes; default results/)")
    ap.add_argument("--tasks", nargs="*", default=None, help="task globs (default: all)")
    ap.add_argument("--methods", nargs="*", default=None, help="methods (default: all listed)")
    ap.add_argument("--reps", type=int, default=None, metavar="N",
                    help="only the first N repetitions of each cell (default: the profile's "
                         "seeds); the reference's other runs are out of scope")
    ap.add_argument("--jobs", type=int, default=2, help="parallel runs (default 2)")
    ap.add_argument("--wall-time-scale", default=None, metavar="FACTOR",
                    help="multiply every run's wall_time cap (see `run --help`); CI uses 4 so "
                         "that a busy machine makes runs slower, not failed")
    ap.add_argument("--reference", default=str(REFERENCE), help="reference CSV")
    ap.add_argument("--rtol", type=float, default=0.02, help="relative tolerance (default 0.02)")
    ap.add_argument("--atol", type=float, default=1e-6, help="absolute tolerance (default 1e-6)")
    ap.add_argument("--update", action="store_true", help="write the current results as the reference")
    args = ap.parse_args(argv)

    t0 = time.time()
    run_args = ["run", "--profile", "ci", "--jobs", str(args.jobs), "--results", args.results]
    if args.tasks:
        run_args += ["--tasks", *args.tasks]
    if args.methods:
        run_args += ["--methods", *args.methods]
    if args.reps is not None:
        run_args += ["--reps", str(args.reps)]
    if args.wall_time_scale is not None:
        run_args += ["--wall-time-scale", str(args.wall_time_scale)]
    cli(run_args)
    registry = load_tasks()

    def scoped(frame: pd.DataFrame) -> pd.DataFrame:
        keep = [in_scope(r, args.tasks, args.methods, args.reps) for r in frame["run_id"]]
        return frame[keep] if len(frame) else frame

    _, runs = collect(Path(args.results), "ci")
    runs = scoped(runs)
    failed = runs[runs["status"] != "finished"]
    current = scoped(summarise(Path(args.results), registry))
    ref_path = Path(args.reference)
    if args.update:
        if len(failed):
            # A reference written from a partial run would hide the failed cells for good.
            for r in failed.itertuples():
                print(f"  failed: run {r.run_id} {r.status}: {r.error}", file=sys.stderr)
            print(f"error: {len(failed)} run(s) did not finish; the reference is not updated "
                  f"(fix or rerun them, then --update again)", file=sys.stderr)
            return 1
        # The runs out of this sweep's scope keep their reference values.
        kept = pd.DataFrame(columns=COLUMNS)
        if ref_path.is_file():
            try:
                old = read_reference(ref_path)
            except ValueError as err:  # another format: nothing of it can be kept
                print(f"note: {err}; it is replaced, and keeps no values", file=sys.stderr)
                old = pd.DataFrame(columns=COLUMNS)
            kept = old[[not in_scope(r, args.tasks, args.methods, args.reps)
                        for r in old["run_id"]]]
        new = pd.concat([kept, current], ignore_index=True) if len(kept) else current
        new = new.sort_values(["task_id", "method", "rep", "metric"]).reset_index(drop=True)
        ref_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(ref_path, new.to_csv(index=False, float_format="%.10g"))
        print(f"wrote {len(current)} reference values of {runs['run_id'].nunique()} runs "
              f"(and kept {len(kept)} of runs out of scope) to {ref_path}")
        costs = write_costs(Path(args.results), costs_path(ref_path),
                            lambda r: in_scope(r, args.tasks, args.methods, args.reps))
        print(f"wrote the cost of {costs} runs to {costs_path(ref_path)}")
        return 0
    if not ref_path.is_file():
        print(f"error: no reference at {ref_path}; create it with --update", file=sys.stderr)
        return 2
    try:
        reference = read_reference(ref_path)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    ref_scope = scoped(reference)
    bad, notes = compare(current, ref_scope, rtol=args.rtol, atol=args.atol)
    broken, slower = failed_runs(failed)
    bad += broken
    notes += [n for n in tight_caps(Path(args.results))
              if in_scope(n.split()[1], args.tasks, args.methods, args.reps)]
    for line in notes:
        print(f"  note: {line}")
    for line in slower:
        print(f"  SLOWER: {line}")
    for line in bad:
        print(f"  REGRESSION: {line}")
    print(f"regression check: {len(current)} values of {runs['run_id'].nunique()} runs compared "
          f"with {len(ref_scope)} reference values ({len(reference) - len(ref_scope)} more are "
          f"out of this sweep's scope), {len(bad)} regressions, {len(slower)} slower (timed "
          f"out), {len(notes)} other changes, in {time.time() - t0:.0f} s")
    return 1 if bad else 3 if slower else 0


def costs_path(reference: Path) -> Path:
    """The cost file that goes with a reference file (``ci.csv`` -> ``ci_costs.csv``)."""
    return reference.with_name(f"{reference.stem}_costs.csv")


def write_costs(results: Path, path: Path, scope: Any, profile: str = "ci") -> int:
    """Write the wall and CPU time of the ``profile`` runs stored under ``results`` that are
    in ``scope`` (a predicate on run ids) to the cost file ``path``, keeping its rows of runs
    out of scope; ``run --dry-run`` estimates from it (:mod:`benchmark.run.estimate`).
    Returns the number of runs written."""
    from benchmark.run.estimate import COST_COLUMNS, cost_rows

    mine = pd.DataFrame([r for r in cost_rows([results]) if r["profile"] == profile
                         and scope(r["run_id"])], columns=COST_COLUMNS)
    kept = pd.DataFrame(columns=COST_COLUMNS)
    if path.is_file():
        try:
            old = pd.read_csv(path)
        except (OSError, ValueError, pd.errors.ParserError):
            old = pd.DataFrame(columns=COST_COLUMNS)
        if set(COST_COLUMNS) <= set(old.columns):
            kept = old[[not scope(r) for r in old["run_id"]]][COST_COLUMNS]
    new = pd.concat([kept, mine], ignore_index=True) if len(kept) else mine
    new = new.sort_values("run_id").reset_index(drop=True)
    atomic_write(path, new.to_csv(index=False, float_format="%.4g"))
    return len(mine)


def failed_runs(failed: pd.DataFrame) -> tuple[list[str], list[str]]:
    """Printable lines for the runs that did not finish: (regressions, slower). A run that
    hit its wall-time cap is slower, not worse (module docstring); any other failure is a
    regression."""
    bad = [f"run {r.run_id} {r.status}: {r.error}" for r in failed.itertuples()
           if r.status != "timeout"]
    slower = [f"run {r.run_id} hit its wall-time cap: {r.error}; rerun with a larger "
              f"--wall-time-scale or on a quieter machine (its values are not compared)"
              for r in failed.itertuples() if r.status == "timeout"]
    return bad, slower


def tight_caps(results: Path, share: float = 0.5, profile: str = "ci") -> list[str]:
    """Finished runs of ``profile`` that took more than ``share`` of their wall-time cap."""
    from benchmark.run.store import iter_manifests

    out = []
    for _, man in iter_manifests(results, profile):
        cap, wall = man.get("wall_time_cap"), man.get("wall_time")
        if (man.get("status") == "finished" and isinstance(cap, (int, float)) and cap > 0
                and isinstance(wall, (int, float)) and wall > share * cap):
            out.append(f"slow: {man.get('run_id')} took {wall:.0f} s of its {cap:g} s cap "
                       f"({100 * wall / cap:.0f} %)")
    return sorted(out)


if __name__ == "__main__":
    sys.exit(main())
