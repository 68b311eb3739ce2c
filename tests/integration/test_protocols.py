"""The hand-crafted reward and the reward protocols (reward recovery, dynamics transfer)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import REPO

from benchmark.reward import G_MIN, V_MAX, desired, mean_reward, reward_from


def test_reward_definition_exact_values() -> None:
    from benchmark.reward import S0, TAU_H, safe_gap

    # The safe gap is a 2 s headway whose value at the speed limit is the paper's g_min.
    assert safe_gap(np.array([V_MAX]))[0] == pytest.approx(G_MIN)
    assert S0 == pytest.approx(3.0) and TAU_H == 2.0
    # Free road at the speed limit: no penalty.
    assert reward_from(np.array([V_MAX]), np.array([V_MAX]), np.array([200.0]))[0] == 0.0
    # Stopped with nothing ahead: v_des = v_max, full speed penalty.
    assert reward_from(np.array([0.0]), np.array([V_MAX]), np.array([200.0]))[0] == pytest.approx(-1.0)
    # Standing in a queue at the standstill gap: v_des = 0, g_des = g: no penalty.
    assert reward_from(np.array([0.0]), np.array([0.0]), np.array([S0]))[0] == 0.0
    # Steady following at the safe headway, at any speed: no penalty.
    for v in (2.0, 5.0, 8.0, V_MAX):
        assert reward_from(np.array([v]), np.array([v]), np.array([S0 + TAU_H * v]))[0] == 0.0
    # 10 m behind a stopped obstacle at 5 m/s: v_des = (10 - 3) / 2, g_des = g_safe(5) = 13.
    r = reward_from(np.array([5.0]), np.array([0.0]), np.array([10.0]))[0]
    assert r == pytest.approx(-(((5 - 3.5) / V_MAX) ** 2 + ((10 - 13) / 25) ** 2))
    # Tailgating at the speed limit: the full gap term of the paper's g_min.
    r = reward_from(np.array([V_MAX]), np.array([V_MAX]), np.array([5.0]))[0]
    assert r == pytest.approx(-(((V_MAX - 1.0) / V_MAX) ** 2 + ((5 - G_MIN) / G_MIN) ** 2))
    v_des, g_des = desired(np.array([4.0]), np.array([4.0]), np.array([45.0]))
    assert v_des[0] == pytest.approx(min((45 - S0) / TAU_H, V_MAX)) and g_des[0] == 45.0


def test_waiting_in_a_queue_costs_less_than_running_the_red() -> None:
    """The reason for the safe-gap form (module docstring): a queue at SUMO's jam gap is free."""
    from benchmark.reward import RED_LIGHT_PENALTY

    queue = reward_from(np.zeros(3), np.zeros(3), np.array([2.5, 3.0, 4.0]))
    assert np.all(queue > -0.01)
    # A minute of waiting in the queue costs less than one red-light crossing.
    assert -60 * queue.min() < RED_LIGHT_PENALTY


def test_red_light_obstacle_has_no_gap_term_and_crossing_on_red_is_penalised() -> None:
    from benchmark.reward import RED_LIGHT_PENALTY, TAU_H

    red = np.array([True])
    # Stopped at the stop line of a red light: nothing to improve, reward 0 (a stopped leader
    # at the same gap would cost the gap term of the standstill gap).
    assert reward_from(np.array([0.0]), np.array([0.0]), np.array([0.0]), red)[0] == 0.0
    assert reward_from(np.array([0.0]), np.array([0.0]), np.array([0.0]))[0] == pytest.approx(
        -((3.0 / G_MIN) ** 2))
    # Approaching a red 10 m away: v_des = 10 / tau_h, no gap penalty.
    v_des, g_des = desired(np.array([8.0]), np.array([0.0]), np.array([10.0]), red)
    assert v_des[0] == pytest.approx(10.0 / TAU_H) and g_des[0] == 10.0
    # The penalty is a few times the stop-and-go cost it must outweigh (module docstring).
    stop_and_go = sum(((V_MAX - 2 * k) / V_MAX) ** 2 for k in range(6))
    assert RED_LIGHT_PENALTY > 3 * stop_and_go


def test_handcrafted_reward_charges_the_crossing_once(tiny_scenario) -> None:
    from benchmark.env.core import N_FEATURES, TrafficSim, feature_index
    from benchmark.reward import RED_LIGHT_PENALTY, HandcraftedReward

    m = len(TrafficSim(tiny_scenario, seed=0, horizon=1.0).lane_ids)
    obs = np.zeros((2, N_FEATURES + m), np.float32)
    obs[:, feature_index("speed", m)] = V_MAX
    obs[:, feature_index("gap", m)] = 200.0
    obs[:, feature_index("signal", m)] = 1.0
    obs[:, feature_index("signal_distance", m)] = 200.0
    r = HandcraftedReward(m)(obs, np.zeros(2), obs, np.zeros(2, bool), np.array([False, True]))
    assert r[0] == 0.0 and r[1] == pytest.approx(-RED_LIGHT_PENALTY)


def test_mean_reward_averages_per_vehicle_first() -> None:
    veh = np.array([0, 0, 0, 1])
    rew = np.array([-1.0, -1.0, -1.0, 0.0])
    assert mean_reward(veh, rew) == pytest.approx(-0.5)  # not -0.75


def test_rank_correlation_of_the_true_reward_is_one(tiny_scenario) -> None:
    from benchmark.demos import record
    from benchmark.env.core import TrafficSim
    from benchmark.experts import get_expert
    from benchmark.experts.sumo_model import expert_route_file
    from benchmark.protocols.reward_recovery import reward_grid, reward_rank_correlation
    from benchmark.reward import handcrafted_reward

    sim = TrafficSim(tiny_scenario, seed=1, horizon=120, controlled=False,
                     route_file=expert_route_file(tiny_scenario, get_expert("idm")))
    demos = record(sim)
    sim.close()
    m = len(demos.meta["lane_ids"])
    assert reward_rank_correlation(lambda o: handcrafted_reward(o, m), demos) == pytest.approx(1.0)
    assert reward_rank_correlation(lambda o: -handcrafted_reward(o, m), demos) == pytest.approx(-1.0)
    grid = reward_grid(lambda o: handcrafted_reward(o, m), demos)
    np.testing.assert_allclose(grid["learned"], grid["true"])
    assert grid["true"].shape == (len(grid["speeds"]), len(grid["gaps"]))


@pytest.mark.sumo
@pytest.mark.slow
def test_both_protocols_end_to_end(tmp_path: Path) -> None:
    """Smoke runs of Expert, BC and PS-AIRL on the tiny reward tasks: the rows, labels and
    metrics each protocol promises, and the expert's quality check."""
    from benchmark.cli import main

    res = tmp_path / "res"
    rc = main(["run", "--profile", "smoke", "--tasks", "tiny/reward-recovery-v0",
               "tiny/dynamics-transfer-v0", "--methods", "Expert", "BC", "PS-AIRL",
               "--results", str(res), "--jobs", "2", "--strict"])
    assert rc == 0
    rows = pd.concat(pd.read_parquet(p) for p in res.rglob("metrics.parquet"))
    rr = rows[rows.task_id == "tiny/reward-recovery-v0"]
    assert set(rr.method) == {"Expert", "BC", "PS-AIRL"}
    assert set(rr[rr.metric == "reward_rank_correlation"].method) == {"PS-AIRL"}
    dt = rows[rows.task_id == "tiny/dynamics-transfer-v0"]
    assert set(dt.method) == {"Expert", "BC (D)", "PS-AIRL", "PS-AIRL (D)"}
    mr = rows[rows.metric == "mean_reward"].value
    assert np.isfinite(mr).all() and (mr <= 0).all()
    man = json.loads((res / "smoke" / "tiny__reward-recovery-v0" / "Expert" / "rep0"
                      / "manifest.json").read_text())
    q = man["expert"]
    assert {"mean_reward", "sumo_idm_mean_reward", "better_than_sumo", "greedy_mean_reward",
            "action", "terminal_value"} <= set(q)
    assert q["action"] == "residual" and q["terminal_value"] == "bootstrap"
    # The checkpoint selection: the initial policy and one row per evaluation, one chosen.
    sel = q["selection"]
    assert sel[0]["episodes"] == 0 and sum(r["chosen"] for r in sel) >= 1
    assert max(r["mean_reward"] for r in sel) == next(r for r in sel if r["chosen"])["mean_reward"]
    # The Expert row re-runs the expert: its reward is the one the quality check measured
    # under another seed; both are real numbers from a simulation.
    assert np.isfinite(q["mean_reward"]) and np.isfinite(q["sumo_idm_mean_reward"])
    assert np.isfinite(q["greedy_mean_reward"])
    assert (res / "smoke" / "tiny__reward-recovery-v0" / "PS-AIRL" / "rep0" / "artifacts"
            / "reward_grid.npz").is_file()


def test_residual_expert_starts_at_the_greedy_speed_and_stays_feasible(tiny_scenario) -> None:
    """The expert's action (ResidualWindow): mode 0.5 is the reward's greedy speed, every
    action is a feasible speed, and ``from_speed`` inverts ``to_speed`` inside the residual."""
    import torch

    from benchmark.env.core import TrafficSim
    from benchmark.learners.learned import BetaSpeedPolicy
    from benchmark.learners.reward_rl import expert_policy as _expert_policy
    from benchmark.tasks import Dynamics

    sim = TrafficSim(tiny_scenario, seed=0, horizon=40.0, controlled=False)
    ids, obs = sim.reset()
    rows = [obs]
    for _ in range(30):
        b = sim.step(None)
        if len(b.obs):
            rows.append(b.obs)
    sim.close()
    obs = np.concatenate(rows).astype(np.float32)
    assert len(obs) > 20
    pol = _expert_policy(obs.shape[1], 11.0, "residual", Dynamics(accel=2.0, decel=4.0), 1.0)
    w = pol.speed_window
    assert w.action == "residual" and w.radius == 4.0
    np.testing.assert_allclose(BetaSpeedPolicy(pol).act(obs, []), w.greedy(obs), atol=1e-5)
    v = obs[:, w.speed_index].astype(np.float64)
    for u in (np.zeros(len(obs)), np.ones(len(obs)), np.random.default_rng(0).random(len(obs))):
        s = w.to_speed(obs, u)
        assert np.all(s >= np.maximum(v - 4.0, 0) - 1e-9) and np.all(s <= np.minimum(v + 2.0, 11.0) + 1e-9)
        np.testing.assert_allclose(w.to_speed(obs, w.from_speed(obs, s)), s, atol=1e-5)
    with torch.no_grad():
        d = pol.dist(torch.tensor(obs))
    np.testing.assert_allclose(d.concentration1.numpy(), d.concentration0.numpy())


def test_overlapping_the_leader_is_priced_as_a_collision() -> None:
    from benchmark.reward import COLLISION_PENALTY

    touching = reward_from(np.array([0.0]), np.array([0.0]), np.array([0.0]))[0]
    overlap = reward_from(np.array([0.0]), np.array([0.0]), np.array([-0.5]))[0]
    assert touching > -0.1 and overlap < touching - COLLISION_PENALTY + 0.1
    # A stop line is never "overlapped": its gap is clipped at 0 and it has no gap term.
    assert reward_from(np.array([0.0]), np.array([0.0]), np.array([-0.5]), np.array([True]))[0] > -1


@pytest.mark.sumo
def test_expert_diagnosis_script_reports_sampled_and_mode_behaviour(capsys) -> None:
    """scripts/diagnose_expert.py: the loop NOTES.md's finding on the expert was measured with."""
    import importlib.util

    path = REPO / "scripts" / "diagnose_expert.py"
    spec = importlib.util.spec_from_file_location("diagnose_expert", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--dataset", "tiny", "--horizon", "40", "--episodes", "2"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 2 and out[0].startswith("episode 1: sampled rollout")
    assert "red crossings" in out[1] and "by its mode: r-bar" in out[1]


def _synthetic_obs(n_lanes: int, **features: float) -> np.ndarray:
    """One observation row with the named features set (others 0; a green light, nothing near)."""
    from benchmark.env.core import FAR, N_FEATURES, feature_index

    o = np.zeros((1, N_FEATURES + n_lanes), dtype=np.float32)
    base = {"signal": 1.0, "signal_distance": FAR, "gap": FAR, "speed_limit": V_MAX}
    for name, value in {**base, **features}.items():
        o[0, feature_index(name, n_lanes)] = value
    return o


def test_greedy_prior_maximises_the_reward_of_the_next_state() -> None:
    """The expert's prior looks one step ahead (the reward is that of the state reached):
    behind a stopped queue 20 m ahead at 8 m/s it brakes to ~(20 - 3) / 3 m/s, not to the
    current state's v_des of 8.5; on a free road it accelerates as hard as allowed; before a
    red line it comes to a stop in front of it."""
    from benchmark.env.core import N_FEATURES
    from benchmark.learners.reward_rl import action_space_for as _action_space
    from benchmark.tasks import Dynamics

    # obs_dim of one one-hot lane and the physical features.
    w = _action_space("residual", N_FEATURES + 1, Dynamics(accel=2.0, decel=4.0), 1.0,
                      V_MAX)[2]
    queue = _synthetic_obs(1, speed=8.0, gap=20.0, leader_speed=0.0)
    g = float(w.greedy(queue)[0])
    grid = np.linspace(4.0, 10.0, 6001)
    best = grid[np.argmax(reward_from(grid, np.zeros_like(grid), 20.0 - grid))]
    assert abs(g - best) < 0.11 and abs(g - 17 / 3) < 0.11
    assert float(w.greedy(_synthetic_obs(1, speed=5.0))[0]) == pytest.approx(7.0)
    v, dist = 11.0, 40.0  # closed loop in front of a red stop line 40 m ahead
    for _ in range(30):
        v = float(w.greedy(_synthetic_obs(1, speed=v, signal=0.0, signal_distance=dist))[0])
        dist -= v
        assert dist >= 0.0
    assert v == pytest.approx(0.0) and dist < 5.0
