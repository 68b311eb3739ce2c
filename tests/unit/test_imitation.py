"""Tests of the learners issue's fixes and additions (issue #20), without SUMO (toy simulation):
BC's training rows and input encodings, the adversarial generator's frozen normaliser and
what its discriminator sees, the queryable experts and BC-DAgger's aggregation.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from helpers import TOY_TASKS

from benchmark.api import FitContext
from benchmark.env.core import FAR, N_FEATURES, feature_index
from benchmark.env.make import build
from benchmark.experts import demonstrations_for, expert_for, get_expert, task_route_file
from benchmark.learners.action import make_window
from benchmark.learners.adversarial import AdversarialParams, fit_adversarial
from benchmark.learners.dagger import fit_dagger
from benchmark.learners.features import FEATURE_SETS, KINEMATIC_NAMES, encode, input_width
from benchmark.learners.learned import bc_rows
from benchmark.learners.ps_trpo import PSTRPO, PSTRPOConfig
from benchmark.oracles import IdmObsPolicy, idm_on_observation
from benchmark.tasks import load_tasks

M = 3  # lanes of the toy chain


@pytest.fixture(scope="module")
def toy_ctx(tmp_path_factory: pytest.TempPathFactory) -> FitContext:
    reg = load_tasks(TOY_TASKS)
    task = reg.get("toy/trajectory-v1")
    prof = task.profile("smoke")
    sc = build(task.dataset)
    demos = demonstrations_for(task, prof.horizon, 1, scenario=sc)
    return FitContext(task=task, profile_name="smoke", profile=prof, scenario=sc, demos=demos,
                      expert_route_file=task_route_file(task, sc), seed=3,
                      workdir=tmp_path_factory.mktemp("fit"))


def _rows(n: int, *, speed: float = 5.0, gap: float = 20.0, leader: float = 3.0,
          signal: float = 1.0, sig_dist: float = 50.0) -> np.ndarray:
    obs = np.zeros((n, M + N_FEATURES), dtype=np.float32)
    obs[:, 0] = 1.0
    for name, value in (("speed", speed), ("gap", gap), ("leader_speed", leader),
                        ("signal", signal), ("signal_distance", sig_dist),
                        ("speed_limit", 11.11), ("lane_length", 100.0)):
        obs[:, feature_index(name, M)] = value
    return obs


# -- input encodings ------------------------------------------------------------------------------


def test_encodings_keep_the_physical_features_where_an_action_window_reads_them() -> None:
    obs = _rows(4)
    assert np.array_equal(encode(obs, M, "all"), obs)
    assert np.array_equal(encode(obs, M, "physical"), obs[:, M:])
    kin = encode(obs, M, "kinematic")
    extra = len(KINEMATIC_NAMES)
    for name in FEATURE_SETS:
        assert encode(obs, M, name).shape[1] == input_width(name, M)
    # The physical features are the last N_FEATURES columns of every encoding, so an
    # acceleration window built for the encoded width reads the own speed right.
    assert np.array_equal(kin[:, extra:], obs[:, M:])
    window = make_window(kin.shape[1], SimpleNamespace(accel=2.0, decel=4.0), 1.0, 11.11,
                         clip_speed=False)
    assert np.allclose(window.bounds(kin)[0], 5.0 - 4.0)


def test_kinematic_columns_follow_their_definitions() -> None:
    red = encode(_rows(1, speed=6.0, gap=9.0, leader=2.0, signal=0.0, sig_dist=17.0), M,
                 "kinematic")[0]
    green = encode(_rows(1, signal=1.0, sig_dist=17.0), M, "kinematic")[0]
    col = {n: i for i, n in enumerate(KINEMATIC_NAMES)}
    assert red[col["closing_speed"]] == pytest.approx(4.0)
    assert red[col["inverse_gap"]] == pytest.approx(1.0 / 10.0)
    assert red[col["leader_stop_decel"]] == pytest.approx((36.0 - 4.0) / 20.0)
    assert red[col["stopline_gap"]] == pytest.approx(17.0)
    assert red[col["stopline_decel"]] == pytest.approx(36.0 / 36.0)
    # A green light is no obstacle: its stop line is as far as nothing at all.
    assert green[col["stopline_gap"]] == pytest.approx(FAR)


def test_an_unknown_encoding_names_the_choices() -> None:
    with pytest.raises(ValueError, match="kinematic"):
        encode(_rows(1), M, "one-hot")


# -- training rows -------------------------------------------------------------------------------


def test_bc_fits_only_rows_with_a_real_next_speed(toy_ctx: FitContext) -> None:
    d = toy_ctx.demos
    made_up = np.asarray(d.terminal) | np.asarray(d.truncated)
    assert made_up.any(), "the toy demonstrations should have exits and a horizon"
    obs, speeds = bc_rows(d)
    assert len(obs) == len(speeds) == int((~made_up).sum())
    assert np.array_equal(obs, np.asarray(d.obs)[~made_up])
    assert np.array_equal(speeds, np.asarray(d.action)[~made_up])


# -- the adversarial generator -------------------------------------------------------------------


def _norm_state(policy: Any) -> list[np.ndarray]:
    return [v.detach().clone().numpy() for v in policy.norm.state_dict().values()]


@pytest.mark.parametrize("freeze", [True, False])
def test_the_generator_normaliser_is_frozen_only_when_asked(toy_ctx: FitContext,
                                                            freeze: bool) -> None:
    d = toy_ctx.demos
    algo = PSTRPO(d.obs.shape[1], 0.0, 11.11, PSTRPOConfig(update_period=10, freeze_norm=freeze))
    algo.policy.norm.update(bc_rows(d)[0])
    before = _norm_state(algo.policy)
    env = toy_ctx.make_env()
    try:
        algo.collect(env, 10)
    finally:
        env.close()
    same = all(np.array_equal(a, b) for a, b in zip(before, _norm_state(algo.policy), strict=True))
    assert same is freeze


def test_adversarial_fit_keeps_the_demonstration_statistics(toy_ctx: FitContext) -> None:
    """The generator's normaliser after training is the one fitted on the (encoded) BC rows."""
    params = AdversarialParams(bc_epochs=1, update_period=10, action="speed")
    trainer = fit_adversarial(SimpleNamespace(params=params), toy_ctx, "gail")
    rows = encode(bc_rows(toy_ctx.demos)[0], M, params.features)
    ref = PSTRPO(rows.shape[1], 0.0, 11.11, PSTRPOConfig())
    ref.policy.norm.update(rows)
    for a, b in zip(_norm_state(ref.policy), _norm_state(trainer.algo.policy), strict=True):
        assert np.array_equal(a, b)
    # The discriminator sees a speed action as the environment applies it: from 2 m/s with
    # accel 2 and decel 4 (dt 1 s), a command of 11 m/s drives 4 m/s and one of 0 m/s stays 0.
    obs = encode(_rows(2, speed=2.0), M, params.features)
    seen = trainer._effective(np.array([11.0, 0.0], dtype=np.float32), obs)
    assert np.allclose(seen, [4.0, 0.0])


@pytest.mark.parametrize("kind", ["gail", "airl"])
def test_absorbing_states_at_exits(toy_ctx: FitContext, kind: str) -> None:
    """With exit_value="absorbing" the discriminator reads an absorbing indicator: an exit's
    next state is the absorbing state, one absorbing row follows per exit (for the expert's
    draws and the policy's rollout alike), and the generator values an exit at the learned
    absorbing reward over (1 - gamma)."""
    params = AdversarialParams(bc_epochs=1, update_period=10, disc_epochs=1, generator_epochs=1,
                               exit_value="absorbing")
    log: list[dict[str, Any]] = []
    # A fresh budget (the module's context is shared) and a log to read.
    ctx = dataclasses.replace(toy_ctx, sim_steps_used=0, log=log.append)
    trainer = fit_adversarial(SimpleNamespace(params=params), ctx, kind)
    x = trainer.expert
    exits = np.flatnonzero(x.terminal)
    assert trainer.absorbing and trainer.n_expert_exits == len(exits) > 0
    width = x.obs.shape[1] + 1
    e = len(exits[:2])  # exit rows first, then 3 rows in the network, then 2 absorbing
    rows = np.r_[exits[:2], np.flatnonzero(~x.terminal)[:3]]
    z, a, zn, t, logp = trainer._batch(x.obs[rows], x.act[rows], x.next_obs[rows],
                                       x.terminal[rows], absorbing_rows=2)
    n = e + 5
    assert z.shape == zn.shape == (n, width) and a.shape == t.shape == logp.shape == (n,)
    assert not t.any()  # what follows an exit is learned, never cut to 0
    assert (z[:e + 3, -1] == 0).all() and (z[e + 3:, -1] == 1).all()  # the indicator
    assert (zn[:e] == trainer.z_absorbing).all() and (zn[e:e + 3, -1] == 0).all()
    assert (z[e + 3:] == trainer.z_absorbing).all() and (zn[e + 3:] == trainer.z_absorbing).all()
    assert (a[e + 3:] == 0).all() and (logp[e + 3:] == 0).all()
    # Expert draws: the absorbing share is the expert's exits among its transitions + exits.
    draw = trainer._expert_batch(20000)
    share = float((draw[0][:, -1] == 1).float().mean())
    assert share == pytest.approx(len(exits) / (len(x) + len(exits)), abs=0.02)
    # The learned reward of states in the network reads indicator 0 (the right width).
    assert trainer.state_reward(toy_ctx.demos.obs[:4]).shape == (4,)
    iters = [row for row in log if row.get("phase") == "adversarial"]
    assert iters and all(np.isfinite(row["absorbing_reward"]) for row in iters)
    assert iters[-1]["absorbing_reward"] == pytest.approx(trainer.absorbing_reward(), abs=1e-6)


# -- queryable experts and DAgger ----------------------------------------------------------------


def test_only_experts_with_a_known_law_can_be_queried(toy_ctx: FitContext) -> None:
    q = get_expert("idm").query_policy(toy_ctx.task, toy_ctx.demos, None)
    assert isinstance(q, IdmObsPolicy)
    obs = np.asarray(toy_ctx.demos.obs[:50])
    assert np.allclose(q.act(obs, []),
                       idm_on_observation(obs, M, q.v_max, step_length=1.0, params=q.params))
    for name in ("idm-hetero", "krauss-sanity", "ngsim"):
        assert get_expert(name).query_policy(toy_ctx.task, toy_ctx.demos, None) is None


def test_dagger_labels_the_states_its_policy_visits(toy_ctx: FitContext) -> None:
    """Each round adds the visited states with the expert's labels; queries are counted and
    the training steps charged to the run's budget."""
    seen: list[tuple[np.ndarray, np.ndarray]] = []

    def fit(obs: np.ndarray, speeds: np.ndarray, scale: float) -> str:
        assert scale == pytest.approx(len(bc_rows(toy_ctx.demos)[0]) / len(obs))
        seen.append((obs, speeds))
        return f"model{len(seen)}"

    class Cruise:
        def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
            return np.full(len(obs), 11.11)

    expert = expert_for(toy_ctx.task).query_policy(toy_ctx.task, toy_ctx.demos, None)
    toy_ctx.sim_steps_used = 0
    model, result = fit_dagger(toy_ctx, expert, fit, lambda m: Cruise(), iterations=2,
                               max_rollout_steps=20)
    assert model == "model3" and result.iterations == 2
    demo_rows = len(bc_rows(toy_ctx.demos)[0])
    assert len(seen[0][0]) == demo_rows == result.demo_rows
    added = len(seen[2][0]) - demo_rows
    assert added == result.expert_queries == result.rows - demo_rows > 0
    new_obs, new_lab = seen[2][0][demo_rows:], seen[2][1][demo_rows:]
    assert np.allclose(new_lab, expert.act(new_obs, []), atol=1e-5)
    assert 0 < toy_ctx.sim_steps_used <= toy_ctx.budget


def test_an_encoded_policy_drives_raw_observations_and_keeps_its_encoding(
        toy_ctx: FitContext, tmp_path: Path) -> None:
    """BC with an encoding acts on the environment's raw observations (the encoding travels
    with the network: BetaPolicy.encoding), and a retraining copy keeps it."""
    from benchmark.learners.learned import BetaSpeedPolicy
    from benchmark.learners.reward_rl import clone_policy
    from methods.bc import BC

    m = BC(BC.make_params({"features": "kinematic"}, profile="smoke"))
    m.fit(toy_ctx)
    net = m.warm_start()
    assert net.encoding == (M, "kinematic") and net.obs_dim == input_width("kinematic", M)
    raw = np.asarray(toy_ctx.demos.obs[:40])
    direct = BetaSpeedPolicy(net).act(raw, [])
    unencoded = BetaSpeedPolicy(clone_policy(net, toy_ctx.task.dynamics, toy_ctx.task))
    assert np.array_equal(direct, unencoded.act(raw, []))
    plain = BC(BC.make_params({"features": "all"}, profile="smoke"))
    plain.fit(toy_ctx)
    assert plain.warm_start().encoding is None


def test_the_planner_skips_dagger_where_the_expert_cannot_be_queried(tmp_path: Path) -> None:
    """A method's ``unsupported(task)`` keeps the cell out of the plan, with the reason, so a
    sweep does not run it into a failure."""
    from benchmark.plugins import discover
    from benchmark.run.plan import plan

    reg = load_tasks(TOY_TASKS)
    runs, skipped = plan(reg, discover(), profile="smoke",
                         tasks=["toy/trajectory-v1", "toy/krauss-sanity-v0"],
                         methods=["BC-DAgger"], results=tmp_path)
    assert {r.spec.task_id for r in runs} == {"toy/trajectory-v1"}
    (cell,) = skipped
    assert cell.task_id == "toy/krauss-sanity-v0" and "cannot be" in cell.reason
    assert get_expert("krauss-sanity").queryable is False and get_expert("idm").queryable
