"""Tests of the PS-TRPO generator optimiser (benchmark/learners/ps_trpo.py) and its networks (benchmark/learners/nets.py)."""

from __future__ import annotations

import importlib.util
import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from helpers import REPO

from benchmark.learners.nets import (
    BetaActor,
    BetaPolicy,
    RunningNorm,
    action_to_unit,
    beta_action_entropy,
    beta_action_log_prob,
    unit_to_action,
)
from benchmark.learners.ps_trpo import (
    PSTRPO,
    AgentBatchEnv,
    EpisodeCursor,
    GymAgentBatchEnv,
    PSTRPOConfig,
    StepBatch,
    collect,
    compute_gae,
    trpo_step,
)

torch.set_num_threads(1)



# ---------------------------------------------------------------------------------------------
# A tiny synthetic multi-agent env with a variable population
# ---------------------------------------------------------------------------------------------
class SchedEnv:
    """Agents enter and leave at fixed steps; reward = -(a - target(obs))^2.

    Agent ``k`` enters at step ``start + gap * k`` and leaves (terminated) after ``5 + 3 * (k % 4)``
    actions; the episode ends at ``horizon`` (agents present then are truncated). No agent is
    present for the first ``start`` steps. Observations are ``[100 u, 0.01 w, 5]`` with fresh
    ``u, w ~ U(-1, 1)`` each step, so raw features span four orders of magnitude plus a constant
    column (exercises the normaliser). The best action is ``target = 5 + 2.5 u + 1.5 w``.
    """

    obs_dim = 3
    action_low = 0.0
    action_high = 10.0

    def __init__(self, n_agents: int = 8, horizon: int = 40, start: int = 2, gap: int = 3) -> None:
        self.n_agents, self.horizon, self.start, self.gap = n_agents, horizon, start, gap
        self.rng = np.random.default_rng(0)

    @staticmethod
    def target(obs: np.ndarray) -> np.ndarray:
        return 5.0 + 2.5 * obs[:, 0] / 100.0 + 1.5 * obs[:, 1] / 0.01

    def _obs(self, n: int) -> np.ndarray:
        uw = self.rng.uniform(-1.0, 1.0, size=(n, 2))
        return np.column_stack([100.0 * uw[:, 0], 0.01 * uw[:, 1], np.full(n, 5.0)]).astype(np.float32)

    def _present(self) -> list[str]:
        ids = []
        for k in range(self.n_agents):
            enter = self.start + self.gap * k
            if enter <= self.t < enter + 5 + 3 * (k % 4):
                ids.append(f"veh{k}")
        return ids

    def reset(self, seed: int | None = None) -> tuple[list[str], np.ndarray]:
        self.rng = np.random.default_rng(seed)
        self.t = 0
        self.ids = self._present()
        self.obs = self._obs(len(self.ids))
        return list(self.ids), self.obs.copy()

    def step(self, actions: np.ndarray) -> StepBatch:
        actions = np.asarray(actions, dtype=np.float64).reshape(len(self.ids))
        reward = -((actions - self.target(self.obs)) ** 2) if len(self.ids) else np.zeros(0)
        prev = self.ids
        self.t += 1
        now = self._present()
        # Each acting agent's obs after the step (for leavers: a last observation).
        nxt = self._obs(len(prev))
        terminated = np.array([aid not in now for aid in prev], dtype=bool)
        done = self.t >= self.horizon
        carried = {aid: nxt[j] for j, aid in enumerate(prev)}
        ids = [] if done else now
        obs = np.array([carried[a] if a in carried else self._obs(1)[0] for a in ids], dtype=np.float32)
        self.ids, self.obs = ids, obs.reshape(len(ids), 3)
        return StepBatch(prev, nxt, reward, terminated, ids, self.obs.copy(), done)


class EmptyEnv:
    """No vehicle ever enters (e.g. the first seconds of a SUMO scenario)."""

    obs_dim = 4
    action_low = 0.0
    action_high = 1.0

    def reset(self, seed: int | None = None) -> tuple[list[str], np.ndarray]:
        self.t = 0
        return [], np.zeros((0, 4), dtype=np.float32)

    def step(self, actions: np.ndarray) -> StepBatch:
        assert np.asarray(actions).shape == (0,)
        self.t += 1
        e = np.zeros((0, 4), dtype=np.float32)
        return StepBatch([], e, np.zeros(0), np.zeros(0, bool), [], e, self.t >= 7)


def mean_abs_error(algo: PSTRPO, n: int = 2000) -> float:
    env = SchedEnv()
    env.rng = np.random.default_rng(123)
    obs = env._obs(n)
    return float(np.mean(np.abs(algo.act(obs, deterministic=True) - SchedEnv.target(obs))))


# ---------------------------------------------------------------------------------------------
# Networks
# ---------------------------------------------------------------------------------------------
def test_beta_log_prob_includes_jacobian_and_integrates_to_one() -> None:
    torch.manual_seed(0)
    actor = BetaActor(3)
    with torch.no_grad():
        actor.net[-1].bias.copy_(torch.tensor([0.7, -0.3]))  # an asymmetric Beta
    obs = torch.zeros(1, 3)
    dist = actor.dist(obs)
    low, high = -2.0, 3.0
    grid = torch.linspace(low, high, 20001)[1:-1]
    logp = beta_action_log_prob(torch.distributions.Beta(dist.concentration1.expand(len(grid)),
                                                         dist.concentration0.expand(len(grid))), grid, low, high)
    integral = float(torch.trapezoid(logp.exp(), grid).detach())
    assert integral == pytest.approx(1.0, abs=1e-3)
    x = action_to_unit(grid[:5], low, high)
    assert torch.allclose(logp[:5], dist.log_prob(x) - math.log(high - low))
    assert torch.allclose(unit_to_action(x, low, high), grid[:5], atol=1e-5)


def test_beta_params_at_least_one_and_mean_action() -> None:
    torch.manual_seed(0)
    pol = BetaPolicy(3, 0.0, 15.0)
    with torch.no_grad():
        for p in pol.actor.parameters():
            p.normal_(0.0, 3.0)  # extreme outputs
    obs = np.random.default_rng(0).normal(size=(256, 3)).astype(np.float32)
    a, b = pol.actor(pol.norm(torch.from_numpy(obs)))
    assert bool((a >= 1.0).all()) and bool((b >= 1.0).all())
    det = pol.act(obs, deterministic=True)
    assert np.allclose(det, 15.0 * (a / (a + b)).detach().numpy(), atol=1e-4)
    samp = pol.act(obs, deterministic=False, rng=np.random.default_rng(1))
    assert samp.shape == (256,) and samp.min() >= 0.0 and samp.max() <= 15.0
    assert np.isfinite(pol.log_prob(torch.from_numpy(obs), torch.from_numpy(samp)).detach().numpy()).all()
    # Boundary actions (e.g. an expert exactly at the speed limit) still have finite log-density.
    edge = torch.tensor([0.0, 15.0, 15.2])
    assert torch.isfinite(pol.log_prob(torch.from_numpy(obs[:3]), edge)).all()
    assert pol.act(np.zeros((0, 3), np.float32)).shape == (0,)


def test_concentration_cap_bounds_alpha_plus_beta_and_keeps_the_mean_side() -> None:
    torch.manual_seed(0)
    free = BetaActor(3)
    capped = BetaActor(3, max_concentration=20.0)
    capped.load_state_dict(free.state_dict())
    with torch.no_grad():
        for p in free.parameters():
            p.normal_(0.0, 3.0)  # extreme outputs: alpha + beta far beyond 20
    capped.load_state_dict(free.state_dict())
    z = torch.randn(512, 3)
    with torch.no_grad():
        a0, b0 = free(z)
        a1, b1 = capped(z)
    assert float((a0 + b0).max()) > 100.0  # the cap has something to do
    assert bool(((a1 + b1) <= 20.0 + 1e-4).all())
    assert bool((a1 >= 1.0).all()) and bool((b1 >= 1.0).all())
    # Below the cap nothing changes; above it the mode keeps its side of the interval.
    under = (a0 + b0) <= 20.0
    assert torch.allclose(a0[under], a1[under]) and torch.allclose(b0[under], b1[under])
    assert bool(((a0 > b0) == (a1 > b1)).all())
    # A capped Beta keeps a usable density one half-interval away from a boundary mode.
    far = beta_action_log_prob(torch.distributions.Beta(a1, b1), torch.full((512,), 0.5), 0.0, 1.0)
    assert float(far.min()) > -15.0
    with pytest.raises(ValueError, match="max_concentration"):
        BetaActor(3, max_concentration=2.0)


def test_entropy_bonus_raises_entropy_of_trpo_step() -> None:
    # With zero advantages plain TRPO has nothing to do; the bonus alone widens the policy.
    torch.manual_seed(0)
    actor = BetaActor(3, hidden=(8, 8))
    with torch.no_grad():
        actor.net[-1].bias.copy_(torch.tensor([3.0, 3.0]))  # a narrow start
    z = torch.randn(400, 3)
    with torch.no_grad():
        actions = unit_to_action(actor.dist(z).sample().clamp(1e-3, 1 - 1e-3), 0.0, 10.0)
    adv = torch.zeros(400)
    with torch.no_grad():  # a number to compare with, not part of any graph
        ent0 = float(beta_action_entropy(actor.dist(z), 0.0, 10.0).mean())
    plain = trpo_step(actor, z, actions, adv, 0.0, 10.0, PSTRPOConfig())
    assert plain["line_search_success"] == 0.0  # no gain to be had
    info = trpo_step(actor, z, actions, adv, 0.0, 10.0, PSTRPOConfig(ent_coef=0.1))
    assert info["line_search_success"] == 1.0 and 0.0 < info["kl"] <= 0.01
    assert info["entropy"] > ent0 + 0.01, (ent0, info["entropy"])


def test_running_norm_matches_numpy_and_is_frozen_outside_update() -> None:
    rng = np.random.default_rng(0)
    data = [rng.normal([100.0, 0.01, 5.0], [30.0, 0.002, 0.0], size=(n, 3)) for n in (5, 0, 17, 40)]
    norm = RunningNorm(3)
    for d in data:
        norm.update(d)
    allx = np.concatenate(data)
    assert np.allclose(norm.mean.numpy(), allx.mean(0), rtol=1e-5, atol=1e-7)
    assert np.allclose(norm.var.numpy(), allx.var(0), rtol=1e-6, atol=1e-12)
    assert float(RunningNorm(3)(torch.ones(1, 3)).sum()) == 3.0  # identity before the first update
    before = {k: v.clone() for k, v in norm.state_dict().items()}
    z = norm(torch.from_numpy(allx.astype(np.float32)))
    assert torch.isfinite(z).all() and float(z.abs().max()) <= 10.0
    assert abs(float(z[:, 0].mean())) < 1e-3 and float(z[:, 2].abs().max()) == 0.0  # constant column -> 0
    assert all(torch.equal(before[k], v) for k, v in norm.state_dict().items())


# ---------------------------------------------------------------------------------------------
# GAE and collection
# ---------------------------------------------------------------------------------------------
def _gae_reference(r, v, vn, term, gamma, lam, bootstrap_exit=False):
    adv, last = np.zeros(len(r)), 0.0
    for i in reversed(range(len(r))):
        nv = vn[i] if (bootstrap_exit or not term[i]) else 0.0
        last = r[i] + gamma * nv - v[i] + (gamma * lam * last if i < len(r) - 1 else 0.0)
        adv[i] = last
    return adv


def test_gae_runs_per_agent_and_handles_terminal_and_cut() -> None:
    # Agent A acts at steps 0,1,2 and leaves (terminated); agent B acts at steps 1,2 and is cut.
    # Agent C acts at step 0 only and is truncated (vanished). Interleaved in time order.
    #            t=0: A0 C0 | t=1: A1 B0 | t=2: B1 A2
    step = np.array([0, 0, 1, 1, 2, 2])
    nxt = np.array([2, -1, 5, 4, -1, -1])
    term = np.array([False, False, False, False, False, True])
    r = np.array([1.0, -2.0, 0.5, 3.0, -1.0, 2.0])
    v = np.array([0.3, 0.1, -0.2, 0.4, 0.6, 0.9])
    vn = np.array([-0.2, 5.0, 0.9, 0.6, 7.0, 11.0])  # vn of a leaver (11.0) must be ignored
    g, lam = 0.9, 0.8
    adv, ret = compute_gae(r, v, vn, term, nxt, step, gamma=g, gae_lambda=lam)
    a_idx, b_idx, c_idx = [0, 2, 5], [3, 4], [1]
    for idx, is_term in ((a_idx, True), (b_idx, False), (c_idx, False)):
        assert bool(np.asarray(term)[idx].any()) == is_term, idx  # the agent's episode ends
        ref = _gae_reference(r[idx], v[idx], vn[idx], term[idx], g, lam)
        assert np.allclose(adv[idx], ref), idx
    assert np.allclose(ret, adv + v)
    assert adv[5] == pytest.approx(2.0 - 0.9)  # zero value after exit
    adv_b, _ = compute_gae(r, v, vn, term, nxt, step, gamma=g, gae_lambda=lam, terminal_value="bootstrap")
    assert adv_b[5] == pytest.approx(2.0 + g * 11.0 - 0.9)
    assert np.allclose(adv_b[a_idx], _gae_reference(r[a_idx], v[a_idx], vn[a_idx], term[a_idx], g, lam, True))
    # Absorbing: the value after the exit is the one given (DAC's r_abs / (1 - gamma)); the
    # other agents' sequences are untouched.
    adv_a, _ = compute_gae(r, v, vn, term, nxt, step, gamma=g, gae_lambda=lam,
                           terminal_value="absorbing", exit_value=-30.0)
    assert adv_a[5] == pytest.approx(2.0 + g * -30.0 - 0.9)
    assert np.allclose(adv_a[b_idx + c_idx], adv[b_idx + c_idx])


def test_collect_links_agents_masks_and_continues_episode() -> None:
    # Horizon 24: agents 3 (steps 11-24) and 5 (17-24) are still present when the episode ends.
    env = SchedEnv(n_agents=6, horizon=24)
    assert isinstance(env, AgentBatchEnv)
    pol = BetaPolicy(3, env.action_low, env.action_high)
    rng = np.random.default_rng(0)
    cursor = EpisodeCursor()
    calls: list[int] = []

    def reward_fn(o, a, no, te):
        calls.append(len(a))
        return -np.abs(a - SchedEnv.target(o))

    ro1 = collect(env, pol, 20, rng=rng, cursor=cursor, reward_fn=reward_fn)
    ro2 = collect(env, pol, 25, rng=rng, cursor=cursor)
    assert calls == [len(ro1)]  # one batched call per rollout
    assert np.allclose(ro1.rewards, -np.abs(ro1.actions - SchedEnv.target(ro1.obs)))
    assert np.allclose(ro1.env_rewards, -((ro1.actions - SchedEnv.target(ro1.obs)) ** 2))
    assert not (ro1.step_index < 2).any()  # nobody present at steps 0, 1: N = 0 handled
    for ro in (ro1, ro2):
        cont = ro.next_index >= 0
        # A continuing transition's successor is the same agent, one step later, observing next_obs.
        assert np.array_equal(ro.agent_key[ro.next_index[cont]], ro.agent_key[cont])
        assert np.array_equal(ro.step_index[ro.next_index[cont]], ro.step_index[cont] + 1)
        assert np.array_equal(ro.obs[ro.next_index[cont]], ro.next_obs[cont])
        # Each transition ends its sequence in exactly one way, or continues.
        assert np.array_equal(cont.astype(int) + ro.terminated + ro.truncated, np.ones(len(ro), int))
        assert np.all(ro.actions >= 0.0) and np.all(ro.actions <= 10.0)
        assert np.all(np.isfinite(ro.logp))
        assert ro.terminated.any()
    # Agents 3 and 5 are present at the 20-step cut: bootstrapped, and the same lives continue.
    cut = ro1.step_index == 19
    assert cut.sum() == 2 and ro1.truncated[cut].all()
    assert set(ro1.agent_key[cut]) == set(ro2.agent_key[ro2.step_index == 0])
    # The episode ends at step 3 of the second rollout with both still present: truncated, not
    # terminated. Then a new episode starts; its agent ids repeat but get new keys.
    end = ro2.step_index == 3
    assert ro2.episodes_done == 1 and end.sum() == 2
    assert ro2.truncated[end].all() and not ro2.terminated[end].any()
    assert len(np.unique(np.concatenate([ro1.agent_key, ro2.agent_key]))) > 6
    assert not (np.isin(ro2.step_index, [4, 5])).any()  # first two steps of episode 2 are empty


def test_empty_population_does_not_crash() -> None:
    algo = PSTRPO(4, 0.0, 1.0, PSTRPOConfig(update_period=5, seed=0))
    infos: list[dict[str, float]] = []
    algo.learn(EmptyEnv(), 23, callback=infos.append)
    assert len(infos) == 5 and all(i["transitions"] == 0 and i["skipped"] == 1.0 for i in infos)
    assert infos[-1]["env_steps"] == 23
    assert algo.act(np.zeros((0, 4), np.float32)).shape == (0,)


def test_gym_adapter_maps_truncation_to_done() -> None:
    env = GymAgentBatchEnv(gym.make("Pendulum-v1", max_episode_steps=3))
    assert (env.obs_dim, env.action_low, env.action_high) == (3, -2.0, 2.0)
    ids, obs = env.reset(seed=0)
    assert ids == ["ep0"] and obs.shape == (1, 3)
    for _ in range(3):
        sb = env.step(np.array([0.5]))
        assert sb.prev_ids == ["ep0"] and not sb.terminated[0]
    assert sb.done and sb.ids == [] and sb.obs.shape == (0, 3)
    assert env.reset(seed=1)[0] == ["ep1"]


# ---------------------------------------------------------------------------------------------
# Optimiser
# ---------------------------------------------------------------------------------------------
def test_trpo_step_is_the_exact_natural_gradient_step() -> None:
    # Tiny actor (46 parameters) so the Fisher can be formed exactly as the Hessian of the KL.
    torch.manual_seed(0)
    actor = BetaActor(3, hidden=(4, 4))
    with torch.no_grad():
        actor.net[-1].weight.normal_(0.0, 0.5)  # away from the symmetric init
    z = torch.randn(300, 3)
    low, high = 0.0, 10.0
    with torch.no_grad():
        actions = unit_to_action(actor.dist(z).sample().clamp(1e-3, 1 - 1e-3), low, high)
    adv = torch.randn(300)
    names = [n for n, _ in actor.named_parameters()]
    shapes = [p.shape for p in actor.parameters()]
    theta0 = torch.nn.utils.parameters_to_vector(actor.parameters()).detach().clone()
    with torch.no_grad():
        a0, b0 = actor(z)
    old = torch.distributions.Beta(a0, b0)
    logp0 = beta_action_log_prob(old, actions, low, high)

    def unflat(theta: torch.Tensor) -> dict[str, torch.Tensor]:
        out, i = {}, 0
        for n, sh in zip(names, shapes, strict=True):
            k = int(np.prod(sh))
            out[n] = theta[i : i + k].view(sh)
            i += k
        return out

    def dist_at(theta: torch.Tensor) -> torch.distributions.Beta:
        a, b = torch.func.functional_call(actor, unflat(theta), (z,))
        return torch.distributions.Beta(a, b)

    def kl_fn(theta: torch.Tensor) -> torch.Tensor:
        return torch.distributions.kl_divergence(old, dist_at(theta)).mean()

    def surr_fn(theta: torch.Tensor) -> torch.Tensor:
        return (torch.exp(beta_action_log_prob(dist_at(theta), actions, low, high) - logp0) * adv).mean()

    fisher = torch.autograd.functional.hessian(kl_fn, theta0)
    g = torch.autograd.functional.jacobian(surr_fn, theta0)
    damping, max_kl = 0.1, 0.01
    a_mat = fisher + damping * torch.eye(len(theta0))
    s = torch.linalg.solve(a_mat, g)
    full = s * torch.sqrt(2 * max_kl / (s @ a_mat @ s))

    cfg = PSTRPOConfig(cg_iters=60, cg_damping=damping, max_kl=max_kl)
    info = trpo_step(actor, z, actions, adv, low, high, cfg)
    assert info["line_search_success"] == 1.0
    taken = torch.nn.utils.parameters_to_vector(actor.parameters()).detach() - theta0
    cos = float(taken @ full / (taken.norm() * full.norm()))
    assert cos > 0.999, cos
    assert float(taken.norm() / full.norm()) == pytest.approx(info["step_fraction"], rel=1e-3)
    assert 0.0 < info["kl"] <= max_kl and info["surrogate_gain"] > 0.0


def _train(seed: int, steps: int, **kw) -> tuple[PSTRPO, list[dict[str, float]]]:
    algo = PSTRPO(3, 0.0, 10.0, PSTRPOConfig(seed=seed, **kw))
    infos: list[dict[str, float]] = []
    algo.learn(SchedEnv(), steps, callback=infos.append)
    return algo, infos


def test_same_seed_gives_identical_parameters() -> None:
    a, ia = _train(3, 300)
    torch.manual_seed(999)  # other torch users must not change our stream
    _ = torch.randn(100)
    b, ib = _train(3, 300)
    c, _ = _train(4, 300)
    for (ka, pa), (_, pb) in zip(a.state_dict()["policy"].items(), b.state_dict()["policy"].items(), strict=True):
        assert torch.equal(pa, pb), ka
    for pa, pb in zip(a.critic.parameters(), b.critic.parameters(), strict=True):
        assert torch.equal(pa, pb)
    assert [i["kl"] for i in ia] == [i["kl"] for i in ib]
    assert any(not torch.equal(pa, pc) for pa, pc in zip(a.policy.parameters(), c.policy.parameters(), strict=True))


def test_reward_fn_replaces_env_reward_in_learn() -> None:
    seen: list[int] = []

    def reward_fn(o, a, no, te):
        seen.append(len(a))
        return np.full(len(a), 0.25)

    algo = PSTRPO(3, 0.0, 10.0, PSTRPOConfig(seed=0, terminal_value="bootstrap"))
    infos: list[dict[str, float]] = []
    algo.learn(SchedEnv(), 100, reward_fn=reward_fn, callback=infos.append)
    assert len(infos) == 2 and [int(i["transitions"]) for i in infos] == seen
    assert all(i["mean_surrogate_reward"] == pytest.approx(0.25) for i in infos)
    assert all(i["mean_env_reward"] < 0.0 for i in infos)  # env reward still reported


def test_state_dict_round_trip() -> None:
    a, _ = _train(0, 200)
    b = PSTRPO(3, 0.0, 10.0, PSTRPOConfig(seed=42))
    b.load_state_dict(a.state_dict())
    obs = SchedEnv()._obs(50)
    assert np.array_equal(a.act(obs), b.act(obs))
    assert np.array_equal(a.value(obs), b.value(obs))
    acts = a.act(obs)
    assert np.array_equal(a.log_prob(obs, acts), b.log_prob(obs, acts))
    assert a.rng.bit_generator.state == b.rng.bit_generator.state


def test_learns_variable_population_task() -> None:
    algo = PSTRPO(3, 0.0, 10.0, PSTRPOConfig(seed=0))
    err0 = mean_abs_error(algo)
    infos: list[dict[str, float]] = []
    algo.learn(SchedEnv(), 6000, callback=infos.append)
    err1 = mean_abs_error(algo)
    keys = {"iteration", "env_steps", "transitions", "mean_env_reward", "entropy", "kl", "line_search_success",
            "value_loss", "wall_time", "transitions_per_sec", "env_seconds", "net_seconds"}
    assert keys <= set(infos[-1])
    assert all(i["kl"] <= 0.01 + 1e-6 for i in infos)
    assert np.mean([i["line_search_success"] for i in infos]) > 0.8
    # Initial policy: mean ~5 everywhere, error E|2.5u + 1.5w| ~ 1.4. The learned map must cut that
    # to a small fraction.
    assert err0 > 0.9
    assert err1 < 0.15 * err0, (err0, err1)  # measured: 1.41 -> 0.05-0.06 (seeds 0-2)
    # The stochastic policy's reward (negative squared error) shrinks too, sampling noise included.
    early = np.mean([i["mean_env_reward"] for i in infos[:5]])
    late = np.mean([i["mean_env_reward"] for i in infos[-10:]])
    assert late > 0.1 * early, (early, late)  # measured: about -7 -> -0.02


# ---------------------------------------------------------------------------------------------
# Cross-check against sb3-contrib TRPO (slow)
# ---------------------------------------------------------------------------------------------
def _load_bench():
    spec = importlib.util.spec_from_file_location("bench_ps_trpo_vs_sb3", REPO / "scripts" / "bench_ps_trpo_vs_sb3.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_pendulum_not_clearly_worse_than_sb3_contrib() -> None:
    bench = _load_bench()
    steps = 20 * 1024
    ours = bench.run_ours(steps, seed=0)
    sb3 = bench.run_sb3(steps, seed=0)
    rand = bench.random_return()
    assert ours >= sb3 - 250.0, (ours, sb3)
    assert ours >= rand + 300.0, (ours, rand)
