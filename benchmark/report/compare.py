"""Paper vs reproduced: the paper's Tables 1-3 next to our numbers, and its claims checked.

For each paper table (:data:`benchmark.paper.PAPER_TABLES`) this builds

* a comparison table: one row per (dataset, metric), one column pair (paper, ours) per paper
  method; ours is ``mean +- sample std`` over seeds with the seed count, from the task whose
  ``paper_table`` is the table's number and whose dataset's paper name
  (``DATASETS[id].paper_name``) is the column's dataset -- tasks without ``paper_table``
  (sanity tasks) never count -- and whose control is the comparison's: the paper's own
  comparison uses the *ceiling*-control tasks (the paper's semantics) only; the same
  comparison against the *direct*-control tasks (beyond the paper) is a separate table, so a
  direct-control result never stands in for the paper's setting;
* one *claim* per pair of methods the paper orders in a column: the paper printed
  ``PS-AIRL 120.9 < CFM-RS 173.0`` for HZ-1 Pos, so it claims PS-AIRL is better there. The
  claim is checked with our percentile-bootstrap intervals:

  ``holds``         our intervals are disjoint and in the paper's order;
  ``reversed``      our intervals are disjoint and in the opposite order;
  ``inconclusive``  the intervals overlap (touching counts as overlap), or a method has fewer
                    than 2 seeds (one seed gives a point, not an interval);
  ``not measured``  we have no result for one of the two methods on that task (or no task).

  Its line reads, e.g.::

    PS-AIRL < CFM-RS on HZ-1 Pos: paper yes (120.9 vs 173.0); ours: reversed
    (12.1 [10.2, 14.0] n=3 vs 8.3 [7.9, 8.8] n=3)

  where ``<`` means "better than" for a lower-is-better metric and ``>`` for a
  higher-is-better one. Pairs the paper prints as equal make no claim.

Everything is formatted here (views are frozen dataclasses of strings) so templates only lay
things out, and iteration follows the paper's own row and column order: deterministic.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from benchmark.metric_registry import get_metric
from benchmark.paper import PAPER_TABLES, TABLE1_IMPROVEMENT, PaperTable, our_method_names
from benchmark.report.common import (
    CONTROL_ORDER,
    MISSING,
    Meta,
    Stat,
    StatIndex,
    data_value,
    format_std,
    format_value,
    order_methods,
    paper_dataset_name,
    protocol_title,
    task_available,
    task_control,
    task_sort_key,
)

#: Verdicts in the order their counts are printed.
VERDICTS: tuple[str, ...] = ("holds", "reversed", "inconclusive", "not measured")

#: Minimum seeds per method before an interval can decide a claim.
MIN_SEEDS = 2


@dataclass(frozen=True)
class PaperCell:
    """A published value as printed, with its sort key and the paper's bold."""

    text: str
    value: str
    bold: bool


@dataclass(frozen=True)
class OursCell:
    """Our ``mean +- std`` of one cell, with interval and seeds (or missing)."""

    missing: bool
    value: str = ""
    mean: str = ""
    std: str = ""
    ci_low: str = ""
    ci_high: str = ""
    n: int = 0


@dataclass(frozen=True)
class CompareRow:
    """One (dataset, metric) row of a comparison table."""

    dataset: str
    metric_label: str
    task_id: str
    task_href: str
    cells: tuple[tuple[PaperCell, OursCell], ...]
    improvement: tuple[str, str] | None


@dataclass(frozen=True)
class Claim:
    """One ordering the paper claims, checked against our results."""

    table: int
    dataset: str
    metric: str
    better: str
    worse: str
    verdict: str
    text: str


@dataclass(frozen=True)
class ComparisonTable:
    """Everything the HTML section and the LaTeX file of one paper table show.

    ``control`` is the control of the tasks compared (``"ceiling"`` for the paper's own
    comparison); ``anchor`` is the section's id in ``paper.html``; ``measured`` says whether
    any of our cells has a value; ``control_note`` is "" for ceiling control, else a caption
    sentence saying what our numbers are.
    """

    number: int
    control: str
    anchor: str
    measured: bool
    control_note: str
    paper_label: str
    label: str
    filename: str
    title: str
    paper_caption: str
    paper_note: str
    methods: tuple[str, ...]
    aliases: tuple[tuple[str, str], ...]
    rows: tuple[CompareRow, ...]
    has_improvement: bool
    claims: tuple[Claim, ...]
    counts: tuple[tuple[str, int], ...]
    counts_text: str
    extra_methods: tuple[str, ...]
    unavailable: tuple[str, ...]
    n_min: int
    n_max: int


def _fmt_stat(st: Stat, fmt: str) -> str:
    return (f"{format_value(st.mean, fmt)} [{format_value(st.ci_low, fmt)}, "
            f"{format_value(st.ci_high, fmt)}] n={st.n}")


def judge(better: Stat | None, worse: Stat | None, direction: str) -> tuple[str, str]:
    """Verdict on "``better`` is better than ``worse``" from our intervals.

    Args:
        better: Our statistic of the method the paper ranks better (None: not measured).
        worse: Our statistic of the method the paper ranks worse.
        direction: ``"min"`` (lower is better) or ``"max"``.

    Returns:
        ``(verdict, reason)``; the verdict is one of :data:`VERDICTS`, the reason is "" or a
        short phrase saying why a claim is inconclusive.
    """
    if better is None or worse is None or better.mean != better.mean or worse.mean != worse.mean:
        return "not measured", ""
    if better.n < MIN_SEEDS or worse.n < MIN_SEEDS:
        return "inconclusive", f"fewer than {MIN_SEEDS} seeds"
    if direction == "max":
        if better.ci_low > worse.ci_high:
            return "holds", ""
        if worse.ci_low > better.ci_high:
            return "reversed", ""
    else:
        if better.ci_high < worse.ci_low:
            return "holds", ""
        if worse.ci_high < better.ci_low:
            return "reversed", ""
    return "inconclusive", "intervals overlap"


def _column_task(table: PaperTable, dataset: str, tasks_meta: Meta,
                 control: str = "ceiling") -> str | None:
    """Our task of ``control`` for one dataset column of a paper table (available ones first),
    or None."""
    cands = [
        t for t, m in tasks_meta.items()
        if m.get("paper_table") == table.number and m.get("protocol") == table.protocol
        and paper_dataset_name(m) == dataset and task_control(tasks_meta, t) == control
    ]
    if not cands:
        return None
    return sorted(cands, key=lambda t: (not task_available(tasks_meta, t),
                                        task_sort_key(tasks_meta, t)))[0]


def _our_name(table: PaperTable, method: str, task: str | None, stats: StatIndex) -> str:
    """The first of our names for a paper row with any result on ``task`` (else the first)."""
    names = our_method_names(table.number, method)
    if task is not None:
        for name in names:
            if any((task, name, x) in stats for x in table.metrics):
                return name
    return names[0]


def _claims_for_column(
    table: PaperTable, dataset: str, metric: str, task: str | None,
    ours: Mapping[str, Stat | None], tasks_meta: Meta, control: str,
) -> list[Claim]:
    spec = get_metric(metric)
    sym = ">" if spec.direction == "max" else "<"
    sign = -1.0 if spec.direction == "max" else 1.0
    present = [m for m in table.methods if table.value(dataset, m, metric) is not None]
    # Paper rank, best first; ties keep the paper's row order (stable sort).
    ranked = sorted(present, key=lambda m: sign * float(table.value(dataset, m, metric) or 0.0))
    if task is None:
        # The paper's own comparison keeps its wording; the other names its control.
        kind = "task" if control == "ceiling" else f"{control} control task"
        why = f"no {kind} for {dataset} in paper Table {table.number}"
    elif not task_available(tasks_meta, task):
        why = f"{task} is not available"
    else:
        why = ""
    out: list[Claim] = []
    for i, b in enumerate(ranked):
        for w in ranked[i + 1:]:
            pb, pw = table.value(dataset, b, metric), table.value(dataset, w, metric)
            if pb == pw:
                continue
            verdict, reason = judge(ours.get(b), ours.get(w), spec.direction)
            if verdict == "not measured":
                missing = [m for m in (b, w) if ours.get(m) is None]
                detail = why or ("no result for " + " and ".join(missing))
            else:
                detail = (f"{_fmt_stat(ours[b], spec.fmt)} vs "  # type: ignore[arg-type]
                          f"{_fmt_stat(ours[w], spec.fmt)}")  # type: ignore[arg-type]
            text = (f"{b} {sym} {w} on {dataset} {spec.label}: paper yes "
                    f"({table.text(dataset, b, metric)} vs {table.text(dataset, w, metric)}); "
                    f"ours: {verdict}{', ' + reason if reason else ''} ({detail})")
            out.append(Claim(table.number, dataset, metric, b, w, verdict, text))
    return out


def _ours_cell(st: Stat | None, fmt: str) -> OursCell:
    if st is None:
        return OursCell(missing=True)
    return OursCell(False, data_value(st.mean), format_value(st.mean, fmt),
                    format_std(st, fmt), format_value(st.ci_low, fmt),
                    format_value(st.ci_high, fmt), st.n)


def _improvement(ours: Mapping[str, Stat | None]) -> str:
    """Our Table 1 "Improvement": 1 - PS-AIRL / best CFM, from our means (MISSING if any of the
    three is unmeasured or the baseline is not positive)."""
    ps, rs, ts = ours.get("PS-AIRL"), ours.get("CFM-RS"), ours.get("CFM-TS")
    if ps is None or rs is None or ts is None:
        return MISSING
    base = min(rs.mean, ts.mean)
    if not base > 0:
        return MISSING
    return format_value(100.0 * (1.0 - ps.mean / base), ".1f") + "%"


def build_comparison(
    table: PaperTable,
    stats: StatIndex,
    methods_meta: Meta,
    tasks_meta: Meta,
    task_hrefs: Mapping[str, str],
    control: str = "ceiling",
) -> ComparisonTable:
    """Build the comparison of one paper table with our aggregated results.

    Args:
        table: The paper table.
        stats: Our aggregated statistics, ``(task, method, metric) -> Stat``.
        methods_meta: Method metadata (for ordering the "also measured" list).
        tasks_meta: Task metadata with ``protocol``, ``dataset``, ``paper_table`` and
            ``control`` (missing: ``"direct"``).
        task_hrefs: Task id -> link to its page (relative to the page showing the table).
        control: Which tasks are ours: ``"ceiling"`` (the paper's semantics; the paper's own
            comparison) or ``"direct"`` (the same comparison beyond the paper).
    """
    rows: list[CompareRow] = []
    claims: list[Claim] = []
    ns: list[int] = []
    aliases: dict[str, str] = {}
    column_tasks: dict[str, str | None] = {d: _column_task(table, d, tasks_meta, control)
                                           for d in table.datasets}
    has_improvement = table.number == 1
    for dataset in table.datasets:
        task = column_tasks[dataset]
        names = {m: _our_name(table, m, task, stats) for m in table.methods}
        for m, name in names.items():
            if name != m:
                aliases[m] = name
        for metric in table.metrics:
            spec = get_metric(metric)
            ours: dict[str, Stat | None] = {
                m: (stats.get((task, names[m], metric)) if task is not None else None)
                for m in table.methods
            }
            ns += [st.n for st in ours.values() if st is not None]
            cells = tuple(
                (PaperCell(table.text(dataset, m, metric),
                           data_value(table.value(dataset, m, metric)),
                           (dataset, m, metric) in table.bold),
                 _ours_cell(ours[m], spec.fmt))
                for m in table.methods
            )
            improvement = None
            if has_improvement:
                paper_imp = TABLE1_IMPROVEMENT.get((dataset, metric))
                improvement = ("" if paper_imp is None else f"{paper_imp:.1f}%",
                               _improvement(ours))
            rows.append(CompareRow(dataset, spec.label, task or "",
                                   task_hrefs.get(task, "") if task else "", cells, improvement))
            claims += _claims_for_column(table, dataset, metric, task, ours, tasks_meta,
                                         control)

    used = {aliases.get(m, m) for m in table.methods}
    col_tasks = {t for t in column_tasks.values() if t is not None}
    extra = order_methods(
        (m for (t, m, x) in stats if t in col_tasks and x in table.metrics and m not in used),
        methods_meta,
    )
    unavailable = tuple(
        f"{d}: {t} is not available ("
        f"{str(tasks_meta[t].get('unavailable_reason') or 'no reason given').rstrip('.')})."
        for d, t in column_tasks.items() if t is not None and not task_available(tasks_meta, t)
        and not any((t, aliases.get(m, m), x) in stats for m in table.methods
                    for x in table.metrics)
    )
    counts = tuple((v, sum(c.verdict == v for c in claims)) for v in VERDICTS)
    # The paper's own comparison keeps its names; the direct-control one is suffixed so both
    # can sit side by side (files, labels, anchors).
    suffix = "" if control == "ceiling" else f"-{control}"
    title = f"Table {table.number}: {protocol_title(table.protocol).lower()}"
    return ComparisonTable(
        number=table.number,
        control=control,
        anchor=f"paper-table-{table.number}{suffix}",
        measured=any(not ours.missing for r in rows for _p, ours in r.cells),
        control_note="" if control == "ceiling" else _DIRECT_NOTE,
        paper_label=table.label,
        label=f"tab:learnsim-paper-vs-ours-{table.number}{suffix}",
        filename=f"paper_vs_ours_table{table.number}{suffix.replace('-', '_')}.tex",
        title=title if control == "ceiling" else f"{title} ({control} control)",
        paper_caption=table.caption,
        paper_note=table.note,
        methods=table.methods,
        aliases=tuple(sorted(aliases.items())),
        rows=tuple(rows),
        has_improvement=has_improvement,
        claims=tuple(claims),
        counts=counts,
        counts_text=", ".join(f"{n} {v}" for v, n in counts),
        extra_methods=tuple(extra),
        unavailable=unavailable,
        n_min=min(ns) if ns else 0,
        n_max=max(ns) if ns else 0,
    )


#: Caption sentence of a comparison against the direct-control tasks.
_DIRECT_NOTE = (
    "Ours here are direct-control results (the policy's speed is applied as is, SUMO's safety "
    "checks off; beyond the paper), not the paper's semantics."
)



def build_comparisons(
    stats: StatIndex, methods_meta: Meta, tasks_meta: Meta, task_hrefs: Mapping[str, str],
    control: str = "ceiling",
) -> tuple[ComparisonTable, ...]:
    """The comparisons of all paper tables against our ``control`` tasks, in table order."""
    if control not in CONTROL_ORDER:
        raise ValueError(f"build_comparisons(): unknown control {control!r}; expected one of "
                         f"{', '.join(CONTROL_ORDER)}")
    return tuple(build_comparison(PAPER_TABLES[k], stats, methods_meta, tasks_meta, task_hrefs,
                                  control)
                 for k in sorted(PAPER_TABLES))


def claims_text(tables: tuple[ComparisonTable, ...]) -> str:
    """All claims as plain text, one line each (``Table N: <claim>``), plus a count per table."""
    lines = ["# Paper claims checked against our results (generated by benchmark.report).",
             "# Verdicts: holds | reversed | inconclusive (intervals overlap, or < 2 seeds) | "
             "not measured.", ""]
    for t in tables:
        lines.append(f"## Table {t.number} ({t.paper_label}): {t.counts_text}")
        lines += [f"Table {t.number}: {c.text}" for c in t.claims]
        lines.append("")
    return "\n".join(lines)
