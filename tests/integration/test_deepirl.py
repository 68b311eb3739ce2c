"""Tests of the DeepIRL plugin (``methods/deepirl.py``).

The contract suite (``tests/contract/test_contract.py``) already runs the generic checks on it (smoke
fit on tiny, actions in ``[0, v_max]``, budget, same seed -> same metrics). Here:

* simulator-free unit tests on synthetic demonstrations: feature map, visitation horizon,
  the fitted pieces' shapes, acting inside the action space, the demonstrated-action
  restriction, ``learned_reward``, saved files and seeded determinism;
* with SUMO: the ci-profile run on ``tiny/trajectory-v0`` through ``benchmark.run``
  finishes and beats a trivial baseline (every vehicle always at 0 m/s), and the fitted
  reward on real observations is finite and deterministic.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import torch

from benchmark.api import FitContext
from benchmark.demos import Demonstrations
from benchmark.env.core import FAR, FEATURE_NAMES, PAPER_FEATURES, feature_index
from benchmark.plugins import discover
from methods.deepirl import DeepIRL, StateFeatures, _best_horizon

torch.set_num_threads(1)

TASK = "tiny/trajectory-v0"
N_LANES = 2
V_MAX = 11.11


# ---------------------------------------------------------------------------------------------
# Synthetic demonstrations (no simulator)
# ---------------------------------------------------------------------------------------------


def synthetic_demos(n_vehicles: int = 40, seed: int = 0) -> Demonstrations:
    """Vehicles that accelerate from insertion, follow a leader at a distance-dependent
    speed and leave; the last few are still driving when the recording ends (truncated)."""
    rng = np.random.default_rng(seed)
    m = N_LANES
    rows: dict[str, list[Any]] = {k: [] for k in ("t", "vehicle", "lane", "position", "speed",
                                                  "obs", "action", "terminal", "truncated")}
    horizon = 80
    for v in range(n_vehicles):
        depart = int(rng.integers(0, 60))
        lane = int(rng.integers(0, m))
        speed, pos = 0.0, 0.0
        length = int(rng.integers(15, 40))
        for k in range(length):
            t = depart + k
            if t >= horizon:
                break
            gap = float(np.clip(rng.normal(40.0, 25.0), 2.5, FAR))
            target = min(V_MAX, gap / 2.0)
            nxt = float(np.clip(target, speed - 4.0, speed + 2.0))
            obs = np.zeros(m + len(FEATURE_NAMES), dtype=np.float32)
            obs[lane] = 1.0
            feats = {"lane_length": 100.0, "speed_limit": V_MAX, "signal": float(rng.integers(0, 2)),
                     "speed": speed, "lane_position": pos % 100.0,
                     "signal_distance": 100.0 - pos % 100.0, "leader_speed": target,
                     "leader_position": min(pos % 100.0 + gap, FAR), "gap": gap,
                     "is_leader": float(gap >= FAR), "exiting": 0.0}
            for name, val in feats.items():
                obs[feature_index(name, m)] = val
            last = k == length - 1
            trunc = (t == horizon - 1) and not last
            rows["t"].append(float(t))
            rows["vehicle"].append(v)
            rows["lane"].append(lane)
            rows["position"].append(pos)
            rows["speed"].append(speed)
            rows["obs"].append(obs)
            rows["action"].append(speed if (last or trunc) else nxt)
            rows["terminal"].append(last)
            rows["truncated"].append(trunc)
            pos += nxt
            speed = nxt
    order = np.argsort(np.asarray(rows["t"]), kind="stable")
    arr = {k: np.asarray(v)[order] for k, v in rows.items()}
    meta = {"obs_dim": m + len(FEATURE_NAMES), "lane_ids": [f"l{i}" for i in range(m)],
            "v_max": V_MAX, "vehicle_ids": [f"veh{i}" for i in range(n_vehicles)]}
    return Demonstrations(
        t=arr["t"].astype(np.float64), vehicle=arr["vehicle"].astype(np.int32),
        lane=arr["lane"].astype(np.int32), position=arr["position"].astype(np.float64),
        speed=arr["speed"].astype(np.float64), obs=np.stack(arr["obs"]).astype(np.float32),
        action=arr["action"].astype(np.float32), terminal=arr["terminal"].astype(bool),
        truncated=arr["truncated"].astype(bool), meta=meta)


def synthetic_ctx(demos: Demonstrations, workdir: Path, seed: int = 0,
                  rows: list[dict[str, Any]] | None = None) -> FitContext:
    """A FitContext without a scenario: DeepIRL learns offline and never builds one."""
    task = SimpleNamespace(id="synthetic", step_length=1.0,
                           dynamics=SimpleNamespace(accel=2.0, decel=4.0))
    profile = SimpleNamespace(horizon=80.0, sim_steps=0, seeds=1, wall_time=0)
    workdir.mkdir(parents=True, exist_ok=True)
    return FitContext(task=task, profile_name="smoke", profile=profile, scenario=None,
                      demos=demos, expert_route_file=None, seed=seed, workdir=workdir,
                      log=(rows.append if rows is not None else (lambda row: None)))


SMALL = {"n_clusters": 8, "cluster_subsample": 200, "irl_iters": 15}


def fitted(tmp_path: Path, seed: int = 0, **over: Any) -> tuple[DeepIRL, Demonstrations,
                                                                 list[dict[str, Any]]]:
    demos = synthetic_demos()
    rows: list[dict[str, Any]] = []
    method = DeepIRL(DeepIRL.make_params({**SMALL, **over}))
    method.fit(synthetic_ctx(demos, tmp_path / f"fit{seed}", seed, rows))
    return method, demos, rows


# ---------------------------------------------------------------------------------------------
# Simulator-free unit tests
# ---------------------------------------------------------------------------------------------


def test_state_features_drop_one_hot_and_log_scale_distances() -> None:
    feats = StateFeatures(FEATURE_NAMES, N_LANES, log_distances=True)
    obs = np.zeros((1, N_LANES + len(FEATURE_NAMES)))
    obs[0, 0] = 1.0  # lane one-hot: not a clustering feature
    obs[0, feature_index("gap", N_LANES)] = FAR
    obs[0, feature_index("speed", N_LANES)] = 5.0
    x = feats(obs)
    assert x.shape == (1, len(FEATURE_NAMES))
    assert x[0, FEATURE_NAMES.index("gap")] == pytest.approx(math.log1p(FAR))
    assert x[0, FEATURE_NAMES.index("speed")] == 5.0  # not a distance: linear
    lin = StateFeatures(("gap",), N_LANES, log_distances=False)(obs)
    assert lin[0, 0] == FAR
    with pytest.raises(ValueError, match="features"):
        StateFeatures(("gap", "no_such_feature"), N_LANES, log_distances=True)


def test_best_horizon_maximises_counted_steps() -> None:
    # Two long terminated episodes and many short truncated ones: a long horizon keeps only
    # the complete episodes, a short one counts a little of everything.
    assert _best_horizon([50, 50], [True, True]) == 50
    lengths = [50, 50] + [5] * 30
    complete = [True, True] + [False] * 30
    # H = 5 counts 5 * 32 = 160 steps; H = 50 counts 100.
    assert _best_horizon(lengths, complete) == 5
    assert _best_horizon([1], [False]) == 1


def test_fit_shapes_logs_and_actions_in_range(tmp_path: Path) -> None:
    method, demos, rows = fitted(tmp_path)
    n = method.clusterer.n_clusters_
    assert 1 <= n <= SMALL["n_clusters"]
    assert method.cluster_action_.shape == (n,)
    assert method.reward_.shape == (n,) and np.isfinite(method.reward_).all()
    assert method.soft_policy_.shape == (n, method.params.n_action_bins)
    assert 1 <= method.svf_horizon_ <= 40
    it_rows = [r for r in rows if "svf_gap_l1" in r]
    assert len(it_rows) == SMALL["irl_iters"]
    assert all(math.isfinite(r["svf_gap_l1"]) and r["reward_min"] <= r["reward_max"]
               for r in it_rows)
    # The MaxEnt gradient closes part of the visitation gap, even in 15 steps.
    assert it_rows[-1]["svf_gap_l1"] < it_rows[0]["svf_gap_l1"]
    speeds = method.policy().act(demos.obs, [""] * demos.n_rows)
    assert speeds.shape == (demos.n_rows,) and np.isfinite(speeds).all()
    assert speeds.min() >= 0.0 and speeds.max() <= V_MAX
    assert method.policy().act(demos.obs[:0], []).shape == (0,)


@pytest.mark.parametrize("action", ["speed", "delta"])
@pytest.mark.parametrize("rule", ["argmax", "mean"])
def test_policy_uses_demonstrated_actions_and_stays_in_bounds(tmp_path: Path, action: str,
                                                              rule: str) -> None:
    method, demos, _ = fitted(tmp_path, action=action, action_rule=rule)
    centres = method.binner.centres
    if rule == "argmax":
        # Each cluster's action is a bin centre demonstrated in that cluster.
        idx = np.searchsorted(centres, method.cluster_action_)
        assert np.allclose(centres[idx], method.cluster_action_)
        seen = method.action_counts.sum(axis=1) > 0  # (a cluster without rows may use any)
        assert seen.any()
        assert (method.action_counts[np.arange(len(idx)), idx][seen] >= 1).all()
    else:
        assert (method.cluster_action_ >= centres[0] - 1e-9).all()
        assert (method.cluster_action_ <= centres[-1] + 1e-9).all()
    obs = np.array(demos.obs)
    obs[:, feature_index("speed", N_LANES)] = V_MAX  # delta > 0 would overshoot: clipped
    speeds = method.policy().act(obs, [""] * len(obs))
    assert speeds.min() >= 0.0 and speeds.max() <= V_MAX


def test_learned_reward_is_the_reward_of_the_assigned_cluster(tmp_path: Path) -> None:
    method, demos, _ = fitted(tmp_path)
    r = method.learned_reward(demos.obs)
    assert r.shape == (demos.n_rows,) and r.dtype == np.float64 and np.isfinite(r).all()
    clusters = method.policy().clusters(demos.obs)
    assert np.array_equal(r, method.reward_[clusters])
    assert method.learned_reward(demos.obs[0]).shape == (1,)
    assert method.learned_reward(demos.obs[:0]).shape == (0,)
    with pytest.raises(RuntimeError, match="not fitted"):
        DeepIRL().learned_reward(demos.obs)


def test_save_writes_reward_net_clusterer_and_summary(tmp_path: Path) -> None:
    method, _, _ = fitted(tmp_path)
    out = tmp_path / "artifacts"
    method.save(out)
    state = torch.load(out / "reward_net.pt", weights_only=True)
    assert len(state["history"]) == SMALL["irl_iters"]
    assert state["cluster_features"].shape[0] == method.clusterer.n_clusters_
    with np.load(out / "clusterer.npz") as z:
        assert z["labels"].shape == (len(z["subsample"]),)
        assert z["centroids"].shape[0] == method.clusterer.n_clusters_
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_clusters"] == method.clusterer.n_clusters_
    assert len(summary["cluster_reward"]) == summary["n_clusters"]
    assert "lane_length" in summary["centroids_physical"]
    assert summary["features"] == list(PAPER_FEATURES)  # "all": the paper's 11


def test_same_seed_same_model_other_seed_other_clustering(tmp_path: Path) -> None:
    a, demos, rows_a = fitted(tmp_path / "a", seed=3)
    b, _, rows_b = fitted(tmp_path / "b", seed=3)
    assert np.array_equal(a.cluster_action_, b.cluster_action_)
    assert np.array_equal(a.reward_, b.reward_)
    assert np.array_equal(a.learned_reward(demos.obs), b.learned_reward(demos.obs))
    assert rows_a == rows_b
    c, _, _ = fitted(tmp_path / "c", seed=4)
    assert not np.array_equal(a.clusterer.subsample_, c.clusterer.subsample_) or \
        not np.array_equal(a.reward_, c.reward_)


def test_bad_choices_are_rejected(tmp_path: Path) -> None:
    demos = synthetic_demos(10)
    for over in ({"action": "accel"}, {"action_rule": "sample"}):
        method = DeepIRL(DeepIRL.make_params({**SMALL, **over}))
        with pytest.raises(ValueError, match=next(iter(over))):
            method.fit(synthetic_ctx(demos, tmp_path))


# ---------------------------------------------------------------------------------------------
# With SUMO: the ci run on tiny through the runner
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module", autouse=True)
def _restore_process_state(restore_process_state: None) -> None:
    """execute() runs in this process here: undo its process-wide settings afterwards
    (tests/conftest.py)."""


@pytest.fixture(scope="module")
def ci_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, dict[str, Any], Path]:
    """DeepIRL's first ci repetition on tiny, planned and executed as the runner does."""
    from benchmark.run.plan import plan
    from benchmark.run.worker import execute
    from benchmark.tasks import load_tasks

    results = tmp_path_factory.mktemp("deepirl_ci") / "results"
    runs, skipped = plan(load_tasks(), discover(), profile="ci", tasks=[TASK],
                         methods=["DeepIRL"], results=results)
    assert len(runs) == 2 and not skipped  # ci: 2 repetitions
    spec = runs[0].spec
    return spec, execute(spec), Path(spec.run_dir)


class _ConstantSpeed:
    """The trivial baseline: every vehicle always asks for the same speed."""

    def __init__(self, speed: float) -> None:
        self.speed = speed

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        return np.full(len(obs), self.speed)


@pytest.mark.sumo
def test_ci_run_on_tiny_finishes_and_beats_standing_still(ci_run: Any) -> None:
    from benchmark.env.make import build
    from benchmark.evaluate import evaluate_trajectory
    from benchmark.experts import demonstrations_for
    from benchmark.tasks import load_tasks

    spec, man, run_dir = ci_run
    assert man["status"] == "finished", f"{man.get('error')}\n{man.get('traceback', '')}"
    assert man["sim_steps_train"] == 0  # offline: the model comes from the demonstrations
    assert man["params"]["n_clusters"] == 64  # the paper's setting at ci
    ours = man["metrics"]
    task = load_tasks().get(TASK)
    prof = task.profile("ci")
    scenario = build(task.dataset)
    demos = demonstrations_for(task, prof.horizon, spec.seeds["demo"], scenario=scenario)
    zero = evaluate_trajectory(task, prof.horizon, _ConstantSpeed(0.0), spec.seeds["eval"],
                               demos, scenario=scenario).metrics
    # Standing still is the baseline: its position error grows with every step. DeepIRL
    # must move the traffic closer to the demonstrations than that, in position and speed.
    assert ours["rmse_position"] < zero["rmse_position"], (ours, zero)
    assert ours["rmse_speed"] < zero["rmse_speed"], (ours, zero)
    # Artifacts and per-iteration diagnostics.
    art = run_dir / "artifacts"
    for name in ("reward_net.pt", "clusterer.npz", "summary.json"):
        assert (art / name).is_file(), name
    diag = [json.loads(ln) for ln in (run_dir / "diagnostics.jsonl").read_text().splitlines()]
    iters = [r for r in diag if "svf_gap_l1" in r]
    assert len(iters) == man["params"]["irl_iters"]
    assert all(math.isfinite(r["svf_gap_l1"]) for r in iters)
    assert min(r["svf_gap_l1"] for r in iters[-10:]) < iters[0]["svf_gap_l1"]
    summary = json.loads((art / "summary.json").read_text())
    assert summary["n_clusters"] <= 64 and len(summary["cluster_reward"]) == summary["n_clusters"]


@pytest.mark.sumo
def test_learned_reward_on_real_observations_is_finite_and_deterministic(tmp_path: Path) -> None:
    from benchmark.env.make import build
    from benchmark.experts import demonstrations_for, task_route_file
    from benchmark.run.plan import plan
    from benchmark.tasks import load_tasks

    reg = load_tasks()
    runs, _ = plan(reg, discover(), profile="smoke", tasks=[TASK], methods=["DeepIRL"],
                   results=tmp_path / "results")
    spec = runs[0].spec
    task = reg.get(TASK)
    prof = task.profile("smoke")
    scenario = build(task.dataset)
    demos = demonstrations_for(task, prof.horizon, spec.seeds["demo"], scenario=scenario)

    def fit(k: int) -> DeepIRL:
        ctx = FitContext(task=task, profile_name="smoke", profile=prof, scenario=scenario,
                         demos=demos, expert_route_file=task_route_file(task, scenario),
                         seed=spec.seeds["train"], workdir=tmp_path / f"art{k}")
        ctx.workdir.mkdir()
        method = DeepIRL(DeepIRL.Params(**spec.params))
        method.fit(ctx)
        return method

    a, b = fit(0), fit(1)
    ra, rb = a.learned_reward(demos.obs), b.learned_reward(demos.obs)
    assert ra.shape == (demos.n_rows,) and np.isfinite(ra).all()
    assert np.array_equal(ra, rb)
    assert np.array_equal(a.cluster_action_, b.cluster_action_)
    speeds = a.policy().act(demos.obs, [""] * demos.n_rows)
    assert speeds.min() >= 0.0 and speeds.max() <= float(demos.meta["v_max"])
