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

from methods._nets import BetaPolicy, adam


class BetaSpeedPolicy:
    """A :class:`~benchmark.plugins.SpeedPolicy` over a trained :class:`BetaPolicy`: one
    batched forward per step for every vehicle."""

    def __init__(self, policy: BetaPolicy, *, mode: str = "mode", seed: int = 0) -> None:
        if mode not in ("mode", "mean", "sample"):
            raise ValueError(f"evaluation mode must be 'mode', 'mean' or 'sample', got {mode!r}")
        self.policy = policy
        self.mode = mode
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """Speeds for ``obs`` ``[N, D]``, inside ``[low, high]`` by construction of the Beta."""
        if len(obs) == 0:
            return np.zeros(0)
        p = self.policy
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
        return np.clip(np.asarray(a, dtype=np.float64), p.low, p.high)


def fit_bc(policy: BetaPolicy, obs: np.ndarray, actions: np.ndarray, *, epochs: int,
           batch_size: int, lr: float, rng: np.random.Generator,
           log: Any = None, progress: Any = None, weight_decay: float = 0.0) -> list[float]:
    """Maximum-likelihood fit of the Beta actor to (observation, action) pairs.

    The policy's observation normaliser is set from the demonstrations first (and frozen), so
    the same normalisation is used when the policy drives.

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
    for ep in range(epochs):
        perm = rng.permutation(n)
        losses = []
        for s in range(0, n, batch_size):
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


class ExpertTransitions:
    """The demonstrations as (s, a, s', exit) transitions, sampled in minibatches.

    Rows truncated by the horizon are left out: their next state is unknown.
    """

    def __init__(self, demos: Any) -> None:
        tr = demos.transitions()
        keep = ~tr["truncated"]
        self.obs = np.ascontiguousarray(tr["obs"][keep], dtype=np.float32)
        self.act = np.ascontiguousarray(tr["action"][keep], dtype=np.float32)
        self.next_obs = np.ascontiguousarray(tr["next_obs"][keep], dtype=np.float32)
        self.terminal = np.ascontiguousarray(tr["terminal"][keep], dtype=bool)

    def __len__(self) -> int:
        return len(self.act)

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``n`` transitions drawn uniformly with replacement."""
        idx = rng.integers(0, len(self), size=n)
        return {"obs": self.obs[idx], "act": self.act[idx], "next_obs": self.next_obs[idx],
                "terminal": self.terminal[idx]}
