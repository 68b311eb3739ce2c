"""The dynamics-transfer protocol (paper Sec. 5.4, Table 3): the same task after the vehicle
dynamics change (accel/decel become the task's ``transfer_dynamics``, 5/5; nothing else).

A method with a learned reward trains a policy on it under the new dynamics, with no
demonstrations (row: the method's name); every method's own policy is also applied directly
(row: ``"<name> (D)"``). The Expert row is the expert policy retrained on the true reward
under the new dynamics (its recipe, checkpoint selection included): it is the reference,
trained on the true reward; methods retrain on their learned rewards without it (selecting
on the true reward would leak it to them). Retraining starts from the policy being
transferred (:meth:`benchmark.api.Method.warm_start`, the same rule for every method) and
spends the profile's ``sim_steps``. Metric: mean hand-crafted reward under the new dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from benchmark.evaluate import with_one_step
from benchmark.protocols.base import Evaluation, PaperTable, Protocol, ProtocolRun
from benchmark.reward import evaluate_reward
from benchmark.tasks import Task


@dataclass(frozen=True)
class DynamicsTransferProtocol(Protocol):
    """Mean true reward under the transfer dynamics, after retraining on a learned reward."""

    def check(self, task: Task) -> list[tuple[str, str]]:
        """A transfer task must say which dynamics it transfers to."""
        if task.transfer_dynamics is None:
            return [("required for protocol 'dynamics-transfer': the dynamics evaluated "
                     "under, e.g. {accel: 5.0, decel: 5.0}", "transfer_dynamics")]
        return []

    def evaluate(self, run: ProtocolRun) -> Evaluation:
        """The direct "(D)" row, then the retrained row (learned reward, or the Expert's)."""
        # The registry imports this module whenever tasks are validated; the PS-TRPO trainer
        # (torch, about 2 s) is loaded only when a transfer run is scored.
        from benchmark.learners.learned import BetaSpeedPolicy
        from benchmark.learners.reward_rl import (
            clone_policy,
            train_on_true_reward,
            train_reward_policy,
        )

        task, prof, ctx, method = run.task, run.profile, run.ctx, run.method
        name = type(method).name
        new = task.transfer_dynamics
        rows: dict[str, dict[str, float]] = {}
        # Row label -> the policy that drove it, for the one-step errors scored at the end.
        drove: dict[str, Any] = {}
        is_expert = method.role == "expert"
        if not is_expert:
            rows[f"{name} (D)"] = evaluate_reward(task, prof.horizon, run.policy, run.eval_seed,
                                                  new, scenario=run.scenario)
            drove[f"{name} (D)"] = run.policy
        init = method.warm_start()
        if is_expert:
            retrained, _ = train_on_true_reward(run.scenario, task, prof.horizon,
                                                clone_policy(init, new, task), ctx.seed,
                                                dynamics=new, steps=ctx.budget, log=ctx.log,
                                                charge=ctx.charge)
            drove[name] = BetaSpeedPolicy(retrained)
            rows[name] = evaluate_reward(task, prof.horizon, drove[name], run.eval_seed, new,
                                         scenario=run.scenario)
        elif method.learns_reward():
            algo = train_reward_policy(run.scenario, task, prof.horizon, new, steps=ctx.budget,
                                       seed=ctx.seed, init_policy=init,
                                       learned_reward=method.learned_reward, log=ctx.log,
                                       charge=ctx.charge)
            drove[name] = BetaSpeedPolicy(algo.policy)
            rows[name] = evaluate_reward(task, prof.horizon, drove[name], run.eval_seed, new,
                                         scenario=run.scenario)
        steps = int(sum(m.pop("sim_steps", 0.0) for m in rows.values()))
        return Evaluation(with_one_step(rows, drove, ctx.demos), steps)


PROTOCOL = DynamicsTransferProtocol(
    name="dynamics-transfer",
    title="Dynamics transfer",
    order=30,
    summary=("As reward recovery, but scored after moving to different vehicle dynamics "
             "(transfer_dynamics; paper Table 3)."),
    expert_kind="reward-optimal",
    expert_note="it scores the true reward that expert optimises",
    table=PaperTable(
        3, "table3_dynamics_transfer.tex", "tab:learnsim-dynamics-transfer",
        ("mean_reward",), False,
        "Dynamics transfer (paper Table 3): reward achieved under the changed system "
        "dynamics.",
    ),
    uses_transfer_dynamics=True,
    figures=("expert_quality",),
)
