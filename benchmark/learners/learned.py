"""Shared pieces of the learning methods (BC, MA-GAIL, PS-AIRL): the speed policy the harness
runs, behavioural-cloning fitting of the Beta actor, and expert transition sampling.

Evaluation mode: a learned policy acts deterministically by default, so evaluation noise comes
from SUMO alone, with the **mode** of its Beta distribution (its most likely action); ``mode``
may also be ``"mean"`` (the Beta mean) or ``"sample"`` (a draw from a generator seeded by the
run's training seed). Why the mode: the demonstrations put a lot of mass exactly at 0 m/s
(queues at red lights), where the fitted Beta has alpha -> 1 and a mode at 0, but its mean stays
visibly above 0 -- a policy acting by the mean creeps through red lights (measured on hz3, ci
profile: BC by the mean has an in-sample error of 0.28 m/s on stopped vehicles).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from benchmark.learners.action import WindowActionEnv, action_space
from benchmark.learners.features import apply_encoding, encode, encoding_for
from benchmark.learners.nets import BetaPolicy, adam


class BetaSpeedPolicy:
    """A :class:`~benchmark.api.SpeedPolicy` over a trained :class:`BetaPolicy`: one
    batched forward per step for every vehicle (on the policy's input encoding, if it has
    one: ``BetaPolicy.encoding``)."""

    def __init__(self, policy: BetaPolicy, *, mode: str = "mode", seed: int = 0) -> None:
        if mode not in ("mode", "mean", "sample"):
            raise ValueError(f"evaluation mode must be 'mode', 'mean' or 'sample', got {mode!r}")
        self.policy = policy
        self.mode = mode
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """Speeds for ``obs`` ``[N, D]``: inside ``[low, high]`` by construction of the Beta, or
        inside the feasible window if the policy has one (``policy.speed_window``)."""
        if len(obs) == 0:
            return np.zeros(0)
        p = self.policy
        obs = apply_encoding(obs, p.encoding)  # the input the policy reads
        if self.mode == "mode":
            with torch.no_grad():
                d = p.dist(torch.tensor(np.asarray(obs), dtype=torch.float32))
                al, be = d.concentration1.double(), d.concentration0.double()
                denom = al + be - 2.0
                # alpha = beta = 1 (uniform) has no mode: take the centre.
                x = torch.where(denom > 1e-6, (al - 1.0) / denom.clamp_min(1e-6),
                                torch.full_like(al, 0.5)).numpy()
            a = p.low + (p.high - p.low) * x
        else:
            with torch.no_grad():
                a = p.act(np.asarray(obs), deterministic=self.mode == "mean", rng=self.rng)
        a = np.clip(np.asarray(a, dtype=np.float64), p.low, p.high)
        return a if p.speed_window is None else p.speed_window.to_speed(np.asarray(obs), a)


def bc_rows(demos: Any) -> tuple[np.ndarray, np.ndarray]:
    """The ``(obs, next-step speed)`` rows behavioural cloning may fit: every demonstration
    row except a vehicle's terminal and truncated ones, whose action is made up (it repeats
    the current speed: the vehicle left the network, or the horizon ended, before a next
    speed existed; ``benchmark.demos``). Fitting them taught BC to hold its speed exactly
    where the expert's last rows were (at exits, at the horizon)."""
    keep = ~(np.asarray(demos.terminal, dtype=bool) | np.asarray(demos.truncated, dtype=bool))
    return np.asarray(demos.obs)[keep], np.asarray(demos.action)[keep]


def fit_bc(policy: BetaPolicy, obs: np.ndarray, actions: np.ndarray, *, epochs: int,
           batch_size: int, lr: float, rng: np.random.Generator,
           log: Any = None, progress: Any = None, weight_decay: float = 0.0,
           cosine: bool = False) -> list[float]:
    """Maximum-likelihood fit of the Beta actor to (observation, action) pairs.

    The policy's observation normaliser is set from the demonstrations first (and frozen), so
    the same normalisation is used when the policy drives. With ``cosine`` the learning rate
    decays from ``lr`` to 0 over the fit (a cosine schedule, per minibatch): at a constant
    rate Adam's minibatch noise leaves a floor on the one-step error that more epochs do not
    lower (NOTES.md, issue #20).

    Returns:
        Mean negative log-likelihood per epoch.
    """
    policy.norm.update(obs)
    # Copies: demonstration arrays are read-only, and torch wants writable memory.
    o = torch.tensor(np.asarray(obs), dtype=torch.float32)
    a = torch.tensor(np.asarray(actions), dtype=torch.float32)
    opt = adam(policy.actor.parameters(), lr=lr, weight_decay=weight_decay)
    n = len(o)
    history: list[float] = []
    total = epochs * ((n + batch_size - 1) // batch_size)
    done = 0
    for ep in range(epochs):
        perm = rng.permutation(n)
        losses = []
        for s in range(0, n, batch_size):
            if cosine:
                for group in opt.param_groups:
                    group["lr"] = lr * 0.5 * (1.0 + np.cos(np.pi * done / max(total, 1)))
            done += 1
            idx = torch.from_numpy(perm[s:s + batch_size])
            nll = -policy.log_prob(o[idx], a[idx]).mean()
            opt.zero_grad()
            nll.backward()
            opt.step()
            losses.append(float(nll.detach()))
        history.append(float(np.mean(losses)) if losses else float("nan"))
        if log is not None:
            log({"phase": "bc", "epoch": ep + 1, "nll": history[-1]})
        if progress is not None:
            progress((ep + 1) / max(epochs, 1))
    return history


def clone(raw_obs: np.ndarray, speeds: np.ndarray, *, n_lanes: int, v_max: float,
          params: Any, ctx: Any, log: bool = True, epoch_scale: float = 1.0) -> BetaPolicy:
    """A fresh Beta policy fitted by :func:`fit_bc` on an encoding of raw observations: the
    fit of BC and of each BC-DAgger round.

    Args:
        raw_obs: ``[N, n_lanes + N_FEATURES]`` observations.
        speeds: ``[N]`` next-step speeds to imitate.
        n_lanes: Width of the lane one-hot.
        v_max: Top speed (m/s).
        params: The plugin's parameters: ``features``, ``action``, ``hidden``, ``epochs``,
            ``batch_size``, ``lr``.
        ctx: The run's FitContext (seed, dynamics, log, progress).
        log: Log and report progress per epoch (False for DAgger's refits).
        epoch_scale: Run ``max(1, round(params.epochs * epoch_scale))`` epochs.
    """
    obs = encode(raw_obs, n_lanes, params.features)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(ctx.seed)
        net = new_speed_policy(obs.shape[1], v_max, action=params.action,
                               dynamics=ctx.task.dynamics, step_length=ctx.task.step_length,
                               hidden=tuple(params.hidden))
    epochs = max(1, round(params.epochs * epoch_scale))
    fit_bc(net, obs, policy_actions(net, obs, speeds), epochs=epochs,
           batch_size=params.batch_size, lr=params.lr, rng=np.random.default_rng(ctx.seed),
           log=ctx.log if log else None, progress=ctx.progress if log else None)
    net.encoding = encoding_for(params.features, n_lanes)
    return net


def policy_record(policy: BetaPolicy, **extra: Any) -> dict[str, Any]:
    """What a plugin saves of a fitted Beta policy (``model.pt``): its weights, action
    window and input encoding, enough to rebuild how it acts; ``extra`` adds entries."""
    window = policy.speed_window
    return {"policy": policy.state_dict(),
            "speed_window": None if window is None else window.to_dict(),
            "encoding": policy.encoding, **extra}


def new_speed_policy(obs_dim: int, v_max: float, *, action: str, dynamics: Any,
                     step_length: float, hidden: tuple[int, ...] = (32, 32)) -> BetaPolicy:
    """A fresh Beta policy for the action parameterisation ``action`` (``benchmark.learners.action``).

    Args:
        obs_dim: Raw observation width.
        v_max: Top speed (m/s) of the flow.
        action: ``"window"`` or ``"speed"``.
        dynamics: The training dynamics (``accel``, ``decel``), which set the window.
        step_length: Simulation step (s).
        hidden: Actor hidden widths.
    """
    low, high, window = action_space(action, obs_dim, dynamics, step_length, v_max)
    pol = BetaPolicy(obs_dim, low, high, hidden)
    pol.speed_window = window
    return pol


def policy_actions(policy: BetaPolicy, obs: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """The policy-unit actions that drive next-step ``speeds`` from ``obs`` (the expert's
    demonstrated speeds, for fitting and for the discriminator)."""
    window = policy.speed_window
    if window is None:
        return np.asarray(speeds, dtype=np.float32)
    return window.from_speed(obs, speeds)


def policy_env(policy: BetaPolicy, env: Any) -> Any:
    """``env`` as the policy acts on it: wrapped to take window actions if the policy has a
    window, else unchanged."""
    window = policy.speed_window
    return env if window is None else WindowActionEnv(env, window)


class ExpertTransitions:
    """The demonstrations as (s, a, s', exit) transitions, sampled in minibatches.

    Rows truncated by the horizon are left out: their next state is unknown. ``policy``, if
    given, sets the units: the observations are encoded as it reads them
    (``BetaPolicy.encoding``, ``benchmark.learners.features``) and the demonstrated speeds
    are converted into its action units (:func:`policy_actions`).
    """

    def __init__(self, demos: Any, policy: BetaPolicy | None = None) -> None:
        tr = demos.transitions()
        keep = ~tr["truncated"]
        encoding = None if policy is None else policy.encoding
        self.obs = np.ascontiguousarray(apply_encoding(tr["obs"][keep], encoding),
                                        dtype=np.float32)
        act = tr["action"][keep]
        if policy is not None:
            act = policy_actions(policy, self.obs, act)
        self.act = np.ascontiguousarray(act, dtype=np.float32)
        self.next_obs = np.ascontiguousarray(apply_encoding(tr["next_obs"][keep], encoding),
                                             dtype=np.float32)
        self.terminal = np.ascontiguousarray(tr["terminal"][keep], dtype=bool)

    def __len__(self) -> int:
        return len(self.act)

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``n`` transitions drawn uniformly with replacement."""
        idx = rng.integers(0, len(self), size=n)
        return {"obs": self.obs[idx], "act": self.act[idx], "next_obs": self.next_obs[idx],
                "terminal": self.terminal[idx]}
