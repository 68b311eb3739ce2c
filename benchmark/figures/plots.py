"""The figure kinds of the leaderboard site, each drawn from plain arrays (no files, no runs).

Five kinds, each a function returning a :class:`matplotlib.figure.Figure`:

* :func:`position_time_figure` -- route position vs time of selected vehicles for the expert
  demonstrations and each method (the paper's case study, ``fig:position-time``: vehicles
  with index 20, 40, 60, 80 and 100 where present);
* :func:`rmse_time_figure` -- per-step RMSE of position and speed over simulation time
  (:func:`benchmark.metrics.rmse_over_time`), mean over runs with their range;
* :func:`calibration_figure` -- best objective vs trials of the CFM calibrations
  (``artifacts/calibration_curve.csv`` of CFM-RS / CFM-TS);
* :func:`training_figure` -- any numeric training diagnostic vs iteration
  (``diagnostics.jsonl``; e.g. ``mean_surrogate_reward``, ``disc_accuracy_expert``,
  ``entropy``, ``kl``);
* :func:`reward_heatmap` -- a reward function over (gap, speed); :func:`ground_truth_reward`
  is the hand-crafted reward of :func:`benchmark.reward.reward_from` with the obstacle speed
  ``v_l`` fixed. The defaults (documented at :data:`DEFAULT_SPEEDS`, :data:`DEFAULT_GAPS`,
  :data:`DEFAULT_OBSTACLE_SPEEDS`) draw it for ``v_l = 0`` (a stopped leader)
  and ``v_l = 11 m/s`` (a leader at the speed limit), and behind a red light;
* :func:`learned_reward_figure` -- a method's learned reward beside the hand-crafted one on
  the same states (the ``artifacts/reward_grid.npz`` the reward-recovery protocol stores).

Which of them a task's page gets, from which stored files, is decided in
:mod:`benchmark.figures.per_task`.

Determinism: every figure is created and saved inside :func:`style` (fixed rcParams: the
bundled DejaVu Sans font, text as paths, a fixed ``svg.hashsalt`` so clip-path ids do not
come from a random UUID) and saved with ``metadata={"Date": None}``, so rendering the same
data twice gives byte-identical SVG files. No pyplot state is used: figures are plain
:class:`~matplotlib.figure.Figure` objects on an Agg canvas, so nothing here depends on, or
changes, the process's matplotlib backend. Nothing here imports SUMO.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from benchmark.atomicio import atomic_path
from benchmark.reward import S0, TAU_H, V_MAX, desired, reward_from, safe_gap

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

#: Vehicles of the paper's case study (``fig:position-time``: "vehicles with id 20, 40, 60,
#: 80 and 100").
CASE_STUDY_VEHICLES: tuple[int, ...] = (20, 40, 60, 80, 100)

#: Speeds (m/s) of the reward heatmaps: 0 to the paper's v_max = 11 m/s in 0.25 m/s steps.
DEFAULT_SPEEDS: np.ndarray = np.linspace(0.0, 11.0, 45)

#: Gaps (m) of the reward heatmaps: 0 to 60 m in 0.5 m steps, past g_min = 25 m (the safe gap
#: at v_max) and past the 47 m at which v_des reaches v_max behind a leader at v_max.
DEFAULT_GAPS: np.ndarray = np.linspace(0.0, 60.0, 121)

#: Obstacle speeds (m/s) of the ground-truth heatmaps: 0 (a stopped leader or a red/yellow
#: signal, the case where the gap term matters most) and 11 (a leader at the speed limit).
DEFAULT_OBSTACLE_SPEEDS: tuple[float, ...] = (0.0, 11.0)

#: Diagnostics plotted by :func:`training_figure` when present, in this order.
PREFERRED_TRAINING_KEYS: tuple[str, ...] = (
    "mean_surrogate_reward", "disc_accuracy_expert", "disc_accuracy_policy", "disc_loss",
    "entropy", "kl", "value_loss", "nll",
)

#: Keys that index a diagnostics row (the x axis), tried in order.
X_KEYS: tuple[str, ...] = ("iteration", "epoch", "trial")

#: Bookkeeping keys never plotted as a training curve (timings, counters, flags).
_NOT_CURVES = frozenset({
    *X_KEYS, "env_steps", "transitions", "wall_time", "iter_seconds", "env_seconds",
    "learn_seconds", "vehicle_steps_per_second", "line_search_success", "phase",
})

#: At most this many panels in a training figure (the first keys in the order above).
MAX_TRAINING_PANELS = 6

#: Colour of the expert demonstrations (red, as in the paper's figure).
EXPERT_COLOR = "#d62728"

_OTHER_COLORS: tuple[str, ...] = ("#bcbd22", "#17becf", "#393b79", "#637939", "#8c6d31",
                                  "#843c39", "#7b4173", "#3182bd")

#: rcParams every figure is drawn and saved with.
STYLE: dict[RcKeyType, Any] = {
    "font.family": "DejaVu Sans",
    "font.size": 8.0,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8.0,
    "legend.fontsize": 7.0,
    "xtick.labelsize": 7.0,
    "ytick.labelsize": 7.0,
    "lines.linewidth": 1.1,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "figure.dpi": 100.0,
    "savefig.dpi": 100.0,
    "savefig.format": "svg",
    "image.interpolation": "nearest",
    "image.cmap": "viridis",
    "svg.fonttype": "path",
    "svg.image_inline": True,
    "svg.hashsalt": "learnsim-bench",
    "path.simplify": True,
    # Labels are data (method names, task ids): drawn as the text they are, never parsed as
    # mathtext, so a name like "$\\nosuchcmd{x}$" cannot make a figure fail to draw.
    "text.parse_math": False,
}

Trajectory = Mapping[str, np.ndarray]
RewardFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@contextlib.contextmanager
def style() -> Iterator[None]:
    """Context in which figures are created and saved with :data:`STYLE`."""
    with rc_context(STYLE):
        yield


#: Colours the plugins declare (``Method.color``), for the figures being drawn (see
#: :func:`plugin_colors`).
_PLUGIN_COLORS: dict[str, str] = {}


@contextlib.contextmanager
def plugin_colors(colors: Mapping[str, str]) -> Iterator[None]:
    """Draw with the colours the plugins declare (empty values are ignored), as
    ``matplotlib.rc_context`` sets a style: for the figures drawn inside the block."""
    saved = dict(_PLUGIN_COLORS)
    _PLUGIN_COLORS.update({k: v for k, v in colors.items() if v})
    try:
        yield
    finally:
        _PLUGIN_COLORS.clear()
        _PLUGIN_COLORS.update(saved)


def method_color(name: str) -> str:
    """A method's colour: its plugin's (``Method.color``, e.g. PS-AIRL blue as in the
    paper's figure), else chosen by a hash of its name (stable across reports)."""
    if name in _PLUGIN_COLORS:
        return _PLUGIN_COLORS[name]
    k = int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:4], "little")
    return _OTHER_COLORS[k % len(_OTHER_COLORS)]


def new_figure(width: float, height: float) -> Figure:
    """A figure on an Agg canvas with constrained layout (no pyplot state)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_svg(fig: Figure, path: Path) -> Path:
    """Save ``fig`` as deterministic SVG (no date, fixed hash salt) and return the path."""
    path = Path(path)
    with style(), atomic_path(path) as tmp:
        fig.savefig(tmp, format="svg", metadata={"Date": None})
    return path


# --------------------------------------------------------------------------------------------
# (a) position vs time
# --------------------------------------------------------------------------------------------


def select_vehicles(expert: Trajectory, preferred: Sequence[int] = CASE_STUDY_VEHICLES,
                    fallback: int = 5) -> tuple[list[int], bool]:
    """The vehicles to plot: the case-study ones present in ``expert``, else evenly spaced ones.

    Args:
        expert: Expert trajectory columns (``vehicle`` is used).
        preferred: Vehicle indices to show when present.
        fallback: How many vehicles to pick when none of ``preferred`` is present.

    Returns:
        ``(vehicles, used_preferred)``; vehicles sorted, empty if the expert has none.
    """
    present = np.unique(np.asarray(expert["vehicle"], dtype=np.int64))
    chosen = [int(v) for v in preferred if v in set(present.tolist())]
    if chosen:
        return sorted(chosen), True
    if len(present) == 0:
        return [], False
    idx = np.unique(np.rint(np.linspace(0, len(present) - 1, min(fallback, len(present))))
                    .astype(np.int64))
    return [int(present[i]) for i in idx], False


def _vehicle_series(traj: Trajectory, vehicle: int) -> tuple[np.ndarray, np.ndarray]:
    sel = np.asarray(traj["vehicle"]) == vehicle
    t = np.asarray(traj["t"], dtype=float)[sel]
    pos = np.asarray(traj["position"], dtype=float)[sel]
    order = np.argsort(t, kind="stable")
    return t[order], pos[order]


def position_time_figure(expert: Trajectory, runs: Mapping[str, Trajectory],
                         vehicles: Sequence[int], title: str) -> Figure:
    """Route position vs time of ``vehicles``, one panel each, expert and every method.

    Args:
        expert: The demonstrations' trajectory columns (``t, vehicle, position``).
        runs: Method -> trajectory columns of one of its evaluation runs, in legend order.
        vehicles: Vehicle indices (one panel each).
        title: Figure title.
    """
    k = max(len(vehicles), 1)
    with style():
        fig = new_figure(min(2.3 * k + 0.6, 12.0), 2.9)
        axes = fig.subplots(1, k, squeeze=False)[0]
        for ax, v in zip(axes, vehicles, strict=False):
            t, p = _vehicle_series(expert, v)
            ax.plot(t, p, color=EXPERT_COLOR, linewidth=2.2, alpha=0.8,
                    label="Expert (demonstrations)")
            for name, traj in runs.items():
                t, p = _vehicle_series(traj, v)
                ax.plot(t, p, color=method_color(name), label=name,
                        linestyle=":" if name == "Expert" else "-")
            ax.set_title(f"vehicle {v}")
            ax.set_xlabel("time (s)")
        axes[0].set_ylabel("route position (m)")
        handles, labels = axes[0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 5),
                       frameon=False)
        fig.suptitle(title)
    return fig


# --------------------------------------------------------------------------------------------
# (b) RMSE over time
# --------------------------------------------------------------------------------------------


def rmse_time_figure(curves: Mapping[str, Sequence[Mapping[str, np.ndarray]]],
                     title: str) -> Figure:
    """RMSE of position and speed over simulation time, per method.

    Args:
        curves: Method -> one :func:`benchmark.metrics.rmse_over_time` result per run (all of
            a method's runs share the time axis); the line is their mean, the band their
            range when there is more than one.
        title: Figure title.
    """
    with style():
        fig = new_figure(8.0, 3.0)
        axes = fig.subplots(1, 2, squeeze=False)[0]
        for ax, key, label in zip(axes, ("rmse_position", "rmse_speed"),
                                  ("RMSE of position (m)", "RMSE of speed (m/s)"), strict=True):
            for name, runs in curves.items():
                if not runs:
                    continue
                n = min(len(r["t"]) for r in runs)
                t = np.asarray(runs[0]["t"], dtype=float)[:n]
                ys = np.stack([np.asarray(r[key], dtype=float)[:n] for r in runs])
                color = method_color(name)
                ax.plot(t, ys.mean(axis=0), color=color, label=f"{name} (n={len(runs)})",
                        linestyle=":" if name == "Expert" else "-")
                if len(runs) > 1:
                    ax.fill_between(t, ys.min(axis=0), ys.max(axis=0), color=color, alpha=0.15,
                                    linewidth=0)
            ax.set_xlabel("simulation time (s)")
            ax.set_ylabel(label)
        handles, labels = axes[0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="outside right center", frameon=False)
        fig.suptitle(title)
    return fig


# --------------------------------------------------------------------------------------------
# (c) calibration curves
# --------------------------------------------------------------------------------------------


def read_calibration_curve(path: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """Read a ``calibration_curve.csv`` (header ``trial,best_<objective>``).

    Returns:
        ``(trials, best, objective)``; objective is the header's second column name without
        its ``best_`` prefix.

    Raises:
        ValueError: if the file does not have two numeric columns.
    """
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    header = [h.strip() for h in lines[0].split(",")] if lines else []
    if len(header) != 2:
        raise ValueError(f"{path}: expected a header 'trial,best_<objective>', got {lines[:1]}")
    rows = [ln.split(",") for ln in lines[1:] if ln.strip()]
    data = np.array([[float(a), float(b)] for a, b in rows], dtype=float).reshape(-1, 2)
    objective = header[1][5:] if header[1].startswith("best_") else header[1]
    return data[:, 0], data[:, 1], objective


def calibration_figure(curves: Mapping[str, Sequence[tuple[int, np.ndarray, np.ndarray]]],
                       ylabel: str, title: str) -> Figure:
    """Best objective so far vs trial, one line per calibration run.

    Args:
        curves: Method -> ``(rep, trials, best)`` per run.
        ylabel: Label of the objective axis.
        title: Figure title.
    """
    with style():
        fig = new_figure(5.6, 3.0)
        ax = fig.subplots()
        for name, runs in curves.items():
            for i, (rep, trials, best) in enumerate(runs):
                ax.step(trials, best, where="post", color=method_color(name),
                        alpha=1.0 if i == 0 else 0.55, marker="o", markersize=2.5,
                        label=f"{name} rep {rep}")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("trial")
        ax.set_ylabel(ylabel)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", frameon=False)
        ax.set_title(title)
    return fig


# --------------------------------------------------------------------------------------------
# (d) training curves
# --------------------------------------------------------------------------------------------


def read_diagnostics(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``diagnostics.jsonl`` (unparsable lines are skipped: a run killed while
    writing leaves a partial last line)."""
    rows: list[dict[str, Any]] = []
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError:
        return rows
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict):
            rows.append(row)
    return rows


def _number(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def training_keys(runs: Sequence[Sequence[Mapping[str, Any]]],
                  max_panels: int = MAX_TRAINING_PANELS) -> list[str]:
    """Keys to plot: the preferred ones that occur with a finite number, else every numeric
    non-bookkeeping key (sorted), at most ``max_panels``."""
    seen = {k for rows in runs for row in rows for k, v in row.items()
            if k not in _NOT_CURVES and _number(v) is not None}
    keys = [k for k in PREFERRED_TRAINING_KEYS if k in seen]
    if not keys:
        keys = sorted(seen)
    return keys[:max_panels]


def _curve(rows: Sequence[Mapping[str, Any]], key: str) -> tuple[np.ndarray, np.ndarray, str]:
    """(x, y, x label) of one key: x is the row's first index key (``X_KEYS``) if every row
    with the key has it, else the row's position in the file."""
    pts = [(i, row) for i, row in enumerate(rows, start=1) if _number(row.get(key)) is not None]
    for xk in X_KEYS:
        if pts and all(_number(row.get(xk)) is not None for _, row in pts):
            return (np.array([float(row[xk]) for _, row in pts]),
                    np.array([float(row[key]) for _, row in pts]), xk)
    return (np.array([float(i) for i, _ in pts]), np.array([float(r[key]) for _, r in pts]),
            "diagnostics row")


def training_figure(runs: Mapping[str, Sequence[tuple[int, Sequence[Mapping[str, Any]]]]],
                    keys: Sequence[str], title: str) -> Figure:
    """One panel per diagnostic key vs iteration, one line per run.

    Args:
        runs: Method -> ``(rep, diagnostics rows)`` per run.
        keys: Keys to plot (see :func:`training_keys`).
        title: Figure title.
    """
    k = max(len(keys), 1)
    ncols = min(k, 3)
    nrows = math.ceil(k / ncols)
    with style():
        fig = new_figure(3.0 * ncols + 0.4, 2.3 * nrows + 0.5)
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        for ax, key in zip(axes, keys, strict=False):
            xlabel = ""
            for name, method_runs in runs.items():
                for i, (rep, rows) in enumerate(method_runs):
                    x, y, xlabel = _curve(rows, key)
                    if len(x):
                        ax.plot(x, y, color=method_color(name), alpha=1.0 if i == 0 else 0.55,
                                label=f"{name} rep {rep}", marker="." if len(x) < 30 else None)
            ax.set_title(key)
            ax.set_xlabel(xlabel)
            # Iterations, epochs and trials are whole numbers.
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        for ax in axes[len(keys):]:
            ax.set_visible(False)
        handles, labels = axes[0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 4),
                       frameon=False)
        fig.suptitle(title)
    return fig


# --------------------------------------------------------------------------------------------
# (e) reward heatmaps
# --------------------------------------------------------------------------------------------


def ground_truth_reward(v_l: float = 0.0, red_light: bool = False) -> RewardFn:
    """The hand-crafted reward as ``fn(speed, gap)`` with the obstacle speed fixed at ``v_l``.

    Args:
        v_l: Leader speed in m/s (0: a stopped leader; see :data:`DEFAULT_OBSTACLE_SPEEDS`).
        red_light: The obstacle is a red stop line instead (gap = distance to the line minus
            the stopping margin; no minimum-gap term; ``v_l`` is ignored).
    """
    def fn(speed: np.ndarray, gap: np.ndarray) -> np.ndarray:
        if red_light:
            return reward_from(speed, np.zeros_like(speed), gap, np.ones(speed.shape, bool))
        return reward_from(speed, np.full_like(speed, float(v_l)), gap)

    return fn


#: Speeds (m/s) marked on the desired-speed curve (leaders) and drawn in its reward slices
#: (own speeds): standing, half the speed limit, the limit.
DESIRED_SPEED_LEADERS: tuple[float, ...] = (0.0, 5.5, 11.0)


def desired_speed_figure(gaps: np.ndarray = DEFAULT_GAPS) -> Figure:
    """The reconstructed v_des over gap, and the reward over gap at fixed own speeds.

    Left: ``v_des`` behind a leader and behind a red stop line (:func:`benchmark.reward.desired`).
    Behind a leader it does not depend on the leader's speed (it is Newell's
    ``(g - S0) / tau_h``), so one curve serves them all; each leader speed of
    :data:`DESIRED_SPEED_LEADERS` is marked where ``v_des`` equals it, at its safe gap. Right:
    the reward behind a stopped leader for a vehicle at each of those speeds: slices of the
    ``reward_truth_vl0`` heatmap, easier to read off than its colours.
    """
    g = np.asarray(gaps, dtype=np.float64)
    zero = np.zeros_like(g)
    with style():
        fig = new_figure(8.0, 3.0)
        left, right = fig.subplots(1, 2, squeeze=False)[0]
        # v_des behind a leader does not depend on its speed (the tests check it for each of
        # DESIRED_SPEED_LEADERS), so one curve, drawn for a stopped leader, serves them all.
        v_des, _ = desired(zero, zero, g)
        left.plot(g, v_des, color="tab:blue", label=f"leader: (g - {S0:g} m) / {TAU_H:g} s")
        marks = np.array([float(safe_gap(v)) for v in DESIRED_SPEED_LEADERS])
        left.plot(marks, DESIRED_SPEED_LEADERS, "o", color="tab:blue", markersize=4,
                  label="v_des = v_l at g_safe(v_l)")
        v_red, _ = desired(zero, zero, g, np.ones(g.shape, bool))
        left.plot(g, v_red, color="tab:red", linestyle="--",
                  label=f"red stop line: g / {TAU_H:g} s")
        left.set_xlabel("gap g (m; to a stop line: distance minus 2 m)")
        left.set_ylabel("desired speed v_des (m/s)")
        left.set_ylim(-0.3, V_MAX + 0.5)
        left.set_title("Desired speed, clipped to [0, v_max]")
        left.legend(loc="lower right", frameon=False)
        for v in DESIRED_SPEED_LEADERS:
            right.plot(g, reward_from(np.full_like(g, v), zero, g), label=f"own speed {v:g} m/s")
        right.set_xlabel("gap g to a stopped leader (m)")
        right.set_ylabel("reward r")
        right.set_title("Reward behind a stopped leader")
        right.legend(loc="lower right", frameon=False)
    return fig


def reward_heatmap(fn: RewardFn, speeds: np.ndarray, gaps: np.ndarray, title: str, *,
                   vmin: float | None = None, vmax: float | None = None,
                   label: str = "reward") -> Figure:
    """A reward function over gap (x) and speed (y).

    Args:
        fn: ``fn(speed, gap) -> reward``, called once with two broadcast 2-D grids of shape
            ``[len(speeds), len(gaps)]`` (speed varies along axis 0); it must return an
            array of that shape. A learned reward fixes its other state features itself.
        speeds: Increasing speeds (m/s), e.g. :data:`DEFAULT_SPEEDS`.
        gaps: Increasing gaps (m), e.g. :data:`DEFAULT_GAPS`.
        title: Figure title.
        vmin: Lower end of the colour scale (default: the minimum), so several heatmaps can
            share one scale.
        vmax: Upper end of the colour scale (default: the maximum).
        label: Colour-bar label.

    Raises:
        ValueError: if ``fn`` returns another shape or a non-finite value.
    """
    speeds = np.asarray(speeds, dtype=float)
    gaps = np.asarray(gaps, dtype=float)
    g, v = np.meshgrid(gaps, speeds)
    z = np.asarray(fn(v, g), dtype=float)
    if z.shape != v.shape:
        raise ValueError(f"reward_heatmap(): fn returned shape {z.shape}, expected {v.shape} "
                         f"([len(speeds), len(gaps)])")
    if not np.isfinite(z).all():
        raise ValueError("reward_heatmap(): fn returned NaN or inf")
    with style():
        fig = new_figure(4.6, 3.2)
        _heatmap_panel(fig, fig.subplots(), z, speeds, gaps, title=title, label=label,
                       xlabel="gap to obstacle (m)", vmin=vmin, vmax=vmax)
    return fig


def _heatmap_panel(fig: Figure, ax: Any, z: np.ndarray, speeds: np.ndarray, gaps: np.ndarray,
                   *, title: str, label: str, xlabel: str, vmin: float | None = None,
                   vmax: float | None = None) -> None:
    """Draw ``z [len(speeds), len(gaps)]`` on ``ax``, cells centred on the grid points, with
    its colour bar (one panel of :func:`reward_heatmap` or :func:`learned_reward_figure`)."""
    dv = (speeds[-1] - speeds[0]) / max(len(speeds) - 1, 1) / 2.0
    dg = (gaps[-1] - gaps[0]) / max(len(gaps) - 1, 1) / 2.0
    ax.grid(False)
    im = ax.imshow(z, origin="lower", aspect="auto", vmin=vmin, vmax=vmax,
                   extent=(gaps[0] - dg, gaps[-1] + dg, speeds[0] - dv, speeds[-1] + dv))
    fig.colorbar(im, ax=ax, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("speed (m/s)")
    ax.set_title(title)


def learned_reward_figure(grid: Mapping[str, np.ndarray], title: str) -> Figure:
    """A learned reward beside the ground truth on the same states (``reward_grid.npz``).

    Two panels over gap (x) and speed (y), each with its own colour scale: a learned reward is
    identified only up to scale and shift (AIRL's also up to shaping), so shapes compare and
    values do not.

    Args:
        grid: ``speeds [S]``, ``gaps [G]``, ``true [S, G]``, ``learned [S, G]`` and
            ``leader_speed`` as written by :func:`benchmark.protocols.reward_grid`.
        title: Figure title.

    Raises:
        ValueError: if the grid lacks a learned reward or holds NaN/inf.
    """
    speeds = np.asarray(grid["speeds"], dtype=float)
    gaps = np.asarray(grid["gaps"], dtype=float)
    if "learned" not in grid:
        raise ValueError("learned_reward_figure(): the grid has no 'learned' reward")
    panels = [("ground truth", np.asarray(grid["true"], dtype=float)),
              ("learned", np.asarray(grid["learned"], dtype=float))]
    for name, z in panels:
        if z.shape != (len(speeds), len(gaps)):
            raise ValueError(f"learned_reward_figure(): {name} has shape {z.shape}, expected "
                             f"{(len(speeds), len(gaps))}")
        if not np.isfinite(z).all():
            raise ValueError(f"learned_reward_figure(): {name} holds NaN or inf")
    with style():
        fig = new_figure(8.4, 3.2)
        for ax, (name, z) in zip(fig.subplots(1, 2), panels, strict=True):
            _heatmap_panel(fig, ax, z, speeds, gaps, title=name, xlabel="gap to leader (m)",
                           label="reward" if name == "ground truth" else "learned reward")
        fig.suptitle(title)
    return fig


# --------------------------------------------------------------------------------------------
# (f) realism: distributions beside the expert's, and the fundamental diagram
# --------------------------------------------------------------------------------------------

#: Points at which an ECDF is drawn (a run's speed sample has one value per vehicle-step;
#: drawing every one would make a megabyte of SVG for no visible difference).
ECDF_POINTS = 200


def _ecdf(sample: np.ndarray, grid: np.ndarray) -> np.ndarray:
    s = np.sort(np.asarray(sample, dtype=float))
    return np.searchsorted(s, grid, side="right") / len(s)


def realism_ecdf_figure(expert: Mapping[str, np.ndarray],
                        runs: Mapping[str, Mapping[str, np.ndarray]],
                        features: Sequence[tuple[str, str]], title: str) -> Figure:
    """ECDF of each realism feature: the expert's and every method's, one panel per feature.

    Args:
        expert: Feature name -> the demonstrations' sample (:func:`benchmark.realism.features`).
        runs: Method -> feature name -> one evaluation run's sample, in legend order.
        features: ``(name, axis label)`` of the panels, in order.
        title: Figure title.

    A panel's x axis runs over the 0.5 to 99.5 percentiles of all samples pooled, so one
    runaway value does not squash the rest; a feature without an expert sample (no signal on
    the network) gets an empty panel that says so.
    """
    def draw(ax: Any, ex: np.ndarray, samples: dict[str, np.ndarray], lo: float,
             hi: float) -> None:
        grid = np.linspace(lo, hi, ECDF_POINTS)
        ax.step(grid, _ecdf(ex, grid), where="post", color=EXPERT_COLOR, linewidth=2.2,
                alpha=0.8, label="Expert (demonstrations)")
        for m, s in samples.items():
            if len(s):
                ax.step(grid, _ecdf(s, grid), where="post", color=method_color(m), label=m,
                        linestyle=":" if m == "Expert" else "-")
        ax.set_ylim(0.0, 1.02)

    return _realism_panels(expert, runs, features, title, "ECDF", draw)


def _realism_panels(expert: Mapping[str, np.ndarray],
                    runs: Mapping[str, Mapping[str, np.ndarray]],
                    features: Sequence[tuple[str, str]], title: str, ylabel: str,
                    draw: Callable[[Any, np.ndarray, dict[str, np.ndarray], Any, Any], None],
                    ) -> Figure:
    """The grid of realism panels the ECDF and histogram figures share: per feature, the
    expert's and each method's sample and the x range (the 0.5 to 99.5 percentiles of all
    samples pooled, so one runaway value does not squash the rest), handed to ``draw(ax,
    expert, samples, lo, hi)``; a feature without an expert sample gets an empty panel that
    says so. One legend below, ``ylabel`` on the left column."""
    cols = 3
    rows = max(math.ceil(len(features) / cols), 1)
    with style():
        fig = new_figure(10.0, 2.6 * rows + 0.6)
        axes = fig.subplots(rows, cols, squeeze=False).reshape(-1)
        for ax, (name, label) in zip(axes, features, strict=False):
            ex = np.asarray(expert.get(name, np.zeros(0)), dtype=float)
            samples = {m: np.asarray(f.get(name, np.zeros(0)), dtype=float) for m, f in runs.items()}
            pooled = np.concatenate([ex, *[s for s in samples.values() if len(s)]])
            ax.set_xlabel(label)
            if len(ex) == 0 or len(pooled) == 0:
                ax.text(0.5, 0.5, "no expert sample", ha="center", va="center",
                        transform=ax.transAxes)
                continue
            lo, hi = np.percentile(pooled, [0.5, 99.5])
            if hi <= lo:
                lo, hi = lo - 0.5, hi + 0.5
            draw(ax, ex, samples, lo, hi)
        for ax in axes[len(features):]:
            ax.set_visible(False)
        for ax in axes[::cols]:
            ax.set_ylabel(ylabel)
        handles, labels = axes[0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 5),
                       frameon=False)
        fig.suptitle(title)
    return fig


#: Bins of a realism histogram (over the same clipped range as the ECDF's x axis).
HIST_BINS = 30


def realism_hist_figure(expert: Mapping[str, np.ndarray],
                        runs: Mapping[str, Mapping[str, np.ndarray]],
                        features: Sequence[tuple[str, str]], title: str) -> Figure:
    """Histogram (density) of each realism feature: the expert's filled, every method's as
    an outline over the same bins, one panel per feature.

    The ECDF figure (:func:`realism_ecdf_figure`) shows shifts and tails; this one shows
    modes, which is where a learned simulator often goes wrong (a policy that never stops
    has no mass at speed 0, one that creeps has it at 0.5 m/s). Same arguments as
    :func:`realism_ecdf_figure`; values outside the 0.5-99.5 percentile range of all samples
    pooled are left out of the bins (each panel's title says how many of the expert's).
    """
    def draw(ax: Any, ex: np.ndarray, samples: dict[str, np.ndarray], lo: float,
             hi: float) -> None:
        bins = np.linspace(lo, hi, HIST_BINS + 1)
        outside = int(np.sum((ex < lo) | (ex > hi)))
        ax.hist(ex, bins=bins, density=True, color=EXPERT_COLOR, alpha=0.3,
                label="Expert (demonstrations)")
        for m, s in samples.items():
            inside = s[(s >= lo) & (s <= hi)]
            if len(inside):
                ax.hist(inside, bins=bins, density=True, histtype="step",
                        color=method_color(m), label=m,
                        linestyle=":" if m == "Expert" else "-")
        if outside:
            ax.set_title(f"{outside} expert values off range", fontsize="small")

    return _realism_panels(expert, runs, features, title, "density", draw)


def fundamental_diagram_figure(expert: tuple[np.ndarray, np.ndarray],
                               runs: Mapping[str, tuple[np.ndarray, np.ndarray]],
                               title: str) -> Figure:
    """Flow against density (one point per lane and time window): the expert's and each
    method's, one panel per method beside the expert's points in grey.

    Args:
        expert: ``(density veh/km, flow veh/h)`` of the demonstrations
            (:func:`benchmark.realism.fundamental_diagram`).
        runs: Method -> the same for one of its evaluation runs, in legend order.
        title: Figure title.
    """
    k = max(len(runs), 1)
    cols = min(k, 4)
    rows = math.ceil(k / cols)
    kmax = max([float(np.max(expert[0], initial=0.0))]
               + [float(np.max(r[0], initial=0.0)) for r in runs.values()]) * 1.05 or 1.0
    qmax = max([float(np.max(expert[1], initial=0.0))]
               + [float(np.max(r[1], initial=0.0)) for r in runs.values()]) * 1.05 or 1.0
    with style():
        fig = new_figure(min(2.6 * cols + 0.6, 12.0), 2.5 * rows + 0.6)
        axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True).reshape(-1)
        for ax, (m, (dens, flow)) in zip(axes, runs.items(), strict=False):
            ax.scatter(expert[0], expert[1], s=6, color=EXPERT_COLOR, alpha=0.35,
                       linewidths=0, label="Expert (demonstrations)")
            ax.scatter(dens, flow, s=6, color=method_color(m), alpha=0.6, linewidths=0, label=m)
            ax.set_title(m)
            ax.set_xlim(0.0, kmax)
            ax.set_ylim(0.0, qmax)
        for ax in axes[len(runs):]:
            ax.set_visible(False)
        for ax in axes[::cols]:
            ax.set_ylabel("flow (veh/h)")
        for ax in axes[-cols:]:
            ax.set_xlabel("density (veh/km)")
        fig.suptitle(title)
    return fig
