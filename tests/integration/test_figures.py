"""Tests of benchmark.figures: byte-identical SVG, the five figure kinds, and no SUMO.

The stored runs here are synthetic but have the runner's real layout (manifest.json,
trajectory.npz, diagnostics.jsonl, artifacts/calibration_curve.csv) and real demonstrations
(:class:`benchmark.demos.Demonstrations` saved to disk), so :func:`task_figures` reads them
exactly as it reads results of the harness.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from benchmark import figures as F
from benchmark.demos import Demonstrations
from benchmark.env.core import FAR, N_FEATURES, feature_index
from benchmark.metrics import rmse_over_time

HORIZON = 60.0
N_VEHICLES = 110
#: A two-lane observation layout for the learned-reward heatmaps.
TEST_LANES = 2
SPEED = feature_index("speed", TEST_LANES)
GAP = feature_index("gap", TEST_LANES)


class SimpleDemos:
    """Just what :func:`benchmark.protocols.reward_grid` reads: following states on lane 0."""

    def __init__(self) -> None:
        rng = np.random.default_rng(0)
        self.meta = {"lane_ids": ["a_0", "a_1"]}
        obs = np.zeros((50, TEST_LANES + N_FEATURES), dtype=np.float32)
        obs[:, 0] = 1.0
        obs[:, feature_index("signal", TEST_LANES)] = 1.0
        obs[:, SPEED] = rng.uniform(0, 11, 50)
        obs[:, GAP] = rng.uniform(2, 60, 50)
        obs[:, feature_index("leader_speed", TEST_LANES)] = 8.0
        self.obs = obs


def synthetic_trajectory(speed_factor: float = 1.0, seed: int = 0) -> dict[str, np.ndarray]:
    """110 vehicles inserted every 0.5 s, each driving ~10 s at a speed around 10 m/s."""
    rng = np.random.default_rng(seed)
    t_list, v_list, p_list, s_list = [], [], [], []
    for v in range(N_VEHICLES):
        t0 = 1 + v // 2
        steps = np.arange(t0, min(t0 + 10, int(HORIZON)) + 1, dtype=float)
        speed = speed_factor * (10.0 + 0.1 * (v % 7)) + rng.normal(0.0, 0.05, len(steps))
        speed = np.clip(speed, 0.0, None)
        t_list.append(steps)
        v_list.append(np.full(len(steps), v, dtype=np.int32))
        p_list.append(np.cumsum(speed) - speed[0])
        s_list.append(speed)
    t, veh = np.concatenate(t_list), np.concatenate(v_list)
    order = np.lexsort((veh, t))
    pos, spd = np.concatenate(p_list)[order], np.concatenate(s_list)[order]
    return {"t": t[order], "vehicle": veh[order], "position": pos, "speed": spd,
            "lane": np.zeros(len(order), dtype=np.int32)}


def save_demos(folder: Path) -> Path:
    tr = synthetic_trajectory()
    k = len(tr["t"])
    # One lane (the one-hot's single column), 500 m long, no leaders: the realism figures
    # read the lane length and the gap from the observation.
    obs = np.zeros((k, 1 + N_FEATURES), dtype=np.float32)
    obs[:, 0] = 1.0
    obs[:, feature_index("lane_length", 1)] = 500.0
    obs[:, feature_index("gap", 1)] = FAR
    demos = Demonstrations(
        t=tr["t"], vehicle=tr["vehicle"], lane=tr["lane"], position=tr["position"],
        speed=tr["speed"], obs=obs, action=tr["speed"].copy(),
        terminal=np.zeros(k, dtype=bool), truncated=np.zeros(k, dtype=bool),
        meta={"vehicle_ids": [f"flow_{i}" for i in range(N_VEHICLES)], "horizon": HORIZON,
              "step_length": 1.0, "obs_dim": 1 + N_FEATURES, "lane_ids": ["e_0"]},
    )
    return demos.save(folder)


def make_run(root: Path, method: str, rep: int, demos: Path, *, speed_factor: float,
             diagnostics: list[dict[str, Any]] | None = None,
             calibration: list[float] | None = None) -> Path:
    folder = root / method / f"rep{rep}"
    (folder / "artifacts").mkdir(parents=True)
    manifest = {"run_id": f"smoke/t/{method}/rep{rep}", "method": method, "rep": rep,
                "status": "finished", "resolved_profile": {"horizon": HORIZON},
                "task": {"step_length": 1.0}, "demonstrations": {"source": str(demos)},
                "signal_cycles": {}}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    np.savez_compressed(folder / "trajectory.npz",
                        **synthetic_trajectory(speed_factor, seed=rep + 1))
    (folder / "diagnostics.jsonl").write_text(
        "".join(json.dumps(r) + "\n" for r in diagnostics or []))
    if calibration is not None:
        best = np.minimum.accumulate(np.array(calibration))
        np.savetxt(folder / "artifacts" / "calibration_curve.csv",
                   np.c_[np.arange(1, len(best) + 1), best], delimiter=",",
                   header="trial,best_rmse_position", comments="")
    return folder


def learner_rows(n: int = 12) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = [{"phase": "bc", "epoch": e + 1, "nll": 2.0 / (e + 1)}
                                  for e in range(3)]
    rows += [{"phase": "adversarial", "iteration": i + 1, "env_steps": 100 * (i + 1),
              "mean_surrogate_reward": -1.0 + 0.05 * i, "disc_accuracy_expert": 0.9 - 0.02 * i,
              "entropy": 1.5 - 0.05 * i, "kl": 0.01, "wall_time": 1.0 * i,
              "line_search_success": True} for i in range(n)]
    return rows


@pytest.fixture(scope="module")
def stored(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[F.StoredRun]]:
    root = tmp_path_factory.mktemp("figs")
    demos = save_demos(root / "demos" / "synthetic")
    runs_root = root / "results"
    make_run(runs_root, "Expert", 0, demos, speed_factor=1.0)
    for rep in range(2):
        make_run(runs_root, "CFM-RS", rep, demos, speed_factor=0.9,
                 diagnostics=[{"trial": i + 1, "accel": 2.0, "rmse_position": 40.0 - i}
                              for i in range(5)],
                 calibration=[40.0, 38.0, 39.0, 35.0, 36.0])
    make_run(runs_root, "PS-AIRL", 0, demos, speed_factor=0.97, diagnostics=learner_rows())
    runs = [F.load_run(p.parent) for p in sorted(runs_root.glob("*/rep*/manifest.json"))]
    return root, runs


ORDER = ("PS-AIRL", "CFM-RS", "Expert")


@pytest.fixture(scope="module")
def rendered(stored: tuple[Path, list[F.StoredRun]]) -> tuple[Path, F.TaskFigures]:
    """The stored runs' figures, drawn once for the tests that only read them."""
    root, runs = stored
    made = F.task_figures("t", "trajectory", runs, root / "rendered", method_order=ORDER)
    F.ground_truth_figures(root / "rendered")
    return root / "rendered", made


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# --------------------------------------------------------------------------------------------
# Determinism
# --------------------------------------------------------------------------------------------


def test_task_figures_are_byte_identical_twice(stored: tuple[Path, list[F.StoredRun]],
                                               rendered: tuple[Path, F.TaskFigures],
                                               tmp_path: Path) -> None:
    _, runs = stored
    folder, made = rendered
    # Again, from the runs in another order, and with the ground-truth cache cleared.
    F._ground_truth_svgs.cache_clear()
    again = F.task_figures("t", "trajectory", list(reversed(runs)), tmp_path,
                           method_order=ORDER)
    F.ground_truth_figures(tmp_path)
    assert again == made
    assert _tree(tmp_path) == _tree(folder)


_SUBPROCESS = r"""
import json, sys
from pathlib import Path
from benchmark import figures as F
runs = [F.load_run(Path(p)) for p in json.loads(sys.argv[1])]
F.task_figures("t", "trajectory", runs, Path(sys.argv[2]), method_order=json.loads(sys.argv[3]))
F.ground_truth_figures(Path(sys.argv[2]))
print(json.dumps(sorted(m for m in sys.modules if "sumo" in m.lower() or "traci" in m.lower())))
"""


def test_figures_are_byte_identical_across_processes_and_need_no_sumo(
        stored: tuple[Path, list[F.StoredRun]], rendered: tuple[Path, F.TaskFigures],
        tmp_path: Path) -> None:
    # A fresh interpreter has other random ids, hash seeds and font caches in memory; the SVG
    # must not depend on any of them. The same run checks that nothing imports libsumo.
    _, runs = stored
    folder, _ = rendered
    done = subprocess.run(
        [sys.executable, "-c", _SUBPROCESS, json.dumps([str(r.folder) for r in runs]),
         str(tmp_path / "there"), json.dumps(ORDER)],
        capture_output=True, text=True, timeout=120, check=True,
    )
    # benchmark.sumo (our lazy wrapper) may be imported; the simulator itself must not be.
    assert [m for m in json.loads(done.stdout) if m != "benchmark.sumo"] == []
    assert _tree(folder) == _tree(tmp_path / "there")


def test_svg_has_no_date(rendered: tuple[Path, F.TaskFigures]) -> None:
    folder, _ = rendered
    for p in folder.glob("*.svg"):
        text = p.read_text()
        assert text.startswith("<?xml") and "<dc:date>" not in text, p.name
        assert "<svg" in text and "</svg>" in text


# --------------------------------------------------------------------------------------------
# The figures of one task
# --------------------------------------------------------------------------------------------


def by_key_caption(made: F.TaskFigures, key: str) -> str:
    return next(f.title + " " + f.caption for f in made.figures if f.key == key)


def test_task_figures_from_stored_runs(rendered: tuple[Path, F.TaskFigures]) -> None:
    folder, made = rendered
    assert [f.key for f in made.figures] == ["position_time", "rmse_time", "realism_ecdf",
                                             "realism_hist", "fundamental_diagram",
                                             "calibration", "training"]
    # The histograms draw the expert's sample and one outline per method.
    hist = (folder / "realism_hist.svg").read_text()
    assert "Histograms against the expert" in by_key_caption(made, "realism_hist") and \
        len(hist) > 1000
    assert made.notes == ()
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [f.path for f in made.figures] + ["reward_truth_vl0.svg", "reward_truth_vl11.svg",
                                          "reward_truth_red.svg", "reward_truth_vdes.svg"])
    by_key = {f.key: f for f in made.figures}
    # The paper's case-study vehicles are all present in this flow.
    assert "vehicles 20, 40, 60, 80, 100 (the paper's case-study vehicles)" in \
        by_key["position_time"].caption
    assert "PS-AIRL rep 0, CFM-RS rep 0, Expert rep 0" in by_key["position_time"].caption
    # CFM runs are calibrations: their trial rows are not training curves.
    assert by_key["training"].caption.endswith(
        "mean_surrogate_reward, disc_accuracy_expert, entropy, kl, nll. One line per run.")
    svg = (folder / "training.svg").read_text()
    assert "CFM-RS" not in by_key["training"].caption and len(svg) > 1000


def test_missing_demonstrations_are_a_note_not_an_error(
        stored: tuple[Path, list[F.StoredRun]], tmp_path: Path) -> None:
    _, runs = stored
    gone = [F.StoredRun(r.method, r.rep, r.folder,
                        {**r.manifest, "demonstrations": {"source": "/nowhere/demo-x"}})
            for r in runs]
    made = F.task_figures("t", "trajectory", gone, tmp_path, method_order=ORDER)
    assert [f.key for f in made.figures] == ["calibration", "training"]
    assert len(made.notes) == 1 and "(demo-x) are not in the demonstration cache" in \
        made.notes[0] and "python -m benchmark demos t" in made.notes[0]


def test_runs_without_a_signal_plan_get_the_other_realism_panels_and_a_note(
        stored: tuple[Path, list[F.StoredRun]], tmp_path: Path) -> None:
    """Runs stored before the manifest recorded ``signal_cycles`` still get the realism
    figures; only queues and throughput need the plan, and the note says so."""
    _, runs = stored
    old = [F.StoredRun(r.method, r.rep, r.folder,
                       {k: v for k, v in r.manifest.items() if k != "signal_cycles"})
           for r in runs]
    made = F.task_figures("t", "trajectory", old, tmp_path, method_order=ORDER)
    assert "realism_ecdf" in [f.key for f in made.figures]
    assert made.notes == ("Queue and throughput distributions omitted: these runs predate "
                          "the signal plan in the manifest (rerun them to draw them).",)


def test_reward_recovery_tasks_get_the_ground_truth(tmp_path: Path) -> None:
    made = F.task_figures("r", "reward-recovery", [], tmp_path)
    assert [f.path for f in made.figures] == ["reward_truth_vl0.svg", "reward_truth_vl11.svg",
                                              "reward_truth_red.svg", "reward_truth_vdes.svg"]
    assert "behind a leader at v_l = 0 m/s (stopped)" in made.figures[0].caption
    assert "red stop line" in made.figures[2].caption and "no minimum-gap term" in \
        made.figures[2].caption
    assert "(g - 3 m) / 2 s whatever the leader's speed" in made.figures[3].caption
    # No runs, no other figure; other protocols get none at all.
    assert F.task_figures("x", "trajectory", [], tmp_path / "x").figures == ()


def test_desired_speed_figure_draws_the_reward_module() -> None:
    """The v_des plot the issue asks for draws benchmark.reward's own functions, not a copy."""
    from benchmark.reward import desired, reward_from, safe_gap

    fig = F.desired_speed_figure()
    left, right = fig.axes
    g = F.DEFAULT_GAPS
    zero = np.zeros_like(g)
    curves = {line.get_label(): line for line in left.get_lines()}
    leader = curves["leader: (g - 3 m) / 2 s"]
    for v_l in (0.0, 5.5, 11.0):  # one curve for any leader speed (Newell's form)
        np.testing.assert_allclose(leader.get_ydata(), desired(zero, np.full_like(g, v_l), g)[0])
    np.testing.assert_allclose(curves["red stop line: g / 2 s"].get_ydata(),
                               np.clip(g / 2.0, 0.0, 11.0))
    dots = curves["v_des = v_l at g_safe(v_l)"]
    np.testing.assert_allclose(dots.get_xdata(), safe_gap(np.array([0.0, 5.5, 11.0])))
    np.testing.assert_allclose(dots.get_ydata(), [0.0, 5.5, 11.0])
    for line, v in zip(right.get_lines(), (0.0, 5.5, 11.0), strict=True):
        assert line.get_label() == f"own speed {v:g} m/s"
        np.testing.assert_allclose(line.get_ydata(), reward_from(np.full_like(g, v), zero, g))
    # Standing in a queue at the standstill gap costs nothing; far from it at 0 m/s costs 1.
    standing = right.get_lines()[0].get_ydata()
    assert standing[np.searchsorted(g, 3.0)] == pytest.approx(0.0)
    assert standing[-1] == pytest.approx(-1.0)


def test_reward_recovery_tasks_draw_each_learned_reward_beside_the_truth(tmp_path: Path) -> None:
    from benchmark.protocols.reward_recovery import reward_grid

    demos = SimpleDemos()
    runs = []
    for method, rep, fn, rho in [("PS-AIRL", 1, lambda o: 3.0 * o[:, SPEED] - o[:, GAP], 0.4),
                                 ("PS-AIRL", 0, lambda o: -o[:, GAP], 0.25),
                                 ("DeepIRL", 0, lambda o: np.zeros(len(o)), float("nan")),
                                 ("BC", 0, None, None)]:
        folder = tmp_path / "runs" / method / f"rep{rep}"
        (folder / "artifacts").mkdir(parents=True)
        metrics = {"mean_reward": -0.2} | ({} if rho is None else {"reward_rank_correlation": rho})
        (folder / "manifest.json").write_text(json.dumps(
            {"method": method, "rep": rep, "status": "finished", "metrics": metrics}))
        if fn is not None:
            np.savez_compressed(folder / "artifacts" / "reward_grid.npz", **reward_grid(fn, demos))
        runs.append(F.load_run(folder))
    made = F.task_figures("r", "reward-recovery", runs, tmp_path / "out",
                          method_order=("PS-AIRL", "DeepIRL", "BC"))
    learned = [f for f in made.figures if f.key.startswith("reward_learned_")]
    # One figure per reward-learning method (BC stores no grid), from its first rep.
    assert [f.path for f in learned] == ["reward_learned_ps_airl.svg", "reward_learned_deepirl.svg"]
    assert all((tmp_path / "out" / f.path).is_file() for f in learned)
    cap = learned[0].caption
    assert "(right; rep 0)" in cap and "0.25 (rep 0), 0.40 (rep 1)" in cap
    assert "own colour scale" in cap
    assert "not recorded" in learned[1].caption  # a constant learned reward has no rank order
    # Same data, same bytes.
    again = F.task_figures("r", "reward-recovery", runs, tmp_path / "again",
                           method_order=("PS-AIRL", "DeepIRL", "BC"))
    assert [(tmp_path / "again" / f.path).read_bytes() for f in again.figures] == \
        [(tmp_path / "out" / f.path).read_bytes() for f in made.figures]
    # A grid without a learned reward, or a broken one, is skipped with a note, not a crash.
    with pytest.raises(ValueError, match="no 'learned'"):
        F.learned_reward_figure({k: v for k, v in np.load(
            runs[0].folder / "artifacts" / "reward_grid.npz").items() if k != "learned"}, "t")
    (runs[2].folder / "artifacts" / "reward_grid.npz").write_bytes(b"not a zip")
    made = F.task_figures("r", "reward-recovery", runs, tmp_path / "broken")
    assert any("DeepIRL: learned-reward heatmap not drawn" in n for n in made.notes)


# --------------------------------------------------------------------------------------------
# The pieces
# --------------------------------------------------------------------------------------------


def test_select_vehicles() -> None:
    full = synthetic_trajectory()
    assert F.select_vehicles(full) == ([20, 40, 60, 80, 100], True)
    few = {k: v[full["vehicle"] < 13] for k, v in full.items()}
    assert F.select_vehicles(few) == ([0, 3, 6, 9, 12], False)
    some = {k: v[full["vehicle"] < 50] for k, v in full.items()}
    assert F.select_vehicles(some) == ([20, 40], True)
    none = {k: v[:0] for k, v in full.items()}
    assert F.select_vehicles(none) == ([], False)


def test_training_keys() -> None:
    assert F.training_keys([learner_rows()]) == [
        "mean_surrogate_reward", "disc_accuracy_expert", "entropy", "kl", "nll"]
    # Without any preferred key: every numeric key that is not bookkeeping, sorted.
    rows = [{"iteration": 1, "headway": 1.5, "b_loss": 0.2, "wall_time": 3.0, "flag": True,
             "name": "x", "bad": float("nan")}]
    assert F.training_keys([rows]) == ["b_loss", "headway"]
    assert F.training_keys([[]]) == []


def test_read_calibration_curve(stored: tuple[Path, list[F.StoredRun]]) -> None:
    _, runs = stored
    cfm = next(r for r in runs if r.method == "CFM-RS")
    trials, best, objective = F.read_calibration_curve(
        cfm.folder / "artifacts" / "calibration_curve.csv")
    assert objective == "rmse_position"
    assert trials.tolist() == [1, 2, 3, 4, 5] and best.tolist() == [40, 38, 38, 35, 35]


def test_ground_truth_reward_values() -> None:
    stopped, free = F.ground_truth_reward(0.0), F.ground_truth_reward(11.0)
    v = np.array([[11.0, 0.0, 0.0, 11.0]])
    g = np.array([[60.0, 0.0, 25.0, 25.0]])
    # Far from a stopped obstacle at full speed: no penalty. Touching it standing still: the
    # gap penalty of the standstill gap, (0 - 3)^2 / g_min^2. Standing g_min behind it:
    # v_des = (25 - 3) / 2 > v_max, the full speed penalty; driving at v_max there: the safe
    # gap at v_max is g_min, no penalty.
    np.testing.assert_allclose(stopped(v, g), [[0.0, -(3.0 / 25.0) ** 2, -1.0, 0.0]])
    # Behind a leader at the speed limit, at g_min the desired speed is the limit.
    np.testing.assert_allclose(free(v, g)[0, 3], 0.0)


def test_reward_heatmap_checks_the_function(tmp_path: Path) -> None:
    fig = F.reward_heatmap(lambda s, g: s - g, F.DEFAULT_SPEEDS, F.DEFAULT_GAPS, "t")
    F.save_svg(fig, tmp_path / "ok.svg")
    assert (tmp_path / "ok.svg").stat().st_size > 0
    with pytest.raises(ValueError, match="shape"):
        F.reward_heatmap(lambda s, g: s[0], F.DEFAULT_SPEEDS, F.DEFAULT_GAPS, "t")
    with pytest.raises(ValueError, match="NaN"):
        F.reward_heatmap(lambda s, g: np.full_like(s, np.nan), F.DEFAULT_SPEEDS, F.DEFAULT_GAPS,
                         "t")


def test_rmse_figure_matches_the_metric(stored: tuple[Path, list[F.StoredRun]]) -> None:
    # The figure draws benchmark.metrics.rmse_over_time; its lines are those arrays.
    expert = synthetic_trajectory()
    sim = synthetic_trajectory(0.9, seed=1)
    curve = rmse_over_time(expert, sim, horizon=HORIZON, step_length=1.0,
                           n_vehicles=N_VEHICLES)
    fig = F.rmse_time_figure({"CFM-RS": [curve]}, "t")
    line = fig.axes[0].get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), curve["rmse_position"])
    np.testing.assert_allclose(line.get_xdata(), curve["t"])


def test_method_colors_are_stable() -> None:
    # A plugin declares its colour (Method.color; PS-AIRL blue as in the paper's figure) and
    # the report draws with the declared colours; a method without one gets a stable colour.
    from benchmark.plugins import discover

    colors = {name: info.meta()["color"] for name, info in discover().items()}
    assert colors["PS-AIRL"] == "#1f77b4"
    with F.plugin_colors(colors):
        assert F.method_color("PS-AIRL") == "#1f77b4"
        assert F.method_color("MA-GAIL") == colors["MA-GAIL"] != "#1f77b4"
    assert F.method_color("Some-New-Method") == F.method_color("Some-New-Method")
    assert F.EXPERT_COLOR == "#d62728"


def test_reward_tasks_state_the_experts_quality_check(tmp_path: Path) -> None:
    """A reward-optimal expert that does not beat SUMO's IDM is flagged on the task page."""
    def run(rep: int, better: bool) -> F.StoredRun:
        info = {"seed": 7, "episodes": 20, "mean_reward": -0.146, "sumo_idm_mean_reward": -0.127,
                "better_than_sumo": better, "red_light_violations": 27.0, "collisions": 0.0}
        return F.StoredRun("Expert", rep, tmp_path, {"expert": info})

    notes = F.expert_quality_notes([run(0, False), run(1, False)])
    assert len(notes) == 1  # one expert (same seed), however many runs learned from it
    assert "-0.146 vs -0.127" in notes[0] and "NOT better" in notes[0]
    assert "27 red-light violations" in notes[0]
    assert "better than SUMO's IDM;" in F.expert_quality_notes([run(0, True)])[0]
    with_prior = run(0, True)
    with_prior.manifest["expert"]["greedy_mean_reward"] = -0.012
    assert "-0.012 for its greedy prior alone" in F.expert_quality_notes([with_prior])[0]
    made = F.task_figures("r", "dynamics-transfer", [run(0, False)], tmp_path / "r")
    assert any("NOT better" in n for n in made.notes)
    assert F.expert_quality_notes([F.StoredRun("BC", 0, tmp_path, {})]) == []
