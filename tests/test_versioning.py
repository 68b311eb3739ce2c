"""Code hashes: which harness files invalidate which stored runs."""

from __future__ import annotations

from pathlib import Path

from benchmark import versioning
from benchmark.versioning import EVAL_CODE, TRAJECTORY_CODE, eval_code


def test_trajectory_runs_do_not_depend_on_the_reward_code() -> None:
    # Fixing the hand-crafted reward must not invalidate stored CFM calibrations...
    assert "reward.py" not in eval_code("trajectory")
    assert "protocols.py" not in eval_code("trajectory")
    # ...but it must invalidate every reward-protocol run and the reward-optimal expert.
    for protocol in ("reward-recovery", "dynamics-transfer"):
        assert {"reward.py", "protocols.py"} <= set(eval_code(protocol))
        assert set(TRAJECTORY_CODE) <= set(eval_code(protocol))
    assert eval_code("reward-recovery") == EVAL_CODE
    # The environment and the metrics key every protocol.
    assert {"env/core.py", "metrics.py", "evaluate.py"} <= set(TRAJECTORY_CODE)


def test_reward_protocol_runs_depend_on_the_expert_trainer_code(monkeypatch) -> None:
    """The reward-optimal expert is trained with benchmark/learners/ps_trpo.py: editing it invalidates
    reward-protocol runs (and the expert cache), not trajectory runs."""
    from benchmark import versioning
    from benchmark.run.plan import config_hash
    from benchmark.tasks import load_tasks

    tasks = load_tasks()
    traj, rew = tasks.get("tiny/trajectory-v0"), tasks.get("tiny/reward-recovery-v0")
    args = ("ci", "X", "h", {}, 0, {"eval": 1})
    before = (config_hash(traj, *args), config_hash(rew, *args))
    monkeypatch.setattr(versioning, "methods_code_hash", lambda files=(): "edited")
    after = (config_hash(traj, *args), config_hash(rew, *args))
    assert after[0] == before[0] and after[1] != before[1]


def test_expert_trainer_code_lists_every_module_it_imports() -> None:
    """The reward-optimal expert's cache key covers the learner modules it runs, transitively."""
    from benchmark.plugins import plugin_dependencies

    methods_dir = Path(versioning.__file__).resolve().parent.parent / "methods"
    needed = {p.name for root in ("_learned.py", "_ps_trpo.py")
              for p in plugin_dependencies(methods_dir / root)}
    assert needed <= set(versioning.EXPERT_TRAINER_CODE)
