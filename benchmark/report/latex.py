"""The paper's LaTeX results tables: which tables there are, their views, their environment.

A *view builder* (:func:`_build_tex_table`) turns the aggregated statistics and metadata into
small frozen dataclasses in which every number is already formatted and every ordering
already decided; the template ``templates/results_table.tex.j2`` only lays them out.

Escaping: the LaTeX environment escapes every expression through :func:`latex_escape` via
Jinja's ``finalize`` hook, so a template cannot forget to escape a string from data; LaTeX
markup lives in the template text itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import jinja2

from benchmark.metric_registry import MetricSpec, get_metric
from benchmark.protocols import protocols
from benchmark.report.common import (
    DIRECT_CONTROL_CAPTION,
    NOT_APPLICABLE_WHY,
    LatexSafe,
    Stat,
    format_std,
    format_value,
    is_reference,
    is_tuned,
    latex_escape,
    order_methods,
    task_available,
    task_control,
    task_sort_key,
    task_title,
)
from benchmark.report.views import TEMPLATE_DIR, _best_methods, _not_applicable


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
        number: The paper's table number; 0 for a results table beyond the paper, whose
            column groups are every task of the protocol.
    """

    protocol: str
    filename: str
    label: str
    metrics: tuple[str, ...]
    wide: bool
    lead: str
    number: int = 0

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


def latex_tables() -> tuple[LatexTableSpec, ...]:
    """The paper tables, in output order: one per protocol that declares one
    (:attr:`benchmark.protocols.base.Protocol.table`), by table number; then the results
    tables beyond the paper (:attr:`~benchmark.protocols.base.Protocol.results_table`,
    number 0: every task of the protocol), in protocol order."""
    specs = [LatexTableSpec(p.name, t.filename, t.label, t.metrics, t.wide, t.lead, t.number)
             for p in protocols().values() if (t := p.table) is not None]
    extra = [LatexTableSpec(p.name, t.filename, t.label, t.metrics, t.wide, t.lead, 0)
             for p in protocols().values() if (t := p.results_table) is not None]
    return tuple(sorted(specs, key=lambda s: s.number)) + tuple(extra)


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


def _direction_word(spec: MetricSpec) -> str:
    """Caption phrase for a metric's direction."""
    return {"min": "lower is better", "max": "higher is better"}.get(spec.direction, "")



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
    tuned: bool = False
    first_tuned: bool = False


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
    tuned: tuple[str, ...]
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
    table_no = spec.number
    proto_tasks = sorted(
        (t for t, m in tasks_meta.items() if m.get("protocol") == spec.protocol
         and (table_no == 0 or m.get("paper_table", table_no) == table_no)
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
    seen_reference = seen_tuned = False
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
        tuned = is_tuned(methods_meta, m)
        rows.append(TexRow(m, ref, ref and not seen_reference and bool(rows), tuple(cells),
                           tuned, tuned and not seen_tuned and bool(rows)))
        seen_reference = seen_reference or ref
        seen_tuned = seen_tuned or tuned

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
        tuned=tuple(r.method for r in rows if r.tuned),
        n_min=min(ns) if ns else 0,
        n_max=max(ns) if ns else 0,
        unavailable_notes=unavailable,
        not_applicable=not_applicable,
        not_applicable_why=NOT_APPLICABLE_WHY.get(spec.protocol, ""),
    )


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
