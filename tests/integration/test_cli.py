"""Tests of the command line (``python -m benchmark ...``), run as real subprocesses.

Results go to ``tmp_path`` (``--results``/``--out``), never to the repository's ``results/``
or ``reports/``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from helpers import cli, file_bytes

from benchmark.cli import build_parser
from benchmark.results import METRIC_COLUMNS
from benchmark.tasks import DEFAULT_TASKS_PATH, load_tasks

PROFILE = "smoke"
PROFILES = ("smoke", "ci", "paper")
REFERENCE = ["Expert", "CFM-default"]


def _subcommands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sorted(sub.choices)


SUBCOMMANDS = _subcommands()


#: Tasks with stored runs: the tiny sanity task and one task of the paper's Table 1 (sanity
#: tasks have no paper table, so Table 1 needs a paper task to be rendered).
STORED_TASKS = ["tiny/trajectory-v0", "hz1/trajectory-v0"]


@pytest.fixture(scope="module")
def stored(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A results folder with the reference methods' smoke runs of STORED_TASKS."""
    results = tmp_path_factory.mktemp("cli") / "results"
    proc = cli("run", "--profile", PROFILE, "--tasks", *STORED_TASKS, "--methods",
               *REFERENCE, "--results", str(results), "--jobs", "2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "4 finished, 0 cached, 0 failed" in proc.stdout, proc.stdout
    return results


# ---------------------------------------------------------------------------------------------
# Help
# ---------------------------------------------------------------------------------------------


def test_subcommands_are_the_documented_ones() -> None:
    assert {"validate", "list", "run", "report", "collect"} <= set(SUBCOMMANDS)


@pytest.mark.parametrize("command", [None, *SUBCOMMANDS])
def test_help_exits_0_and_mentions_the_profiles(command: str | None) -> None:
    proc = cli(*([command] if command else []), "--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    out = proc.stdout
    assert out.startswith("usage: python -m benchmark")
    for profile in PROFILES:
        assert re.search(rf"\b{profile}\b", out), f"{command or 'main'} --help lacks {profile!r}"
    if command:
        assert f"python -m benchmark {command}" in out


def test_no_command_is_a_usage_error() -> None:
    proc = cli()
    assert proc.returncode == 2 and "usage:" in proc.stderr


# ---------------------------------------------------------------------------------------------
# validate
# ---------------------------------------------------------------------------------------------


def test_validate_repository_tasks() -> None:
    proc = cli("validate")
    assert proc.returncode == 0, proc.stderr
    assert "all valid" in proc.stdout and str(DEFAULT_TASKS_PATH) in proc.stdout


def _break(text: str, kind: str) -> tuple[str, int, str]:
    """A broken copy of tasks.yaml: (text, expected 1-based line, expected message part)."""
    lines = text.splitlines(keepends=True)
    start = lines.index("  tiny/krauss-sanity-v0:\n")
    if kind == "unknown-expert":
        i = lines.index("    expert: krauss-sanity\n", start)
        lines[i] = "    expert: krauss-sanityy\n"
        return "".join(lines), i + 1, "unknown expert 'krauss-sanityy'; did you mean 'krauss-sanity'?"
    if kind == "unknown-key":
        i = lines.index("    protocol: trajectory\n", start)
        lines[i] = "    protocl: trajectory\n"
        return "".join(lines), i + 1, "protocl"
    if kind == "bad-value":
        i = next(k for k in range(start, len(lines)) if "smoke: {horizon: 30" in lines[k])
        lines[i] = lines[i].replace("horizon: 30", "horizon: -30")
        return "".join(lines), i + 1, "horizon"
    if kind == "malformed-yaml":
        i = lines.index("    dataset: tiny\n", start)
        lines[i] = "    dataset: [tiny\n"
        return "".join(lines), -1, "malformed YAML"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["unknown-expert", "unknown-key", "bad-value", "malformed-yaml"])
def test_validate_broken_copy_names_file_and_line(tmp_path: Path, kind: str) -> None:
    text, line, needle = _break(DEFAULT_TASKS_PATH.read_text(), kind)
    (tmp_path / "tasks.yaml").write_text(text)
    proc = cli("--tasks-file", "tasks.yaml", "validate", cwd=tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    err = proc.stderr.strip()
    m = re.match(r"error: tasks\.yaml:(\d+)(?::\d+)?: ", err)
    assert m, err
    if line > 0:
        assert int(m.group(1)) == line, err
    assert needle in err, err


# ---------------------------------------------------------------------------------------------
# run --dry-run
# ---------------------------------------------------------------------------------------------


@pytest.mark.sumo
def test_dry_run_prints_grid_with_cached_and_todo(stored: Path) -> None:
    before = file_bytes(stored)
    proc = cli("run", "--profile", PROFILE, "--tasks", "tiny/trajectory-v0",
               "tiny/krauss-sanity-v0", "hz1/trajectory-v0", "hz1/reward-recovery-v0",
               "--methods", *REFERENCE, "--results", str(stored), "--dry-run")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.splitlines()
    states = {}
    for ln in out:
        m = re.match(r"(cached|todo|stale|retry)\s+(\S+)\s+seeds=\{", ln)
        if m:
            states[m.group(2)] = m.group(1)
    assert states == {
        "smoke/tiny/trajectory-v0/Expert/rep0": "cached",
        "smoke/tiny/trajectory-v0/CFM-default/rep0": "cached",
        "smoke/tiny/krauss-sanity-v0/Expert/rep0": "todo",
        "smoke/tiny/krauss-sanity-v0/CFM-default/rep0": "todo",
        "smoke/hz1/trajectory-v0/Expert/rep0": "cached",
        "smoke/hz1/trajectory-v0/CFM-default/rep0": "cached",
        # The Expert takes part in the reward protocols; the CFM rows do not (paper Sec. 5.3).
        "smoke/hz1/reward-recovery-v0/Expert/rep0": "todo",
    }, proc.stdout
    skips = [ln for ln in out if ln.startswith("skip ")]
    assert len(skips) == 1 and "hz1/reward-recovery-v0/CFM-default" in skips[0] \
        and "does not take part in reward-recovery" in skips[0], proc.stdout
    assert "7 runs (4 cached), 1 cells skipped" in proc.stdout
    assert file_bytes(stored) == before  # a dry run writes nothing
    assert not (stored / PROFILE / "tiny__krauss-sanity-v0").exists()


def test_reps_plans_the_first_repetitions_with_the_seeds_of_a_full_plan(tmp_path: Path) -> None:
    def grid(*extra: str) -> dict[str, str]:
        proc = cli("run", "--profile", "paper", "--tasks", "hz3/trajectory-v0", "--methods",
                   "Expert", "--results", str(tmp_path / "r"), "--dry-run", *extra)
        assert proc.returncode == 0, proc.stderr
        # Each line: state, run id, seeds, then the run's cost estimate.
        return dict(re.findall(r"^\w+\s+(\S+)\s+seeds=(\{[^}]*\})", proc.stdout, re.M))

    full, first = grid(), grid("--reps", "1")
    paper_seeds = load_tasks().get("hz3/trajectory-v0").profile("paper").seeds
    assert len(full) == paper_seeds and list(first) == ["paper/hz3/trajectory-v0/Expert/rep0"]
    assert first.items() <= full.items()  # same run ids, same seeds: resumable into the full grid
    assert grid("--reps", str(paper_seeds + 3)) == full  # more than the profile has: all of it
    bad = cli("run", "--tasks", "tiny/*", "--reps", "0", "--dry-run")
    assert bad.returncode == 2 and "--reps must be a whole number >= 1" in bad.stderr


def test_dry_run_of_an_unknown_method_is_an_error(tmp_path: Path) -> None:
    proc = cli("run", "--profile", PROFILE, "--tasks", "tiny/*", "--methods", "Expertt",
               "--results", str(tmp_path / "r"), "--dry-run")
    assert proc.returncode == 2
    assert "unknown method 'Expertt'" in proc.stderr and "'Expert'" in proc.stderr
    assert "Traceback" not in proc.stderr


# ---------------------------------------------------------------------------------------------
# report and collect
# ---------------------------------------------------------------------------------------------


@pytest.mark.sumo
def test_report_from_stored_results_only_and_byte_identical(stored: Path, tmp_path: Path) -> None:
    # Make SUMO unimportable: the report must not simulate anything.
    blocker = tmp_path / "no_sumo"
    blocker.mkdir()
    for mod in ("libsumo", "traci", "sumolib"):
        (blocker / f"{mod}.py").write_text(f"raise ImportError('{mod} is blocked by the test')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(blocker)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    probe = subprocess.run([sys.executable, "-c", "import libsumo"], env=env,
                           capture_output=True, text=True, timeout=60)
    assert probe.returncode != 0 and "blocked by the test" in probe.stderr
    results_before = file_bytes(stored)
    out = tmp_path / "report"
    first = cli("report", "--profile", PROFILE, "--results", str(stored), "--out", str(out),
                env=env)
    assert first.returncode == 0, first.stdout + first.stderr
    # The stored tasks are -v0 (direct control): their Table 1 is the direct-control group's.
    for name in ("index.html", "table1_trajectory_direct.tex"):
        assert (out / name).is_file(), first.stdout
        assert f"wrote {out / name}" in first.stdout
    html = (out / "index.html").read_text()
    tex = (out / "table1_trajectory_direct.tex").read_text()
    for method in REFERENCE:
        assert method in html and method in tex
    for task in STORED_TASKS:
        assert task in html
    assert "manifest.json" in html
    files1 = file_bytes(out)
    second = cli("report", "--profile", PROFILE, "--results", str(stored), "--out", str(out),
                 env=env)
    assert second.returncode == 0, second.stderr
    assert file_bytes(out) == files1  # byte-identical
    assert file_bytes(stored) == results_before  # reporting never touches the results
    # The same stored results copied elsewhere render the same tables.
    copy = tmp_path / "copy"
    shutil.copytree(stored, copy)
    out2 = tmp_path / "report2"
    third = cli("report", "--profile", PROFILE, "--results", str(copy), "--out", str(out2),
                env=env)
    assert third.returncode == 0, third.stderr
    assert (out2 / "table1_trajectory_direct.tex").read_bytes() == files1["table1_trajectory_direct.tex"]


@pytest.mark.sumo
def test_report_leaves_stale_runs_out_of_the_tables(stored: Path, tmp_path: Path) -> None:
    """A run the current code would not reproduce (its manifest's config hash differs from the
    one the runner plans today) is listed as stale, and its numbers join no mean unless asked."""
    copy = tmp_path / "results"
    shutil.copytree(stored, copy)
    manifests = sorted(copy.rglob("manifest.json"))
    victim = next(p for p in manifests if "/CFM-default/" in str(p))
    man = json.loads(victim.read_text())
    man["config_hash"] = "0" * len(man["config_hash"])  # as if made by older code
    victim.write_text(json.dumps(man))
    task_slug = victim.parent.parent.parent.name
    out, out_all = tmp_path / "rep", tmp_path / "rep_all"
    assert cli("report", "--profile", PROFILE, "--results", str(copy), "--out",
               str(out)).returncode == 0
    assert cli("report", "--profile", PROFILE, "--results", str(copy), "--out", str(out_all),
               "--include-stale").returncode == 0
    assert task_slug == "hz1__trajectory-v0"  # sorted first: a Table 1 column
    index, index_all = (out / "index.html").read_text(), (out_all / "index.html").read_text()
    assert "stale: made by other code or settings" in index
    assert "stale: made by other code" not in index_all
    page = (out / "tasks" / "hz1-trajectory-v0.html").read_text()
    assert 'badge stale' in page
    # Its number is in Table 1 only when asked for.
    row = [ln for ln in (out / "table1_trajectory_direct.tex").read_text().splitlines()
           if ln.startswith("CFM-default")]
    row_all = [ln for ln in (out_all / "table1_trajectory_direct.tex").read_text().splitlines()
               if ln.startswith("CFM-default")]
    assert row_all and row != row_all
    html, html_all = index, index_all
    # The untouched Expert run is reported either way.
    assert "Expert" in html and "Expert" in html_all


@pytest.mark.sumo
def test_collect_writes_metric_tables(stored: Path, tmp_path: Path) -> None:
    out = tmp_path / "collected"
    proc = cli("collect", "--profile", PROFILE, "--results", str(stored), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "4 runs (4 finished)" in proc.stdout
    parquet = pd.read_parquet(out / "metrics.parquet")
    csv = pd.read_csv(out / "metrics.csv")
    runs = pd.read_csv(out / "runs.csv")
    assert list(parquet.columns) == METRIC_COLUMNS == list(csv.columns)
    assert len(parquet) == len(csv) > 0
    stored_rows = pd.concat([pd.read_parquet(p) for p in sorted(stored.rglob("metrics.parquet"))])
    key = ["run_id", "metric"]
    pd.testing.assert_frame_equal(
        parquet.sort_values(key).reset_index(drop=True),
        stored_rows.sort_values(key).reset_index(drop=True), check_exact=True)
    pd.testing.assert_frame_equal(
        csv.sort_values(key).reset_index(drop=True)[["run_id", "metric", "value"]],
        parquet.sort_values(key).reset_index(drop=True)[["run_id", "metric", "value"]],
        check_exact=False, rtol=1e-12)
    assert sorted(parquet["method"].unique()) == sorted(REFERENCE)
    assert list(runs["status"]) == ["finished"] * 4
    assert set(runs["task_id"]) == set(STORED_TASKS)
    # An empty results folder collects to empty tables, not an error.
    empty = tmp_path / "empty_out"
    proc = cli("collect", "--results", str(tmp_path / "nothing"), "--out", str(empty))
    assert proc.returncode == 0, proc.stderr
    assert len(pd.read_parquet(empty / "metrics.parquet")) == 0


@pytest.mark.parametrize("bad", ["0", "-2", "abc"])
def test_wall_time_scale_must_be_a_positive_factor(bad: str, tmp_path: Path) -> None:
    proc = cli("run", "--tasks", "tiny/*", "--wall-time-scale", bad, "--dry-run",
               "--results", str(tmp_path / "r"))
    assert proc.returncode == 2
    assert "--wall-time-scale must be" in proc.stderr and "Traceback" not in proc.stderr
