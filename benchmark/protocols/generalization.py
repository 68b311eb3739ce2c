"""The generalization protocol (issue #26; beyond the paper): fit on one dataset, evaluate on
another.

A generalization task names a training dataset (``dataset``: the method fits on its expert
demonstrations exactly as in the trajectory protocol, with the same budget) and a test dataset
(``test_dataset``). Evaluation builds the test scenario, records the same expert there (one
demonstration set per task, seeded by the derived ``test_demo`` seed, cached like every
demonstration set), lets the fitted policy drive every vehicle of the test scenario under the
evaluation seed, and scores the run against the test demonstrations with the trajectory
protocol's code path (:func:`benchmark.evaluate.evaluate_trajectory`): position and speed
RMSE, the realism metrics, the secondary metrics, and the one-step error on the test states.

How a policy moves to the test network (the choice issue #26 asks to state):

* **No new lane descriptor.** The observation already describes a lane without naming it
  (``lane_length``, ``speed_limit``, ``next_speed_limit``, ``turn``, ``yield`` after the lane
  one-hot, :data:`benchmark.env.core.FEATURE_NAMES`), and the learners' default input
  encodings (``kinematic``, ``physical``; :mod:`benchmark.learners.features`) drop the
  one-hot. Adding a descriptor would change every task's observation and every stored run.
* **Only network-agnostic policies generalise to a new network.** On a test network whose
  lanes are the training network's (all Hangzhou 1x1 roadnets are byte-identical, so
  hz -> hz tests new demand and sites), a speed policy sees the test observations as they
  are: the one-hot means the same lanes. On another network (hz -> gd), the test
  observations are given to the policy in the training layout: the lane one-hot replaced by
  zeros of the training network's width, the physical features unchanged, so a policy that
  reads only the physical features acts exactly as it would on any network. A policy that
  reads the one-hot (a learner with ``features="all"``, whose policy carries encoding None;
  or any policy that says ``reads_lane_onehot = True``) fails the run with a message saying
  so: its one-hot columns are the training network's lanes. A policy that says nothing is
  taken to read the physical features only, as every shipped one without an encoding does
  (IDM-obs, Const-Vmax, DeepIRL's clusters of the physical features).
* **SUMO models generalise by construction**: vType parameters (CFM-RS and CFM-TS,
  calibrated on the training network only) are written into the test scenario's vehicles.
  A SUMO model that names a route file of the training scenario is moved to the test
  scenario's counterpart (its base routes: CFM-default; the expert's routes); per-vehicle
  parameters (training vehicles' ids) and other route files are refused.
* **The Expert row** is the expert re-run on the test network: the noise floor (0 for the
  deterministic ``idm`` expert), a reference as on trajectory tasks.

Methods: every method of the trajectory protocol takes part (``same_methods_as``), so the
plugins need no edit; one whose policy cannot move fails with the reason above.

The run's manifest records the test demonstrations as ``demonstrations`` (what the metrics
and the task's figures compare with) and the training ones as ``training_demonstrations``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.api import SpeedPolicy, SumoModel
from benchmark.env.core import N_FEATURES
from benchmark.env.make import build
from benchmark.evaluate import evaluate_trajectory
from benchmark.experts import expert_for, get_expert
from benchmark.protocols.base import Evaluation, PaperTable, Protocol, ProtocolRun
from benchmark.seeding import PURPOSE_DEMO, derive_seed
from benchmark.tasks import Profile, Task

#: The seed of the test dataset's demonstrations in a run's ``seeds``.
TEST_DEMO_SEED = "test_demo"


class GeneralizationError(ValueError):
    """A fitted policy cannot be applied to the test network; the message says why."""


def evaluated_task(task: Task) -> Task:
    """The task as it is evaluated: the same task on its ``test_dataset`` (same expert,
    dynamics, control, step length and profiles). Not validated again: its id still names
    the training dataset, which is what the run belongs to."""
    if task.test_dataset is None:
        raise GeneralizationError(f"task {task.id!r} has no test_dataset")
    return task.model_copy(update={"dataset": task.test_dataset, "test_dataset": None})


class TrainingLayout:
    """A speed policy fitted on a network of ``n_train`` lanes, fed a network of ``n_test``
    lanes: each observation's lane one-hot is replaced by zeros of the training width, the
    physical features are kept (see the module docstring for when this is exact)."""

    def __init__(self, policy: Any, n_train: int, n_test: int) -> None:
        self.policy, self.n_train, self.n_test = policy, int(n_train), int(n_test)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """The wrapped policy's speeds for the test observations ``[N, n_test + F]``."""
        obs = np.asarray(obs, dtype=np.float32).reshape(len(obs), self.n_test + N_FEATURES)
        out = np.zeros((len(obs), self.n_train + N_FEATURES), dtype=np.float32)
        out[:, self.n_train:] = obs[:, self.n_test:]
        return self.policy.act(out, ids)


def reads_lane_onehot(policy: Any) -> bool:
    """Whether a speed policy reads the lane one-hot: its own ``reads_lane_onehot`` if it
    says, else a learned policy's input encoding (None: the observation as it is, one-hot
    included), else False (the shipped policies without an encoding read only the physical
    features)."""
    said = getattr(policy, "reads_lane_onehot", None)
    if said is not None:
        return bool(said)
    net = getattr(policy, "policy", None)
    if net is not None and hasattr(net, "encoding"):
        return net.encoding is None
    return False


def transfer_policy(run: ProtocolRun, test: Task, scenario: Any, demos: Any) -> Any:
    """What drives the test scenario for the fitted method of ``run``.

    Raises:
        GeneralizationError: the policy is tied to the training network (see the module
            docstring), naming the method, the reason and what to do.
    """
    task, name, policy = run.task, type(run.method).name, run.policy
    if run.method.role == "expert":
        return expert_for(test).rerun_policy(test, scenario, run.ctx.expert_policy)
    if isinstance(policy, SumoModel):
        if policy.per_vehicle:
            raise GeneralizationError(
                f"{name} returned per-vehicle SUMO parameters, keyed by {task.dataset}'s "
                f"vehicle ids, which are not {test.dataset}'s vehicles: a generalization task "
                "needs parameters that apply to any vehicle (SumoModel(model, params))")
        if policy.route_file is None:
            return policy
        expert = expert_for(task)
        here = Path(policy.route_file).resolve()
        if here == Path(expert.base_route_file(task, run.scenario)).resolve():
            return dataclasses.replace(policy,
                                       route_file=expert.base_route_file(test, scenario))
        own = expert.route_file(task, run.scenario)
        if own is not None and here == Path(own).resolve():
            return dataclasses.replace(policy, route_file=expert.route_file(test, scenario))
        raise GeneralizationError(
            f"{name} returned a SUMO model that names a route file of {task.dataset} "
            f"({policy.route_file}), whose vehicles are not {test.dataset}'s: return vType "
            "parameters (SumoModel(model, params)) so that they apply to the test vehicles")
    if not isinstance(policy, SpeedPolicy):
        raise TypeError(f"policy() must return a SpeedPolicy or a SumoModel, got {type(policy)!r}")
    train_lanes = list(run.ctx.demos.meta["lane_ids"])
    test_lanes = list(demos.meta["lane_ids"])
    if train_lanes == test_lanes:  # the same lanes: the one-hot means the same on both
        return policy
    if reads_lane_onehot(policy):
        raise GeneralizationError(
            f"{name}'s policy reads the lane one-hot (input encoding 'all'), whose columns are "
            f"{task.dataset}'s {len(train_lanes)} lanes; {test.dataset} has {len(test_lanes)} "
            "other lanes, so the policy is tied to the training network. Generalization to "
            "a new network needs a network-agnostic input: features='kinematic' (the "
            "learners' default) or 'physical' (benchmark/learners/features.py)")
    return TrainingLayout(policy, len(train_lanes), len(test_lanes))


def _demo_record(demos: Any) -> dict[str, Any]:
    """A demonstration set as the manifest records it (the worker's ``demonstrations``)."""
    from benchmark.scenario import CACHE_ROOT

    source: Any = demos.source
    try:
        source = f"cache:{Path(str(source)).resolve().relative_to(CACHE_ROOT.resolve())}"
    except (ValueError, OSError):
        pass
    return {"rows": demos.n_rows, "source": source, "sha256": demos.meta.get("arrays_sha256")}


@dataclass(frozen=True)
class GeneralizationProtocol(Protocol):
    """Trajectory scores on the test dataset of a policy fitted on the training dataset."""

    def check(self, task: Task) -> list[tuple[str, str]]:
        """A generalization task names its test dataset, which its expert must accept."""
        if task.test_dataset is None:
            return [("required for protocol 'generalization': the dataset the fitted method "
                     "is evaluated on, e.g. hz3", "test_dataset")]
        return [(f"on the test dataset {task.test_dataset!r}: {message}", "test_dataset")
                for message, _ in get_expert(task.expert).check(evaluated_task(task))]

    def extra_seeds(self, base_seed: int, task: Task) -> dict[str, int]:
        """The test demonstrations' seed: the demonstration stream of the task's (training
        -> test) pair, repetition 0 (one set per task, never per method)."""
        return {TEST_DEMO_SEED: derive_seed(base_seed, PURPOSE_DEMO,
                                            f"{task.id}>{task.test_dataset}", 0)}

    def test_demonstrations(self, task: Task, horizon: float, seed: int) -> tuple[Any, Any]:
        """The test scenario and the expert's demonstrations on it (recorded once, cached)."""
        test = evaluated_task(task)
        scenario = build(test.dataset)
        return scenario, expert_for(test).demonstrations(test, horizon, seed, scenario=scenario)

    def prepare(self, task: Task, profile: Profile, seeds: dict[str, int]) -> None:
        """Record the test demonstrations once, before the runs."""
        self.test_demonstrations(task, profile.horizon, seeds[TEST_DEMO_SEED])

    def evaluate(self, run: ProtocolRun) -> Evaluation:
        """Roll the transferred policy out on the test scenario; compare with the expert
        there."""
        task, horizon = run.task, run.profile.horizon
        if TEST_DEMO_SEED not in run.seeds:
            raise GeneralizationError(f"run of {task.id} has no {TEST_DEMO_SEED!r} seed "
                                      "(plan it with benchmark.run.plan)")
        scenario, demos = self.test_demonstrations(task, horizon, run.seeds[TEST_DEMO_SEED])
        test = evaluated_task(task)
        policy = transfer_policy(run, test, scenario, demos)
        res = evaluate_trajectory(test, horizon, policy, run.eval_seed, demos,
                                  scenario=scenario)
        # numpy's stub: mypy matches a **dict of arrays against savez_compressed's
        # `allow_pickle: bool` too; the keys here are array names.
        np.savez_compressed(run.run_dir / "trajectory.npz",
                            **res.trajectory)  # type: ignore[arg-type]
        lane_ids = demos.meta["lane_ids"]
        return Evaluation({type(run.method).name: dict(res.metrics)}, res.sim_steps,
                          {"vehicle_steps_eval": res.vehicle_steps,
                           "sumo_command_eval": res.command,
                           "signal_cycles": {lane_ids[k]: c
                                             for k, c in res.signal_cycles.items()},
                           "test_dataset": test.dataset,
                           "test_scenario": {"key": scenario.key,
                                             "files": scenario.file_hashes()},
                           # The figures compare trajectory.npz with `demonstrations`.
                           "demonstrations": _demo_record(demos),
                           "training_demonstrations": _demo_record(run.ctx.demos)})


PROTOCOL = GeneralizationProtocol(
    name="generalization",
    title="Generalization",
    order=40,
    summary=("Fit on one dataset's demonstrations, evaluate on another's (new demand, site or "
             "network): position/speed RMSE and realism against the expert there."),
    expert_kind="imitation",
    expert_note="it imitates a driver's trajectories",
    results_table=PaperTable(
        0, "generalization.tex", "tab:learnsim-generalization",
        ("rmse_position", "rmse_speed", "realism_score"), True,
        "Generalization (beyond the paper): each method is fitted on the first dataset's "
        "expert demonstrations only and scored against the same expert on the second "
        "(position and speed RMSE, and the distributional realism score).",
    ),
    const_vmax_badge=True,
    uses_test_dataset=True,
    same_methods_as="trajectory",
)
