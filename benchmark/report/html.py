"""The HTML site's views: pages, rows and cells, figures, and the HTML environment.

*View builders* (``_build_*``) turn the aggregated statistics, run metadata and figure
descriptions into small frozen dataclasses in which every number is already formatted and
every ordering already decided; the templates (``templates/*.html.j2``) only lay them out.
:class:`FigureRef` and :class:`TaskFigures` are what the ``figures`` callback of
:func:`benchmark.report.render.render_all` returns for a task page to embed.

Escaping: the HTML environment autoescapes every expression. Links built from data
(manifest paths) are percent-quoted, so they cannot become a ``javascript:`` or any other
scheme URL.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import quote

import jinja2
import pandas as pd

from benchmark import realism
from benchmark.metric_registry import get_metric
from benchmark.protocols import protocols
from benchmark.report.common import (
    CONST_VMAX,
    CONST_VMAX_BADGE,
    CONST_VMAX_LEGEND,
    CONTROL_NOTES,
    CONTROL_TITLES,
    MISSING,
    NOT_APPLICABLE_WHY,
    Meta,
    Stat,
    control_rank,
    data_value,
    format_value,
    is_reference,
    is_tuned,
    order_methods,
    protocol_title,
    slugify,
    task_available,
    task_control,
    task_sort_key,
    task_title,
    unique_slugs,
)
from benchmark.report.compare import ComparisonTable, build_comparisons
from benchmark.report.views import TEMPLATE_DIR, _best_methods, _not_applicable

#: Folder of the task pages inside the output directory.
TASKS_DIR = "tasks"

#: Protocols whose pages and index rows flag methods that do not beat Const-Vmax: on a
#: trajectory task the constant max-speed policy is what the safety layer gives for free.
def const_vmax_protocols() -> frozenset[str]:
    """The protocols whose registry entry asks for the badge."""
    return frozenset(n for n, p in protocols().items() if p.const_vmax_badge)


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
# Formatting helpers
# --------------------------------------------------------------------------------------------


def _counts_text(counts: Mapping[str, int]) -> str:
    """``"2 finished, 1 failed"``; finished and failed are always shown, other states if any."""
    parts = [f"{counts.get('finished', 0)} finished", f"{counts.get('failed', 0)} failed"]
    parts += [f"{counts[s]} {s}" for s in sorted(counts) if s not in ("finished", "failed")]
    return ", ".join(parts)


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
    if str(meta.get("protocol", "")) not in const_vmax_protocols() or not primary:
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
    tuned: bool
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
class RealismTable:
    """One distance of the realism metrics on a task page: a column per feature.

    ``rows`` are ``(label, cells)``; the expert's row is labelled as the noise floor.
    """

    title: str
    metrics: tuple[MetricHeader, ...]
    rows: tuple[tuple[str, tuple[HtmlCell, ...]], ...]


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
    onestep_metrics: tuple[MetricHeader, ...] = ()
    onestep_rows: tuple[tuple[str, tuple[HtmlCell, ...]], ...] = ()
    realism_tables: tuple[RealismTable, ...] = ()


#: The one-step diagnostic's columns on a task page: overall, then by state class
#: (``benchmark.oracles.state_classes``).
ONESTEP_METRICS: tuple[str, ...] = (
    "onestep_mae", "onestep_p99", *(f"onestep_mae_{c}" for c in
                                    ("free", "following", "signal", "queued", "junction")))


def _onestep_table(task_id: str, methods: Sequence[str],
                   stats: Mapping[tuple[str, str, str], Stat],
                   ) -> tuple[tuple[MetricHeader, ...], tuple[tuple[str, tuple[HtmlCell, ...]], ...]]:
    """The one-step error by state class of every method that has one (speed policies):
    where a learner's failure shows before any closed-loop RMSE does (issue #20)."""
    rows = tuple(
        (m, tuple(_html_cell(stats.get((task_id, m, x)), x, False) for x in ONESTEP_METRICS))
        for m in methods if any((task_id, m, x) in stats for x in ONESTEP_METRICS))
    if not rows:
        return (), ()
    return tuple(_metric_header(x) for x in ONESTEP_METRICS), rows


#: The realism tables of a task page: (title, distance, with the composite score first).
REALISM_TABLES: tuple[tuple[str, str, bool], ...] = (
    ("Wasserstein-1 distance to the expert (in each feature's unit), and the composite",
     "w1", True),
    ("Kolmogorov-Smirnov statistic against the expert (0..1)", "ks", False),
)

#: Label suffix of the expert's row in the realism tables: the expert re-run under the
#: evaluation seed against its demonstrations (recorded under the demonstration seed) is the
#: distance between two expert runs that differ only in a seed.
NOISE_FLOOR = " (noise floor)"


def _is_noise_floor(meta: Mapping[str, Any]) -> bool:
    """The expert's row, or a reference row that measures a floor (``Method.noise_floor``)."""
    return meta.get("role") == "expert" or bool(meta.get("noise_floor"))


def _realism_tables(task_id: str, methods: Sequence[str],
                    stats: Mapping[tuple[str, str, str], Stat], methods_meta: Meta,
                    ) -> tuple[RealismTable, ...]:
    """The realism metrics of every method that has them (trajectory runs), one table per
    distance; best ranked method marked per column as in the main table."""
    out = []
    for title, dist, with_score in REALISM_TABLES:
        names = ([realism.SCORE] if with_score else []) + [
            realism.metric_name(dist, f.name) for f in realism.FEATURES]
        shown = [m for m in methods if any((task_id, m, x) in stats for x in names)]
        if not shown:
            continue
        best = {x: _best_methods(stats, task_id, x, shown, methods_meta) for x in names}
        rows = tuple(
            (m + (NOISE_FLOOR if _is_noise_floor(methods_meta.get(m) or {}) else ""),
             tuple(_html_cell(stats.get((task_id, m, x)), x, m in best[x]) for x in names))
            for m in shown)
        out.append(RealismTable(title, tuple(_metric_header(x) for x in names), rows))
    return tuple(out)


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
    tuned: bool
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
class SummaryGroup:
    """A column group of a :class:`SummaryTable`: one task, linking to its page."""

    title: str
    task_id: str
    href: str


@dataclass(frozen=True)
class SummaryRow:
    method: str
    method_href: str
    reference: bool
    tuned: bool
    cells: tuple[HtmlCell, ...]


@dataclass(frozen=True)
class SummaryTable:
    """A results table beyond the paper's (:attr:`~benchmark.protocols.base.Protocol.results_table`)
    for one control: rows are methods, a column group per task, a sub-column per metric."""

    slug: str
    title: str
    lead: str
    groups: tuple[SummaryGroup, ...]
    metrics: tuple[MetricHeader, ...]
    rows: tuple[SummaryRow, ...]
    not_applicable: tuple[str, ...]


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
    summaries: tuple[SummaryTable, ...] = ()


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
            tuned=is_tuned(methods_meta, m),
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
    onestep_metrics, onestep_rows = _onestep_table(task_id, methods, stats)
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
        protocol_title=protocol_title(protocol),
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
        onestep_metrics=onestep_metrics,
        onestep_rows=onestep_rows,
        realism_tables=_realism_tables(task_id, methods, stats, methods_meta),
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
        tuned=bool(meta.get("tuned", False)),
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


def _build_summaries(
    stats: Mapping[tuple[str, str, str], Stat],
    methods: Sequence[str],
    methods_meta: Meta,
    tasks_meta: Meta,
    hrefs: Mapping[str, str],
    method_slugs: Mapping[str, str],
) -> tuple[SummaryTable, ...]:
    """The results tables beyond the paper, per protocol that declares one and control,
    each from the available tasks of that protocol and control that have data (the same
    tasks and best-value rule as its LaTeX twin, :func:`benchmark.report.latex._build_tex_table`)."""
    out: list[SummaryTable] = []
    for proto in protocols().values():
        spec = proto.results_table
        if spec is None:
            continue
        mine = [t for t, m in tasks_meta.items() if m.get("protocol") == proto.name
                and task_available(tasks_meta, t)]
        for control in sorted({task_control(tasks_meta, t) for t in mine},
                              key=lambda c: (control_rank(c), c)):
            tasks = sorted((t for t in mine if task_control(tasks_meta, t) == control),
                           key=lambda t: task_sort_key(tasks_meta, t))
            shown = [m for m in methods
                     if any((t, m, x) in stats for t in tasks for x in spec.metrics)]
            if not shown:
                continue
            best = {(t, x): _best_methods(stats, t, x, shown, methods_meta)
                    for t in tasks for x in spec.metrics}
            rows = tuple(
                SummaryRow(m, f"#{method_slugs[m]}" if m in method_slugs else "",
                           is_reference(methods_meta, m), is_tuned(methods_meta, m),
                           tuple(_html_cell(stats.get((t, m, x)), x, m in best[(t, x)])
                                 for t in tasks for x in spec.metrics))
                for m in shown)
            title = CONTROL_TITLES.get(control, f"{control} control")
            out.append(SummaryTable(
                slug=f"summary-{slugify(proto.name)}-{slugify(control)}",
                title=f"{proto.title}: {title}",
                lead=spec.lead,
                groups=tuple(SummaryGroup(task_title(tasks_meta, t), t, hrefs.get(t, ""))
                             for t in tasks),
                metrics=tuple(_metric_header(x) for x in spec.metrics),
                rows=rows,
                not_applicable=tuple(_not_applicable(methods_meta, proto.name, shown)),
            ))
    return tuple(out)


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
    values: Mapping[tuple[str, str, str], Mapping[int, float]] | None = None,
) -> SiteView:
    task_ids = _site_tasks(stats, runs, tasks_meta)
    methods = order_methods(
        [m for (_t, m, _x) in stats] + list(runs["method"]) + list(methods_meta), methods_meta
    )
    method_slugs = unique_slugs(methods, "method")
    # Links to the task pages are known before the pages are built, so the comparisons (which
    # the pages link to) can be built first.
    hrefs = {t: _task_href(page_slugs[t]) for t in task_ids}
    comparisons = build_comparisons(stats, methods_meta, tasks_meta, hrefs, "ceiling", values)
    # The paper's comparison is always shown (it prints the published numbers even where
    # ours are missing); the direct-control one only where it has a number of ours.
    direct = tuple(c for c in build_comparisons(stats, methods_meta, tasks_meta, hrefs,
                                                "direct", values) if c.measured)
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
        summaries=_build_summaries(stats, methods, methods_meta, tasks_meta, hrefs,
                                   method_slugs),
    )


# --------------------------------------------------------------------------------------------
# The HTML environment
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
