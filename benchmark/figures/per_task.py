"""The figures of one task: which ones its stored runs allow, drawn and written as SVG.

:func:`task_figures` loads one task's runs (:class:`StoredRun`, never a live simulation) and
writes every figure that its data allows, from the kinds in :mod:`benchmark.figures.plots`;
it is what ``python -m benchmark report`` uses.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from benchmark import realism
from benchmark.atomicio import atomic_write
from benchmark.demos import DemonstrationError, Demonstrations
from benchmark.env.core import N_FEATURES, feature_index
from benchmark.figures.plots import (
    CASE_STUDY_VEHICLES,
    DEFAULT_GAPS,
    DEFAULT_OBSTACLE_SPEEDS,
    DEFAULT_SPEEDS,
    _curve,
    calibration_figure,
    desired_speed_figure,
    fundamental_diagram_figure,
    ground_truth_reward,
    learned_reward_figure,
    plugin_colors,
    position_time_figure,
    read_calibration_curve,
    read_diagnostics,
    realism_ecdf_figure,
    realism_hist_figure,
    reward_heatmap,
    rmse_time_figure,
    save_svg,
    select_vehicles,
    training_figure,
    training_keys,
)
from benchmark.metrics import rmse_over_time
from benchmark.protocols import protocols
from benchmark.report.render import FigureRef, TaskFigures
from benchmark.run.paths import REPO_ROOT

# --------------------------------------------------------------------------------------------
# One task's figures from stored runs
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StoredRun:
    """A finished run as the figures see it.

    Attributes:
        method: Method name.
        rep: Repetition.
        folder: The run folder (``results/<profile>/<task>/<method>/repK``).
        manifest: Its ``manifest.json``.
    """

    method: str
    rep: int
    folder: Path
    manifest: Mapping[str, Any] = field(default_factory=dict)


def load_run(folder: Path) -> StoredRun:
    """A run folder with its manifest."""
    folder = Path(folder)
    man = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    return StoredRun(str(man.get("method", "")), int(man.get("rep", 0)), folder, man)


def _load_trajectory(path: Path) -> dict[str, np.ndarray] | None:
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError):
        return None


def _demo_folder(manifest: Mapping[str, Any]) -> Path | None:
    """The run's demonstration folder: the recorded path, else the same name in this
    checkout's cache (results copied from another machine keep their absolute path)."""
    src = str((manifest.get("demonstrations") or {}).get("source") or "")
    if not src:
        return None
    for cand in (Path(src), REPO_ROOT / ".cache" / "demos" / Path(src).name):
        if (cand / "manifest.json").is_file():
            return cand
    return None


def _group(runs: Sequence[StoredRun], order: Sequence[str]) -> dict[str, list[StoredRun]]:
    """Runs by method in legend order (``order`` first, then by name), each in rep order."""
    rank = {m: i for i, m in enumerate(order)}
    out: dict[str, list[StoredRun]] = {}
    for r in sorted(runs, key=lambda r: (rank.get(r.method, len(rank)), r.method, r.rep)):
        out.setdefault(r.method, []).append(r)
    return out


def _trajectory_figures(task_id: str, by_method: Mapping[str, list[StoredRun]], folder: Path,
                        figs: list[FigureRef], notes: list[str]) -> None:
    """(a) and (b): need the demonstrations and each run's trajectory.npz."""
    trajs: dict[str, list[tuple[StoredRun, dict[str, np.ndarray]]]] = {}
    for name, runs in by_method.items():
        for r in runs:
            tr = _load_trajectory(r.folder / "trajectory.npz")
            if tr is not None:
                trajs.setdefault(name, []).append((r, tr))
    if not trajs:
        return
    first = next(iter(trajs.values()))[0][0]
    demo_dir = _demo_folder(first.manifest)
    src_name = Path(str((first.manifest.get("demonstrations") or {}).get("source") or "?")).name
    if demo_dir is None:
        notes.append(f"Position and RMSE-over-time figures omitted: the expert demonstrations "
                     f"({src_name}) are not in the demonstration cache; record them with "
                     f"`python -m benchmark demos {task_id}`.")
        return
    try:
        demos = Demonstrations.load(demo_dir)
    except DemonstrationError as exc:
        notes.append(f"Position and RMSE-over-time figures omitted: {exc}")
        return
    expert = demos.trajectory()
    horizon = float((first.manifest.get("resolved_profile") or {}).get("horizon")
                    or demos.meta.get("horizon") or 0.0)
    step = float((first.manifest.get("task") or {}).get("step_length")
                 or demos.meta.get("step_length") or 1.0)
    n_veh = len(demos.meta.get("vehicle_ids", [])) or int(np.max(expert["vehicle"], initial=-1)) + 1

    vehicles, preferred = select_vehicles(expert)
    if vehicles:
        shown = {name: runs[0][1] for name, runs in trajs.items()}
        reps = ", ".join(f"{name} rep {runs[0][0].rep}" for name, runs in trajs.items())
        figs.append(_save(
            position_time_figure(expert, shown, vehicles, f"{task_id}: position vs time"),
            folder, "position_time.svg", "position_time", "Position vs time",
            ("Route position over time of vehicles " + ", ".join(map(str, vehicles))
             + (" (the paper's case-study vehicles)" if preferred else
                f" (none of the paper's case-study vehicles "
                f"{', '.join(map(str, CASE_STUDY_VEHICLES))} is in this horizon; these are "
                f"evenly spaced over the vehicles present)")
             + f": the expert demonstrations (red) and one evaluation run per method ({reps})."),
        ))
    if horizon > 0:
        curves = {name: [rmse_over_time(expert, tr, horizon=horizon, step_length=step,
                                        n_vehicles=n_veh) for _, tr in runs]
                  for name, runs in trajs.items()}
        figs.append(_save(
            rmse_time_figure(curves, f"{task_id}: RMSE over simulation time"),
            folder, "rmse_time.svg", "rmse_time", "RMSE over simulation time",
            "Per-step RMSE of route position and speed against the expert demonstrations "
            "(benchmark.metrics.rmse_over_time; vehicles present in only one run count). "
            "Line: mean over a method's finished runs (n in the legend); band: their range.",
        ))
    if horizon > 0:
        _realism_figures(task_id, demos, expert, trajs, horizon, step, folder, figs, notes)


def _realism_figures(task_id: str, demos: Demonstrations, expert: dict[str, np.ndarray],
                     trajs: Mapping[str, list[tuple[StoredRun, dict[str, np.ndarray]]]],
                     horizon: float, step: float, folder: Path, figs: list[FigureRef],
                     notes: list[str]) -> None:
    """(f): each method's realism distributions beside the expert's, and the fundamental
    diagram; one run per method (its first), as the position figure."""
    lane_ids = list(demos.meta.get("lane_ids", []))
    first = {name: runs[0] for name, runs in trajs.items()}
    # The signal plan the evaluation recorded (any run of the task: it is the scenario's).
    recorded = [r.manifest.get("signal_cycles") for r, _ in first.values()]
    plan = next((c for c in recorded if isinstance(c, dict)), None)
    index = {lane: k for k, lane in enumerate(lane_ids)}
    cycles = {index[lane]: float(c) for lane, c in (plan or {}).items() if lane in index}
    approach, cyc = realism.approach_of_lanes(lane_ids, cycles)

    def feats(tr: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return realism.features(tr, horizon=horizon, step_length=step, approach=approach,
                                cycles=cyc)

    ex = feats(expert)
    runs = {name: feats(tr) for name, (_, tr) in first.items()}
    if plan is None:
        notes.append("Queue and throughput distributions omitted: these runs predate the "
                     "signal plan in the manifest (rerun them to draw them).")
        for f in (ex, *runs.values()):
            f["queue"] = f["throughput"] = np.zeros(0)
    panels = [(f.name, f"{f.label} ({f.unit})" if f.unit else f.label) for f in realism.FEATURES]
    reps = ", ".join(f"{name} rep {r.rep}" for name, (r, _) in first.items())
    figs.append(_save(
        realism_ecdf_figure(ex, runs, panels, f"{task_id}: distributions against the expert"),
        folder, "realism_ecdf.svg", "realism_ecdf", "Distributions against the expert",
        "Empirical CDF of each realism feature (benchmark.realism; the README says what one "
        "sample is): the expert demonstrations (red) and one evaluation run per method "
        f"({reps}). The Expert row's curve (dotted) is the expert under another seed: the "
        "noise floor. A curve to the right means larger values.",
    ))
    figs.append(_save(
        realism_hist_figure(ex, runs, panels, f"{task_id}: histograms against the expert"),
        folder, "realism_hist.svg", "realism_hist", "Histograms against the expert",
        "Density histogram of each realism feature over the same bins (benchmark.realism): "
        "the expert demonstrations (filled) and one evaluation run per method as an outline "
        f"({reps}); the ECDFs above show shifts and tails, these the modes (stops, creeping, "
        "cruising).",
    ))
    n_lanes = len(lane_ids)
    if demos.obs.shape[1] != n_lanes + N_FEATURES:
        notes.append("Fundamental diagram omitted: the demonstrations' observations do not "
                     f"have the layout of {n_lanes} lanes + {N_FEATURES} features (no lane "
                     "lengths).")
        return
    lengths = realism.lane_lengths(demos.obs, np.asarray(demos.lane, dtype=np.int64), n_lanes,
                                   feature_index("lane_length", demos.obs.shape[1] - N_FEATURES))

    def fd(tr: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        return realism.fundamental_diagram(tr, lengths=lengths, horizon=horizon,
                                           step_length=step)

    window = min(realism.FD_WINDOW, horizon)
    figs.append(_save(
        fundamental_diagram_figure(fd(expert), {name: fd(tr) for name, (_, tr) in first.items()},
                                   f"{task_id}: flow against density"),
        folder, "fundamental_diagram.svg", "fundamental_diagram",
        "Fundamental diagram (flow against density)",
        f"One point per lane and {window:g} s window, by Edie's definitions (time spent and "
        "distance driven on the lane over its length and the window; "
        "benchmark.realism.fundamental_diagram): each method's evaluation run (colour) over the "
        f"expert demonstrations (red), on this task's network ({reps}).",
    ))


def _calibration_figures(task_id: str, by_method: Mapping[str, list[StoredRun]], folder: Path,
                         figs: list[FigureRef], notes: list[str]) -> set[str]:
    """(c): calibration curves; returns the methods that have them."""
    curves: dict[str, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    objectives: set[str] = set()
    for name, runs in by_method.items():
        for r in runs:
            p = r.folder / "artifacts" / "calibration_curve.csv"
            if not p.is_file():
                continue
            try:
                trials, best, objective = read_calibration_curve(p)
            except (ValueError, IndexError) as exc:
                notes.append(f"Calibration curve of {name} rep {r.rep} unreadable: {exc}")
                continue
            curves.setdefault(name, []).append((r.rep, trials, best))
            objectives.add(objective)
    if curves:
        ylabel = "best " + (objectives.pop() if len(objectives) == 1 else "objective")
        figs.append(_save(
            calibration_figure(curves, ylabel, f"{task_id}: calibration"),
            folder, "calibration.svg", "calibration", "Calibration curves",
            "Best calibration objective found so far vs trial "
            "(artifacts/calibration_curve.csv), one line per run.",
        ))
    return set(curves)


def _training_figures(task_id: str, by_method: Mapping[str, list[StoredRun]], folder: Path,
                      figs: list[FigureRef], skip: set[str]) -> None:
    """(d): training diagnostics of every run that is not a calibration."""
    runs: dict[str, list[tuple[int, list[dict[str, Any]]]]] = {}
    for name, method_runs in by_method.items():
        if name in skip:
            continue
        for r in method_runs:
            rows = read_diagnostics(r.folder / "diagnostics.jsonl")
            if rows:
                runs.setdefault(name, []).append((r.rep, rows))
    keys = training_keys([rows for rs in runs.values() for _, rows in rs])
    if not keys:
        return
    runs = {name: rs for name, rs in runs.items()
            if any(_curve(rows, k)[0].size for _, rows in rs for k in keys)}
    figs.append(_save(
        training_figure(runs, keys, f"{task_id}: training diagnostics"),
        folder, "training.svg", "training", "Training curves",
        "Diagnostics the methods logged during training (diagnostics.jsonl) vs iteration: "
        + ", ".join(keys) + ". One line per run.",
    ))


def _learned_reward_figures(task_id: str, by_method: Mapping[str, list[StoredRun]],
                            folder: Path, figs: list[FigureRef], notes: list[str]) -> None:
    """(e'): each reward-learning method's learned reward beside the truth (its first rep
    that stored ``artifacts/reward_grid.npz``), captioned with the rank correlations."""
    for method, runs in by_method.items():
        with_grid = [r for r in runs if (r.folder / "artifacts" / "reward_grid.npz").is_file()]
        if not with_grid:
            continue
        r = with_grid[0]
        try:
            with np.load(r.folder / "artifacts" / "reward_grid.npz") as z:
                grid = {k: z[k] for k in z.files}
            if "learned" not in grid:
                continue
            fig = learned_reward_figure(grid, f"{task_id}: {method} (rep {r.rep})")
        except (OSError, ValueError) as exc:
            notes.append(f"{method}: learned-reward heatmap not drawn ({exc})")
            continue
        rhos = [((x.manifest.get("metrics") or {}).get("reward_rank_correlation"), x.rep)
                for x in runs]
        rho_txt = ", ".join(f"{rho:.2f} (rep {rep})" for rho, rep in rhos
                            if isinstance(rho, (int, float)) and np.isfinite(rho))
        slug = "".join(c if c.isalnum() else "_" for c in method.lower()).strip("_")
        caption = (f"{method}'s learned reward (right; rep {r.rep}) beside the hand-crafted "
                   "reward (left) on the same states: the median following state of the "
                   "expert's demonstrations (green signal, leader at "
                   f"{float(grid.get('leader_speed', np.nan)):.1f} m/s) with speed and gap "
                   "varied. A learned reward is identified only up to scale and shift (AIRL's "
                   "r(s) also up to shaping), so each panel has its own colour scale: compare "
                   "shapes, not values. Spearman rank correlation of learned and true reward "
                   "over the states the expert visits: " + (rho_txt or "not recorded") + ".")
        figs.append(_save(fig, folder, f"reward_learned_{slug}.svg", f"reward_learned_{slug}",
                          f"Learned reward: {method}", caption))


@functools.cache
def _ground_truth_svgs() -> tuple[tuple[str, str, str, str, bytes], ...]:
    """``(name, key, title, caption, svg bytes)`` of each ground-truth heatmap.

    The heatmaps depend on the reward's constants only, so every reward-recovery page gets
    the same bytes; drawing them once per process keeps a report with many such tasks fast.
    """
    import tempfile

    # Leaders at each default speed, then a red stop line.
    panels = [(v, False) for v in DEFAULT_OBSTACLE_SPEEDS] + [(0.0, True)]
    zs = [ground_truth_reward(v, red)(*np.meshgrid(DEFAULT_SPEEDS, DEFAULT_GAPS, indexing="ij"))
          for v, red in panels]
    # One colour scale for all panels, so they can be compared by eye.
    vmin, vmax = float(min(z.min() for z in zs)), float(max(z.max() for z in zs))
    out = []
    with tempfile.TemporaryDirectory(prefix="learnsim-fig-") as tmp:
        for v_l, red in panels:
            tag = "red" if red else "vl" + format(v_l, "g").replace(".", "p")
            name = f"reward_truth_{tag}.svg"
            what = "red light" if red else f"obstacle speed {v_l:g} m/s"
            fig = reward_heatmap(ground_truth_reward(v_l, red), DEFAULT_SPEEDS, DEFAULT_GAPS,
                                 f"Ground-truth reward, {what}", vmin=vmin, vmax=vmax)
            data = save_svg(fig, Path(tmp) / name).read_bytes()
            if red:
                detail = ("behind a red stop line (gap = distance to the line minus 2 m; "
                          "v_des = gap / 2 s and no minimum-gap term; crossing on red costs "
                          "a further one-off 10, not drawn)")
            else:
                detail = (f"behind a leader at v_l = {v_l:g} m/s"
                          + (" (stopped)" if v_l == 0 else " (the speed limit)"))
            caption = ("The hand-crafted reward (benchmark.reward; lambda = 1, v_max = 11 m/s, "
                       "g_min = 25 m, safe gap 3 m + 2 s x speed) over gap and speed, "
                       f"{detail}. Learned rewards of the "
                       "reward-recovery protocol are drawn on the same axes.")
            out.append((name, f"reward_truth_{tag}", f"Ground-truth reward ({what})",
                        caption, data))
        name = "reward_truth_vdes.svg"
        data = save_svg(desired_speed_figure(), Path(tmp) / name).read_bytes()
        out.append((name, "reward_truth_vdes",
                    "Ground-truth desired speed v_des, and reward slices",
                    "The reconstructed desired speed (benchmark.reward.desired) over gap. "
                    "Behind a leader it closes the gap to the leader's safe gap "
                    "g_safe(v_l) = 3 m + 2 s x v_l in 2 s, which makes it (g - 3 m) / 2 s "
                    "whatever the leader's speed (dots: v_des = v_l at g_safe(v_l)); before a "
                    "red stop line it is gap / 2 s. Right: the reward over gap behind a stopped "
                    "leader at three own speeds (slices of the stopped-leader heatmap); standing "
                    "in a queue at the 3 m standstill gap costs nothing.", data))
    return tuple(out)


def ground_truth_figures(folder: Path) -> list[FigureRef]:
    """(e): write the ground-truth reward heatmaps, one per leader speed in
    :data:`DEFAULT_OBSTACLE_SPEEDS` and one behind a red light, on one colour scale, into
    ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    refs = []
    for name, key, title, caption, data in _ground_truth_svgs():
        atomic_write(folder / name, data)
        refs.append(FigureRef(key=key, title=title, caption=caption, path=name))
    return refs


def _save(fig: Figure, folder: Path, name: str, key: str, title: str, caption: str
          ) -> FigureRef:
    save_svg(fig, folder / name)
    return FigureRef(key=key, title=title, caption=caption, path=name)


def task_figures(task_id: str, protocol: str, runs: Sequence[StoredRun], folder: Path, *,
                 method_order: Sequence[str] = (),
                 method_colors: Mapping[str, str] | None = None) -> TaskFigures:
    """Write every figure one task's stored runs allow into ``folder`` as SVG.

    Trajectory figures (a, b) need the runs' ``trajectory.npz`` and the demonstrations in the
    cache; calibration curves (c) the CFM runs' ``artifacts/calibration_curve.csv``; training
    curves (d) numeric rows in ``diagnostics.jsonl`` of the other runs; reward-recovery tasks
    always get the ground-truth reward heatmaps (e), and each reward-learning method's
    learned reward beside the truth where its runs stored ``artifacts/reward_grid.npz``.

    Args:
        task_id: The task.
        protocol: Its protocol.
        runs: Its finished runs.
        folder: Where to write (created when a figure is written).
        method_order: Legend order of the methods (others follow by name).
        method_colors: Colours the plugins declare (``Method.color``), by method name.

    Returns:
        The figures written, and notes on figures that could not be drawn.
    """
    figs: list[FigureRef] = []
    notes: list[str] = []
    by_method = _group(runs, method_order)
    entry = protocols().get(protocol)
    with plugin_colors(method_colors or {}):
        _trajectory_figures(task_id, by_method, folder, figs, notes)
        calibrated = _calibration_figures(task_id, by_method, folder, figs, notes)
        _training_figures(task_id, by_method, folder, figs, calibrated)
        if entry is not None and "reward_heatmaps" in entry.figures:
            figs += ground_truth_figures(folder)
            _learned_reward_figures(task_id, by_method, folder, figs, notes)
    if entry is not None and "expert_quality" in entry.figures:
        notes += expert_quality_notes(runs)
    return TaskFigures(tuple(figs), tuple(notes))


def expert_quality_notes(runs: Sequence[StoredRun]) -> list[str]:
    """One line per reward-optimal expert the runs learned from: its quality check.

    The issue's check (and the reader's question) is whether the PS-TRPO expert beats SUMO's
    own driver under the reward it was trained on; if not, the Expert row is no upper bound.
    """
    seen: dict[str, str] = {}
    for r in runs:
        info = (r.manifest or {}).get("expert")
        if not isinstance(info, dict) or "mean_reward" not in info:
            continue
        try:
            mine, sumo = float(info["mean_reward"]), float(info["sumo_idm_mean_reward"])
        except (KeyError, TypeError, ValueError):
            continue
        verdict = ("better than SUMO's IDM" if info.get("better_than_sumo") else
                   "NOT better than SUMO's IDM: read the Expert row as a weak reference, "
                   "not an upper bound")
        greedy = info.get("greedy_mean_reward")
        prior = (f", {float(greedy):.3f} for its greedy prior alone"
                 if isinstance(greedy, (int, float)) else "")
        line = (f"Reward-optimal expert (seed {info.get('seed')}, {info.get('episodes')} PS-TRPO "
                f"episodes after a BC warm start on IDM): mean reward {mine:.3f} vs {sumo:.3f} "
                f"for SUMO's IDM under the same reward{prior}, {verdict}; "
                f"{info.get('red_light_violations', float('nan')):g} red-light violations and "
                f"{info.get('collisions', float('nan')):g} collisions in its check run.")
        seen.setdefault(str(info.get("seed")), line)
    return list(seen.values())
