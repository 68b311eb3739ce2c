"""Pieces shared by the report's renderers: statistics lookup, formatting, escaping, ordering.

Kept apart from :mod:`benchmark.report.render` so the paper comparison
(:mod:`benchmark.report.compare`) can use them without an import cycle.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import pandas as pd

from benchmark.control import CONTROL_SPECS, CONTROLS, DEFAULT_CONTROL
from benchmark.datasets import DATASETS
from benchmark.protocols import protocols

#: Text of a cell without a value.
MISSING = "--"

def protocol_order() -> tuple[str, ...]:
    """Order in which protocols (and so task sections) appear: the registry's."""
    return tuple(protocols())


def protocol_title(name: str) -> str:
    """Human title of a protocol (its registry entry's), or the name itself if unknown."""
    p = protocols().get(name)
    return p.title if p is not None else (name or "unknown protocol")


#: Control semantics of a task, in the order their groups appear (:mod:`benchmark.control`:
#: ``ceiling`` is the paper's, ``direct`` goes beyond it). A task without a ``control`` key
#: is ``DEFAULT_CONTROL``: the tasks made before the key existed were all direct control.
CONTROL_ORDER: tuple[str, ...] = CONTROLS

#: Headings of the control groups of the HTML index (:data:`benchmark.control.CONTROL_SPECS`).
CONTROL_TITLES: dict[str, str] = {c.name: c.heading for c in CONTROL_SPECS}

#: One sentence per control saying what it means (task pages, index groups).
CONTROL_NOTES: dict[str, str] = {c.name: c.note for c in CONTROL_SPECS}

#: Caption sentence of every LaTeX table of direct-control tasks, so such a table is never
#: mistaken for the paper's (ceiling-control) one.
DIRECT_CONTROL_CAPTION = (
    "Direct control: the policy's speed is applied as is, SUMO's safety checks off; beyond "
    "the paper."
)

#: Name of the reference row that always commands the maximum speed. Under ceiling control it
#: shows what the safety layer alone achieves, so a learned method that does not beat it on a
#: trajectory task has learned nothing the safety layer does not give.
CONST_VMAX = "Const-Vmax"

#: Text of the marker on a method that does not beat :data:`CONST_VMAX`, and its legend.
CONST_VMAX_BADGE = "\u2264 Const-Vmax"
#: ``{metric}`` is the metric compared (or a phrase naming it).
CONST_VMAX_LEGEND = (
    "\u2264 Const-Vmax: the method does not beat the Const-Vmax reference row (always the "
    "maximum speed) on {metric}; a learned method that does not beat the constant max-speed "
    "policy has learned nothing the safety layer does not give."
)

#: Why a protocol leaves methods out, printed after its "not applicable" list. The paper
#: (Sec. 5.3 and 5.4) leaves the calibrated car-following models out of both reward
#: protocols; the methods say so by their ``protocols``, and this says why.
NOT_APPLICABLE_WHY: dict[str, str] = {
    "reward-recovery": (
        "As in the paper, calibrated car-following models are not scored here: fitted to the "
        "trajectories of a reward-optimal expert they take unreal parameters (the paper's "
        "example: a maximum acceleration of 10 m/s per s) and cannot recover the policy "
        "vehicles follow."
    ),
    "dynamics-transfer": (
        "As in the paper, calibrated car-following models are not scored here, for the reason "
        "given for reward recovery; nor do they learn a reward to retrain a policy on."
    ),
}

# --------------------------------------------------------------------------------------------
# Escaping and formatting
# --------------------------------------------------------------------------------------------

_LATEX_SPECIALS: dict[str, str] = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    # In the default OT1 font encoding these print as other glyphs (inverted ! and ?).
    "<": r"\textless{}",
    ">": r"\textgreater{}",
    "|": r"\textbar{}",
    # A blank line inside \caption{} or a table cell is a LaTeX error; a newline is a space.
    "\n": " ",
    "\r": " ",
    "→": r"$\rightarrow$",  # train -> test in generalization titles
}
_LATEX_TRANS = str.maketrans(_LATEX_SPECIALS)


def latex_escape(text: object) -> str:
    """Escape a string so LaTeX prints it literally.

    Translation is one pass over the characters, so the backslash inserted for ``&`` is never
    itself escaped again. ``None`` becomes the empty string.

    Args:
        text: Any value; non-strings are converted with ``str``.

    Returns:
        The escaped text, e.g. ``latex_escape("a_b & 5%")`` is ``a\\_b \\& 5\\%``.
    """
    if text is None:
        return ""
    return str(text).translate(_LATEX_TRANS)


class LatexSafe(str):
    """A string that is already valid LaTeX and must not be escaped again."""


def format_value(value: float, fmt: str) -> str:
    """Format a float with a metric's format spec, without a negative zero.

    Args:
        value: The number.
        fmt: A Python format spec such as ``".1f"``.

    Returns:
        The formatted number; ``-0.0`` rounds to ``"0.0"`` rather than ``"-0.0"`` so a tiny
        negative value does not look like a sign error.
    """
    text = format(float(value), fmt)
    if text.startswith("-") and not any(ch in "123456789" for ch in text):
        text = text[1:]
    return text


def format_std(st: Stat, fmt: str) -> str:
    """The sample sd of a cell as text, or ``""`` for a single seed, which has none.

    Every table prints ``mean ± sd`` only when this is not empty, so a one-seed cell shows
    its value alone rather than a misleading ``± 0.000``.
    """
    return "" if st.n == 1 else format_value(st.std, fmt)


def data_value(value: float | None) -> str:
    """Sort key of an HTML cell: a JavaScript-parsable number, or "" for a missing value."""
    if value is None or math.isnan(value):
        return ""
    if math.isinf(value):
        return "Infinity" if value > 0 else "-Infinity"
    return repr(float(value))


def slugify(text: str) -> str:
    """Lower-case ASCII slug for HTML ids, anchors and file names."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "item"


def unique_slugs(names: Iterable[str], prefix: str = "") -> dict[str, str]:
    """Map each name to a unique slug (``prefix-slug``); later duplicates get ``-2``, ``-3``."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for name in names:
        base = f"{prefix}-{slugify(name)}" if prefix else slugify(name)
        slug, k = base, 2
        while slug in used:
            slug, k = f"{base}-{k}", k + 1
        used.add(slug)
        out[name] = slug
    return out


# --------------------------------------------------------------------------------------------
# Aggregated statistics
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stat:
    """Aggregated statistic of one (task, method, metric); see :func:`aggregate`."""

    n: int
    mean: float
    std: float
    ci_low: float
    ci_high: float


StatIndex = Mapping[tuple[str, str, str], Stat]


def stat_index(agg: pd.DataFrame) -> dict[tuple[str, str, str], Stat]:
    """``(task, method, metric) -> Stat`` from the output of :func:`aggregate`."""
    return {
        (str(r.task_id), str(r.method), str(r.metric)): Stat(
            int(r.n), float(r.mean), float(r.std), float(r.ci_low), float(r.ci_high)
        )
        for r in agg.itertuples(index=False)
    }


# --------------------------------------------------------------------------------------------
# Ordering
# --------------------------------------------------------------------------------------------

Meta = Mapping[str, Mapping[str, Any]]


def is_reference(methods_meta: Meta, method: str) -> bool:
    """Whether a method is a reference row (Expert, ...), never ranked."""
    return bool(methods_meta.get(method, {}).get("reference", False))


def is_tuned(methods_meta: Meta, method: str) -> bool:
    """Whether a method is a tuned variant (``Method.tuned``): its own group, never ranked
    among the paper's methods."""
    return bool(methods_meta.get(method, {}).get("tuned", False))


def is_ranked(methods_meta: Meta, method: str) -> bool:
    """Whether a method competes for "best": a paper method, not a reference or tuned row."""
    return not is_reference(methods_meta, method) and not is_tuned(methods_meta, method)


def method_sort_key(methods_meta: Meta, method: str) -> tuple[bool, bool, float, str, str]:
    """The paper's methods first, then tuned variants, then reference rows (Expert, ...);
    then the optional integer ``order`` key of the method metadata; then the name
    (case-insensitive, then exact)."""
    meta = methods_meta.get(method, {})
    order = meta.get("order")
    return (
        is_reference(methods_meta, method),
        is_tuned(methods_meta, method),
        float(order) if isinstance(order, (int, float)) else math.inf,
        method.casefold(),
        method,
    )


def order_methods(methods: Iterable[str], methods_meta: Meta) -> list[str]:
    """Distinct methods in display order (see :func:`method_sort_key`)."""
    return sorted(set(methods), key=lambda m: method_sort_key(methods_meta, m))


def dataset_rank(dataset: str) -> tuple[int, str]:
    """Paper order of datasets (HZ-1, HZ-2, HZ-3, GD, LA = registry order), unknown ones last."""
    ids = list(DATASETS)
    return (ids.index(dataset) if dataset in ids else len(ids), dataset)


def task_control(tasks_meta: Meta, task_id: str) -> str:
    """A task's control semantics, ``"ceiling"`` or ``"direct"``.

    A task without metadata or without a ``control`` key is :data:`DEFAULT_CONTROL`; an
    unknown value is kept as it is (it sorts after the known ones) rather than hidden.
    """
    return str(tasks_meta.get(task_id, {}).get("control") or DEFAULT_CONTROL)


def control_rank(control: str) -> int:
    """Position of a control's group (:data:`CONTROL_ORDER`), unknown controls last."""
    return CONTROL_ORDER.index(control) if control in CONTROL_ORDER else len(CONTROL_ORDER)


def task_sort_key(tasks_meta: Meta,
                  task_id: str) -> tuple[int, int, tuple[int, str], tuple[int, str], str]:
    """Control order (ceiling first), protocol order, the paper's dataset order, that of
    the test dataset (generalization; the same for every other task), the id."""
    meta = tasks_meta.get(task_id, {})
    protocol = str(meta.get("protocol", ""))
    order = protocol_order()
    p_rank = order.index(protocol) if protocol in order else len(order)
    return (control_rank(task_control(tasks_meta, task_id)), p_rank,
            dataset_rank(str(meta.get("dataset", ""))),
            dataset_rank(str(meta.get("test_dataset") or "")), task_id)


def task_title(tasks_meta: Meta, task_id: str) -> str:
    """Human title of a task: its dataset's paper name, else the dataset, else the id; a
    task with a test dataset (generalization) is ``"<train> → <test>"``."""
    meta = tasks_meta.get(task_id, {})
    title = str(meta.get("paper_name") or meta.get("dataset") or task_id)
    test = meta.get("test_dataset")
    if test:
        ds = DATASETS.get(str(test))
        title += f" → {(ds.paper_name if ds is not None else '') or test}"
    return title


def task_available(tasks_meta: Meta, task_id: str) -> bool:
    """Whether a task's protocol is implemented (tasks without metadata are)."""
    return bool(tasks_meta.get(task_id, {}).get("available", True))


def paper_dataset_name(meta: Mapping[str, Any]) -> str:
    """The paper's name of a task's dataset: ``DATASETS[id].paper_name``, else the metadata's
    ``paper_name``, else ""."""
    ds = DATASETS.get(str(meta.get("dataset", "")))
    if ds is not None and ds.paper_name:
        return ds.paper_name
    return str(meta.get("paper_name") or "")
