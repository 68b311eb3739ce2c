"""Parameter-sharing TRPO (PS-TRPO, Gupta et al. 2017) for a variable population of vehicles.

PS-AIRL's generator (Zheng et al., IJCAI 2021, Sec. "Parameter-sharing Agents") is a single
Beta policy shared by every vehicle, trained with TRPO on the pooled experience of all vehicles.
Control is decentralised (each vehicle acts on its own observation) and learning is centralised
(one surrogate objective over all agents' transitions).

Iteration (``PSTRPO.learn``)::

    rollout  = collect(env, policy, update_period)     # one batched forward per env step
    rewards  = reward_fn(rollout) or env rewards         # e.g. the AIRL discriminator reward
    adv, ret = GAE per agent sequence                     # agents never mix in the recursion
    TRPO step on the actor                                # CG on the Fisher, KL line search
    critic   <- Adam regression on ret                    # "generator update epochs" = 10

**Update period.** ``update_period`` counts *environment steps* (the paper's 50 timesteps), not
transitions: with ``N`` vehicles in the network a rollout holds about ``50 N`` transitions. For a
single-agent env (the Pendulum cross-check) 50 transitions per TRPO step are far too few, so the
cross-check sets ``update_period`` like sb3's ``n_steps``.

**Agent sequences and bootstrapping.** Transitions are keyed by (episode, agent id). For each
transition we store the index of the same agent's next transition inside the rollout (or -1), so
GAE is a per-agent recursion. Three ways a sequence ends:

* the agent *left the network* (``terminated``): a true terminal; with the default
  ``terminal_value="zero"`` the value after it is 0;
* the rollout was cut after ``update_period`` steps, or the episode ended (horizon / nothing left
  to simulate) while the agent was present (``truncated``): bootstrapped with ``V(next_obs)``;
* the agent disappeared without a terminal flag (should not happen under the protocol): treated
  as truncated, the conservative choice.

**Terminal value and exit-timing leakage.** We use a zero value at exit and no absorbing-state
reward. That is exact for the environment's own reward, but for a *learned* reward it leaks
information through exit timing: if the learned per-step reward has a sign bias, leaving the
network is itself rewarded or punished. A reward that is positive on average (e.g. GAIL's
``-log(1 - D)``) makes every extra step in the network worth something, so the policy learns to
drive slowly and delay its exit; a reward that is negative on average (``log D``) makes exiting
early the best move, so the policy speeds regardless of the expert (Kostrikov et al. 2019, DAC,
"implicit reward bias"). AIRL's ``log D - log(1 - D)`` has no fixed sign but can still drift.
Remedies belong to the adversarial method: learn an absorbing-state reward (DAC), centre the
learned reward, or treat exits as truncations. The last is exposed here as
``terminal_value="bootstrap"`` (use ``V(next_obs)`` after exit too, i.e. the value of "keeping
driving"), which removes the exit-timing incentive at the price of ignoring the real end of
the vehicle's trip. ``terminal_value="absorbing"`` takes the value after an exit from the
rollout (``Rollout.exit_value``): the adversarial core sets it to the learned reward of an
absorbing state forever, ``r_abs / (1 - gamma)`` (DAC). The choice is made by the adversarial
core, not by this optimiser.

**Observation normalisation.** The collector folds every step's raw observations into the
policy's :class:`~benchmark.learners.nets.RunningNorm` *before* acting, so even the first rollout sees
sensibly scaled inputs. Raw observations are stored; at update time the "old" policy is
re-evaluated with the current statistics (as in OpenAI baselines' TRPO), so the importance ratio
starts at exactly 1 and the KL is measured between parameter sets under one normaliser.

**CG damping.** Default 0.01 rather than sb3-contrib's 0.1: the Beta head's Fisher is 5-70x
smaller than a unit Gaussian's, so 0.1 dominated it (see ``PSTRPOConfig.cg_damping``
for the measurement that found this in the Pendulum cross-check).

**Use from an adversarial method.** Either ``learn(env, steps, reward_fn=...)`` (``reward_fn``
sees each whole rollout once, may train the discriminator on it first, and returns the reward),
or an explicit loop::

    ro = algo.collect(env)                  # ro.obs, ro.actions, ro.next_obs, ro.terminated, ro.logp
    ...train D on ro and expert data...     # log pi(a|s): algo.log_prob(obs, act) (current normaliser)
    ro.rewards = learned_reward(ro)         # [len(ro)]; ro.env_rewards keeps the env's reward
    info = algo.update(ro)

``ro.logp`` is the behaviour log-density at collection time; ``algo.log_prob`` re-evaluates with
the current parameters and normaliser (the "pi of the last iteration" in AIRL's D).

**Determinism.** All randomness comes from (a) a numpy ``Generator`` seeded with
``config.seed`` (action sampling, env reset seeds, critic mini-batches) and (b) a private torch
RNG state seeded with ``config.seed`` (network init and the conjugate-gradient start vector of
sb3-contrib's solver), swapped in with ``torch.random.fork_rng`` so other torch users (e.g. the
discriminator) neither disturb nor are disturbed by it. Same seed => identical parameters.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np
import torch
from sb3_contrib.common.utils import conjugate_gradient_solver, flat_grad
from torch import nn
from torch.distributions import Beta, kl_divergence
from torch.nn.utils import parameters_to_vector, vector_to_parameters

from benchmark.learners import npmlp
from benchmark.learners.nets import (
    UNIT_EPS,
    BetaActor,
    BetaPolicy,
    Critic,
    adam,
    beta_action_entropy,
    beta_action_log_prob,
)

#: ``reward_fn(obs, act, next_obs, terminated) -> reward``: batch of the whole rollout,
#: shapes ``[T, obs_dim]``, ``[T]``, ``[T, obs_dim]``, ``[T]`` (bool) -> ``[T]``.
RewardFn = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


# =============================================================================================
# Environment protocol
# =============================================================================================
@dataclass
class StepBatch:
    """Result of one step of an :class:`AgentBatchEnv`.

    Attributes:
        prev_ids: The agents that just acted (same order as the actions passed to ``step``).
        next_obs: ``[len(prev_ids), obs_dim]``: each acting agent's observation after the step
            (for an agent that left: its last observation before leaving).
        reward: ``[len(prev_ids)]`` environment reward (zeros if the task has none).
        terminated: ``[len(prev_ids)]`` bool: the agent left the network this step (true terminal).
        ids: Agents present now, which act next (includes newly inserted ones).
        obs: ``[len(ids), obs_dim]``.
        done: Episode over (horizon reached, or nothing left to simulate): agents still present
            are truncated, not terminated.
    """

    prev_ids: list[str]
    next_obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    ids: list[str]
    obs: np.ndarray
    done: bool


@runtime_checkable
class AgentBatchEnv(Protocol):
    """Batched multi-agent env with a variable population, driven by one shared policy.

    Attributes:
        obs_dim: Observation width.
        action_low: Scalar lower bound of the 1-D continuous action, same for every agent.
        action_high: Scalar upper bound.
    """

    obs_dim: int
    action_low: float
    action_high: float

    def reset(self, seed: int | None = None) -> tuple[list[str], np.ndarray]:
        """Start an episode; return the ids present and their obs ``[N, obs_dim]`` (N may be 0)."""
        ...

    def step(self, actions: np.ndarray) -> StepBatch:
        """Apply ``actions [N]`` to the agents of the last returned ids, in that order."""
        ...


class GymAgentBatchEnv:
    """Adapter: a single-agent gymnasium env with a 1-D ``Box`` action as an :class:`AgentBatchEnv`.

    One agent per episode, named ``"ep<k>"`` (a new id per episode, so sequences never join
    across episodes). ``terminated`` maps to the agent's ``terminated``; ``truncated`` (time limit)
    maps to ``done`` with ``terminated=False``, i.e. bootstrapped. After either, ``done=True`` and
    no agent is present until the next ``reset``.

    Args:
        env: The gymnasium env (observation: 1-D Box; action: Box of shape ``(1,)``).
    """

    def __init__(self, env: gym.Env) -> None:
        space = env.action_space
        if not (isinstance(space, gym.spaces.Box) and space.shape == (1,)):
            raise ValueError(f"need a Box action of shape (1,), got {space}")
        obs_space = env.observation_space
        assert obs_space.shape is not None and len(obs_space.shape) == 1
        self.env = env
        self.obs_dim: int = int(obs_space.shape[0])
        self.action_low: float = float(space.low[0])
        self.action_high: float = float(space.high[0])
        self._episode = -1
        self._ids: list[str] = []

    def reset(self, seed: int | None = None) -> tuple[list[str], np.ndarray]:
        """Reset the wrapped env; one agent with a fresh id."""
        obs, _ = self.env.reset(seed=seed)
        self._episode += 1
        self._ids = [f"ep{self._episode}"]
        return list(self._ids), np.asarray(obs, dtype=np.float32).reshape(1, -1)

    def step(self, actions: np.ndarray) -> StepBatch:
        """Step the wrapped env with ``actions[0]``."""
        if not self._ids:
            raise RuntimeError("episode is over: call reset()")
        act = np.asarray(actions, dtype=self.env.action_space.dtype).reshape(1)
        obs, reward, terminated, truncated, _ = self.env.step(act)
        next_obs = np.asarray(obs, dtype=np.float32).reshape(1, -1)
        prev = self._ids
        done = bool(terminated or truncated)
        self._ids = [] if done else list(prev)
        return StepBatch(
            prev_ids=list(prev),
            next_obs=next_obs,
            reward=np.array([reward], dtype=np.float64),
            terminated=np.array([bool(terminated)]),
            ids=list(self._ids),
            obs=next_obs if not done else np.zeros((0, self.obs_dim), dtype=np.float32),
            done=done,
        )


# =============================================================================================
# Config
# =============================================================================================
@dataclass
class PSTRPOConfig:
    """Hyper-parameters of PS-TRPO (paper values where the paper gives them)."""

    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda (bias/variance trade-off of the advantage estimate)."""
    max_kl: float = 0.01
    """Trust region: bound on mean KL(pi_old || pi) over the rollout's states."""
    cg_iters: int = 10
    """Conjugate-gradient iterations for the natural-gradient direction."""
    cg_damping: float = 0.01
    """Damping added to the Fisher-vector product (F + damping I), for a well-posed CG solve.

    0.01, not the 0.1 of sb3-contrib / OpenAI baselines: damping is absolute, but its effect is
    relative to the Fisher's scale, which depends on the action distribution. Those defaults were
    set for Gaussian heads, whose Fisher w.r.t. the head's outputs is 1/sigma^2 = 1 (mean) and 2
    (log-std) at init. Our Beta head's Fisher w.r.t. its two logits has eigenvalues 0.20 (the
    mean-shifting direction) and 0.028 (the concentration direction) at init -- softplus slope
    0.5 and a broad Beta(1.69, 1.69) -- i.e. 5-70x smaller, so 0.1 swamped the curvature and bent
    the natural gradient towards the plain gradient. Measured on Pendulum-v1
    (20 x 1024 steps, seeds 0-3, deterministic eval): damping 0.1 -> -678, 0.03 -> -584,
    0.01 -> -541, against sb3-contrib TRPO -501 (0.1) / -562 (0.01), which is insensitive; at
    50 x 1024 steps (seeds 0-2) 0.1 -> -169, 0.01 -> -149, sb3-contrib -146.
    """
    line_search_steps: int = 10
    """Maximum backtracking steps of the line search."""
    line_search_shrink: float = 0.8
    """Step-size factor per backtracking step (sb3-contrib's default)."""
    update_period: int = 50
    """Environment steps per rollout/TRPO iteration (paper: "update period" = 50 timesteps)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic (paper: learning rate 0.001)."""
    critic_epochs: int = 10
    """Critic regression epochs per iteration (paper: "generator update epoch" = 10)."""
    batch_size: int = 64
    """Critic mini-batch size (paper: batch size 64)."""
    hidden: tuple[int, ...] = (32, 32)
    """Hidden widths of actor and critic (paper: FC(32), FC(32), ReLU)."""
    normalize_advantage: bool = True
    """Standardise advantages over the rollout before the surrogate (as sb3-contrib does)."""
    terminal_value: Literal["zero", "bootstrap", "absorbing"] = "zero"
    """Value after an agent leaves the network: 0 (true terminal) or V(next_obs); see module doc."""
    ent_coef: float = 0.0
    """Weight of the mean action entropy added to the TRPO surrogate (0: plain TRPO, as the
    paper and sb3-contrib). The advantages are standardised, so this is relative to one
    standard deviation of advantage."""
    max_concentration: float | None = None
    """Cap on the Beta's ``alpha + beta`` (``benchmark.learners.nets.BetaActor``); None: no cap."""
    freeze_norm: bool = False
    """Keep the policy's observation normaliser as it is instead of folding every rollout
    into it. The adversarial learners freeze it at the demonstrations' statistics (set by
    the BC warm start): their discriminator standardises with those same statistics, and a
    normaliser that drifts with the generator's own rollouts changes what every input of the
    warm-started actor means (issue #20). RL on a known reward (the reward-optimal expert)
    keeps the running update, as sb3's VecNormalize does."""
    seed: int = 0
    """Seed of the numpy Generator and of the private torch RNG stream."""


# =============================================================================================
# Rollout collection
# =============================================================================================
@dataclass
class EpisodeCursor:
    """Live state of the env between ``collect`` calls, so an episode spans several rollouts.

    Attributes:
        ids: Agents present now (act next).
        obs: Their observations ``[len(ids), obs_dim]``.
        needs_reset: The env must be reset before the next step.
        episode: Index of the current episode (part of the per-agent key).
        returns: Running env-reward sum of each present agent over its whole life.
        keys: Integer key of each present agent's current life (unique across episodes).
        next_key: Next unused key.
    """

    ids: list[str] = field(default_factory=list)
    obs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.float32))
    needs_reset: bool = True
    episode: int = -1
    returns: dict[str, float] = field(default_factory=dict)
    keys: dict[str, int] = field(default_factory=dict)
    next_key: int = 0


@dataclass
class Rollout:
    """Flat per-transition arrays of one rollout (all agents, time-ordered), ``T`` transitions.

    Attributes:
        obs: Raw observations ``[T, obs_dim]``.
        actions: Actions in env units ``[T]``.
        logp: Behaviour log-density of the actions at collection time ``[T]``.
        next_obs: Raw next observations ``[T, obs_dim]``.
        env_rewards: Environment rewards ``[T]``.
        rewards: Rewards the optimiser uses ``[T]`` (env rewards unless replaced by ``reward_fn``).
        terminated: Agent left the network ``[T]`` bool.
        truncated: Agent's sequence was cut (rollout end, episode end) ``[T]`` bool.
        next_index: Index of the same agent's next transition in this rollout, -1 if none ``[T]``.
        step_index: Env step (0..n_steps-1) of each transition ``[T]``.
        agent_key: Integer key of (episode, agent id) ``[T]``.
        n_steps: Env steps taken.
        finished_returns: Env-reward returns of agents whose life ended in this rollout.
        episodes_done: Episodes that ended during this rollout.
        env_seconds: Time spent in ``env.reset`` / ``env.step``.
        net_seconds: Time spent in policy forwards.
        exit_value: Value after an exit, for ``terminal_value="absorbing"`` (set by the
            caller before :meth:`PSTRPO.update`; the adversarial core's absorbing state).
    """

    obs: np.ndarray
    actions: np.ndarray
    logp: np.ndarray
    next_obs: np.ndarray
    env_rewards: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    next_index: np.ndarray
    step_index: np.ndarray
    agent_key: np.ndarray
    n_steps: int
    finished_returns: list[float]
    episodes_done: int
    env_seconds: float
    net_seconds: float
    exit_value: float = 0.0

    def __len__(self) -> int:
        return int(self.actions.shape[0])


def _as_obs(x: np.ndarray, n: int, obs_dim: int) -> np.ndarray:
    """Copy an env observation array to float32 ``[n, obs_dim]`` (handles empty arrays).

    Always a copy: an env may reuse its observation buffer in place on the next step.
    """
    return np.array(x, dtype=np.float32, copy=True).reshape(n, obs_dim)


def collect(
    env: AgentBatchEnv,
    policy: BetaPolicy,
    n_steps: int,
    *,
    reward_fn: RewardFn | None = None,
    rng: np.random.Generator,
    cursor: EpisodeCursor | None = None,
    update_norm: bool = True,
) -> Rollout:
    """Run ``n_steps`` env steps with the shared stochastic policy and record every transition.

    Args:
        env: The batched multi-agent env.
        policy: Shared Beta policy (its normaliser is updated if ``update_norm``).
        n_steps: Env steps to take (resets, when an episode ends, are not counted).
        reward_fn: Optional replacement reward, evaluated once on the whole rollout.
        rng: Source of action noise and env reset seeds.
        cursor: Live episode state, updated in place; pass the same object to keep the episode
            going across calls. None starts a fresh episode that is dropped afterwards.
        update_norm: Fold observed observations into the normaliser (training only).

    Returns:
        The rollout.
    """
    cur = cursor if cursor is not None else EpisodeCursor()
    d = policy.obs_dim
    obs_l: list[np.ndarray] = []
    act_l: list[np.ndarray] = []
    logp_l: list[np.ndarray] = []
    nobs_l: list[np.ndarray] = []
    rew_l: list[np.ndarray] = []
    term_l: list[np.ndarray] = []
    trunc_l: list[np.ndarray] = []
    step_l: list[np.ndarray] = []
    key_l: list[np.ndarray] = []
    next_index: list[int] = []
    pending: dict[str, int] = {}  # agent id -> index of its last, still-continuing transition
    finished: list[float] = []
    episodes_done = 0
    env_s = net_s = 0.0
    n_trans = 0

    for t in range(n_steps):
        if cur.needs_reset:
            t0 = time.perf_counter()
            ids, obs = env.reset(seed=int(rng.integers(2**31 - 1)))
            env_s += time.perf_counter() - t0
            cur.ids, cur.obs = list(ids), _as_obs(obs, len(ids), d)
            cur.needs_reset, cur.episode, cur.returns = False, cur.episode + 1, {}
            cur.keys.clear()
        ids, obs = cur.ids, cur.obs
        n = len(ids)

        # ALGO LOGIC: one batched forward for every agent present (parameter sharing).
        t0 = time.perf_counter()
        if n > 0:
            if update_norm:
                policy.norm.update(obs)
            with torch.no_grad():
                dist = policy.dist(torch.from_numpy(obs))
                alpha = dist.concentration1.numpy().astype(np.float64)
                beta = dist.concentration0.numpy().astype(np.float64)
                # numpy sampling keeps the action noise on our own Generator (reproducible).
                x = np.clip(rng.beta(alpha, beta), UNIT_EPS, 1.0 - UNIT_EPS)
                actions = (policy.low + (policy.high - policy.low) * x).astype(np.float32)
                logp = beta_action_log_prob(dist, torch.from_numpy(actions), policy.low, policy.high).numpy()
        else:
            actions = np.zeros(0, dtype=np.float32)
            logp = np.zeros(0, dtype=np.float32)
        net_s += time.perf_counter() - t0

        t0 = time.perf_counter()
        sb = env.step(actions)
        env_s += time.perf_counter() - t0
        if list(sb.prev_ids) != list(ids):
            raise RuntimeError("env.step returned prev_ids that differ from the agents that acted")

        # ALGO LOGIC: record one transition per acting agent and link it to the agent's previous one.
        if n > 0:
            term = np.asarray(sb.terminated, dtype=bool).reshape(n)
            rew = np.asarray(sb.reward, dtype=np.float64).reshape(n)
            present_next = set(sb.ids)
            trunc = np.zeros(n, dtype=bool)
            key_arr = np.empty(n, dtype=np.int64)
            for j, aid in enumerate(ids):
                i = n_trans + j
                if aid in pending:
                    next_index[pending.pop(aid)] = i
                if aid not in cur.keys:
                    cur.keys[aid], cur.next_key = cur.next_key, cur.next_key + 1
                key_arr[j] = cur.keys[aid]
                next_index.append(-1)
                cur.returns[aid] = cur.returns.get(aid, 0.0) + float(rew[j])
                if term[j]:
                    finished.append(cur.returns.pop(aid))
                    cur.keys.pop(aid)
                elif sb.done or aid not in present_next:
                    # Episode over (or vanished without a terminal flag): bootstrapped cut.
                    trunc[j] = True
                    finished.append(cur.returns.pop(aid))
                    cur.keys.pop(aid)
                else:
                    pending[aid] = i
            obs_l.append(obs)
            act_l.append(actions)
            logp_l.append(logp.astype(np.float32))
            nobs_l.append(_as_obs(sb.next_obs, n, d))
            rew_l.append(rew)
            term_l.append(term)
            trunc_l.append(trunc)
            step_l.append(np.full(n, t, dtype=np.int64))
            key_l.append(key_arr)
            n_trans += n

        if sb.done:
            episodes_done += 1
            cur.needs_reset = True
            cur.ids, cur.obs = [], np.zeros((0, d), dtype=np.float32)
        else:
            cur.ids, cur.obs = list(sb.ids), _as_obs(sb.obs, len(sb.ids), d)

    def cat(parts: list[np.ndarray], shape: tuple[int, ...], dtype: Any) -> np.ndarray:
        return np.concatenate(parts).astype(dtype) if parts else np.zeros(shape, dtype=dtype)

    trunc_all = cat(trunc_l, (0,), bool)
    nidx = np.asarray(next_index, dtype=np.int64)
    # Agents still present at the cut: their last transition is bootstrapped with V(next_obs).
    trunc_all[list(pending.values())] = True
    env_rewards = cat(rew_l, (0,), np.float64)
    ro = Rollout(
        obs=cat(obs_l, (0, d), np.float32),
        actions=cat(act_l, (0,), np.float32),
        logp=cat(logp_l, (0,), np.float32),
        next_obs=cat(nobs_l, (0, d), np.float32),
        env_rewards=env_rewards,
        rewards=env_rewards.copy(),
        terminated=cat(term_l, (0,), bool),
        truncated=trunc_all,
        next_index=nidx,
        step_index=cat(step_l, (0,), np.int64),
        agent_key=cat(key_l, (0,), np.int64),
        n_steps=n_steps,
        finished_returns=finished,
        episodes_done=episodes_done,
        env_seconds=env_s,
        net_seconds=net_s,
    )
    if reward_fn is not None and len(ro) > 0:
        r = np.asarray(reward_fn(ro.obs, ro.actions, ro.next_obs, ro.terminated), dtype=np.float64)
        ro.rewards = r.reshape(len(ro))
    return ro


# =============================================================================================
# Advantages
# =============================================================================================
def compute_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminated: np.ndarray,
    next_index: np.ndarray,
    step_index: np.ndarray,
    *,
    gamma: float,
    gae_lambda: float,
    terminal_value: Literal["zero", "bootstrap", "absorbing"] = "zero",
    exit_value: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """GAE(gamma, lambda) along each agent's own sequence of transitions.

    ``delta_i = r_i + gamma * V'_i - V(s_i)`` where ``V'_i = V(next_obs_i)``, except that
    ``V'_i = 0`` for a terminated transition when ``terminal_value == "zero"``, and
    ``V'_i = exit_value`` when it is ``"absorbing"``. The recursion
    ``A_i = delta_i + gamma * lambda * A_next(i)`` follows ``next_index`` and stops (``A = delta``)
    wherever the sequence ends (terminal or cut), so no credit flows between agents or lives.

    Args:
        rewards: ``[T]``.
        values: ``V(obs)`` ``[T]``.
        next_values: ``V(next_obs)`` ``[T]``.
        terminated: ``[T]`` bool.
        next_index: ``[T]`` index of the agent's next transition, -1 if its sequence ends.
        step_index: ``[T]`` non-decreasing env-step index (transitions are time-ordered).
        gamma: Discount.
        gae_lambda: GAE lambda.
        terminal_value: "zero", "bootstrap" or "absorbing" (see module docstring).
        exit_value: The value after an exit under ``"absorbing"``.

    Returns:
        ``(advantages, returns)``, each ``[T]`` float64, with ``returns = advantages + values``.
    """
    T = rewards.shape[0]
    nv = next_values.astype(np.float64)
    if terminal_value == "zero":
        nv = np.where(terminated, 0.0, nv)
    elif terminal_value == "absorbing":
        nv = np.where(terminated, float(exit_value), nv)
    delta = rewards.astype(np.float64) + gamma * nv - values.astype(np.float64)
    adv = np.zeros(T, dtype=np.float64)
    if T == 0:
        return adv, adv.copy()
    # A transition's successor is always at a later env step, so sweeping the steps backwards
    # (vectorised over the agents of one step) has every successor's advantage ready.
    steps = np.unique(step_index)
    bounds = np.searchsorted(step_index, np.append(steps, steps[-1] + 1))
    for k in range(len(steps) - 1, -1, -1):
        sl = slice(bounds[k], bounds[k + 1])
        nxt = next_index[sl]
        carry = np.where(nxt >= 0, adv[np.maximum(nxt, 0)], 0.0)
        adv[sl] = delta[sl] + gamma * gae_lambda * carry
    return adv, adv + values.astype(np.float64)


# =============================================================================================
# TRPO actor step
# =============================================================================================
def trpo_step(
    actor: BetaActor,
    z: torch.Tensor,
    actions: torch.Tensor,
    adv: torch.Tensor,
    low: float,
    high: float,
    cfg: PSTRPOConfig,
) -> dict[str, float]:
    """One trust-region step of ``actor`` in place (Schulman et al. 2015; sb3-contrib's recipe).

    Maximises the surrogate ``mean(ratio * adv)`` (plus ``ent_coef`` times the mean entropy,
    if set) subject to ``mean KL(pi_old || pi) <= max_kl``:
    the natural-gradient direction ``s = (F + damping I)^-1 g`` by conjugate gradient on
    Fisher-vector products (double backprop through the KL, whose Hessian at ``pi = pi_old`` is
    the Fisher matrix), scaled to the quadratic-model boundary ``sqrt(2 max_kl / s^T F s)``, then a
    backtracking line search that accepts the first step with a real KL ``<= max_kl`` and a
    surrogate improvement; if none qualifies the parameters are restored.

    Args:
        actor: The Beta actor (updated in place).
        z: Normalised observations ``[T, obs_dim]``.
        actions: Actions taken, env units ``[T]``.
        adv: Advantages ``[T]`` (already normalised if desired).
        low: Lower action bound.
        high: Upper action bound.
        cfg: Supplies ``max_kl``, ``cg_iters``, ``cg_damping``, ``line_search_steps``,
            ``line_search_shrink``.

    Returns:
        ``kl`` (realised, 0 if rejected), ``line_search_success`` (0/1), ``step_fraction``
        (accepted fraction of the full step, 0 if rejected), ``surrogate_gain``, ``entropy``
        (action-space entropy after the step).
    """
    params = list(actor.parameters())
    with torch.no_grad():
        a_old, b_old = actor(z)
        old_dist = Beta(a_old, b_old, validate_args=False)
        logp_old = beta_action_log_prob(old_dist, actions, low, high)

    def surrogate_and_kl() -> tuple[torch.Tensor, torch.Tensor]:
        dist = actor.dist(z)
        ratio = torch.exp(beta_action_log_prob(dist, actions, low, high) - logp_old)
        surr = (ratio * adv).mean()
        if cfg.ent_coef:  # no term at all when off: plain TRPO keeps its exact numerics
            surr = surr + cfg.ent_coef * beta_action_entropy(dist, low, high).mean()
        return surr, kl_divergence(old_dist, dist).mean()

    surr, kl = surrogate_and_kl()
    g = flat_grad(surr, params, retain_graph=True)
    # create_graph: we differentiate grad_kl again in every Fisher-vector product.
    grad_kl = flat_grad(kl, params, create_graph=True, retain_graph=True)

    def fisher_vector_product(v: torch.Tensor, retain_graph: bool = True) -> torch.Tensor:
        # F v = d(grad_kl . v)/d theta; damping keeps CG well-posed on near-singular directions.
        return flat_grad((grad_kl * v).sum(), params, retain_graph=retain_graph) + cfg.cg_damping * v

    step_dir = conjugate_gradient_solver(fisher_vector_product, g, max_iter=cfg.cg_iters)
    shs = float(step_dir @ fisher_vector_product(step_dir, retain_graph=False))
    # Largest step along step_dir whose quadratic KL model equals max_kl.
    max_step = float(np.sqrt(2.0 * cfg.max_kl / max(shs, 1e-12)))
    theta0 = parameters_to_vector(params).detach().clone()
    surr0 = float(surr.detach())

    success, kl_new, surr_new, coef = False, 0.0, surr0, 1.0
    with torch.no_grad():
        for _ in range(cfg.line_search_steps):
            vector_to_parameters(theta0 + coef * max_step * step_dir, params)
            s_new, k_new = surrogate_and_kl()
            # Accept the first step that improves the surrogate inside the trust region.
            if np.isfinite(float(k_new)) and float(k_new) <= cfg.max_kl and float(s_new) > surr0:
                success, kl_new, surr_new = True, float(k_new), float(s_new)
                break
            coef *= cfg.line_search_shrink
        if not success:
            vector_to_parameters(theta0, params)
        entropy = float(beta_action_entropy(actor.dist(z), low, high).mean())
    return {
        "kl": kl_new,
        "line_search_success": float(success),
        "step_fraction": coef if success else 0.0,
        "surrogate_gain": surr_new - surr0,
        "entropy": entropy,
    }


# =============================================================================================
# PS-TRPO
# =============================================================================================
class PSTRPO:
    """Parameter-sharing TRPO with a Beta policy and a separate critic.

    Attributes:
        config: Hyper-parameters.
        policy: The shared :class:`~benchmark.learners.nets.BetaPolicy` (normaliser + Beta actor); this is
            what a simulator runs for every vehicle.
        critic: State-value network (fed by ``policy.norm``).
        cursor: The env episode in progress (continues across ``collect``/``learn`` calls).
        iteration: Rollouts processed by ``update`` (skipped empty ones included).
        env_steps: Env steps collected.

    Args:
        obs_dim: Observation width.
        action_low: Lower bound of the scalar action.
        action_high: Upper bound of the scalar action.
        config: Hyper-parameters; defaults to :class:`PSTRPOConfig`.
    """

    def __init__(
        self,
        obs_dim: int,
        action_low: float,
        action_high: float,
        config: PSTRPOConfig | None = None,
    ) -> None:
        self.config = cfg = config if config is not None else PSTRPOConfig()
        self.rng = np.random.default_rng(cfg.seed)
        # Private torch RNG stream: seeded once, swapped in around every torch-random operation.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            self.policy = BetaPolicy(obs_dim, action_low, action_high, cfg.hidden,
                                     cfg.max_concentration)
            self.critic = Critic(obs_dim, cfg.hidden)
            self._torch_rng = torch.get_rng_state()
        self.critic_opt = adam(self.critic.parameters(), lr=cfg.critic_lr)
        self.cursor = EpisodeCursor()
        self.iteration = 0
        self.env_steps = 0

    # ------------------------------------------------------------------ acting
    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Actions (env units) for raw observations ``[N, obs_dim]``; the Beta mean by default.

        Sampling (``deterministic=False``) uses the optimiser's numpy Generator.
        """
        return self.policy.act(obs, deterministic=deterministic, rng=self.rng)

    @torch.no_grad()
    def log_prob(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """``log pi(a|s)`` in action units (Jacobian included), e.g. for AIRL's discriminator."""
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(-1, self.policy.obs_dim)
        a = torch.as_tensor(np.asarray(actions, dtype=np.float32)).reshape(-1)
        if o.shape[0] == 0:
            return np.zeros(0, dtype=np.float32)
        return self.policy.log_prob(o, a).numpy()

    @torch.no_grad()
    def value(self, obs: np.ndarray) -> np.ndarray:
        """Critic values ``V(s)`` for raw observations ``[N, obs_dim]``."""
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(-1, self.policy.obs_dim)
        return self.critic(self.policy.norm(o)).numpy()

    def collect(self, env: AgentBatchEnv, n_steps: int | None = None, *, reward_fn: RewardFn | None = None) -> Rollout:
        """Collect ``n_steps`` (default ``update_period``) env steps, continuing the live episode."""
        ro = collect(
            env,
            self.policy,
            n_steps if n_steps is not None else self.config.update_period,
            reward_fn=reward_fn,
            rng=self.rng,
            cursor=self.cursor,
            update_norm=not self.config.freeze_norm,
        )
        self.env_steps += ro.n_steps
        return ro

    # ------------------------------------------------------------------ update
    def update(self, ro: Rollout) -> dict[str, float]:
        """One TRPO step on the actor and the critic regression, from ``ro.rewards``.

        Rollouts with fewer than 2 transitions (e.g. an empty network) are skipped.

        Returns:
            Diagnostics: ``kl``, ``line_search_success``, ``step_fraction``, ``entropy``, ``surrogate_gain``,
            ``value_loss``, ``explained_variance``, ``update_seconds``, ``skipped``.
        """
        t_start = time.perf_counter()
        nan = float("nan")
        self.iteration += 1  # counts rollouts, including skipped (empty) ones
        if len(ro) < 2:
            return {
                "kl": 0.0,
                "line_search_success": nan,
                "step_fraction": 0.0,
                "entropy": nan,
                "surrogate_gain": 0.0,
                "value_loss": nan,
                "explained_variance": nan,
                "update_seconds": time.perf_counter() - t_start,
                "skipped": 1.0,
            }
        with torch.random.fork_rng(devices=[]):
            torch.set_rng_state(self._torch_rng)
            diag = self._update(ro)
            self._torch_rng = torch.get_rng_state()
        diag["update_seconds"] = time.perf_counter() - t_start
        diag["skipped"] = 0.0
        return diag

    def _update(self, ro: Rollout) -> dict[str, float]:
        cfg = self.config
        pol = self.policy
        obs = torch.from_numpy(ro.obs)
        next_obs = torch.from_numpy(ro.next_obs)
        actions = torch.from_numpy(ro.actions)
        with torch.no_grad():
            z, z_next = pol.norm(obs), pol.norm(next_obs)
            values = self.critic(z).numpy()
            next_values = self.critic(z_next).numpy()

        # ALGO LOGIC: per-agent GAE; exits are terminals, cuts/truncations bootstrap.
        adv_np, ret_np = compute_gae(
            ro.rewards,
            values,
            next_values,
            ro.terminated,
            ro.next_index,
            ro.step_index,
            gamma=cfg.gamma,
            gae_lambda=cfg.gae_lambda,
            terminal_value=cfg.terminal_value,
            exit_value=ro.exit_value,
        )
        adv = torch.as_tensor(adv_np, dtype=torch.float32)
        if cfg.normalize_advantage:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)

        # ALGO LOGIC: TRPO step. pi_old is the current actor under the current normaliser.
        step = trpo_step(pol.actor, z, actions, adv, pol.low, pol.high, cfg)

        # ALGO LOGIC: critic regression on the GAE returns (paper: 10 epochs, batch 64, lr 1e-3).
        ret = torch.as_tensor(ret_np, dtype=torch.float32)
        n = len(ro)
        losses: list[float] = []
        if npmlp.ENABLED:
            # Same loop in numpy (same permutations, same Adam): at batch 64 a torch step is
            # almost all per-call overhead. Weights and Adam state round-trip through torch.
            all_losses = npmlp.train_regression(self.critic.net, self.critic_opt, z.numpy(), ret.numpy(),
                                                 epochs=cfg.critic_epochs, batch_size=cfg.batch_size,
                                                 rng=self.rng)
            losses = [float(x) for x in all_losses[-1]] if len(all_losses) else []
        else:
            for _ in range(cfg.critic_epochs):
                perm = torch.from_numpy(self.rng.permutation(n))
                epoch_losses = []
                for s in range(0, n, cfg.batch_size):
                    idx = perm[s : s + cfg.batch_size]
                    loss = nn.functional.mse_loss(self.critic(z[idx]), ret[idx])
                    self.critic_opt.zero_grad()
                    loss.backward()
                    self.critic_opt.step()
                    epoch_losses.append(loss.detach())  # no float() per step: one sync per epoch
                losses = [float(x) for x in torch.stack(epoch_losses)] if epoch_losses else []
        var_ret = float(np.var(ret_np))
        explained = float(1.0 - np.var(ret_np - values) / var_ret) if var_ret > 0 else float("nan")
        return {
            **step,
            "value_loss": float(np.mean(losses)),
            "explained_variance": explained,
        }

    # ------------------------------------------------------------------ training loop
    def learn(
        self,
        env: AgentBatchEnv,
        total_steps: int,
        *,
        reward_fn: RewardFn | None = None,
        callback: Callable[[dict[str, float]], bool | None] | None = None,
    ) -> PSTRPO:
        """Train for ``total_steps`` env steps in rollouts of ``update_period`` steps.

        Args:
            env: The env (its episode continues across rollouts and across ``learn`` calls).
            total_steps: Env steps to run (the last rollout may be shorter).
            reward_fn: Replacement reward (e.g. the discriminator's); env reward if None.
            callback: Called once per iteration with a diagnostics dict (keys: ``iteration``,
                ``env_steps``, ``transitions``, ``mean_env_reward``, ``mean_surrogate_reward``
                (only with ``reward_fn``), ``mean_agent_return`` (env-reward return of agents whose
                life ended this rollout, nan if none), ``episodes_done``, ``entropy``, ``kl``,
                ``line_search_success``, ``step_fraction``, ``surrogate_gain``, ``value_loss``,
                ``explained_variance``, ``wall_time``, ``iter_seconds``,
                ``transitions_per_sec``, ``env_seconds``, ``net_seconds``). Returning ``False``
                stops training.

        Returns:
            self.
        """
        t_learn = time.perf_counter()
        done = 0
        while done < total_steps:
            t_it = time.perf_counter()
            n = min(self.config.update_period, total_steps - done)
            ro = self.collect(env, n, reward_fn=reward_fn)
            done += n
            up = self.update(ro)
            it_s = time.perf_counter() - t_it
            nan = float("nan")
            info: dict[str, float] = {
                "iteration": float(self.iteration),
                "env_steps": float(self.env_steps),
                "transitions": float(len(ro)),
                "mean_env_reward": float(ro.env_rewards.mean()) if len(ro) else nan,
                "mean_agent_return": float(np.mean(ro.finished_returns)) if ro.finished_returns else nan,
                "episodes_done": float(ro.episodes_done),
                **{k: v for k, v in up.items() if k != "update_seconds"},
                "wall_time": time.perf_counter() - t_learn,
                "iter_seconds": it_s,
                "transitions_per_sec": len(ro) / it_s if it_s > 0 else nan,
                "env_seconds": ro.env_seconds,
                "net_seconds": ro.net_seconds + up["update_seconds"],
            }
            if reward_fn is not None:
                info["mean_surrogate_reward"] = float(ro.rewards.mean()) if len(ro) else nan
            if callback is not None and callback(info) is False:
                break
        return self

    # ------------------------------------------------------------------ (de)serialisation
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: networks, optimiser, RNG states, counters, config.

        The live env episode (``cursor``) is not saved: a resumed run starts a new episode.
        """
        return {
            "config": asdict(self.config),
            "policy": self.policy.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "numpy_rng": self.rng.bit_generator.state,
            "torch_rng": self._torch_rng.clone(),
            "iteration": self.iteration,
            "env_steps": self.env_steps,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore from :meth:`state_dict` (the config must describe the same network shapes)."""
        self.policy.load_state_dict(state["policy"])
        self.critic.load_state_dict(state["critic"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.rng.bit_generator.state = state["numpy_rng"]
        self._torch_rng = state["torch_rng"].clone()
        self.iteration = int(state["iteration"])
        self.env_steps = int(state["env_steps"])
        self.cursor = EpisodeCursor()
