"""Figures of the leaderboard site, drawn from stored runs (never from a live simulation).

Modules: :mod:`~benchmark.figures.plots` (the figure kinds: position vs time, RMSE over
time, calibration and training curves, reward heatmaps; the deterministic SVG style) and
:mod:`~benchmark.figures.per_task` (which figures one task's stored runs allow, written as
SVG: :func:`task_figures`). Everything is re-exported here; import from
``benchmark.figures``. Nothing here imports SUMO.
"""

# Names imported as ``X as X`` are not in __all__ but were module attributes of the single
# module this package replaces, read by callers (and the tests): they stay importable here.
from benchmark.figures.per_task import (
    StoredRun,
    expert_quality_notes,
    ground_truth_figures,
    load_run,
    task_figures,
)
from benchmark.figures.per_task import _ground_truth_svgs as _ground_truth_svgs
from benchmark.figures.plots import (
    CASE_STUDY_VEHICLES,
    DEFAULT_GAPS,
    DEFAULT_OBSTACLE_SPEEDS,
    DEFAULT_SPEEDS,
    DESIRED_SPEED_LEADERS,
    STYLE,
    calibration_figure,
    desired_speed_figure,
    ground_truth_reward,
    learned_reward_figure,
    method_color,
    position_time_figure,
    read_calibration_curve,
    read_diagnostics,
    reward_heatmap,
    rmse_time_figure,
    save_svg,
    select_vehicles,
    style,
    training_figure,
    training_keys,
)
from benchmark.figures.plots import EXPERT_COLOR as EXPERT_COLOR
from benchmark.figures.plots import MAX_TRAINING_PANELS as MAX_TRAINING_PANELS
from benchmark.figures.plots import PREFERRED_TRAINING_KEYS as PREFERRED_TRAINING_KEYS
from benchmark.figures.plots import X_KEYS as X_KEYS
from benchmark.figures.plots import RewardFn as RewardFn
from benchmark.figures.plots import Trajectory as Trajectory
from benchmark.figures.plots import new_figure as new_figure
from benchmark.figures.plots import plugin_colors as plugin_colors
from benchmark.report.render import FigureRef as FigureRef
from benchmark.report.render import TaskFigures as TaskFigures

__all__ = [
    "CASE_STUDY_VEHICLES", "DEFAULT_GAPS", "DEFAULT_OBSTACLE_SPEEDS", "DEFAULT_SPEEDS",
    "DESIRED_SPEED_LEADERS", "STYLE", "StoredRun", "calibration_figure", "desired_speed_figure",
    "expert_quality_notes", "ground_truth_figures", "ground_truth_reward", "learned_reward_figure",
    "load_run", "method_color", "position_time_figure", "read_calibration_curve",
    "read_diagnostics", "reward_heatmap", "rmse_time_figure", "save_svg", "select_vehicles",
    "style", "task_figures", "training_figure", "training_keys",
]
