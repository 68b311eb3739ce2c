"""How the generalization protocol moves a fitted policy to the test network (no SUMO): the
observation re-laid into the training layout, and the policies it refuses, with why."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from benchmark.api import SumoModel
from benchmark.env.core import N_FEATURES
from benchmark.protocols.generalization import (
    GeneralizationError,
    TrainingLayout,
    evaluated_task,
    reads_lane_onehot,
    transfer_policy,
)
from benchmark.tasks import load_tasks


class _Echo:
    """A speed policy that records what it was given."""

    def __init__(self, encoding: Any = "none") -> None:
        self.seen: np.ndarray | None = None
        if encoding != "none":
            self.policy = SimpleNamespace(encoding=encoding)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        self.seen = np.asarray(obs)
        return np.zeros(len(obs))


class _Fake:
    name = "Fake"  # type(run.method).name names the row
    role = "method"


def _run(policy: Any, train_lanes: list[str]) -> Any:
    task = load_tasks().get("hz1/generalization-gd-v1")
    method = _Fake()
    ctx = SimpleNamespace(demos=SimpleNamespace(meta={"lane_ids": train_lanes}),
                          expert_policy=None)
    return SimpleNamespace(task=task, method=method, policy=policy, ctx=ctx,
                           scenario=SimpleNamespace(route_file="/nowhere/routes.rou.xml"))


def _demos(lanes: list[str]) -> Any:
    return SimpleNamespace(meta={"lane_ids": lanes})


def test_training_layout_replaces_the_one_hot_and_keeps_the_physical_features() -> None:
    echo = _Echo()
    obs = np.zeros((2, 3 + N_FEATURES), dtype=np.float32)
    obs[0, 1] = obs[1, 2] = 1.0  # test-network lanes 1 and 2
    obs[:, 3:] = np.arange(2 * N_FEATURES).reshape(2, N_FEATURES)
    TrainingLayout(echo, n_train=5, n_test=3).act(obs, ["a", "b"])
    assert echo.seen is not None and echo.seen.shape == (2, 5 + N_FEATURES)
    assert not echo.seen[:, :5].any()
    np.testing.assert_array_equal(echo.seen[:, 5:], obs[:, 3:])


def test_a_policy_reading_the_one_hot_is_refused_on_another_network() -> None:
    onehot = _Echo(encoding=None)  # a learner with features="all"
    assert reads_lane_onehot(onehot)
    test = evaluated_task(load_tasks().get("hz1/generalization-gd-v1"))
    with pytest.raises(GeneralizationError, match=r"reads the lane one-hot .* hz1's 2 lanes; "
                       r"gd has 3 other lanes.*features='kinematic'"):
        transfer_policy(_run(onehot, ["l0", "l1"]), test, None, _demos(["a", "b", "c"]))
    # On the same lanes (all Hangzhou roadnets are one) the one-hot means the same: kept.
    assert transfer_policy(_run(onehot, ["l0"]), test, None, _demos(["l0"])) is onehot


def test_network_agnostic_policies_move_to_another_network() -> None:
    test = evaluated_task(load_tasks().get("hz1/generalization-gd-v1"))
    for policy in (_Echo(encoding=(2, "kinematic")), _Echo()):
        assert not reads_lane_onehot(policy)
        moved = transfer_policy(_run(policy, ["l0", "l1"]), test, None, _demos(["a", "b", "c"]))
        assert isinstance(moved, TrainingLayout) and (moved.n_train, moved.n_test) == (2, 3)


def test_sumo_models_generalise_unless_they_name_training_vehicles() -> None:
    test = evaluated_task(load_tasks().get("hz1/generalization-gd-v1"))
    params = SumoModel("Krauss", {"tau": 1.0})
    assert transfer_policy(_run(params, []), test, None, _demos([])) is params
    with pytest.raises(GeneralizationError, match="per-vehicle SUMO parameters"):
        transfer_policy(_run(SumoModel("Krauss", per_vehicle={"v0": {"tau": 1.0}}), []),
                        test, None, _demos([]))
    # The training scenario's own routes (CFM-default) become the test scenario's.
    own = SumoModel("Krauss", route_file=Path("/nowhere/routes.rou.xml"))
    moved = transfer_policy(_run(own, []), test, SimpleNamespace(route_file="/t/r.rou.xml"),
                            _demos([]))
    assert moved == SumoModel("Krauss", route_file=Path("/t/r.rou.xml"))
