"""The method plugin API: what a method gets (:class:`FitContext`), what it returns (a
:class:`SpeedPolicy` or a :class:`SumoModel`) and the base class it extends (:class:`Method`).

A method is one file in ``methods/`` with one subclass of :class:`Method`::

    class MyMethod(Method):
        name = "My-Method"                  # row label in every table
        description = "One sentence."
        cite = "@article{...}"              # BibTeX, or "" (reference rows)
        protocols = ("trajectory",)         # which protocols it takes part in

        @dataclass
        class Params:
            lr: float = 1e-3
            '''Learning rate of the policy.'''

        smoke = {"epochs": 1}               # Params overrides for the smoke profile

        def fit(self, ctx: FitContext) -> None: ...
        def policy(self) -> Policy: ...

Methods only learn; the harness evaluates: ``policy()`` returns either a
:class:`SpeedPolicy` (the harness lets it drive every vehicle of the evaluation run) or a
:class:`SumoModel` (SUMO's own car-following model with the returned parameters drives).

Optional hooks, each declared here with its default (``methods/template_method.py``
documents them all): :meth:`Method.learned_reward` (a method that learns a reward; the reward
protocols score and retrain on it), :meth:`Method.warm_start` (the policy network that
dynamics-transfer retraining starts from), ``reference`` / ``role`` (reference rows such as
the Expert), ``order`` and ``color`` (place and colour in tables and figures), and
per-profile parameter overrides (``profile_params``; ``smoke`` is the smoke profile's).

Plugins import only this module and ``benchmark`` code (never another plugin); the shared
learner machinery lives in :mod:`benchmark.learners`.
"""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from benchmark.demos import Demonstrations
from benchmark.env.core import TrafficSim
from benchmark.env.make import sim_class
from benchmark.experts import expert_for
from benchmark.metrics import trajectory_rmse
from benchmark.scenario import Scenario
from benchmark.tasks import Profile, Task

#: What a plugin's row can be (:attr:`Method.role`).
ROLES: tuple[str, ...] = ("method", "expert", "reference")

#: A learned reward: observations ``[N, D]`` (and optionally actions ``[N]``) -> ``[N]``.
RewardFn = Callable[..., np.ndarray]


class PluginError(RuntimeError):
    """A plugin is unknown, invalid or broken; the message says which and why."""


class BudgetExceeded(PluginError):
    """A run spent more training simulator steps than its budget allows (``sim_steps`` plus
    one episode's worth of slack: a rollout in flight when the budget ends may finish)."""


# ---------------------------------------------------------------------------------------------
# What a method returns
# ---------------------------------------------------------------------------------------------


@runtime_checkable
class SpeedPolicy(Protocol):
    """A learned policy: next-step speeds for a batch of vehicles."""

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """Return ``[N]`` speeds (m/s) for ``obs`` ``[N, D]``; one batched call per step."""
        ...


@dataclass(frozen=True)
class SumoModel:
    """SUMO's own car-following model drives, with these vType attributes.

    Attributes:
        model: SUMO ``carFollowModel`` (e.g. "Krauss").
        params: vType attributes for every vehicle.
        per_vehicle: Optional per-vehicle overrides (vehicle id -> attributes).
        route_file: Use this route file as is (e.g. the expert's); overrides the above.
    """

    model: str
    params: dict[str, float] = field(default_factory=dict)
    per_vehicle: dict[str, dict[str, float]] | None = None
    route_file: Path | None = None


Policy = SpeedPolicy | SumoModel


# ---------------------------------------------------------------------------------------------
# What a method gets
# ---------------------------------------------------------------------------------------------


@dataclass
class FitContext:
    """Everything a method may use while it learns.

    Attributes:
        task: The task (``benchmark.tasks.Task``).
        profile_name: "smoke", "ci" or "paper".
        profile: The resolved budget (horizon, seeds, sim_steps, wall_time).
        scenario: The built scenario.
        demos: The expert demonstrations to learn from.
        expert_route_file: Route file of the expert's run (its vehicle types; learned policies
            are trained and evaluated on it so insertions match the demonstrations).
        seed: The training seed of this run (derived from base seed, task and repetition).
        workdir: Folder for the run's artifacts (saved reward networks, curves ...).
        n_workers: Processes the method may use for independent simulations.
        log: Record a diagnostics row (dict of numbers/strings) for this run.
        progress: Report progress as a fraction in [0, 1] (drives the progress bar).
        expert_policy: For tasks whose expert is a learned policy (reward-optimal): that
            policy (a ``benchmark.learners.nets.BetaPolicy``), so the Expert row can drive with it.
    """

    task: Task
    profile_name: str
    profile: Profile
    scenario: Scenario
    demos: Demonstrations
    expert_route_file: Path | None
    seed: int
    workdir: Path
    n_workers: int = 1
    log: Callable[[dict[str, Any]], None] = lambda row: None
    progress: Callable[[float], None] = lambda frac: None
    sim_steps_used: int = 0
    # A torch module (benchmark.learners.nets.BetaPolicy); typed loosely so that this API,
    # which task validation and listing import, does not import torch.
    expert_policy: Any = None

    @property
    def rng(self) -> np.random.Generator:
        """A fresh generator seeded with the run's training seed."""
        return np.random.default_rng(self.seed)

    @property
    def budget(self) -> int:
        """Simulator steps this run may spend on training (the profile's ``sim_steps``)."""
        return int(self.profile.sim_steps)

    @property
    def base_route_file(self) -> Path:
        """The vehicles of this task (the scenario's flow, or an NGSIM task's recorded ones):
        what SUMO-model methods must write their vehicle types into."""
        return expert_for(self.task).base_route_file(self.task, self.scenario)

    @property
    def horizon_steps(self) -> int:
        """Steps of one episode at the task's step length."""
        return int(round(self.profile.horizon / self.task.step_length))

    def charge(self, steps: int) -> None:
        """Count simulator steps spent (e.g. by trials run in worker processes).

        Raises:
            BudgetExceeded: once the run is over its budget (:meth:`check_budget`).
        """
        self.sim_steps_used += int(steps)
        self.check_budget()

    def check_budget(self) -> None:
        """Fail the run if it has spent more than ``budget`` plus one episode
        (``horizon_steps``) of training simulator steps: the budget is what makes methods
        of different kinds comparable, so a run over it is not a result.

        Raises:
            BudgetExceeded: naming what was spent, the budget and what to do.
        """
        limit = self.budget + self.horizon_steps
        if self.sim_steps_used > limit:
            raise BudgetExceeded(
                f"the method spent {self.sim_steps_used} training simulator steps, over its "
                f"budget of {self.budget} (the profile's sim_steps) plus one episode of "
                f"{self.horizon_steps} steps; stop training when ctx.sim_steps_used reaches "
                "ctx.budget")

    def make_env(self, *, seed: int | None = None, horizon: float | None = None,
                 accel: float | None = None, decel: float | None = None,
                 reward_fn: Any = None, record: bool = False) -> TrafficSim:
        """A controlled :class:`~benchmark.env.core.TrafficSim` for training, on the task's
        scenario and dynamics, whose steps are charged to this run (the scenario's own
        simulation class: SUMO, or the toy test double)."""
        ctx = self
        base: Any = sim_class(self.scenario)

        class _Charged(base):
            def _advance(self) -> list[str]:
                ctx.sim_steps_used += 1
                if ctx.sim_steps_used > ctx.budget:  # cheap test first: the common case
                    ctx.check_budget()
                return super()._advance()

        dyn = self.task.dynamics
        return _Charged(
            self.scenario, seed=self.seed if seed is None else seed,
            horizon=self.profile.horizon if horizon is None else horizon,
            step_length=self.task.step_length,
            accel=dyn.accel if accel is None else accel,
            decel=dyn.decel if decel is None else decel,
            controlled=True, route_file=self.expert_route_file, record=record,
            reward_fn=reward_fn, control=self.task.control,
        )

    def trajectory_rmse(self, traj: dict[str, np.ndarray]) -> dict[str, float]:
        """The harness's RMSE of a trajectory against the demonstrations."""
        return trajectory_rmse(self.demos.trajectory(), traj, horizon=self.profile.horizon,
                               step_length=self.task.step_length,
                               n_vehicles=len(self.demos.meta["vehicle_ids"]))


# ---------------------------------------------------------------------------------------------
# The base class
# ---------------------------------------------------------------------------------------------


@dataclass
class _NoParams:
    """No parameters."""


class Method:
    """Base class of every method plugin (see the module docstring for the contract)."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    cite: ClassVar[str] = ""
    notes: ClassVar[str] = ""
    protocols: ClassVar[tuple[str, ...]] = ("trajectory",)
    #: Reference rows (Expert, uncalibrated model, trivial and oracle rows) are shown apart
    #: and never "best".
    reference: ClassVar[bool] = False
    #: What the row is: "method" (a learner or calibration under test), "expert" (the
    #: demonstrations' own driver re-run: the protocols' upper bound, treated as the ground
    #: truth, e.g. retrained on the true reward under dynamics transfer) or "reference".
    role: ClassVar[str] = "method"
    #: A tuned method (a variant beyond the paper's settings, or one that needs more than the
    #: paper's setting gives, e.g. a queryable expert): shown in its own group below the
    #: paper's methods and never marked best among them (issue #20).
    tuned: ClassVar[bool] = False
    #: A reference row that measures a noise floor (two equally valid expert runs), labelled
    #: so in the realism tables as the Expert row is (e.g. ``Expert-population``).
    noise_floor: ClassVar[bool] = False
    #: Params overrides applied for the smoke profile (tests must run in seconds).
    smoke: ClassVar[dict[str, Any]] = {}
    #: Params overrides per profile name (e.g. ``{"ci": {"epochs": 20}}``); applied after
    #: ``smoke`` (which is the smoke profile's entry, kept for brevity).
    profile_params: ClassVar[dict[str, dict[str, Any]]] = {}
    #: False keeps a plugin (e.g. the template) out of default sweeps; it is still tested.
    listed: ClassVar[bool] = True
    #: Place in tables and figures (lower first; ties by name). Reference rows come first
    #: by the report's own rule, whatever their order.
    order: ClassVar[int] = 100
    #: Colour in figures (any matplotlib colour, e.g. "#1f77b4"); "" picks a stable one.
    color: ClassVar[str] = ""

    #: The parameters' dataclass. A subclass replaces it, by a nested ``@dataclass class
    #: Params`` or by assigning one (``Params = SharedParams``); typed ``type[Any]`` so that
    #: either form type-checks and ``self.params.<field>`` reads the subclass's fields.
    Params: ClassVar[type[Any]] = _NoParams

    def __init__(self, params: Any = None) -> None:
        #: An instance of the subclass's :attr:`Params`.
        self.params: Any = params if params is not None else self.Params()

    def fit(self, ctx: FitContext) -> None:
        """Learn from ``ctx.demos`` (and simulations from ``ctx.make_env``)."""
        raise NotImplementedError

    def policy(self) -> Policy:
        """Return the learned policy (called after :meth:`fit`)."""
        raise NotImplementedError

    def save(self, folder: Path) -> None:
        """Save what was learned (optional; called after fit, into the run's artifacts)."""

    @classmethod
    def unsupported(cls, task: Task) -> str | None:
        """Why this method cannot run on ``task``, or None (the default: it can).

        For needs a protocol cannot express (e.g. an expert that can be queried): the
        planner skips such cells with this reason, which ``run --dry-run`` lists, instead of
        running them into a failure.
        """
        return None

    def learned_reward(self, obs: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        """Optional hook: the learned reward of states ``obs`` ``[N, D]`` (``[N]``).

        Override it in a method that learns a reward: the reward-recovery protocol then
        scores its rank correlation with the true reward, and dynamics transfer retrains a
        policy on it. A method that does not override it learns no reward.
        """
        raise NotImplementedError(f"{self.name} learns no reward")

    @classmethod
    def learns_reward(cls) -> bool:
        """True if the method overrides :meth:`learned_reward`."""
        return cls.learned_reward is not Method.learned_reward

    def warm_start(self) -> Any | None:
        """Optional hook: the policy network dynamics-transfer retraining starts from (a
        ``benchmark.learners.nets.BetaPolicy``), or None to start afresh."""
        return None

    @classmethod
    def make_params(cls, overrides: dict[str, Any] | None = None, *, profile: str = "") -> Any:
        """Build ``Params`` from defaults, smoke overrides (for ``profile == "smoke"``), then
        ``overrides``; unknown names are errors with a suggestion."""
        merged: dict[str, Any] = {}
        if profile == "smoke":
            merged.update(cls.smoke)
        merged.update(cls.profile_params.get(profile, {}))
        merged.update(overrides or {})
        names = [f.name for f in dataclasses.fields(cls.Params)]
        for k in merged:
            if k not in names:
                close = difflib.get_close_matches(k, names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise PluginError(f"method {cls.name!r}: unknown parameter {k!r}{hint} "
                                  f"Parameters: {', '.join(names) or '(none)'}.")
        return cls.Params(**merged)


