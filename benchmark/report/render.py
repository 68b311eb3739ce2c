"""Render aggregated results as the paper's LaTeX tables and a static HTML leaderboard site.

The module is split in two layers so the site can grow without touching the templates' logic:

* *view builders* (``_build_*``) turn the data frames and metadata into small frozen
  dataclasses in which every number is already formatted and every ordering already decided;
* *templates* (``templates/*.j2``) only lay those views out.

The site written by :func:`render_all` (all links relative, so it works from disk and served)::

    index.html                 overview of every task, paper-claim summary, method cards
    tasks/<task>.html          one page per task: results, compute cost, runs, figures
    tasks/<task>/*.svg         the task's figures (made by the ``figures`` callback)
    paper.html                 the paper's Tables 1-3 next to ours, and its claims checked
    table{1,2,3}_*.tex         our ceiling-control results in the layout of the paper's
                               Tables 1-3 (the paper's semantics)
    table{1,2,3}_*_direct.tex  the same layout for the direct-control tasks (beyond the paper)
    paper_vs_ours_table{N}.tex the paper's numbers beside ours (ceiling control), per table
    paper_vs_ours_table{N}_direct.tex  the same beside our direct-control results
    paper_claims.txt           one line per claim of the paper's orderings, with a verdict

Control: a task is ``ceiling`` (the paper's semantics: a policy's speed is a ceiling under
SUMO's safety layer) or ``direct`` (the speed is applied as is; a task without the key). Only
ceiling tasks make the paper's tables and its comparison; direct-control tasks go into the
``_direct`` files, written only when they have data, and never stand in for the paper's
columns, even when no ceiling task has data. The index groups its task sections by control,
ceiling first.

Determinism is a requirement: rendering the same input twice yields byte-identical files. No
clock is read (a timestamp is printed only when the caller passes one), every collection is
iterated in a sorted order, and floats are formatted with the fixed format spec of their
metric from :mod:`benchmark.metric_registry`.

Escaping: the HTML environment autoescapes every expression. The LaTeX environment escapes
every expression through :func:`latex_escape` via Jinja's ``finalize`` hook, so a template
cannot forget to escape a string from data; LaTeX markup lives in the template text itself.
Links built from data (manifest paths) are percent-quoted, so they cannot become a
``javascript:`` or any other scheme URL.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

import jinja2
import pandas as pd

from benchmark.metric_registry import MetricSpec, get_metric
from benchmark.report.aggregate import AGG_COLUMNS
from benchmark.report.common import (
    CONST_VMAX,
    CONST_VMAX_BADGE,
    CONST_VMAX_LEGEND,
    CONTROL_NOTES,
    CONTROL_ORDER,
    CONTROL_TITLES,
    DIRECT_CONTROL_CAPTION,
    MISSING,
    NOT_APPLICABLE_WHY,
    PROTOCOL_ORDER,
    PROTOCOL_TITLES,
    LatexSafe,
    Meta,
    Stat,
    control_rank,
    data_value,
    format_std,
    format_value,
    is_reference,
    latex_escape,
    order_methods,
    slugify,
    stat_index,
    task_available,
    task_control,
    task_sort_key,
    task_title,
    unique_slugs,
)
from benchmark.report.compare import ComparisonTable, build_comparisons, claims_text

__all__ = [
    "FigureRef", "LATEX_TABLES", "LatexSafe", "LatexTableSpec", "MISSING", "PROTOCOL_ORDER",
    "PROTOCOL_TITLES", "TaskFigures", "format_value", "html_environment", "latex_environment",
    "latex_escape", "render_all",
]

#: Directory holding the Jinja templates (resolved relative to this file, not the CWD).
TEMPLATE_DIR: Path = Path(__file__).resolve().parent / "templates"

#: Columns ``render_all`` needs in the run metadata; the others are optional.
RUN_REQUIRED_COLUMNS: tuple[str, ...] = ("run_id", "task_id", "method", "rep", "status")
RUN_OPTIONAL_COLUMNS: tuple[str, ...] = (
    "wall_time", "sim_steps", "vehicle_steps", "eval_time", "manifest_path", "command", "error",
)

#: Folder of the task pages inside the output directory.
TASKS_DIR = "tasks"

#: Hidden file listing what the last render wrote, so files of tasks or figures that no
#: longer exist are removed on the next render (and nothing the report did not write is).
LISTING_FILE = ".report-files"

#: Protocols whose pages and index rows flag methods that do not beat Const-Vmax: on a
#: trajectory task the constant max-speed policy is what the safety layer gives for free.
CONST_VMAX_PROTOCOLS: frozenset[str] = frozenset({"trajectory"})


@dataclass(frozen=True)
class LatexTableSpec:
    """One paper table: which protocol it shows, with which metrics, written where.

    Attributes:
        protocol: Task protocol whose tasks become the table's column groups.
        filename: Output file name inside ``out_dir``.
        label: LaTeX ``\\label`` key.
        metrics: Metric names shown per dataset (one sub-column each).
        wide: Use ``table*`` (spanning both columns of a two-column paper), as the paper's
            Table 1 does.
        lead: First sentence of the caption (plain text; escaped by the template).
    """

    protocol: str
    filename: str
    label: str
    metrics: tuple[str, ...]
    wide: bool
    lead: str

    def filename_for(self, control: str) -> str:
        """Output file of the table of ``control`` tasks: ``filename`` for ceiling control
        (the paper's table), ``<stem>_<control>.tex`` otherwise."""
        if control == "ceiling":
            return self.filename
        stem, dot, ext = self.filename.rpartition(".")
        return f"{stem}_{control}{dot}{ext}" if dot else f"{self.filename}_{control}"

    def label_for(self, control: str) -> str:
        """``\\label`` key of the table of ``control`` tasks (``label`` for ceiling control)."""
        return self.label if control == "ceiling" else f"{self.label}-{control}"


#: The paper's Tables 1-3, in output order.
LATEX_TABLES: tuple[LatexTableSpec, ...] = (
    LatexTableSpec(
        "trajectory", "table1_trajectory.tex", "tab:learnsim-trajectory",
        ("rmse_position", "rmse_speed"), True,
        "Trajectory simulation (paper Table 1): RMSE between the expert trajectories and the "
        "simulated ones.",
    ),
    LatexTableSpec(
        "reward-recovery", "table2_reward_recovery.tex", "tab:learnsim-reward-recovery",
        ("mean_reward",), False,
        "Reward recovery (paper Table 2): reward achieved under the hand-crafted reward "
        "function; a higher reward indicates better imitation of the expert.",
    ),
    LatexTableSpec(
        "dynamics-transfer", "table3_dynamics_transfer.tex", "tab:learnsim-dynamics-transfer",
        ("mean_reward",), False,
        "Dynamics transfer (paper Table 3): reward achieved under the changed system "
        "dynamics.",
    ),
)


# --------------------------------------------------------------------------------------------
# Figures (made by a callback, see render_all)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FigureRef:
    """One figure file a task page embeds.

    Attributes:
        key: Stable identifier of the kind of figure (``position_time`` ...).
        title: Heading shown above the figure.
        caption: What the figure shows (plain text; escaped).
        path: File name relative to the folder the callback was given (POSIX, no ``..``).
    """

    key: str
    title: str
    caption: str
    path: str


@dataclass(frozen=True)
class TaskFigures:
    """The figures of one task, and notes on figures that could not be drawn (and why)."""

    figures: tuple[FigureRef, ...] = ()
    notes: tuple[str, ...] = ()


#: ``(task_id, folder) -> TaskFigures``: writes a task's figures into ``folder`` (which it may
#: create) and describes them.
FigureMaker = Callable[[str, Path], TaskFigures]


# --------------------------------------------------------------------------------------------
# Escaping and formatting helpers
# --------------------------------------------------------------------------------------------


def _latex_finalize(value: object) -> str:
    """Jinja ``finalize`` hook of the LaTeX environment: escape everything not marked safe."""
    if isinstance(value, LatexSafe):
        return value
    return latex_escape(value)


def _latex_filter(value: object) -> LatexSafe:
    """The ``latex_escape`` template filter; marks its result so finalize does not redo it."""
    return LatexSafe(latex_escape(value))


def _counts_text(counts: Mapping[str, int]) -> str:
    """``"2 finished, 1 failed"``; finished and failed are always shown, other states if any."""
    parts = [f"{counts.get('finished', 0)} finished", f"{counts.get('failed', 0)} failed"]
    parts += [f"{counts[s]} {s}" for s in sorted(counts) if s not in ("finished", "failed")]
    return ", ".join(parts)


def _direction_word(spec: MetricSpec) -> str:
    """Caption phrase for a metric's direction."""
    return {"min": "lower is better", "max": "higher is better"}.get(spec.direction, "")


def _not_applicable(methods_meta: Meta, protocol: str, shown: Iterable[str]) -> list[str]:
    """Methods that declare ``protocols`` without ``protocol`` and have no row shown.

    A method whose metadata has no ``protocols`` key is assumed to apply everywhere, and a
    method with results is shown even if it declares otherwise: data is never hidden.
    """
    shown_set = set(shown)
    out = [
        m for m, meta in methods_meta.items()
        if "protocols" in meta and protocol not in (meta.get("protocols") or [])
        and m not in shown_set
    ]
    return order_methods(out, methods_meta)


def _best_methods(
    stats: Mapping[tuple[str, str, str], Stat],
    task_id: str,
    metric: str,
    methods: Sequence[str],
    methods_meta: Meta,
) -> set[str]:
    """Methods with the best mean (all of them on a tie), reference rows excluded."""
    spec = get_metric(metric)
    if spec.direction == "none":
        return set()
    vals = {
        m: stats[(task_id, m, metric)].mean
        for m in methods
        if (task_id, m, metric) in stats and not is_reference(methods_meta, m)
        and not math.isnan(stats[(task_id, m, metric)].mean)
    }
    if not vals:
        return set()
    best = min(vals.values()) if spec.direction == "min" else max(vals.values())
    return {m for m, v in vals.items() if v == best}


def _below_const_vmax(
    stats: Mapping[tuple[str, str, str], Stat],
    tasks_meta: Meta,
    task_id: str,
    methods: Sequence[str],
    methods_meta: Meta,
) -> tuple[str | None, set[str]]:
    """Non-reference methods that do not beat Const-Vmax on a trajectory task.

    The comparison is on the task's first primary metric, mean against mean, in the metric's
    direction; a tie does not beat it.

    Returns:
        ``(metric, methods)``: the metric compared and the methods that do not beat
        Const-Vmax on it; ``(None, set())`` when the task is not a trajectory task, has no
        primary metric, or has no Const-Vmax row with a value of it.
    """
    meta = tasks_meta.get(task_id, {})
    primary = list(meta.get("primary") or [])
    if str(meta.get("protocol", "")) not in CONST_VMAX_PROTOCOLS or not primary:
        return None, set()
    metric = str(primary[0])
    spec = get_metric(metric)
    base = stats.get((task_id, CONST_VMAX, metric))
    if spec.direction not in ("min", "max") or base is None or math.isnan(base.mean):
        return None, set()
    out: set[str] = set()
    for m in methods:
        st = stats.get((task_id, m, metric))
        if st is None or is_reference(methods_meta, m) or math.isnan(st.mean):
            continue
        beats = st.mean < base.mean if spec.direction == "min" else st.mean > base.mean
        if not beats:
            out.add(m)
    return metric, out


def _vmax_legend(metric: str | None) -> str:
    """The Const-Vmax marker's legend, naming the metric compared when one is given."""
    if metric is None:
        return CONST_VMAX_LEGEND.format(metric="the task's first primary metric")
    return CONST_VMAX_LEGEND.format(
        metric=f"{get_metric(metric).label}, the task's first primary metric")


# --------------------------------------------------------------------------------------------
# LaTeX views
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TexCell:
    """One ``mean ± std`` cell; ``missing`` cells print ``--``."""

    missing: bool
    mean: str = ""
    std: str = ""
    best: bool = False


@dataclass(frozen=True)
class TexRow:
    method: str
    reference: bool
    first_reference: bool
    cells: tuple[TexCell, ...]


@dataclass(frozen=True)
class TexGroup:
    """A column group: one task (dataset) with one sub-column per metric."""

    title: str
    task_id: str
    first_col: int
    last_col: int


@dataclass(frozen=True)
class TexTable:
    """One LaTeX results table of one control group (``filename``, ``label`` and the caption's
    ``lead`` already say which)."""

    spec: LatexTableSpec
    control: str
    filename: str
    label: str
    lead: str
    env: str
    colspec: str
    groups: tuple[TexGroup, ...]
    metric_labels: tuple[str, ...]
    metric_notes: tuple[str, ...]
    rows: tuple[TexRow, ...]
    references: tuple[str, ...]
    n_min: int
    n_max: int
    unavailable_notes: tuple[str, ...]
    not_applicable: tuple[str, ...]
    not_applicable_why: str


def _build_tex_table(
    spec: LatexTableSpec,
    stats: Mapping[tuple[str, str, str], Stat],
    methods_meta: Mapping[str, Mapping[str, Any]],
    tasks_meta: Mapping[str, Mapping[str, Any]],
    control: str = "ceiling",
) -> TexTable | None:
    """Build one paper table from the tasks of one control.

    Args:
        spec: The paper table.
        stats: Aggregated statistics.
        methods_meta: Method metadata.
        tasks_meta: Task metadata.
        control: ``"ceiling"`` builds the paper's table; any other control builds the same
            layout from its tasks only, captioned as beyond the paper.

    Returns:
        The table, or ``None`` when no available task of its protocol and control has data.
    """
    # Tasks that say which paper table they belong to ("paper_table") are placed by it, so
    # sanity tasks of the same protocol (no paper table) stay out of the paper's layout. Each
    # control is its own table: a direct-control result never fills a paper column, not even
    # when no ceiling task has data.
    table_no = LATEX_TABLES.index(spec) + 1
    proto_tasks = sorted(
        (t for t, m in tasks_meta.items() if m.get("protocol") == spec.protocol
         and m.get("paper_table", table_no) == table_no
         and task_control(tasks_meta, t) == control),
        key=lambda t: task_sort_key(tasks_meta, t),
    )
    tasks = [t for t in proto_tasks if task_available(tasks_meta, t)]
    task_set = set(tasks)
    methods = order_methods(
        (m for (t, m, metric) in stats if t in task_set and metric in spec.metrics),
        methods_meta,
    )
    if not methods:
        return None

    k = len(spec.metrics)
    groups = tuple(
        TexGroup(task_title(tasks_meta, t), t, 2 + i * k, 1 + (i + 1) * k)
        for i, t in enumerate(tasks)
    )
    best = {
        (t, metric): _best_methods(stats, t, metric, methods, methods_meta)
        for t in tasks for metric in spec.metrics
    }
    rows: list[TexRow] = []
    ns: list[int] = []
    seen_reference = False
    for m in methods:
        cells: list[TexCell] = []
        for t in tasks:
            for metric in spec.metrics:
                st = stats.get((t, m, metric))
                if st is None:
                    cells.append(TexCell(missing=True))
                    continue
                fmt = get_metric(metric).fmt
                ns.append(st.n)
                cells.append(TexCell(
                    False, format_value(st.mean, fmt), format_std(st, fmt),
                    m in best[(t, metric)],
                ))
        ref = is_reference(methods_meta, m)
        rows.append(TexRow(m, ref, ref and not seen_reference and bool(rows), tuple(cells)))
        seen_reference = seen_reference or ref

    metric_specs = [get_metric(x) for x in spec.metrics]
    notes = []
    for ms in metric_specs:
        bits = [b for b in (ms.unit, _direction_word(ms)) if b]
        notes.append(ms.label + (f" ({', '.join(bits)})" if bits else ""))
    unavailable = tuple(
        f"{task_title(tasks_meta, t)} ({t}) is not available: "
        f"{str(tasks_meta[t].get('unavailable_reason') or 'no reason given').rstrip('.')}."
        for t in proto_tasks if t not in task_set
    )
    not_applicable = tuple(_not_applicable(methods_meta, spec.protocol, methods))
    return TexTable(
        spec=spec,
        control=control,
        filename=spec.filename_for(control),
        label=spec.label_for(control),
        lead=spec.lead if control == "ceiling" else f"{spec.lead} {DIRECT_CONTROL_CAPTION}",
        env="table*" if spec.wide else "table",
        colspec="l" + "c" * (k * len(tasks)),
        groups=groups,
        metric_labels=tuple(ms.label for ms in metric_specs),
        metric_notes=tuple(notes),
        rows=tuple(rows),
        references=tuple(r.method for r in rows if r.reference),
        n_min=min(ns) if ns else 0,
        n_max=max(ns) if ns else 0,
        unavailable_notes=unavailable,
        not_applicable=not_applicable,
        not_applicable_why=NOT_APPLICABLE_WHY.get(spec.protocol, ""),
    )


# --------------------------------------------------------------------------------------------
# HTML views
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MetricHeader:
    name: str
    label: str
    unit: str
    direction: str
    description: str


@dataclass(frozen=True)
class HtmlCell:
    """A metric cell: mean with its bootstrap interval and number of seeds."""

    missing: bool
    value: str = ""
    mean: str = ""
    ci_low: str = ""
    ci_high: str = ""
    n: int = 0
    best: bool = False
    missing_text: str = MISSING
    below_vmax: bool = False


@dataclass(frozen=True)
class NumberCell:
    """A plain number cell (wall time, steps, throughput) with its sort key."""

    text: str
    value: str


@dataclass(frozen=True)
class RunLink:
    """One run of a (task, method): its manifest link and its own compute cost."""

    run_id: str
    rep: int
    status: str
    href: str
    command: str
    wall_time: str
    sim_steps: str
    throughput: str


@dataclass(frozen=True)
class TaskRow:
    """One method's row of a task page; ``below_vmax``: it does not beat Const-Vmax."""

    method: str
    method_href: str
    reference: bool
    below_vmax: bool
    cells: tuple[HtmlCell, ...]
    status: str
    n_finished: int
    wall_time: NumberCell
    sim_steps: NumberCell
    throughput: NumberCell
    runs: tuple[RunLink, ...]
    commands: tuple[str, ...]


@dataclass(frozen=True)
class FigureView:
    title: str
    caption: str
    src: str


@dataclass(frozen=True)
class TaskView:
    task_id: str
    slug: str
    page: str
    href: str
    title: str
    protocol: str
    protocol_title: str
    control: str
    control_title: str
    control_note: str
    dataset: str
    description: str
    available: bool
    unavailable_reason: str
    status: str
    paper_table: str
    paper_anchor: str
    metrics: tuple[MetricHeader, ...]
    rows: tuple[TaskRow, ...]
    not_applicable: tuple[str, ...]
    not_applicable_why: str
    figures: tuple[FigureView, ...]
    figure_notes: tuple[str, ...]
    vmax_legend: str


@dataclass(frozen=True)
class OverviewRow:
    task_id: str
    task_href: str
    title: str
    protocol_title: str
    metric: MetricHeader | None
    cells: tuple[HtmlCell, ...]
    unavailable_reason: str


@dataclass(frozen=True)
class ControlGroup:
    """The index's section of one control: its tasks and their overview rows.

    ``vmax_legend`` is the Const-Vmax marker's legend when a cell of the group carries the
    marker, else "".
    """

    control: str
    slug: str
    title: str
    note: str
    tasks: tuple[TaskView, ...]
    overview: tuple[OverviewRow, ...]
    vmax_legend: str


@dataclass(frozen=True)
class MethodCard:
    name: str
    slug: str
    reference: bool
    description: str
    params: tuple[tuple[str, str], ...]
    cite: str
    notes: str
    protocols: tuple[str, ...] | None


@dataclass(frozen=True)
class RunRow:
    """One run in the site-wide run index (every run, finished or not)."""

    task_id: str
    task_href: str
    method: str
    rep: int
    status: str
    error: str
    wall_time: NumberCell
    href: str


@dataclass(frozen=True)
class SiteView:
    """Everything a page template needs; one instance per render.

    ``groups`` are the index's control groups (ceiling first); ``comparisons`` the paper's
    (ceiling-control) comparisons of Tables 1-3, ``direct_comparisons`` the direct-control
    ones that have a number of ours; ``vmax_badge`` the text of the Const-Vmax marker.
    """

    title: str
    generated_at: str | None
    ci_percent: str
    status: str
    methods: tuple[str, ...]
    method_slugs: dict[str, str]
    groups: tuple[ControlGroup, ...]
    tasks: tuple[TaskView, ...]
    cards: tuple[MethodCard, ...]
    comparisons: tuple[ComparisonTable, ...]
    direct_comparisons: tuple[ComparisonTable, ...]
    runs: tuple[RunRow, ...]
    vmax_badge: str = CONST_VMAX_BADGE


@dataclass(frozen=True)
class Page:
    """Where a page sits: ``root`` is the relative path from it to the site root."""

    root: str
    title: str


def _metric_header(name: str) -> MetricHeader:
    spec = get_metric(name)
    return MetricHeader(spec.name, spec.label, spec.unit, spec.direction, spec.description)


def _html_cell(st: Stat | None, metric: str, best: bool, applicable: bool = True,
               below_vmax: bool = False) -> HtmlCell:
    if st is None:
        return HtmlCell(missing=True, missing_text=MISSING if applicable else "n/a")
    fmt = get_metric(metric).fmt
    return HtmlCell(
        False, data_value(st.mean), format_value(st.mean, fmt),
        format_value(st.ci_low, fmt), format_value(st.ci_high, fmt), st.n, best,
        below_vmax=below_vmax,
    )


def _number_cell(value: float | None, fmt: str, suffix: str = "") -> NumberCell:
    if value is None or math.isnan(value):
        return NumberCell(MISSING, "")
    return NumberCell(format_value(value, fmt) + suffix, data_value(value))


def _float_or_none(x: object) -> float | None:
    try:
        v = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return None if math.isnan(v) else v


def _task_metrics(tasks_meta: Meta, task_id: str, stats: Mapping[tuple[str, str, str], Stat],
                  ) -> list[str]:
    """Primary then secondary metrics of a task (deduplicated); all metrics with data when the
    task has no metadata."""
    meta = tasks_meta.get(task_id)
    if meta is None:
        return sorted({metric for (t, _m, metric) in stats if t == task_id})
    out: list[str] = []
    for name in [*meta.get("primary", []), *meta.get("secondary", [])]:
        if name not in out:
            out.append(name)
    return out


def _text(x: object) -> str:
    """A frame cell as text; ``None`` and NaN (pandas' missing values) become ""."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return ""
    return str(x)


def _href(path: str, prefix: str) -> str:
    """A link to a data path, relative to the page (``prefix`` leads from the page to it).

    quote() keeps the link inert: ':' is encoded, so a path can never turn into a
    "javascript:" or other scheme URL, and '#', '?' or spaces stay path characters. An
    absolute path is kept absolute (a prefix in front of it would point nowhere).
    """
    if not path:
        return ""
    full = path if path.startswith("/") else prefix + path
    return quote(full, safe="/")


def _throughput(vsteps: pd.Series, seconds: pd.Series) -> float | None:
    ok = vsteps.notna() & seconds.notna()
    total = float(seconds[ok].sum())
    return float(vsteps[ok].sum()) / total if total > 0 else None


def _run_links(runs: pd.DataFrame, prefix: str) -> tuple[RunLink, ...]:
    """Links to the manifests of one (task, method)'s runs, in rep order, with each run's
    cost (wall time, simulator steps, evaluation vehicle-steps per second)."""
    out = []
    for r in runs.sort_values(["rep", "run_id"], kind="mergesort").itertuples(index=False):
        wall = _float_or_none(r.wall_time)
        steps = _float_or_none(r.sim_steps)
        vsteps = _float_or_none(r.vehicle_steps)
        secs = _float_or_none(r.eval_time) or wall
        out.append(RunLink(
            str(r.run_id), int(r.rep), str(r.status), _href(_text(r.manifest_path), prefix),
            _text(r.command),
            MISSING if wall is None else format_value(wall, ".1f") + " s",
            MISSING if steps is None else format_value(steps, ",.0f") + " steps",
            MISSING if vsteps is None or not secs else
            format_value(vsteps / secs, ",.0f") + " veh-steps/s",
        ))
    return tuple(out)


def _source_method(label: str) -> str:
    """The method whose runs report a row label: ``"BC (D)"`` -> ``"BC"``; others unchanged."""
    base, sep, tail = label.rpartition(" (")
    return base if sep and base and tail.endswith(")") else label


def _task_href(slug: str) -> str:
    """Link from the site root to a task's page."""
    return f"{TASKS_DIR}/{quote(slug)}.html"


def _build_task_view(
    task_id: str,
    slug: str,
    stats: Mapping[tuple[str, str, str], Stat],
    runs: pd.DataFrame,
    methods_meta: Meta,
    tasks_meta: Meta,
    method_slugs: Mapping[str, str],
    link_prefix: str,
    figures: TaskFigures,
    direct_tables: frozenset[int] = frozenset(),
) -> TaskView:
    """One task's page view; ``direct_tables`` are the paper tables whose direct-control
    comparison is on ``paper.html`` (where a direct task's paper link leads)."""
    meta = tasks_meta.get(task_id, {})
    metrics = _task_metrics(tasks_meta, task_id, stats)
    task_runs = runs[runs["task_id"] == task_id]
    methods = order_methods(
        [m for (t, m, _x) in stats if t == task_id] + list(task_runs["method"]), methods_meta
    )
    best = {x: _best_methods(stats, task_id, x, methods, methods_meta) for x in metrics}
    vmax_metric, below_vmax = _below_const_vmax(stats, tasks_meta, task_id, methods,
                                                methods_meta)
    # Task pages live one folder below the site root.
    prefix = "../" + link_prefix
    rows = []
    status_of = {str(k): _counts_text(g["status"].value_counts().to_dict())
                 for k, g in task_runs.groupby("method")}
    for m in methods:
        mr = task_runs[task_runs["method"] == m]
        # A row such as "BC (D)" is a second row reported by BC's runs (dynamics transfer
        # scores the directly applied policy beside the retrained one). It has no runs under
        # its own label, so its status names the runs it comes from instead of "0 finished";
        # their cost is shown once, on the source row.
        source = _source_method(m)
        if m not in status_of and source in status_of:
            status = f"from {source}'s runs ({status_of[source]})"
        else:
            status = status_of.get(m, _counts_text({}))
        fin = mr[mr["status"] == "finished"]
        wall = pd.to_numeric(fin["wall_time"], errors="coerce")
        vsteps = pd.to_numeric(fin["vehicle_steps"], errors="coerce")
        evals = pd.to_numeric(fin["eval_time"], errors="coerce")
        # Vehicle-steps are counted in the evaluation run, so they are divided by its time;
        # runs that did not record it fall back to their whole wall time.
        seconds = evals.where(evals.notna() & (evals > 0), wall)
        commands = tuple(sorted({c for c in (_text(x) for x in mr["command"]) if c}))
        rows.append(TaskRow(
            method=m,
            method_href=f"../index.html#{method_slugs[m]}",
            reference=is_reference(methods_meta, m),
            below_vmax=m in below_vmax,
            cells=tuple(_html_cell(stats.get((task_id, m, x)), x, m in best[x]) for x in metrics),
            status=status,
            n_finished=len(fin),
            wall_time=_number_cell(_float_or_none(wall.mean()), ".1f", " s"),
            sim_steps=_number_cell(
                _float_or_none(pd.to_numeric(fin["sim_steps"], errors="coerce").mean()), ",.0f"
            ),
            throughput=_number_cell(_throughput(vsteps, seconds), ",.0f"),
            runs=_run_links(mr, prefix),
            commands=commands,
        ))
    protocol = str(meta.get("protocol", ""))
    not_applicable = tuple(_not_applicable(methods_meta, protocol, methods)) if protocol else ()
    table = meta.get("paper_table")
    control = task_control(tasks_meta, task_id)
    table_no = table if isinstance(table, int) and not isinstance(table, bool) else None
    # A direct-control task is set beside the paper's table, not a reproduction of it: its
    # link leads to the direct comparison when there is one.
    paper_anchor = "" if table_no is None else f"paper-table-{table_no}" + (
        "-direct" if control == "direct" and table_no in direct_tables else "")
    return TaskView(
        task_id=task_id,
        slug=f"task-{slug}",
        page=f"{TASKS_DIR}/{slug}.html",
        href=_task_href(slug),
        title=task_title(tasks_meta, task_id),
        protocol=protocol,
        protocol_title=PROTOCOL_TITLES.get(protocol, protocol or "unknown protocol"),
        control=control,
        control_title=CONTROL_TITLES.get(control, f"{control} control"),
        control_note=CONTROL_NOTES.get(control, ""),
        dataset=str(meta.get("dataset", "")),
        description=str(meta.get("description", "")),
        available=task_available(tasks_meta, task_id),
        unavailable_reason=str(meta.get("unavailable_reason", "") or ""),
        status=_counts_text(task_runs["status"].value_counts().to_dict()),
        paper_table="" if table_no is None else str(table_no),
        paper_anchor=paper_anchor,
        metrics=tuple(_metric_header(x) for x in metrics),
        rows=tuple(rows),
        not_applicable=not_applicable,
        not_applicable_why=NOT_APPLICABLE_WHY.get(protocol, ""),
        figures=tuple(FigureView(f.title, f.caption, f"{quote(slug)}/{quote(f.path, safe='/')}")
                      for f in figures.figures),
        figure_notes=tuple(figures.notes),
        vmax_legend=_vmax_legend(vmax_metric) if below_vmax else "",
    )


def _param_text(value: Any) -> str:
    """Stable text of a parameter value (JSON with sorted keys; strings as they are)."""
    if isinstance(value, str):
        return value
    return json.dumps(value, sort_keys=True, default=str)


def _build_card(name: str, slug: str, meta: Mapping[str, Any]) -> MethodCard:
    params = meta.get("params") or {}
    protocols = meta.get("protocols")
    return MethodCard(
        name=name,
        slug=slug,
        reference=bool(meta.get("reference", False)),
        description=str(meta.get("description", "") or ""),
        params=tuple((str(k), _param_text(params[k])) for k in sorted(params, key=str)),
        cite=str(meta.get("cite", "") or ""),
        notes=str(meta.get("notes", "") or ""),
        protocols=tuple(str(p) for p in protocols) if protocols is not None else None,
    )


def _build_group(
    control: str,
    tasks: Sequence[TaskView],
    stats: Mapping[tuple[str, str, str], Stat],
    methods: Sequence[str],
    methods_meta: Meta,
    tasks_meta: Meta,
) -> ControlGroup:
    """The index section of one control: one overview row per (task, primary metric)."""
    overview: list[OverviewRow] = []
    flagged = False
    for tv in tasks:
        has_data = any(not c.missing for r in tv.rows for c in r.cells)
        meta = tasks_meta.get(tv.task_id)
        primary = list(meta.get("primary", [])) if meta is not None else [
            h.name for h in tv.metrics
        ]
        if not tv.available and not has_data:
            overview.append(OverviewRow(tv.task_id, tv.href, tv.title, tv.protocol_title, None,
                                        (), tv.unavailable_reason or "not available"))
            continue
        na = set(tv.not_applicable)
        vmax_metric, below = _below_const_vmax(stats, tasks_meta, tv.task_id, methods,
                                               methods_meta)
        flagged = flagged or bool(below)
        for metric in primary:
            best = _best_methods(stats, tv.task_id, metric, methods, methods_meta)
            overview.append(OverviewRow(
                tv.task_id, tv.href, tv.title, tv.protocol_title, _metric_header(metric),
                tuple(_html_cell(stats.get((tv.task_id, m, metric)), metric, m in best,
                                 applicable=m not in na,
                                 below_vmax=metric == vmax_metric and m in below)
                      for m in methods),
                "",
            ))
    return ControlGroup(
        control=control,
        slug=f"control-{slugify(control)}",
        title=CONTROL_TITLES.get(control, f"{control} control"),
        note=CONTROL_NOTES.get(control, ""),
        tasks=tuple(tasks),
        overview=tuple(overview),
        vmax_legend=_vmax_legend(None) if flagged else "",
    )


def _site_tasks(stats: Mapping[tuple[str, str, str], Stat], runs: pd.DataFrame,
                tasks_meta: Meta) -> list[str]:
    return sorted(
        {t for (t, _m, _x) in stats} | set(runs["task_id"]) | set(tasks_meta),
        key=lambda t: task_sort_key(tasks_meta, t),
    )


def _build_site(
    stats: Mapping[tuple[str, str, str], Stat],
    runs: pd.DataFrame,
    methods_meta: Meta,
    tasks_meta: Meta,
    *,
    title: str,
    generated_at: str | None,
    link_prefix: str,
    ci: float,
    page_slugs: Mapping[str, str],
    figures: Mapping[str, TaskFigures],
) -> SiteView:
    task_ids = _site_tasks(stats, runs, tasks_meta)
    methods = order_methods(
        [m for (_t, m, _x) in stats] + list(runs["method"]) + list(methods_meta), methods_meta
    )
    method_slugs = unique_slugs(methods, "method")
    # Links to the task pages are known before the pages are built, so the comparisons (which
    # the pages link to) can be built first.
    hrefs = {t: _task_href(page_slugs[t]) for t in task_ids}
    comparisons = build_comparisons(stats, methods_meta, tasks_meta, hrefs, "ceiling")
    # The paper's comparison is always shown (it prints the published numbers even where
    # ours are missing); the direct-control one only where it has a number of ours.
    direct = tuple(c for c in build_comparisons(stats, methods_meta, tasks_meta, hrefs,
                                                "direct") if c.measured)
    tasks = tuple(
        _build_task_view(t, page_slugs[t], stats, runs, methods_meta, tasks_meta,
                         method_slugs, link_prefix, figures.get(t, TaskFigures()),
                         frozenset(c.number for c in direct))
        for t in task_ids
    )

    groups = tuple(
        _build_group(control, [tv for tv in tasks if tv.control == control], stats,
                     methods, methods_meta, tasks_meta)
        for control in sorted({tv.control for tv in tasks}, key=lambda c: (control_rank(c), c))
    )

    cards = tuple(_build_card(m, method_slugs[m], methods_meta.get(m, {})) for m in methods)
    rank = {t: i for i, t in enumerate(task_ids)}
    m_rank = {m: i for i, m in enumerate(methods)}
    run_rows = tuple(
        RunRow(str(r.task_id), hrefs.get(str(r.task_id), ""), str(r.method), int(r.rep),
               str(r.status), _text(r.error) if str(r.status) != "finished" else "",
               _number_cell(_float_or_none(r.wall_time), ".1f", " s"),
               _href(_text(r.manifest_path), link_prefix))
        for r in sorted(runs.itertuples(index=False), key=lambda r: (
            rank.get(str(r.task_id), len(rank)), m_rank.get(str(r.method), len(m_rank)),
            int(r.rep), str(r.run_id)))
    )
    return SiteView(
        title=title,
        generated_at=generated_at,
        ci_percent=format_value(100.0 * ci, ".10g"),
        status=_counts_text(runs["status"].value_counts().to_dict()),
        methods=tuple(methods),
        method_slugs=dict(method_slugs),
        groups=groups,
        tasks=tasks,
        cards=cards,
        comparisons=comparisons,
        direct_comparisons=direct,
        runs=run_rows,
    )


# --------------------------------------------------------------------------------------------
# Environments and entry point
# --------------------------------------------------------------------------------------------


def html_environment() -> jinja2.Environment:
    """Jinja environment of the HTML pages: autoescape on for every template."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    return env


def latex_environment() -> jinja2.Environment:
    """Jinja environment of the LaTeX tables.

    Delimiters are ``<< expr >>``, ``<% stmt %>`` and ``<# comment #>`` because Jinja's
    defaults (``{{``, ``{%``, ``{#``) collide with LaTeX braces. Every expression is escaped
    by :func:`latex_escape` unless it is a :class:`LatexSafe`.
    """
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
        block_start_string="<%",
        block_end_string="%>",
        variable_start_string="<<",
        variable_end_string=">>",
        comment_start_string="<#",
        comment_end_string="#>",
        autoescape=False,
        finalize=_latex_finalize,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["latex_escape"] = _latex_filter
    return env


def _check_columns(df: pd.DataFrame, required: Sequence[str], what: str) -> None:
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise ValueError(
            f"render_all(): {what} is missing column(s) {', '.join(missing)}; expected "
            f"{', '.join(required)}."
        )


def _write(path: Path, text: str) -> Path:
    # newline="\n" so the bytes are the same on every OS (golden files compare bytes).
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
    return path


def _safe_relative(path: str) -> bool:
    """Whether a figure path stays inside its folder (relative, no ``..``, no backslash)."""
    parts = path.split("/")
    return bool(path) and not path.startswith("/") and "\\" not in path \
        and all(p not in ("", ".", "..") for p in parts)


def _prune_stale(out_dir: Path, written: Sequence[Path]) -> None:
    """Remove files the previous render listed but this one did not write.

    Only files named in the listing are ever deleted, so anything a user put into the output
    folder stays; folders emptied by the removal are removed too.
    """
    listing = out_dir / LISTING_FILE
    now = sorted({p.resolve().relative_to(out_dir.resolve()).as_posix() for p in written})
    try:
        before = [ln for ln in listing.read_text(encoding="utf-8").splitlines() if ln]
    except OSError:
        before = []
    keep = set(now)
    for rel in before:
        if rel in keep or not _safe_relative(rel):
            continue
        stale = out_dir / rel
        if stale.is_file():
            stale.unlink()
            parent = stale.parent
            while parent != out_dir and parent.is_dir() and not any(parent.iterdir()):
                parent.rmdir()
                parent = parent.parent
    _write(listing, "".join(f"{rel}\n" for rel in now))


def render_all(
    agg: pd.DataFrame,
    runs: pd.DataFrame,
    methods_meta: Mapping[str, Mapping[str, Any]],
    tasks_meta: Mapping[str, Mapping[str, Any]],
    out_dir: Path,
    *,
    title: str = "LearnSim Bench leaderboard",
    generated_at: str | None = None,
    link_prefix: str = "",
    ci: float = 0.95,
    figures: FigureMaker | None = None,
) -> list[Path]:
    """Write the paper's Tables 1-3 (LaTeX), the paper comparison and the HTML site.

    Each paper table is split by the tasks' ``control``: the ceiling-control tasks (the
    paper's semantics) make ``table{N}_*.tex``, the direct-control ones (beyond the paper)
    ``table{N}_*_direct.tex`` in the same layout. Either file is written only when at least
    one *available* task of its protocol and control has results; unavailable tasks of that
    protocol and control get a note in its caption. The paper comparison (``paper.html``,
    ``paper_vs_ours_table{1,2,3}.tex``, ``paper_claims.txt``) uses the ceiling-control tasks
    only and is always written: it shows the published numbers even where ours are not
    measured yet. ``paper_vs_ours_table{N}_direct.tex`` (and a section of ``paper.html``)
    compares the paper with the direct-control tasks, when they have results.

    Args:
        agg: Output of :func:`benchmark.report.aggregate`.
        runs: Run metadata, one row per run (finished and failed): ``run_id, task_id,
            method, rep, status`` and optionally ``wall_time, sim_steps, vehicle_steps,
            eval_time, manifest_path, command``.
        methods_meta: Method name -> metadata (``description, cite, notes, params,
            reference`` and optionally ``protocols``, a list of supported protocols, and
            ``order``, an integer placing the method before alphabetical order).
        tasks_meta: Task id -> metadata (``dataset, paper_name, protocol, primary,
            secondary, description, available, unavailable_reason`` and optionally
            ``paper_table``, the number of the paper table the task reproduces, and
            ``control``, ``"ceiling"`` or ``"direct"``; missing means ``"direct"``).
        out_dir: Directory to write into (created if needed).
        title: Title of the HTML pages.
        generated_at: Optional timestamp text printed in the page footer; nothing
            time-dependent is printed when it is ``None``.
        link_prefix: Prefix prepended to every ``manifest_path`` to make it relative to
            ``out_dir`` (e.g. ``"../"`` when the report lives one level below the results).
        ci: Confidence level the intervals in ``agg`` were computed with; only printed.
        figures: Optional :data:`FigureMaker` called once per task, in page order, with the
            folder ``out_dir/tasks/<task>/`` beside the task's page; the figures it returns
            are embedded in that page.

    Returns:
        The written paths, in order: the LaTeX results tables that were rendered (per paper
        table, the ceiling one then the direct one), the three ``paper_vs_ours_table{N}.tex``
        (each followed by its ``_direct`` twin when written), ``paper_claims.txt``,
        ``index.html``, ``paper.html``, then each task page followed by its figure files.

    Raises:
        ValueError: if ``agg`` or ``runs`` lacks required columns, or a figure path leaves
            its folder.
        KeyError: if a metric is not in the metric registry.
    """
    _check_columns(agg, AGG_COLUMNS, "agg")
    _check_columns(runs, RUN_REQUIRED_COLUMNS, "runs")
    runs = runs.copy()
    for col in RUN_OPTIONAL_COLUMNS:
        if col not in runs.columns:
            runs[col] = None
    for col in ("run_id", "task_id", "method", "status"):
        runs[col] = runs[col].astype(str)

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stats = stat_index(agg)
    written: list[Path] = []

    tex_env = latex_environment()
    tex_template = tex_env.get_template("results_table.tex.j2")
    for spec in LATEX_TABLES:
        for control in CONTROL_ORDER:
            table = _build_tex_table(spec, stats, methods_meta, tasks_meta, control)
            if table is not None:
                written.append(_write(out_dir / table.filename, tex_template.render(t=table)))

    task_ids = _site_tasks(stats, runs, tasks_meta)
    page_slugs = unique_slugs(task_ids)
    task_figures: dict[str, TaskFigures] = {}
    figure_files: dict[str, list[Path]] = {}
    for t in task_ids:
        if figures is None:
            continue
        folder = out_dir / TASKS_DIR / page_slugs[t]
        made = figures(t, folder)
        for f in made.figures:
            if not _safe_relative(f.path):
                raise ValueError(f"render_all(): figure path {f.path!r} of task {t!r} must be "
                                 f"relative to its folder, without '..'")
        task_figures[t] = made
        figure_files[t] = [folder / f.path for f in made.figures]

    site = _build_site(stats, runs, methods_meta, tasks_meta, title=title,
                       generated_at=generated_at, link_prefix=link_prefix, ci=ci,
                       page_slugs=page_slugs, figures=task_figures)

    compare_template = tex_env.get_template("paper_compare.tex.j2")
    direct_of = {c.number: c for c in site.direct_comparisons}
    for comp in site.comparisons:
        written.append(_write(out_dir / comp.filename, compare_template.render(t=comp)))
        if comp.number in direct_of:
            extra = direct_of[comp.number]
            written.append(_write(out_dir / extra.filename, compare_template.render(t=extra)))
    written.append(_write(out_dir / "paper_claims.txt", claims_text(site.comparisons)))

    html_env = html_environment()
    written.append(_write(out_dir / "index.html", html_env.get_template("index.html.j2").render(
        site=site, page=Page(root="", title=title))))
    written.append(_write(out_dir / "paper.html", html_env.get_template("paper.html.j2").render(
        site=site, page=Page(root="", title=f"Paper vs reproduced - {title}"))))
    task_template = html_env.get_template("task.html.j2")
    for tv in site.tasks:
        written.append(_write(out_dir / tv.page, task_template.render(
            site=site, task=tv, page=Page(root="../", title=f"{tv.task_id} - {title}"))))
        written += figure_files.get(tv.task_id, [])
    _prune_stale(out_dir, written)
    return written

