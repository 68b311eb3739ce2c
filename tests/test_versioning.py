"""Code hashes: which harness files invalidate which stored runs."""

from __future__ import annotations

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
