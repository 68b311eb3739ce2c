"""What the LaTeX tables and the HTML pages share: best methods, inapplicable methods, templates.

Both view builders (:mod:`benchmark.report.latex`, :mod:`benchmark.report.html`) mark the
best mean of a metric and list the methods that declare they do not apply to a protocol; the
rule must be the same in the paper tables and on the site, so it lives here once.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from benchmark.metric_registry import get_metric
from benchmark.protocols import get_protocol
from benchmark.report.common import (
    Meta,
    Stat,
    is_ranked,
    order_methods,
)

#: Directory holding the Jinja templates (resolved relative to this file, not the CWD).
TEMPLATE_DIR: Path = Path(__file__).resolve().parent / "templates"


def _not_applicable(methods_meta: Meta, protocol: str, shown: Iterable[str]) -> list[str]:
    """Methods that declare ``protocols`` without ``protocol`` and have no row shown.

    A method whose metadata has no ``protocols`` key is assumed to apply everywhere, and a
    method with results is shown even if it declares otherwise: data is never hidden. A
    registered protocol decides by its own rule (``same_methods_as``:
    :meth:`benchmark.protocols.base.Protocol.admits`).
    """
    shown_set = set(shown)
    def admits(declared: tuple[str, ...]) -> bool:
        try:
            return get_protocol(protocol).admits(declared)
        except KeyError:  # results of a protocol no longer registered: its name alone
            return protocol in declared

    out = [
        m for m, meta in methods_meta.items()
        if "protocols" in meta and not admits(tuple(meta.get("protocols") or ()))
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
    """Methods with the best mean (all of them on a tie), reference and tuned rows excluded."""
    spec = get_metric(metric)
    if spec.direction == "none":
        return set()
    vals = {
        m: stats[(task_id, m, metric)].mean
        for m in methods
        if (task_id, m, metric) in stats and is_ranked(methods_meta, m)
        and not math.isnan(stats[(task_id, m, metric)].mean)
    }
    if not vals:
        return set()
    best = min(vals.values()) if spec.direction == "min" else max(vals.values())
    return {m for m, v in vals.items() if v == best}
