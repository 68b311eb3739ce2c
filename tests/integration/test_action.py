"""The window action parameterisation (benchmark/learners/action.py): mapping, real SUMO stepping, and
the learners that can use it (BC, MA-GAIL)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import REPO

from benchmark.env.core import N_FEATURES, TrafficSim, feature_index
from benchmark.learners.action import SpeedWindow, WindowActionEnv, check_action, make_window

N_LANES = 3
OBS_DIM = N_LANES + N_FEATURES
V = feature_index("speed", N_LANES)


def _window() -> SpeedWindow:
    return make_window(OBS_DIM, SimpleNamespace(accel=2.0, decel=4.0), 1.0, 11.0)


def _obs(speeds: np.ndarray) -> np.ndarray:
    obs = np.zeros((len(speeds), OBS_DIM), dtype=np.float32)
    obs[:, V] = speeds
    return obs


def test_window_bounds_follow_the_dynamics_and_the_speed_range() -> None:
    w = _window()
    assert w.speed_index == V and (w.low, w.high) == (-0.05, 1.05)
    lo, hi = w.bounds(_obs(np.array([0.0, 3.0, 10.0, 11.0])))
    np.testing.assert_allclose(lo, [0.0, 0.0, 6.0, 7.0])
    np.testing.assert_allclose(hi, [2.0, 5.0, 11.0, 11.0])


def test_to_speed_and_from_speed_are_inverse_inside_the_window() -> None:
    rng = np.random.default_rng(0)
    w = _window()
    obs = _obs(rng.uniform(0, 11, 500))
    u = rng.uniform(0, 1, 500)
    speeds = w.to_speed(obs, u)
    lo, hi = w.bounds(obs)
    assert np.all(speeds >= lo - 1e-9) and np.all(speeds <= hi + 1e-9)
    np.testing.assert_allclose(w.from_speed(obs, speeds), u, atol=1e-5)


def test_actions_beyond_the_window_act_as_its_boundary() -> None:
    w = _window()
    obs = _obs(np.array([5.0, 5.0]))
    np.testing.assert_allclose(w.to_speed(obs, np.array([-0.05, 1.05])), [1.0, 7.0])
    # An expert braking harder than decel (an emergency stop) maps to u = 0, not below.
    np.testing.assert_allclose(w.from_speed(obs, np.array([0.0, 9.0])), [0.0, 1.0])
    assert SpeedWindow.from_dict(w.to_dict()) == w


def test_unknown_action_names_the_choices() -> None:
    with pytest.raises(ValueError, match="window.*speed.*accel"):
        check_action("acceleration")


def _accel() -> SpeedWindow:
    return make_window(OBS_DIM, SimpleNamespace(accel=2.0, decel=4.0), 1.0, 11.0,
                       clip_speed=False)


def test_accel_actions_mean_the_same_acceleration_from_every_speed() -> None:
    w = _accel()
    assert (w.action, _window().action) == ("accel", "window")
    obs = _obs(np.array([0.0, 3.0, 10.0, 11.0]))
    lo, hi = w.bounds(obs)  # not cut at 0 and v_max
    np.testing.assert_allclose(lo, [-4.0, -1.0, 6.0, 7.0])
    np.testing.assert_allclose(hi, [2.0, 5.0, 12.0, 13.0])
    cruise = 4.0 / 6.0
    np.testing.assert_allclose(w.to_speed(obs, np.full(4, cruise)), [0.0, 3.0, 10.0, 11.0])
    # The expert's stopped and cruising speeds are one interior action each, not a corner.
    np.testing.assert_allclose(w.from_speed(obs, np.array([0.0, 3.0, 10.0, 11.0])),
                               np.full(4, cruise), rtol=1e-6)
    # A stopped vehicle stays at exactly 0 for every braking action; speeds stay in range.
    stopped = _obs(np.zeros(5))
    np.testing.assert_array_equal(w.to_speed(stopped, np.linspace(-0.05, cruise, 5)), 0.0)
    np.testing.assert_allclose(w.to_speed(_obs(np.array([11.0])), np.array([1.05])), [11.0])
    # What a discriminator sees: actions that drive the same speed look the same.
    eff = w.effective(stopped, np.linspace(-0.05, cruise, 5))
    np.testing.assert_allclose(eff, cruise, rtol=1e-6)
    np.testing.assert_allclose(w.effective(_obs(np.array([5.0])), np.array([0.3])), [0.3],
                               rtol=1e-6)
    # The window's effective action is its plain clip, as before.
    u = np.array([-0.05, 0.5, 1.05], dtype=np.float32)
    np.testing.assert_array_equal(_window().effective(_obs(np.full(3, 5.0)), u),
                                  np.clip(u, 0.0, 1.0))
    assert SpeedWindow.from_dict(w.to_dict()) == w


@pytest.mark.sumo
def test_window_env_drives_sumo_at_the_mapped_speeds(tiny_scenario) -> None:
    """Through the wrapper, u = 1 accelerates by accel * dt and u = 0 brakes by decel * dt."""
    sim = TrafficSim(tiny_scenario, seed=3, horizon=60.0, accel=2.0, decel=4.0, controlled=True)
    w = make_window(sim.obs_dim, SimpleNamespace(accel=2.0, decel=4.0), 1.0, sim.action_high)
    env = WindowActionEnv(sim, w)
    try:
        ids, obs = env.reset(seed=3)
        assert env.action_low == w.low and env.obs_dim == sim.obs_dim
        checked = 0
        for t in range(40):
            u = np.full(len(ids), 1.0 if t < 20 else 0.0)
            want = w.to_speed(obs, u)
            sb = env.step(u)
            got = dict(zip(sb.ids, sb.obs[:, w.speed_index], strict=True))
            for vid, s in zip(sb.prev_ids, want, strict=True):
                if vid in got:  # still in the network: its speed is what the window chose
                    assert got[vid] == pytest.approx(min(s, sim._vmax[sim._vindex[vid]]), abs=1e-3)
                    checked += 1
            ids, obs = sb.ids, sb.obs
        assert checked > 50
    finally:
        env.close()


@pytest.mark.sumo
@pytest.mark.parametrize("method,action", [("BC", "window"), ("MA-GAIL", "window"),
                                           ("MA-GAIL", "accel")])
def test_learners_with_window_actions_fit_drive_and_repeat(method: str, action: str,
                                                           tiny_scenario, tmp_path: Path) -> None:
    """A learner with action="window" (or "accel") fits on tiny, keeps every speed in what
    the dynamics allow, and the same seed gives the same policy outputs."""
    import torch

    from benchmark.api import FitContext
    from benchmark.experts import demonstrations_for, task_route_file
    from benchmark.learners.action import make_window
    from benchmark.tasks import load_tasks
    from methods.bc import BC
    from methods.ma_gail import MAGAIL

    task = load_tasks().get("tiny/trajectory-v0")
    prof = task.profile("smoke")
    demos = demonstrations_for(task, prof.horizon, 1, scenario=tiny_scenario,
                               cache=tmp_path / "demos")
    cls = {"BC": BC, "MA-GAIL": MAGAIL}[method]

    def fit() -> np.ndarray:
        ctx = FitContext(task=task, profile_name="smoke", profile=prof, scenario=tiny_scenario,
                         demos=demos, expert_route_file=task_route_file(task, tiny_scenario),
                         seed=4, workdir=tmp_path)
        m = cls(cls.make_params({"action": action}, profile="smoke"))
        m.fit(ctx)
        m.save(tmp_path)
        saved = torch.load(tmp_path / "model.pt")
        assert saved["speed_window"]["accel"] == task.dynamics.accel
        pol = m.policy()
        speeds = pol.act(demos.obs, [""] * len(demos.obs))
        # The window of the task's dynamics on the raw observation (BC reads an encoding of
        # it, whose speed column sits elsewhere: the bounds must not depend on that).
        lo, hi = make_window(demos.obs.shape[1], task.dynamics, task.step_length,
                             float(demos.meta["v_max"]),
                             clip_speed=action == "window").bounds(demos.obs)
        assert np.all(speeds >= np.maximum(lo, 0.0) - 1e-6)
        assert np.all(speeds <= np.minimum(hi, float(demos.meta["v_max"])) + 1e-6)
        return speeds

    np.testing.assert_array_equal(fit(), fit())


@pytest.mark.sumo
@pytest.mark.parametrize("action", ["window", "accel"])
def test_retraining_keeps_window_actions_with_the_new_dynamics(action: str, tiny_scenario) -> None:
    """Dynamics transfer: a window (or acceleration) policy retrained under 5/5 gets the 5/5
    interval of the same kind; a policy applied directly keeps its own (benchmark/learners/action.py)."""
    from benchmark.learners.learned import new_speed_policy
    from benchmark.learners.reward_rl import train_reward_policy
    from benchmark.tasks import load_tasks

    task = load_tasks().get("tiny/dynamics-transfer-v0")
    sim = TrafficSim(tiny_scenario, seed=0, horizon=1.0)
    init = new_speed_policy(sim.obs_dim, sim.action_high, action=action,
                            dynamics=task.dynamics, step_length=task.step_length)
    algo = train_reward_policy(tiny_scenario, task, 30.0, task.transfer_dynamics, steps=20,
                               seed=1, init_policy=init)
    w = algo.policy.speed_window
    assert w.action == action
    assert (w.accel, w.decel) == (task.transfer_dynamics.accel, task.transfer_dynamics.decel)
    assert (init.speed_window.accel, init.speed_window.decel) == (task.dynamics.accel,
                                                                  task.dynamics.decel)


def _load_script(name: str):
    import importlib.util

    path = REPO / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.sumo
def test_ablation_script_fits_evaluates_and_reports(capsys) -> None:
    """scripts/ablate_learner.py: the ablation loop NOTES.md's findings were measured with."""
    mod = _load_script("ablate_learner")
    assert mod.main(["PS-AIRL", "--task", "tiny/trajectory-v0", "--horizon", "60",
                     "--steps", "150", "--set", "action=window", "bc_epochs=1"]) == 0
    out = capsys.readouterr().out
    assert "action=window" in out and "rmse_position" in out
    assert "disc_accuracy_expert" in out and "r(s) on expert states" in out
    assert "rollout_stopped_fraction" in out and "expert_stopped_fraction" in out
    with pytest.raises(SystemExit, match="name=value"):
        mod.main(["BC", "--set", "epochs"])


@pytest.mark.sumo
def test_noisy_oracle_script_scores_idm_obs_with_added_one_step_error(capsys) -> None:
    """scripts/noisy_oracle.py: IDM-obs with noise of a chosen one-step error, closed loop."""
    mod = _load_script("noisy_oracle")
    assert mod.main(["--task", "tiny/trajectory-v1", "--horizon", "60", "--mae", "0", "0.2",
                     "--seeds", "2"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "added MAE" in ln]
    assert len(lines) == 2
    clean, noisy = (float(ln.split("one-step MAE ")[1].split(";")[0]) for ln in lines)
    assert noisy > clean  # the noise is there, and measured on the demonstrations
    assert lines[1].count(",") >= 2  # one RMSE per noise seed


@pytest.mark.sumo
def test_adversarial_diagnostics_carry_the_rollout_census(tiny_scenario, tmp_path: Path) -> None:
    """Every adversarial iteration logs the share of stopped vehicles and the mean speed of its
    rollout beside the expert's (the census that shows a generator that never waits)."""
    from benchmark.api import FitContext
    from benchmark.experts import demonstrations_for, task_route_file
    from benchmark.learners.adversarial import HALTING_SPEED
    from benchmark.tasks import load_tasks
    from methods.ps_airl import PSAIRL

    task = load_tasks().get("tiny/trajectory-v0")
    prof = task.profile("smoke")
    demos = demonstrations_for(task, prof.horizon, 1, scenario=tiny_scenario,
                               cache=tmp_path / "demos")
    rows: list[dict] = []
    ctx = FitContext(task=task, profile_name="smoke", profile=prof, scenario=tiny_scenario,
                     demos=demos, expert_route_file=task_route_file(task, tiny_scenario),
                     seed=4, workdir=tmp_path, log=rows.append)
    m = PSAIRL(PSAIRL.make_params(profile="smoke"))
    m.fit(ctx)
    adv = [r for r in rows if r.get("phase") == "adversarial"]
    assert adv
    tr = demos.transitions()
    v_next = tr["next_obs"][~tr["truncated"]][:, feature_index("speed", len(demos.meta["lane_ids"]))]
    for r in adv:
        assert 0.0 <= r["rollout_stopped_fraction"] <= 1.0
        assert 0.0 <= r["rollout_mean_speed"] <= float(demos.meta["v_max"]) + 1e-6
        assert r["expert_stopped_fraction"] == pytest.approx(float(np.mean(v_next < HALTING_SPEED)))
        assert r["expert_mean_speed"] == pytest.approx(float(np.mean(v_next)), rel=1e-5)
