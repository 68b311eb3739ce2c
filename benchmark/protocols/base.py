"""What a protocol is: one object per protocol that says what it measures, which expert it
needs, how its tasks are checked, which paper table shows it, and how a fitted method is
scored (:meth:`Protocol.evaluate`).

The registry (:mod:`benchmark.protocols`) collects every module of this folder that defines
``PROTOCOL``. Everything that once spelled protocol names out (task validation, planning,
the worker, plugin validation, the report) reads these objects.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from benchmark.versioning import module_closure

if TYPE_CHECKING:
    from benchmark.api import FitContext, Method, Policy
    from benchmark.metric_registry import MetricSpec
    from benchmark.scenario import Scenario
    from benchmark.tasks import Profile, Task


@dataclass(frozen=True)
class PaperTable:
    """The paper table a protocol's tasks fill (one column group per dataset).

    Attributes:
        number: The paper's table number.
        filename: LaTeX output file (ceiling-control tasks; other controls get a suffix).
        label: LaTeX ``\\label`` key.
        metrics: Metric names shown per dataset (one sub-column each).
        wide: Use ``table*`` (spanning both columns of a two-column paper).
        lead: First sentence of the caption (plain text).
    """

    number: int
    filename: str
    label: str
    metrics: tuple[str, ...]
    wide: bool
    lead: str


@dataclass
class ProtocolRun:
    """What :meth:`Protocol.evaluate` gets: a fitted method and everything about its run.

    Attributes:
        task: The task.
        profile: The resolved budget.
        method: The fitted method.
        policy: ``method.policy()``.
        ctx: The context the method was fitted with (demonstrations, training seed, budget,
            ``log`` and ``charge`` for the simulation a protocol spends on retraining).
        eval_seed: The evaluation seed (per repetition, never per method).
        scenario: The built scenario.
        run_dir: The run's (temporary) folder: protocol outputs beside ``metrics.parquet``
            (``trajectory.npz``); artifacts go to ``ctx.workdir``.
        seeds: Every derived seed of the run (``demo``, ``train``, ``eval`` and those the
            protocol adds, :meth:`Protocol.extra_seeds`).
    """

    task: Task
    profile: Profile
    method: Method
    policy: Policy
    ctx: FitContext
    eval_seed: int
    scenario: Scenario
    run_dir: Path
    seeds: dict[str, int] = field(default_factory=dict)


@dataclass
class Evaluation:
    """What :meth:`Protocol.evaluate` returns.

    Attributes:
        rows: Row label -> metrics. The method's own row is labelled with its name; a
            protocol may add rows (dynamics transfer: ``"<name> (D)"``).
        sim_steps: Simulator steps spent evaluating (and retraining, for transfer).
        info: Extra manifest fields (``vehicle_steps_eval``, ``sumo_command_eval`` ...).
    """

    rows: dict[str, dict[str, float]]
    sim_steps: int
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Protocol:
    """One protocol: what is learned from whom, and how it is scored.

    Attributes:
        name: Identifier used in tasks.yaml and plugins' ``protocols``.
        title: Human title (report headings).
        order: Place in reports (lower first).
        summary: One sentence on what it measures.
        expert_kind: The kind of expert its tasks need (:data:`~benchmark.experts.base.EXPERT_KINDS`).
        expert_note: Why that kind, for the error a task with another expert gets.
        table: The paper table it fills, or None.
        results_table: A results table beyond the paper's (LaTeX and the site's index):
            rows are methods, a column group per task of the protocol (every one, no
            paper column), one sub-column per metric; its ``number`` is 0. None: none.
        const_vmax_badge: Flag learned methods that do not beat Const-Vmax (what a safety
            layer gives a policy for free) on its tasks.
        uses_transfer_dynamics: Its tasks state ``transfer_dynamics`` (others may not).
        uses_test_dataset: Its tasks state ``test_dataset`` (others may not).
        same_methods_as: Methods that take part in this (existing) protocol take part in
            this one too, so a new protocol needs no edit of the plugins (empty: only the
            methods that name this protocol in their ``protocols``).
        metrics: Metrics it adds to :data:`benchmark.metric_registry.METRICS` (name, unit,
            direction), so a new protocol brings its metrics in its own file.
        figures: Figures its task pages get beyond every task's (``"reward_heatmaps"``: the
            true and learned rewards over speed x gap; ``"expert_quality"``: notes on the
            learned expert's check).
    """

    name: str
    title: str
    order: int
    summary: str
    expert_kind: str
    expert_note: str = ""
    table: PaperTable | None = None
    results_table: PaperTable | None = None
    const_vmax_badge: bool = False
    uses_transfer_dynamics: bool = False
    uses_test_dataset: bool = False
    same_methods_as: str = ""
    metrics: tuple[MetricSpec, ...] = ()
    figures: tuple[str, ...] = ()

    def admits(self, method_protocols: tuple[str, ...]) -> bool:
        """Whether a method that declares ``method_protocols`` takes part in this protocol."""
        return self.name in method_protocols or (
            bool(self.same_methods_as) and self.same_methods_as in method_protocols)

    def check(self, task: Task) -> list[tuple[str, str]]:
        """Problems of a task of this protocol, as ``(message, field)`` pairs."""
        return []

    def evaluate(self, run: ProtocolRun) -> Evaluation:
        """Score a fitted method (the harness's one path from a policy to numbers)."""
        raise NotImplementedError

    def extra_seeds(self, base_seed: int, task: Task) -> dict[str, int]:
        """Seeds a run of ``task`` needs beyond ``demo``, ``train`` and ``eval`` (derived,
        never per method); the planner adds them to the run's seeds (and so to its
        configuration hash). Default: none, so other protocols' hashes are unchanged."""
        return {}

    def prepare(self, task: Task, profile: Profile, seeds: dict[str, int]) -> None:
        """Build what every run of ``task`` shares beyond its scenario and demonstrations
        (once per task, before the runs; e.g. another scenario's demonstrations). Default:
        nothing."""

    def module_file(self) -> Path:
        """The file that defines this protocol."""
        return Path(sys.modules[type(self).__module__].__file__ or "")

    def code_files(self) -> list[Path]:
        """The code its results depend on: the import closure of its module."""
        return module_closure(self.module_file())
