"""The adversarial imitation core shared by MA-GAIL and PS-AIRL.

One loop (paper, Algorithm 1), with the discriminator as the only part that differs:

1. roll the shared policy out for ``update_period`` steps on every vehicle (PS-TRPO collect);
2. train the discriminator ``disc_epochs`` epochs (batch ``batch_size``, Adam ``lr``) to tell
   expert transitions (label 1) from the policy's (label 0);
3. replace the rollout's rewards by the discriminator's and take one PS-TRPO step.

Discriminators (``logit`` is the log-odds that a transition is the expert's, so
``D = sigmoid(logit)``):

* GAIL (MA-GAIL): ``logit = MLP(s, a)``.
* AIRL (PS-AIRL): ``logit = f(s, a, s') - log pi(a|s)`` with
  ``f = r_theta(s) + gamma * h_phi(s') - h_phi(s)``; ``r_theta`` (state-only reward) and ``h_phi``
  (shaping) are ReLU nets of two hidden layers of 32 (paper, network table).

Policy reward: ``log D - log(1 - D) = logit`` for both (AIRL's form; for AIRL it equals
``f - log pi``, an entropy-regularised reward). Why the log-odds for GAIL too: ``log D`` is always
negative and ``-log(1 - D)`` always positive, so with vehicles that leave the network either
form pays them to leave early or to linger -- exit timing would leak reward information. The
log-odds has no fixed sign.

Exits (``exit_value``): a vehicle that leaves the network ends its sequence. "bootstrap"
values what follows as if it kept driving (no exit-timing incentive at all, but the trip's
real end is ignored); "zero" gives it value 0 (with AIRL's shaping ``h_phi`` zero there).
"absorbing" is DAC's fix (Kostrikov et al. 2019): an exit leads to an absorbing state
``s_a`` (its own indicator input, every other input 0) that loops on itself. The
discriminator sees, for expert and policy alike, the exit transition ``(s, a, s_a)`` and one
absorbing transition ``(s_a, 0, s_a)`` per exit, so it *learns* the reward of being gone,
``r_abs``; the generator values an exit as ``r_abs / (1 - gamma)``. A generator whose
vehicles leave sooner than the expert's (more exits per transition) gets ``r_abs < 0``:
racing out is penalised by what the data say, not by a sign chosen in advance.

Diagnostics (one ``diagnostics.jsonl`` row per iteration): discriminator accuracy on expert
and policy transitions, surrogate reward, policy entropy, KL, timings, and a census of the
rollout beside the expert's: the share of stopped vehicles (``rollout_stopped_fraction``
against ``expert_stopped_fraction``) and the mean speed. On HZ-3 the expert's vehicles are
stopped in about a third of their transitions; a generator whose sampled speeds never hold
exactly 0 shows a census near 0 from the first iterations on.

Inputs: observations are standardised with statistics of the demonstrations (frozen, for
the generator's policy too: ``PSTRPOConfig.freeze_norm``), actions scaled to [0, 1]. The
discriminator and ``log pi`` see the action as the environment applies it
(``AdversarialTrainer._effective``): speed actions clipped to the speeds the dynamics allow,
window actions to the window: actions beyond it drive the same speed as the boundary, so they
must look the same (else the raw value alone would give the policy away).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from benchmark.api import FitContext, Method
from benchmark.env.core import N_FEATURES, feature_index
from benchmark.learners import npmlp
from benchmark.learners.action import SpeedWindow, action_space, make_window
from benchmark.learners.features import (
    apply_encoding,
    check_features,
    encoded_env,
    encoding_for,
    input_width,
)
from benchmark.learners.learned import (
    BetaSpeedPolicy,
    ExpertTransitions,
    bc_rows,
    fit_bc,
    policy_actions,
    policy_env,
    policy_record,
)
from benchmark.learners.nets import BetaPolicy, adam, mlp
from benchmark.learners.ps_trpo import PSTRPO, PSTRPOConfig

#: A vehicle slower than this counts as stopped in the rollout census (SUMO's own threshold
#: for a halting vehicle).
HALTING_SPEED = 0.1


def speed_census(next_obs: np.ndarray, speed_col: int | None) -> dict[str, float]:
    """Share of stopped vehicles and mean speed over transitions' next states (empty if the
    observation has no speed column)."""
    if speed_col is None or len(next_obs) == 0:
        return {}
    v = np.asarray(next_obs)[:, speed_col]
    return {"stopped_fraction": float(np.mean(v < HALTING_SPEED)), "mean_speed": float(np.mean(v))}


class Standardizer:
    """Frozen feature standardisation from the demonstrations (constant features map to 0)."""

    def __init__(self, obs: np.ndarray) -> None:
        self.mean = torch.as_tensor(obs.mean(axis=0), dtype=torch.float32)
        self.std = torch.as_tensor(np.maximum(obs.std(axis=0), 1e-3), dtype=torch.float32)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        return ((obs - self.mean) / self.std).clamp(-10.0, 10.0)


class Discriminator(nn.Module):
    """Base: ``logit(obs, act_unit, next_obs, terminal, logp)`` of being the expert's."""

    def logit(self, z: torch.Tensor, a: torch.Tensor, z_next: torch.Tensor,
              terminal: torch.Tensor, logp: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError


class GAILDiscriminator(Discriminator):
    """MA-GAIL: a state-action classifier ``D(s, a)``."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.net = mlp(obs_dim + 1, hidden, 1, 1.0)

    def logit(self, z, a, z_next, terminal, logp):
        return self.net(torch.cat([z, a[:, None]], dim=1)).squeeze(-1)


class AIRLDiscriminator(Discriminator):
    """PS-AIRL: ``f(s, a, s') - log pi(a|s)`` with a state-only reward and a shaping term."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...], gamma: float) -> None:
        super().__init__()
        self.reward_net = mlp(obs_dim, hidden, 1, 1.0)
        self.shaping_net = mlp(obs_dim, hidden, 1, 1.0)
        self.gamma = gamma

    def reward(self, z: torch.Tensor) -> torch.Tensor:
        """The learned, dynamics-independent reward ``r_theta(s)``."""
        return self.reward_net(z).squeeze(-1)

    def f(self, z, z_next, terminal):  # noqa: D102
        h, h_next = self.shaping_net(z).squeeze(-1), self.shaping_net(z_next).squeeze(-1)
        return self.reward(z) + self.gamma * (1.0 - terminal) * h_next - h

    def logit(self, z, a, z_next, terminal, logp):
        return self.f(z, z_next, terminal) - logp


@dataclass
class AdversarialConfig:
    """Settings of the adversarial loop (defaults: the paper's hyper-parameter table)."""

    disc_epochs: int = 5
    batch_size: int = 64
    lr: float = 1e-3
    hidden: tuple[int, ...] = (32, 32)
    gamma: float = 0.99
    grad_penalty: float = 0.0
    """Weight of an R1 gradient penalty on expert transitions (0: none); see
    :meth:`AdversarialTrainer._train_discriminator_torch`."""
    absorbing: bool = False
    """Absorbing states at exits (module docstring): the discriminator's inputs get one
    more column, the absorbing indicator."""


class AdversarialTrainer:
    """Alternate discriminator epochs and PS-TRPO steps on one environment.

    Args:
        algo: The PS-TRPO generator (its policy drives every vehicle).
        disc: GAIL or AIRL discriminator.
        expert: Expert transitions.
        config: Loop settings.
        seed: Seed of the discriminator's minibatch sampling and initialisation.
    """

    def __init__(self, algo: PSTRPO, disc: Discriminator, expert: ExpertTransitions,
                 config: AdversarialConfig, seed: int, feasible: SpeedWindow | None = None) -> None:
        self.algo, self.disc, self.expert, self.cfg = algo, disc, expert, config
        # Speed actions are seen as the speed the environment applies: clipped to what the
        # dynamics allow from the current speed (the window of the task's dynamics).
        self.feasible = feasible
        self.rng = np.random.default_rng(seed)
        self.std = Standardizer(expert.obs)
        self.low, self.high = algo.policy.low, algo.policy.high
        # Window and acceleration actions are seen as the speed they drive (_effective).
        self.window = algo.policy.speed_window
        self.opt = adam(disc.parameters(), lr=config.lr)
        self.iteration = 0
        # The rollout census (logged per iteration beside the expert's): a generator whose
        # vehicles never wait at a red shows here long before it shows in any metric.
        n_lanes = expert.obs.shape[1] - N_FEATURES
        self.speed_col = feature_index("speed", n_lanes) if n_lanes >= 0 else None
        self.expert_census = {f"expert_{k}": v
                              for k, v in speed_census(expert.next_obs, self.speed_col).items()}
        self.absorbing = bool(config.absorbing)
        self.n_expert_exits = int(np.count_nonzero(expert.terminal))
        width = expert.obs.shape[1] + 1
        #: The absorbing state as the discriminator sees it: the indicator, nothing else.
        self.z_absorbing = torch.zeros(width)
        self.z_absorbing[-1] = 1.0

    # -- tensors --------------------------------------------------------------------------------

    def _batch(self, obs: np.ndarray, act: np.ndarray, next_obs: np.ndarray,
               terminal: np.ndarray, *, absorbing_rows: int = 0) -> tuple[torch.Tensor, ...]:
        """Discriminator inputs ``(z, a, z_next, terminal, logp)`` of transitions. With
        absorbing states, every state gets the indicator column (0), an exit's next state is
        the absorbing state and ``terminal`` is 0 (what follows an exit is learned), and
        ``absorbing_rows`` absorbing transitions are appended."""
        z = self.std(torch.as_tensor(obs, dtype=torch.float32))
        zn = self.std(torch.as_tensor(next_obs, dtype=torch.float32))
        act = self._effective(act, obs)
        a = torch.as_tensor((act - self.low) / (self.high - self.low))
        t = torch.as_tensor(np.asarray(terminal, dtype=np.float32))
        logp = torch.as_tensor(self.algo.log_prob(obs, act), dtype=torch.float32)
        if not self.absorbing:
            return z, a, zn, t, logp
        flag = torch.zeros((len(z), 1))
        z, zn = torch.cat([z, flag], dim=1), torch.cat([zn, flag], dim=1)
        zn[t > 0] = self.z_absorbing
        t = torch.zeros_like(t)
        if absorbing_rows:
            za = self.z_absorbing.expand(absorbing_rows, -1)
            zero = torch.zeros(absorbing_rows)
            z, zn = torch.cat([z, za]), torch.cat([zn, za])
            a, t = torch.cat([a, zero.to(a.dtype)]), torch.cat([t, zero])
            logp = torch.cat([logp, zero])  # nothing to choose in the absorbing state
        return z, a, zn, t, logp

    def _expert_batch(self, n: int) -> tuple[torch.Tensor, ...]:
        """``n`` expert rows drawn uniformly with replacement; with absorbing states, from
        the expert's transitions and one absorbing transition per expert exit."""
        if not self.absorbing:
            e = self.expert.sample(n, self.rng)
            return self._batch(e["obs"], e["act"], e["next_obs"], e["terminal"])
        x = self.expert
        idx = self.rng.integers(0, len(x) + self.n_expert_exits, size=n)
        real = idx[idx < len(x)]
        return self._batch(x.obs[real], x.act[real], x.next_obs[real], x.terminal[real],
                           absorbing_rows=int(n - len(real)))

    def _policy_batch(self, ro: Any) -> tuple[torch.Tensor, ...]:
        """The rollout's rows (and, with absorbing states, one absorbing row per exit)."""
        k = int(np.count_nonzero(ro.terminated)) if self.absorbing else 0
        return self._batch(ro.obs, ro.actions, ro.next_obs, ro.terminated, absorbing_rows=k)

    @torch.no_grad()
    def absorbing_reward(self) -> float:
        """The policy reward of the absorbing state (the logit of ``(s_a, 0, s_a)``)."""
        za = self.z_absorbing[None, :]
        zero = torch.zeros(1)
        return float(self.disc.logit(za, zero, za, zero, zero)[0])

    def _effective(self, act: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """The action as the environment applies it: window actions clipped to [0, 1],
        acceleration actions to what the speed range allows (``SpeedWindow.effective``),
        speed actions to the speeds the dynamics allow from the current one,
        ``[v - decel dt, v + accel dt]`` within ``[0, v_max]`` (the environment's own clip).

        Before the last rule (issue #20) a speed action reached the discriminator raw: a
        sampled 11 m/s from a standing start, which drives as 2 m/s, told the policy apart
        from the expert by its infeasibility alone. What the safety layer does under ceiling
        control is not undone: the discriminator sees the command, so the policy is taught to
        command what the expert drives, not to lean on the layer.
        """
        act = np.asarray(act, dtype=np.float32)
        if self.window is not None:
            return self.window.effective(obs, act)
        if self.feasible is None:
            return act
        lo, hi = self.feasible.bounds(obs)
        return np.clip(act, lo, hi).astype(np.float32)

    # -- the loop --------------------------------------------------------------------------------

    def train_discriminator(self, ro: Any) -> dict[str, float]:
        """``disc_epochs`` epochs over the rollout, each policy minibatch paired with an equally
        large expert minibatch; returns accuracies and loss."""
        pol = self._policy_batch(ro)
        n = len(pol[0])
        # The numpy mirror has no second derivatives: a gradient penalty trains in torch.
        if npmlp.ENABLED and not self.cfg.grad_penalty:
            disc_loss = self._train_discriminator_numpy(ro, pol)
        else:
            disc_loss = self._train_discriminator_torch(ro, pol)
        with torch.no_grad():
            acc_e = float((self.disc.logit(*self._expert_batch(min(n, 4096))) > 0)
                          .float().mean())
            acc_p = float((self.disc.logit(*pol) < 0).float().mean())
        return {"disc_loss": disc_loss,
                "disc_accuracy_expert": acc_e, "disc_accuracy_policy": acc_p}

    def _train_discriminator_numpy(self, ro: Any, pol: tuple[torch.Tensor, ...]) -> float:
        """The loop of :meth:`_train_discriminator_torch` in numpy (``benchmark.learners.npmlp``): same
        expert draws and permutations from ``self.rng``, same Adam; returns the mean loss.

        At batch 64 a torch step is almost all per-call overhead; the weights and the Adam
        state go torch -> numpy -> torch around the loop, so nothing else sees a difference.
        """
        n = len(pol[0])

        def draw_expert() -> npmlp.DiscBatch:
            return tuple(x.numpy() for x in  # type: ignore[return-value]
                         self._expert_batch(n))

        pol_np: npmlp.DiscBatch = tuple(x.numpy() for x in pol)  # type: ignore[assignment]
        kw: dict[str, Any] = {"epochs": self.cfg.disc_epochs, "batch_size": self.cfg.batch_size,
                              "rng": self.rng}
        # Exact types: a subclass may compute a different logit than the numpy mirror.
        if type(self.disc) is AIRLDiscriminator:
            losses = npmlp.train_discriminator_airl(self.disc.reward_net, self.disc.shaping_net,
                                                     self.disc.gamma, self.opt, pol_np, draw_expert, **kw)
        elif type(self.disc) is GAILDiscriminator:
            losses = npmlp.train_discriminator_gail(self.disc.net, self.opt, pol_np, draw_expert, **kw)
        else:  # another discriminator: autograd handles whatever it computes
            return self._train_discriminator_torch(ro, pol)
        return float(losses.mean()) if losses.size else float("nan")

    def _train_discriminator_torch(self, ro: Any, pol: tuple[torch.Tensor, ...]) -> float:
        """``disc_epochs`` epochs of torch autograd + Adam steps; returns the mean loss.

        With ``grad_penalty`` > 0 the loss adds ``grad_penalty`` times the mean squared norm
        of the logit's gradient with respect to the expert rows' inputs (observation, action,
        next observation): the R1 penalty of Mescheder et al. (2018), used in GAIL by
        Kostrikov et al. (2019, DAC) among others. A smooth discriminator cannot separate
        the expert's two driving modes (cruising, stopped at a red) faster than the
        generator learns the second one; without it both adversarial learners collapse
        onto cruising (NOTES.md, the rollout census).
        """
        n = len(pol[0])
        bs = self.cfg.batch_size
        gp = float(self.cfg.grad_penalty)
        losses = []
        bce = nn.functional.binary_cross_entropy_with_logits
        for _ in range(self.cfg.disc_epochs):
            # One expert draw per epoch, as large as the rollout: log pi(a|s) does not change
            # while the discriminator trains, so it is computed once, not per minibatch.
            ex = self._expert_batch(n)
            # Policy rows then expert rows in one tensor each, so a minibatch (b policy + b
            # expert rows) is one forward pass: the networks are tiny and per-call overhead,
            # not arithmetic, is what costs at batch 64.
            joint = [torch.cat([xp, xe]) for xp, xe in zip(pol, ex, strict=True)]
            perm = torch.from_numpy(self.rng.permutation(n))
            for s in range(0, n, bs):
                idx = perm[s:s + bs]
                b = len(idx)
                rows = [x[torch.cat([idx, idx + n])] for x in joint]
                if gp:  # inputs (z, a, z_next) as leaves, for the penalty's gradient
                    rows[:3] = [x.detach().requires_grad_(True) for x in rows[:3]]
                out = self.disc.logit(*rows)
                lp, le = out[:b], out[b:]
                loss = bce(le, torch.ones_like(le)) + bce(lp, torch.zeros_like(lp))
                if gp:
                    grads = torch.autograd.grad(le.sum(), rows[:3], create_graph=True,
                                                allow_unused=True)
                    sq = sum((g[b:] ** 2).sum() for g in grads if g is not None)
                    loss = loss + gp * sq / b
                self.opt.zero_grad()
                loss.backward()
                self.opt.step()
                losses.append(loss.detach())
        return float(torch.stack(losses).mean()) if losses else float("nan")

    @torch.no_grad()
    def policy_reward(self, obs: np.ndarray, act: np.ndarray, next_obs: np.ndarray,
                      terminal: np.ndarray) -> np.ndarray:
        """``log D - log(1 - D)`` for transitions (see the module docstring)."""
        if len(act) == 0:
            return np.zeros(0, dtype=np.float32)
        return self.disc.logit(*self._batch(obs, act, next_obs, terminal)).numpy().astype(np.float32)

    def learn(self, env: Any, total_steps: int, *, log: Callable[[dict[str, Any]], None],
              progress: Callable[[float], None],
              steps_left: Callable[[], int] | None = None) -> None:
        """Run the loop for ``total_steps`` environment steps.

        ``steps_left`` reports the simulator steps left in the run's budget; a rollout never
        overdraws it (an episode reset costs one simulator step too, hence the margin of 1).
        """
        algo = self.algo
        done = 0
        t0 = time.perf_counter()
        while done < total_steps:
            t_it = time.perf_counter()
            n = min(algo.config.update_period, total_steps - done)
            if steps_left is not None:
                n = min(n, steps_left() - 1)
            if n <= 0:
                break
            ro = algo.collect(env, n)
            done += n
            t_env = ro.env_seconds
            if len(ro) < 2:
                algo.update(ro)
                continue
            d = self.train_discriminator(ro)
            ro.rewards = self.policy_reward(ro.obs, ro.actions, ro.next_obs, ro.terminated)
            r_abs = self.absorbing_reward() if self.absorbing else None
            if r_abs is not None:  # an exit is worth the absorbing state's reward forever
                ro.exit_value = r_abs / (1.0 - algo.config.gamma)
            up = algo.update(ro)
            self.iteration += 1
            it_s = time.perf_counter() - t_it
            log({"phase": "adversarial", "iteration": self.iteration, "env_steps": done,
                 "transitions": len(ro), **d,
                 "mean_surrogate_reward": float(ro.rewards.mean()),
                 "absorbing_reward": r_abs, "exits": int(np.count_nonzero(ro.terminated)),
                 **{f"rollout_{k}": v for k, v in speed_census(ro.next_obs, self.speed_col).items()},
                 **self.expert_census,
                 "entropy": up.get("entropy"), "kl": up.get("kl"),
                 "line_search_success": up.get("line_search_success"),
                 "value_loss": up.get("value_loss"), "wall_time": time.perf_counter() - t0,
                 "iter_seconds": it_s, "env_seconds": t_env,
                 "learn_seconds": it_s - t_env,
                 "vehicle_steps_per_second": len(ro) / it_s if it_s > 0 else float("nan")})
            progress(done / max(total_steps, 1))

    # -- for the protocols ------------------------------------------------------------------------

    @torch.no_grad()
    def state_reward(self, obs: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        """The learned reward of states: AIRL's ``r_theta(s)``; for GAIL the surrogate
        ``logit D(s, a)`` at ``a`` (default: the policy's mean action). ``obs`` are raw
        observations (encoded here if the learner reads an encoding)."""
        obs = np.asarray(apply_encoding(np.asarray(obs, dtype=np.float32),
                                        self.algo.policy.encoding), dtype=np.float32)
        z = self.std(torch.tensor(obs))  # a copy: demos are read-only
        if self.absorbing:  # a state in the network: indicator 0
            z = torch.cat([z, torch.zeros((len(z), 1))], dim=1)
        if isinstance(self.disc, AIRLDiscriminator):
            return self.disc.reward(z).numpy()
        if act is None:
            act = self.algo.act(obs, deterministic=True)
        a = torch.as_tensor((self._effective(act, obs) - self.low) / (self.high - self.low))
        return self.disc.logit(z, a, z, torch.zeros(len(z)), torch.zeros(len(z))).numpy()


# ---------------------------------------------------------------------------------------------
# What the MA-GAIL and PS-AIRL plugins share: their parameters, fit and base class
# ---------------------------------------------------------------------------------------------

ZHENG_2020 = """@inproceedings{zheng2020learning,
  title     = {Learning to Simulate Vehicle Trajectories from Demonstrations},
  author    = {Zheng, Guanjie and Liu, Hanyang and Xu, Kai and Li, Zhenhui},
  booktitle = {IEEE 36th International Conference on Data Engineering (ICDE)},
  pages     = {1822--1825},
  year      = {2020}
}"""

ZHENG_2021 = """@inproceedings{zheng2021objective,
  title     = {Objective-aware Traffic Simulation via Inverse Reinforcement Learning},
  author    = {Zheng, Guanjie and Liu, Hanyang and Xu, Kai and Li, Zhenhui},
  booktitle = {Proceedings of the Thirtieth International Joint Conference on Artificial Intelligence (IJCAI)},
  pages     = {3771--3777},
  year      = {2021}
}"""


@dataclass
class AdversarialParams:
    """Hyper-parameters of the adversarial learners (paper's table where it gives them)."""

    update_period: int = 50
    """Simulation steps per generator update (paper: 50)."""
    disc_epochs: int = 5
    """Discriminator epochs per update (paper: 5)."""
    generator_epochs: int = 10
    """Critic regression epochs per update (paper: generator update epochs 10)."""
    batch_size: int = 64
    """Minibatch size of discriminator and critic (paper: 64)."""
    lr: float = 1e-3
    """Adam learning rate of discriminator and critic (paper: 0.001)."""
    hidden: tuple[int, ...] = (32, 32)
    """Hidden widths of every network (paper: FC(32), FC(32), ReLU)."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    max_kl: float = 0.001
    """TRPO trust-region size (the paper gives none). 0.001: at 0.01 the adversarial phase
    takes the generator far from its warm start within the ci budget (PS-AIRL on hz3 52 m
    against 3.8 m; NOTES.md, issue #20)."""
    bc_epochs: int = 100
    """Behavioural-cloning warm start of the generator (our choice: the paper is silent; 0
    switches it off). 100 epochs, as BC's own fit: 5 left a generator that raced."""
    train_steps: int = 0
    """Simulation steps of adversarial training; 0 spends the profile's whole sim_steps budget."""
    exit_value: str = "bootstrap"
    """Value after a vehicle leaves the network, for the generator's advantages: "bootstrap"
    (V of its last state, as if it kept driving), "zero" (a true terminal) or "absorbing"
    (DAC's absorbing state, whose reward the discriminator learns; module docstring).
    Bootstrap is the default because the surrogate reward is learned: with "zero" a
    discriminator that wins makes the per-step reward negative, so leaving the network early
    pays (the termination bias of Kostrikov et al. 2019; see benchmark/learners/ps_trpo.py
    and NOTES.md)."""
    action: str = "accel"
    """Action parameterisation (benchmark/learners/action.py): "accel" (default: an
    acceleration; a stopped vehicle can hold exactly 0), "speed" (the next-step speed itself,
    the paper's wording, clipped by the environment) or "window" (a point of the speeds the
    dynamics allow from the current one)."""
    eval_mode: str = "mode"
    """How the policy acts in evaluation: "mode" (most likely action), "mean" or "sample"."""
    ent_coef: float = 0.0
    """Entropy bonus in the generator's TRPO surrogate (0: the paper's plain TRPO)."""
    max_concentration: float = 0.0
    """Cap on the generator Beta's alpha + beta (benchmark/learners/nets.py, BetaActor); 0: no cap."""
    features: str = "kinematic"
    """Input of the generator and the discriminator (benchmark/learners/features.py):
    "kinematic" (default, as BC's), "physical" or "all" (the observation, one-hot included).
    With an encoding the training simulation's observations are encoded (EncodedEnv), and
    so are the demonstrations and the states a learned reward is asked about."""
    disc_grad_penalty: float = 0.0
    """Weight of an R1 gradient penalty on the discriminator's expert inputs (0: the paper's
    plain discriminator). Trains the discriminator in torch (~2x slower); NOTES.md has its
    measurements."""


#: The values of ``AdversarialParams.exit_value``.
EXIT_VALUES = ("bootstrap", "zero", "absorbing")


def fit_adversarial(method: Any, ctx: Any, kind: str) -> AdversarialTrainer:
    """Fit a GAIL- or AIRL-style method from its Params (see ma_gail.py / ps_airl.py).

    Steps: optional behavioural-cloning warm start of the generator on the demonstrations,
    then the adversarial loop for the run's simulator-step budget (``ctx.budget``; every step
    of the training simulation is charged to the run).
    """
    p = method.params
    if p.exit_value not in EXIT_VALUES:
        raise ValueError(f"exit_value must be one of {', '.join(map(repr, EXIT_VALUES))}, "
                         f"got {p.exit_value!r}")
    absorbing = p.exit_value == "absorbing"
    demos = ctx.demos
    check_features(p.features)
    n_lanes = len(demos.meta["lane_ids"])

    obs_dim = input_width(p.features, n_lanes)
    v_max = float(demos.meta.get("v_max", 11.11))
    cfg = PSTRPOConfig(gamma=p.gamma, gae_lambda=p.gae_lambda, max_kl=p.max_kl,
                       update_period=p.update_period, critic_lr=p.lr,
                       critic_epochs=p.generator_epochs, batch_size=p.batch_size,
                       hidden=tuple(p.hidden), seed=ctx.seed % (2**31),
                       terminal_value=p.exit_value, ent_coef=p.ent_coef,
                       max_concentration=p.max_concentration or None, freeze_norm=True)
    low, high, window = action_space(p.action, obs_dim, ctx.task.dynamics,
                                     ctx.task.step_length, v_max)
    algo = PSTRPO(obs_dim, low, high, cfg)
    algo.policy.speed_window = window
    algo.policy.encoding = encoding_for(p.features, n_lanes)
    bc_obs, bc_speed = bc_rows(demos)
    bc_obs = apply_encoding(bc_obs, algo.policy.encoding)
    if p.bc_epochs > 0:
        fit_bc(algo.policy, bc_obs, policy_actions(algo.policy, bc_obs, bc_speed),
               epochs=p.bc_epochs, batch_size=p.batch_size, lr=p.lr,
               rng=np.random.default_rng(ctx.seed), log=ctx.log)
    else:  # the same frozen input statistics as with a warm start (PSTRPOConfig.freeze_norm)
        algo.policy.norm.update(bc_obs)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(ctx.seed)
        width = obs_dim + int(absorbing)  # the absorbing indicator
        if kind == "airl":
            disc: Discriminator = AIRLDiscriminator(width, tuple(p.hidden), p.gamma)
        else:
            disc = GAILDiscriminator(width, tuple(p.hidden))
    trainer = AdversarialTrainer(algo, disc, ExpertTransitions(demos, algo.policy),
                                 AdversarialConfig(p.disc_epochs, p.batch_size, p.lr,
                                                   tuple(p.hidden), p.gamma,
                                                   p.disc_grad_penalty, absorbing),
                                 seed=ctx.seed,
                                 feasible=make_window(obs_dim, ctx.task.dynamics,
                                                      ctx.task.step_length, v_max))
    env = policy_env(algo.policy, encoded_env(ctx.make_env(), algo.policy.encoding))
    try:
        steps = ctx.budget if p.train_steps <= 0 else min(p.train_steps, ctx.budget)
        trainer.learn(env, steps, log=ctx.log, progress=ctx.progress,
                      steps_left=lambda: ctx.budget - ctx.sim_steps_used)
    finally:
        env.close()
    return trainer


def save_adversarial(trainer: AdversarialTrainer, folder: Any) -> None:
    """Save generator, discriminator and the input standardisation."""
    folder = Path(folder)
    torch.save(policy_record(trainer.algo.policy, discriminator=trainer.disc.state_dict(),
                             std_mean=trainer.std.mean, std_std=trainer.std.std),
               folder / "model.pt")
    if isinstance(trainer.disc, AIRLDiscriminator):
        # absorbing: the reward net reads one more column, the absorbing indicator (0 for
        # a state in the network).
        torch.save({"reward_net": trainer.disc.reward_net.state_dict(),
                    "std_mean": trainer.std.mean, "std_std": trainer.std.std,
                    "absorbing": trainer.absorbing},
                   folder / "reward.pt")


class AdversarialMethod(Method):
    """Base of the adversarial plugins: a PS-TRPO generator against a discriminator of kind
    :attr:`discriminator` ("gail" or "airl"), fitted by :func:`fit_adversarial`.

    A subclass sets ``name``, ``description``, ``cite``, ``discriminator`` and, if it learns
    a reward the protocols should use, overrides :meth:`learned_reward`.
    """

    discriminator: ClassVar[str] = ""
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")
    Params = AdversarialParams
    smoke = {"bc_epochs": 1, "update_period": 10, "disc_epochs": 1, "generator_epochs": 1}

    def fit(self, ctx: FitContext) -> None:
        """Behavioural-cloning warm start, then the adversarial loop on the run's budget."""
        self.trainer = fit_adversarial(self, ctx, self.discriminator)
        self._seed = ctx.seed

    def save(self, folder: Path) -> None:
        """Generator, discriminator and input standardisation (``model.pt``, ``reward.pt``)."""
        save_adversarial(self.trainer, folder)

    def policy(self) -> BetaSpeedPolicy:
        """The generator, acting by ``eval_mode`` (on its input encoding, if any)."""
        return BetaSpeedPolicy(self.trainer.algo.policy, mode=self.params.eval_mode,
                               seed=self._seed)

    def warm_start(self) -> BetaPolicy:
        """The generator (with its input encoding): dynamics-transfer retraining starts
        from it."""
        return self.trainer.algo.policy
