"""The PS-AIRL paper's published numbers (Zheng et al., IJCAI 2021, Tables 1-3).

Typed in by hand from the paper's LaTeX source, ``/work/shared/paper/000_53ef194ab14f9563.txt``
(file ``LearnSim/experiment.tex`` inside it):

* Table 1 -- ``\\label{tab:Exp1}``: RMSE of position (m) and speed (m/s), trajectory simulation.
  Only CFM-RS, CFM-TS and PS-AIRL have numbers; the paper shows BC, DeepIRL and MA-GAIL on
  the same task only in a bar chart (``fig:exp1-learning``) whose image is not in the source,
  so they have no entry here.
* Table 2 -- ``\\label{tab:Exp2}``: achieved hand-crafted reward, reward recovery (all rows).
* Table 3 -- ``\\label{tab:Exp3}``: reward under the changed dynamics (all rows); the suffix
  ``(D)`` marks a policy applied directly, without re-training on the learned reward.

Values are keyed by ``(paper dataset name, paper method name, metric)`` per table, with the
metric names of :mod:`benchmark.metric_registry` (``rmse_position``, ``rmse_speed``,
``mean_reward``), because Tables 2 and 3 report the same metric for the same (dataset,
method) pairs. The values are the strings the paper prints, parsed with ``float``; ``digits``
keeps how many decimals it printed, so a comparison table can show them exactly as published.

Nothing here depends on SUMO or on results; it is data plus small lookup helpers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

#: The LaTeX source the numbers were copied from.
PAPER_SOURCE = "/work/shared/paper/000_53ef194ab14f9563.txt"

#: Short citation key of the paper (as in the methods' BibTeX).
PAPER_CITE_KEY = "zheng2021objective"


@dataclass(frozen=True)
class PaperTable:
    """One results table of the paper.

    Attributes:
        number: Table number in the paper (1, 2, 3).
        label: The table's ``\\label`` in the LaTeX source.
        protocol: Our protocol that reproduces it (see ``tasks.yaml``).
        caption: The paper's caption, lightly de-LaTeXed.
        datasets: Column datasets in the paper's order (paper names, e.g. ``HZ-1``).
        metrics: Metrics per dataset, in the paper's sub-column order.
        methods: Row methods in the paper's order (paper names).
        values: ``(dataset, method, metric) -> value`` as printed.
        digits: Decimals the paper printed for each metric.
        bold: Cells the paper set in bold (its claimed best per column).
        note: What the table leaves out or how its rows are to be read (plain text).
    """

    number: int
    label: str
    protocol: str
    caption: str
    datasets: tuple[str, ...]
    metrics: tuple[str, ...]
    methods: tuple[str, ...]
    values: Mapping[tuple[str, str, str], float]
    digits: Mapping[str, int]
    bold: frozenset[tuple[str, str, str]] = field(default_factory=frozenset)
    note: str = ""

    def value(self, dataset: str, method: str, metric: str) -> float | None:
        """The published value, or None when the paper has no such cell."""
        return self.values.get((dataset, method, metric))

    def text(self, dataset: str, method: str, metric: str) -> str:
        """The published value printed with the paper's number of decimals ("" if none)."""
        v = self.value(dataset, method, metric)
        return "" if v is None else f"{v:.{self.digits[metric]}f}"


def _grid(datasets: tuple[str, ...], metrics: tuple[str, ...],
          rows: Mapping[str, tuple[float, ...]]) -> dict[tuple[str, str, str], float]:
    """Expand rows of a table (values in dataset-major, metric-minor order) into cells."""
    out: dict[tuple[str, str, str], float] = {}
    for method, values in rows.items():
        cols = [(d, m) for d in datasets for m in metrics]
        if len(values) != len(cols):
            raise ValueError(f"paper row {method!r}: {len(values)} values for {len(cols)} columns")
        for (d, m), v in zip(cols, values, strict=True):
            out[(d, method, m)] = v
    return out


_T1_DATASETS = ("HZ-1", "HZ-2", "HZ-3", "GD", "LA")
_T1_METRICS = ("rmse_position", "rmse_speed")
# Table 1 (tab:Exp1), rows "CFM-RS", "CFM-TS", "\ours"; per dataset: Pos, Speed.
_T1_ROWS: dict[str, tuple[float, ...]] = {
    "CFM-RS": (173.0, 5.3, 153.0, 5.6, 129.0, 5.7, 286.0, 5.3, 1280.9, 10.3),
    "CFM-TS": (188.3, 5.8, 147.0, 6.1, 149.0, 6.1, 310.0, 5.5, 1294.7, 10.8),
    "PS-AIRL": (120.9, 4.5, 41.0, 2.1, 10.7, 1.1, 45.6, 1.0, 681.5, 5.1),
}

#: Table 1's "Improvement" row: PS-AIRL's relative RMSE reduction over the better CFM, in
#: percent, as printed (``(dataset, metric) -> percent``). It is derived from the rows above
#: (e.g. HZ-1 Pos: 1 - 120.9 / 173.0 = 30.1%), kept so a report can set ours beside it. One
#: printed cell does not follow from the rows: HZ-2 Speed reads 47.6% where 1 - 2.1 / 5.6 is
#: 62.5%; it is kept as published (tests/unit/test_report.py pins this as the only mismatch).
TABLE1_IMPROVEMENT: dict[tuple[str, str], float] = {
    (d, m): v
    for (d, m), v in zip(
        [(d, m) for d in _T1_DATASETS for m in _T1_METRICS],
        (30.1, 15.1, 72.1, 47.6, 91.7, 80.7, 84.1, 81.1, 46.8, 50.5),
        strict=True,
    )
}

_T23_DATASETS = ("HZ-1", "HZ-2", "HZ-3", "GD")
_REWARD = ("mean_reward",)
# Table 2 (tab:Exp2): rows \bc, \deepirl, \gail, \ours, Expert.
_T2_ROWS: dict[str, tuple[float, ...]] = {
    "BC": (-0.345, -0.277, -0.248, -0.349),
    "DeepIRL": (-0.586, -0.238, -0.311, -0.360),
    "MA-GAIL": (-0.524, -0.210, -0.228, -0.181),
    "PS-AIRL": (-0.173, -0.203, -0.201, -0.161),
    "Expert": (-0.060, -0.052, -0.062, -0.065),
}
# Table 3 (tab:Exp3): rows \bc ($\mathcal{D}$), \deepirl, \gail, \ours ($\mathcal{D}$), \ours.
_T3_ROWS: dict[str, tuple[float, ...]] = {
    "BC (D)": (-0.406, -0.322, -0.336, -0.681),
    "DeepIRL": (-0.586, -0.288, -0.362, -0.369),
    "MA-GAIL": (-0.483, -0.243, -0.337, -0.175),
    "PS-AIRL (D)": (-0.448, -0.254, -0.321, -0.598),
    "PS-AIRL": (-0.384, -0.192, -0.248, -0.161),
}


def _bold_row(method: str, datasets: tuple[str, ...], metrics: tuple[str, ...],
              ) -> frozenset[tuple[str, str, str]]:
    return frozenset((d, method, m) for d in datasets for m in metrics)


#: The paper's Tables 1-3 by number.
PAPER_TABLES: dict[int, PaperTable] = {
    1: PaperTable(
        number=1, label="tab:Exp1", protocol="trajectory",
        caption="Performance comparison of PS-AIRL with state-of-art methods in terms of RMSE "
                "of recovered vehicle position (m) and speed (m/s).",
        datasets=_T1_DATASETS, metrics=_T1_METRICS, methods=tuple(_T1_ROWS),
        values=_grid(_T1_DATASETS, _T1_METRICS, _T1_ROWS),
        digits={"rmse_position": 1, "rmse_speed": 1},
        bold=_bold_row("PS-AIRL", _T1_DATASETS, _T1_METRICS),
        note="BC, DeepIRL and MA-GAIL are compared on this task only in a figure of the paper "
             "(fig:exp1-learning) whose data is not published, so the paper gives no numbers "
             "for them here.",
    ),
    2: PaperTable(
        number=2, label="tab:Exp2", protocol="reward-recovery",
        caption="Achieved reward of different imitation learning methods. Higher reward "
                "indicates better imitation of the expert.",
        datasets=_T23_DATASETS, metrics=_REWARD, methods=tuple(_T2_ROWS),
        values=_grid(_T23_DATASETS, _REWARD, _T2_ROWS),
        digits={"mean_reward": 3},
        bold=_bold_row("PS-AIRL", _T23_DATASETS, _REWARD),
        note="CFM-based methods are left out by the paper (Sec. 5.3); Expert is the upper "
             "bound the methods imitate.",
    ),
    3: PaperTable(
        number=3, label="tab:Exp3", protocol="dynamics-transfer",
        caption="Reward under new dynamics. BC (D) and PS-AIRL (D) mean directly applying the "
                "learned policy. The other methods use the learned reward to retrain a policy "
                "under new dynamics.",
        datasets=_T23_DATASETS, metrics=_REWARD, methods=tuple(_T3_ROWS),
        values=_grid(_T23_DATASETS, _REWARD, _T3_ROWS),
        digits={"mean_reward": 3},
        bold=_bold_row("PS-AIRL", _T23_DATASETS, _REWARD),
        note="Max acceleration/deceleration change from 2/4 to 5/5 m/s^2 (Sec. 5.4).",
    ),
}

#: Our method names that stand for a paper row, tried in order (default: the same name).
#: BC has no reward to re-train on, so our BC is the paper's directly transferred "BC (D)".
#: A directly transferred PS-AIRL must be registered under the name "PS-AIRL (D)".
OUR_METHOD_NAMES: dict[tuple[int, str], tuple[str, ...]] = {
    (3, "BC (D)"): ("BC (D)", "BC"),
}


def our_method_names(table: int, paper_method: str) -> tuple[str, ...]:
    """Our method names that can stand for a paper row, in order of preference."""
    return OUR_METHOD_NAMES.get((table, paper_method), (paper_method,))


def paper_value(table: int, dataset: str, method: str, metric: str) -> float | None:
    """The published value of one cell of Table ``table``, or None if the paper has none.

    Args:
        table: 1, 2 or 3.
        dataset: Paper dataset name, e.g. ``"HZ-1"``.
        method: Paper method name, e.g. ``"PS-AIRL"`` or ``"BC (D)"``.
        metric: ``rmse_position``, ``rmse_speed`` or ``mean_reward``.

    Raises:
        KeyError: for a table number the paper does not have.
    """
    return PAPER_TABLES[table].value(dataset, method, metric)


__all__ = ["OUR_METHOD_NAMES", "PAPER_CITE_KEY", "PAPER_SOURCE", "PAPER_TABLES", "PaperTable",
           "TABLE1_IMPROVEMENT", "our_method_names", "paper_value"]
