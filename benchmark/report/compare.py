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
  paper's own argued orderings -- PS-AIRL against each other method (Table 3's "PS-AIRL
  (D)" included; never against the Expert, the bound all imitate) -- are the claims; every
  other ordering it happens to print (CFM-RS vs CFM-TS) is shown as *information* and
  counts in no verdict. A claim is checked with a paired test over the
  evaluation seeds both methods share (:mod:`benchmark.report.paired`: mean paired
  difference with a bootstrap interval, exact one-sided sign-flip p-value, probability of
  improvement), Holm-corrected within the paper table's family of measured claims:

  ``holds``         the corrected p-value of "better, as the paper says" is below 0.05;
  ``reversed``      the corrected p-value of "worse" is below 0.05;
  ``inconclusive``  neither, with the seeds this effect would need (or fewer than 2 pairs);
  ``not measured``  we have no result for one of the two methods on that task (or no task).

  Its line reads, e.g.::

    PS-AIRL < CFM-RS on HZ-1 Pos: paper yes (120.9 vs 173.0); ours: inconclusive (paired
    diff 52.1 [49.7, 54.4], p better/worse 0.125/1 (Holm 0.25/1), P(better)=1.00, n=3;
    PS-AIRL 120.9 vs CFM-RS 173.0; needs >= 6 seeds)

  where ``<`` means "better than" for a lower-is-better metric and ``>`` for a
  higher-is-better one. Pairs the paper prints as equal make no claim. Where the task
  reports safety metrics, the line adds both methods' red-light violations, collisions and
  unfinished vehicles, and a win of a method that broke far more of them than the other
  is labelled as bought with them.

Everything is formatted here (views are frozen dataclasses of strings) so templates only lay
things out, and iteration follows the paper's own row and column order: deterministic.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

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
from benchmark.report.paired import ALPHA, PairedTest, holm, paired_test, seeds_needed

#: Verdicts in the order their counts are printed.
VERDICTS: tuple[str, ...] = ("holds", "reversed", "inconclusive", "not measured")

#: Minimum paired seeds before a test can decide a claim.
MIN_SEEDS = 2

#: Per-seed results: ``(task, method, metric) -> {evaluation seed: value}``.
SeedIndex = Mapping[tuple[str, str, str], Mapping[int, float]]

#: Safety metrics shown beside a claim, with their short labels.
SAFETY_METRICS: tuple[tuple[str, str], ...] = (
    ("red_light_violations", "red lights"), ("collisions", "collisions"),
    ("unfinished_vehicles", "unfinished"))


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
    """One ordering the paper prints, checked against our results.

    ``argued`` is True for the paper's own claims (:func:`is_argued`); other orderings are
    information and count in no verdict. ``test`` is the
    paired test (None: not measured), ``p_adjusted`` its Holm-corrected p-value of the
    verdict's direction within the table's family of argued claims (the raw p-value for
    information).
    """

    table: int
    dataset: str
    metric: str
    better: str
    worse: str
    verdict: str
    text: str
    argued: bool = True
    test: PairedTest | None = None
    p_adjusted: float | None = None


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


def is_argued(better: str, worse: str) -> bool:
    """Whether the paper argues this ordering: PS-AIRL against another method (its text
    argues PS-AIRL's wins, Table 3's "PS-AIRL (D)" included: direct transfer "fails to
    generalize"). The Expert is the bound every method imitates, not a rival, and the
    orderings among the baselines are never argued: those are information."""
    return "PS-AIRL" in (better, worse) and "Expert" not in (better, worse)


def _verdict(test: PairedTest | None, p_better: float, p_worse: float) -> tuple[str, str]:
    """``(verdict, reason)`` from a paired test and its (corrected) one-sided p-values."""
    if test is None:
        return "not measured", ""
    if test.n < MIN_SEEDS:
        return "inconclusive", f"fewer than {MIN_SEEDS} paired seeds"
    if p_better < ALPHA:
        return "holds", ""
    if p_worse < ALPHA:
        return "reversed", ""
    return "inconclusive", ""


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
    names: Mapping[str, str], values: SeedIndex | None,
) -> list[Claim]:
    """The orderings the paper prints in one column, each with its paired test (verdicts
    and texts are set by :func:`_finalize` once the table's family is known)."""
    spec = get_metric(metric)
    sign = -1.0 if spec.direction == "max" else 1.0
    present = [m for m in table.methods if table.value(dataset, m, metric) is not None]
    # Paper rank, best first; ties keep the paper's row order (stable sort).
    ranked = sorted(present, key=lambda m: sign * float(table.value(dataset, m, metric) or 0.0))
    out: list[Claim] = []
    for i, b in enumerate(ranked):
        for w in ranked[i + 1:]:
            if table.value(dataset, b, metric) == table.value(dataset, w, metric):
                continue
            test = None
            if task is not None and values is not None:
                vb = values.get((task, names[b], metric))
                vw = values.get((task, names[w], metric))
                if vb and vw:
                    test = paired_test(vb, vw, spec.direction,
                                       key=f"{task}\x1f{b}\x1f{w}\x1f{metric}")
            out.append(Claim(table.number, dataset, metric, b, w, "", "",
                             argued=is_argued(b, w), test=test))
    return out


def _why_missing(table: PaperTable, dataset: str, task: str | None, tasks_meta: Meta,
                 control: str, c: Claim, ours: Mapping[str, Stat | None]) -> str:
    if task is None:
        # The paper's own comparison keeps its wording; the other names its control.
        kind = "task" if control == "ceiling" else f"{control} control task"
        return f"no {kind} for {dataset} in paper Table {table.number}"
    if not task_available(tasks_meta, task):
        return f"{task} is not available"
    missing = [m for m in (c.better, c.worse) if ours.get(m) is None]
    if missing:
        return "no result for " + " and ".join(missing)
    return "no shared evaluation seeds"


def _safety_text(task: str | None, names: Mapping[str, str], stats: StatIndex, b: str,
                 w: str) -> tuple[str, str]:
    """``(safety summary, "bought with ..." label)`` of two methods on a task ("" if the
    task reports no safety metric)."""
    if task is None:
        return "", ""
    parts, bought = [], []
    for m in (b, w):
        got = [(label, stats.get((task, names[m], key))) for key, label in SAFETY_METRICS]
        shown = [f"{format_value(st.mean, '.0f')} {label}" for label, st in got if st is not None]
        if shown:
            parts.append(f"{m} {', '.join(shown)}")
    for key, label in SAFETY_METRICS[:2]:  # red lights and collisions buy a score
        sb, sw = stats.get((task, names[b], key)), stats.get((task, names[w], key))
        if sb is not None and sw is not None and sb.mean > max(10.0, 2.0 * sw.mean):
            bought.append(f"{format_value(sb.mean, '.0f')} {label}")
    return ("; safety: " + "; ".join(parts)) if parts else "", " and ".join(bought)


def _finalize(claims: list[Claim], table: PaperTable, columns: Mapping[tuple[str, str], Any],
              stats: StatIndex, tasks_meta: Meta, control: str) -> list[Claim]:
    """Holm-correct the table's family of measured argued claims, then set each claim's
    verdict and text (information orderings keep their raw p-values)."""
    family = [i for i, c in enumerate(claims) if c.argued and c.test is not None]
    adj_better = holm([claims[i].test.p_better for i in family])  # type: ignore[union-attr]
    adj_worse = holm([claims[i].test.p_worse for i in family])  # type: ignore[union-attr]
    adjusted = {i: (adj_better[k], adj_worse[k]) for k, i in enumerate(family)}
    out: list[Claim] = []
    for i, c in enumerate(claims):
        spec = get_metric(c.metric)
        sym = ">" if spec.direction == "max" else "<"
        task, names, ours = columns[(c.dataset, c.metric)]
        t = c.test
        if t is None:
            pb = pw = 1.0
        elif c.argued:
            pb, pw = adjusted[i]
        else:
            pb, pw = t.p_better, t.p_worse
        verdict, reason = _verdict(t, pb, pw)
        p_adj = None if t is None else (pw if verdict == "reversed" else pb)
        if t is None:
            detail = _why_missing(table, c.dataset, task, tasks_meta, control, c, ours)
        else:
            f = spec.fmt
            corrected = (f" (Holm {_p(pb)}/{_p(pw)})" if c.argued else " (not corrected)")
            detail = (f"paired diff {format_value(t.mean_diff, f)} "
                      f"[{format_value(t.ci_low, f)}, {format_value(t.ci_high, f)}], "
                      f"p better/worse {_p(t.p_better)}/{_p(t.p_worse)}{corrected}, "
                      f"P(better)={t.prob_improvement:.2f}, n={t.n}; "
                      f"{c.better} {_mean(ours, c.better, f)} vs {c.worse} "
                      f"{_mean(ours, c.worse, f)}")
            if verdict == "inconclusive" and t.n >= MIN_SEEDS:
                need = seeds_needed(t, len(family) if c.argued else 1)
                detail += (f"; needs >= {need} seeds" if need
                           else "; no difference observed" if abs(t.mean_diff) < 1e-12
                           else "; the observed difference is the other way")
            safety, bought = _safety_text(task, names, stats, c.better, c.worse)
            if verdict == "holds" and bought:
                reason = f"won with {bought}"
            detail += safety
        kind = "" if c.argued else "[information] "
        text = (f"{kind}{c.better} {sym} {c.worse} on {c.dataset} {spec.label}: paper yes "
                f"({table.text(c.dataset, c.better, c.metric)} vs "
                f"{table.text(c.dataset, c.worse, c.metric)}); "
                f"ours: {verdict}{', ' + reason if reason else ''} ({detail})")
        out.append(replace(c, verdict=verdict, text=text, p_adjusted=p_adj))
    return out


def _p(p: float | None) -> str:
    return "-" if p is None else f"{p:.3g}"


def _mean(ours: Mapping[str, Stat | None], m: str, fmt: str) -> str:
    st = ours.get(m)
    return MISSING if st is None else format_value(st.mean, fmt)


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
    values: SeedIndex | None = None,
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
        values: Our per-seed results, which the claims' paired tests need (None: every
            claim is "not measured").
    """
    rows: list[CompareRow] = []
    columns: dict[tuple[str, str], Any] = {}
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
            columns[(dataset, metric)] = (task, names, ours)
            claims += _claims_for_column(table, dataset, metric, task, names, values)
    claims = _finalize(claims, table, columns, stats, tasks_meta, control)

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
    argued = [c for c in claims if c.argued]
    counts = tuple((v, sum(c.verdict == v for c in argued)) for v in VERDICTS)
    n_info = len(claims) - len(argued)
    n_tested = sum(c.test is not None for c in argued)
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
        counts_text=(", ".join(f"{n} {v}" for v, n in counts)
                     + f" (paired tests, Holm-corrected over {n_tested} measured claim"
                     + ("s" if n_tested != 1 else "") + ")"
                     + (f"; {n_info} other ordering{'s' if n_info != 1 else ''} as "
                        "information" if n_info else "")),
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
    control: str = "ceiling", values: SeedIndex | None = None,
) -> tuple[ComparisonTable, ...]:
    """The comparisons of all paper tables against our ``control`` tasks, in table order."""
    if control not in CONTROL_ORDER:
        raise ValueError(f"build_comparisons(): unknown control {control!r}; expected one of "
                         f"{', '.join(CONTROL_ORDER)}")
    return tuple(build_comparison(PAPER_TABLES[k], stats, methods_meta, tasks_meta, task_hrefs,
                                  control, values)
                 for k in sorted(PAPER_TABLES))


def claims_text(tables: tuple[ComparisonTable, ...]) -> str:
    """All claims as plain text, one line each (``Table N: <claim>``), plus a count per table."""
    lines = ["# Paper claims checked against our results (generated by benchmark.report).",
             "# Claims are the paper's argued orderings (PS-AIRL against each other method but "
             "the Expert); other printed",
             "# orderings are [information]. Each is a paired test over shared evaluation "
             "seeds: mean paired difference",
             "# (> 0: the paper's better method did better) with a 95 % bootstrap interval, "
             "exact one-sided sign-flip p,",
             "# Holm-corrected within the table, and P(better), the share of seeds it won.",
             "# Verdicts: holds (corrected p < 0.05) | reversed (the other way, p < 0.05) | "
             "inconclusive (with the seeds",
             "# the effect would need) | not measured. With n seeds the smallest p is 2^-n: "
             "3 seeds can never reach 0.05,", "# and a table's ~20 claims need 9 (the paper "
             "profile's seeds) to hold after Holm.", ""]
    for t in tables:
        lines.append(f"## Table {t.number} ({t.paper_label}): {t.counts_text}")
        lines += [f"Table {t.number}: {c.text}" for c in t.claims]
        lines.append("")
    return "\n".join(lines)
