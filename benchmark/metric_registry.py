"""The one registry of metrics: name, unit, direction and how to print them.

Every table, leaderboard and regression check reads metric metadata from here, so a metric's
direction ("min" means lower is better) and unit are defined exactly once.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Literal

from benchmark import realism
from benchmark.protocols import protocols

Direction = Literal["min", "max", "none"]


@dataclass(frozen=True)
class MetricSpec:
    """Metadata of one metric.

    Attributes:
        name: Identifier used in tasks.yaml and in result rows.
        label: Short human label for table headers (plain text; templates escape it).
        unit: Unit string, e.g. "m" or "m/s"; empty when dimensionless.
        direction: "min" if lower is better, "max" if higher is better, "none" if neither
            (descriptive statistics such as travel time).
        description: One sentence saying exactly what is measured.
        fmt: Python format spec used when printing a value, e.g. ".1f".
    """

    name: str
    label: str
    unit: str
    direction: Direction
    description: str
    fmt: str = ".3f"

    def better(self, a: float, b: float) -> bool:
        """Return True if value ``a`` is strictly better than ``b`` under this metric."""
        if self.direction == "min":
            return a < b
        if self.direction == "max":
            return a > b
        return False


def _realism_specs() -> list[MetricSpec]:
    """One metric per distance and feature of :mod:`benchmark.realism`."""
    out = []
    for f in realism.FEATURES:
        units = {"w1": f.unit, "ks": "", "energy": f"({f.unit})^1/2" if f.unit else ""}
        names = {"w1": ("W1", "Wasserstein-1 distance"), "ks": ("KS", "Kolmogorov-Smirnov statistic"),
                 "energy": ("E", "Energy distance")}
        for d in realism.DISTANCES:
            short, long = names[d]
            out.append(MetricSpec(
                realism.metric_name(d, f.name), f"{f.label} {short}", units[d], "min",
                f"{long} between the run's and the expert's distribution of "
                f"{f.label.lower()}: {f.description}.",
                ".3f" if d == "ks" else ".2f",
            ))
    return out


METRICS: dict[str, MetricSpec] = {
    m.name: m
    for m in [
        MetricSpec(
            "rmse_position", "Pos", "m", "min",
            "Per-step RMSE of route position over vehicles, averaged over time (paper, App. C).",
            ".1f",
        ),
        MetricSpec(
            "rmse_speed", "Speed", "m/s", "min",
            "Per-step RMSE of speed over vehicles, averaged over time (paper, App. C).",
            ".2f",
        ),
        MetricSpec(
            "mean_reward", "Reward", "", "max",
            "Mean hand-crafted reward: per vehicle averaged over its time in the network, "
            "then averaged over vehicles (paper, Eq. 9).",
            ".3f",
        ),
        MetricSpec(
            "collisions", "Collisions", "", "min",
            "Collision events detected by SUMO (junctions included) during evaluation.",
            ".1f",
        ),
        MetricSpec(
            "red_light_violations", "Red-light", "", "min",
            "Vehicles that entered a junction on a red signal during evaluation.",
            ".1f",
        ),
        MetricSpec(
            "unfinished_vehicles", "Unfinished", "", "min",
            "Vehicles of the flow that did not arrive by the end of the horizon.",
            ".1f",
        ),
        MetricSpec(
            "mean_travel_time", "Travel time", "s", "none",
            "Mean time from insertion to arrival over arrived vehicles.",
            ".1f",
        ),
        MetricSpec(
            "wall_time", "Wall time", "s", "none",
            "Wall-clock seconds of the whole run (fit and evaluation).",
            ".1f",
        ),
        MetricSpec(
            "reward_rank_correlation", "Reward rank corr.", "", "max",
            "Spearman rank correlation between learned and true reward over expert states.",
            ".3f",
        ),
        MetricSpec(
            "safety_cut_share", "Safety cut", "", "none",
            "Share of a policy's commanded vehicle-steps that SUMO drove slower than "
            "commanded (ceiling control: the safety layer overrode the policy).",
            ".3f",
        ),
        MetricSpec(
            "onestep_mae", "1-step MAE", "m/s", "min",
            "Mean absolute error of the policy's next-step speed against the expert's, on the "
            "demonstration states (one step, no closed loop).",
            ".3f",
        ),
        MetricSpec(
            "onestep_p99", "1-step p99", "m/s", "min",
            "99th percentile of the policy's one-step speed error on the demonstration states.",
            ".3f",
        ),
        *[MetricSpec(
            f"onestep_mae_{cls}", f"1-step MAE ({cls})", "m/s", "min",
            f"One-step speed MAE on the demonstration states of class '{cls}' "
            f"(benchmark.oracles.state_classes).",
            ".3f",
        ) for cls in ("free", "following", "signal", "queued", "junction")],
        MetricSpec(
            realism.SCORE, "Realism", "", "min",
            "Composite distributional realism: weighted mean over the realism features of "
            "Wasserstein-1 against the expert / the feature's scale (benchmark.realism.FEATURES; "
            "0 = the expert's distributions).",
            ".2f",
        ),
        *_realism_specs(),
    ]
}


def all_metrics() -> dict[str, MetricSpec]:
    """:data:`METRICS` plus the metrics each registered protocol adds (``Protocol.metrics``),
    so a new protocol brings its metrics in its own file."""
    out = dict(METRICS)
    for protocol in protocols().values():
        for spec in protocol.metrics:
            out.setdefault(spec.name, spec)
    return out


def get_metric(name: str) -> MetricSpec:
    """Look up a metric by name, with a "did you mean" hint on a typo.

    Raises:
        KeyError: if no metric has that name.
    """
    if name in METRICS:  # the common case, without loading the protocols
        return METRICS[name]
    known = all_metrics()
    if name in known:
        return known[name]
    close = difflib.get_close_matches(name, list(known), n=3)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise KeyError(
        f"unknown metric {name!r}.{hint} Known metrics: {', '.join(sorted(known))}."
    ) from None
