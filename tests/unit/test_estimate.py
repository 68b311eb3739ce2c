"""The cost estimate of ``run --dry-run`` (benchmark.run.estimate): its bases and its scaling,
on constructed histories with a known answer."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from benchmark.run.estimate import Estimate, _Past, departures, estimate, history, summary, work
from benchmark.tasks import load_tasks

REG = load_tasks()


def _spec(task: str, method: str, profile: str = "paper") -> SimpleNamespace:
    return SimpleNamespace(task_id=task, method=method, profile=profile)


def _past(task: str, method: str, wall: float, profile: str = "paper") -> _Past:
    t = REG.get(task)
    return _Past(task, t.protocol, method, profile, wall, work(t, profile))


def test_departures_count_the_flow_within_the_horizon() -> None:
    # hz1: 1848 vehicles in the hour (datasets.py); none before t=0, all by 3600 s.
    assert departures("hz1", 3600.0) == 1848
    assert 0 < departures("hz1", 300.0) < 1848
    assert departures("toy", 100.0) == 0  # not a SUMO flow: no load, no scaled basis


def test_measured_beats_scaled_and_scaling_follows_steps_times_load() -> None:
    past = [_past("hz3/trajectory-v1", "BC", 100.0), _past("hz3/trajectory-v1", "BC", 140.0)]
    same = estimate(_spec("hz3/trajectory-v1", "BC"), REG.get("hz3/trajectory-v1"), past)
    assert same == Estimate(120.0, "measured (2 runs)")
    hz1 = REG.get("hz1/trajectory-v1")
    other = estimate(_spec("hz1/trajectory-v1", "BC"), hz1, past)
    ratio = work(hz1, "paper") / work(REG.get("hz3/trajectory-v1"), "paper")
    assert other.seconds == pytest.approx(120.0 * ratio)
    assert other.basis == "scaled (2 runs on hz3/trajectory-v1, this protocol and profile)"
    # ci from paper runs: fewer steps at the same load.
    ci = estimate(_spec("hz3/trajectory-v1", "BC", "ci"), REG.get("hz3/trajectory-v1"), past)
    assert ci.seconds is not None and ci.seconds < 120.0 and "any profile" in ci.basis
    assert estimate(_spec("hz3/trajectory-v1", "New"), REG.get("hz3/trajectory-v1"),
                    past) == Estimate(None, "no basis")


def test_a_generalization_run_is_priced_by_its_training_and_its_test_flows() -> None:
    # Trained on hz1 (sim_steps at hz1's load), evaluated on gd (the horizon at gd's load).
    task = REG.get("hz1/generalization-gd-v1")
    prof = task.profile("ci")
    h = float(prof.horizon)
    want = (prof.sim_steps * departures("hz1", h) / h
            + h / task.step_length * departures("gd", h) / h)
    assert work(task, "ci") == pytest.approx(want)
    # gd's flow is heavier than hz1's: the gd test costs more than an hz1 -> hz3 one.
    assert work(task, "ci") > work(REG.get("hz1/generalization-hz3-v1"), "ci")


def test_summary_packs_runs_onto_slots() -> None:
    ests = [Estimate(3600.0, "x"), Estimate(1800.0, "x"), Estimate(1800.0, "x"),
            Estimate(None, "no basis")]
    text = summary(ests, 2)
    assert "2.00 core-hours" in text and "about 60 min at 2 run(s) at once" in text
    assert "1 run(s) have no basis" in text


def test_history_reads_finished_and_timed_out_manifests(tmp_path: Path) -> None:
    def put(method: str, status: str, wall: float, **extra: float) -> None:
        folder = tmp_path / "paper" / "hz3__trajectory-v1" / method / "rep0"
        folder.mkdir(parents=True)
        (folder / "manifest.json").write_text(json.dumps({
            "run_id": f"paper/hz3/trajectory-v1/{method}/rep0", "config_hash": "h",
            "task_id": "hz3/trajectory-v1", "profile": "paper", "method": method,
            "status": status, "wall_time": wall, **extra}))

    put("BC", "finished", 100.0)  # a manifest from before cpu_time: its wall time
    put("MA-GAIL", "timeout", 900.0, cpu_time=300.0)  # a timeout costs its cap
    put("PS-AIRL", "failed", 5.0)  # a failure ends early: no basis for the cost
    # Measured beside other work: 250 s of wall time for 120 s of CPU; the CPU is the cost.
    put("DeepIRL", "finished", 250.0, cpu_time=120.0)
    got = {p.method: p.wall_time for p in history([tmp_path, tmp_path], REG)}
    assert got == {"BC": 100.0, "MA-GAIL": 900.0, "DeepIRL": 120.0}


def test_sweep_clock_counts_and_estimates_what_is_left() -> None:
    from benchmark.run.estimate import SweepClock

    now = [0.0]
    clock = SweepClock({"a": 600.0, "b": 600.0, "c": None, "d": 1200.0}, slots=2)
    clock._time = lambda: now[0]  # a fake clock: the test must not race the real one
    clock.t0 = 0.0
    assert clock.eta() == (600 + 600 + 1200) / 2
    clock.start("a")
    clock.start("b")
    now[0] = 300.0
    assert clock.eta() == (300 + 300 + 1200) / 2  # half of each running estimate spent
    clock.finish("a", ok=True)
    clock.finish("b", ok=False)
    # "c" has no basis: the ETA cannot count it, and says so.
    assert clock.line() == ("1 finished, 0 running, 1 failed, 2 left, 5 min elapsed, ETA ~10 min "
                            "(+1 without an estimate)")
    clock.finish("d", ok=True)
    assert clock.eta() is None  # only "c" is left, and it has no basis


def test_sweep_clock_follows_a_running_runs_own_progress() -> None:
    from benchmark.run.estimate import SweepClock

    now = [0.0]
    a, b = "paper/hz3/trajectory-v1/PS-AIRL/rep0", "paper/hz3/trajectory-v1/BC/rep1"
    clock = SweepClock({a: 600.0, b: None}, slots=1)
    clock._time = lambda: now[0]
    clock.t0 = 0.0
    clock.start(a)
    clock.start(b)
    clock.observe(b, "demonstrations", None)
    now[0] = 120.0
    assert clock.eta() == 600 - 120  # b has no basis and no fraction yet
    clock.observe(a, "fit", 0.01)  # under 2 %: too early to trust the pace
    assert clock.eta() == 600 - 120
    clock.observe(a, "fit", 0.5)  # half of fit in 120 s: 120 s more, whatever the estimate
    clock.observe(b, "fit", 0.25)  # a run with no basis gets one from its pace: 360 s more
    assert clock.eta() == 120 + 360
    assert clock.line() == ("0 finished, 2 running, 0 failed, 0 left, 2 min elapsed, "
                            "ETA ~8 min; PS-AIRL hz3/trajectory-v1 rep0: fit 50%; "
                            "BC hz3/trajectory-v1 rep1: fit 25%")
    clock.observe(a, "evaluate", None)  # past fit: back to the estimate (600 - 120)
    assert clock.eta() == 480 + 360
    clock.finish(a, ok=True)
    clock.observe(a, "fit", 0.9)  # a late note of a finished run is ignored
    assert a not in clock.notes and clock.eta() == 360


def test_a_cost_file_is_a_basis_and_a_stored_run_counts_once(tmp_path: Path) -> None:
    from benchmark.regression import REFERENCE, costs_path, write_costs
    from benchmark.run.paths import REFERENCE_COSTS

    assert costs_path(REFERENCE) == REFERENCE_COSTS  # what --update writes, dry-run reads
    def put(root: Path, method: str, rep: int, wall: float, cpu: float | None) -> None:
        folder = root / "ci" / "hz3__trajectory-v1" / method / f"rep{rep}"
        folder.mkdir(parents=True)
        man = {"run_id": f"ci/hz3/trajectory-v1/{method}/rep{rep}", "config_hash": "h",
               "task_id": "hz3/trajectory-v1", "profile": "ci", "method": method,
               "status": "finished", "wall_time": wall}
        if cpu is not None:
            man["cpu_time"] = cpu
        (folder / "manifest.json").write_text(json.dumps(man))

    made = tmp_path / "made"
    put(made, "BC", 0, 40.0, 20.0)
    put(made, "BC", 1, 44.0, None)
    put(made, "DeepIRL", 0, 30.0, 25.0)
    costs = tmp_path / "ci_costs.csv"
    # A first file of BC and DeepIRL; then an update of BC's runs only keeps DeepIRL's row.
    assert write_costs(made, costs, lambda r: True) == 3
    (made / "ci" / "hz3__trajectory-v1" / "BC" / "rep0" / "manifest.json").unlink()
    assert write_costs(made, costs, lambda r: "/BC/" in r) == 1
    got = sorted((p.method, p.wall_time) for p in history([], REG, cost_files=[costs]))
    assert got == [("BC", 44.0), ("DeepIRL", 25.0)]  # CPU time where recorded
    # The store holds DeepIRL's run too: it counts once; a missing file is no basis at all.
    past = history([made], REG, cost_files=[costs, tmp_path / "missing.csv"])
    assert sorted(p.method for p in past) == ["BC", "DeepIRL"]
    est = estimate(_spec("hz3/trajectory-v1", "DeepIRL", "ci"), REG.get("hz3/trajectory-v1"),
                   past)
    assert est.seconds == 25.0 and est.basis.startswith("measured")
