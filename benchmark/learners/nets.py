"""Networks of the PS-AIRL generator: a Beta actor, a critic and an observation normaliser.

The PS-AIRL appendix ("Network Architectures", Table "Summary of network structures") gives the
generator as an actor-critic pair, each an MLP with two hidden layers of 32 ReLU units; the actor
outputs the two parameters of a Beta distribution "as it can restrict the range of the output
action" (the action is the vehicle's next speed, a bounded scalar).

Conventions used throughout:

* The Beta lives on the unit interval; ``x in (0, 1)`` is mapped affinely to the action
  ``a = low + (high - low) * x``. Log-probabilities of actions are returned *in action units*,
  i.e. they include the Jacobian ``-log(high - low)`` so they are true densities of ``a``
  (AIRL's discriminator uses ``log pi(a|s)`` and must see the density of the action the
  environment received, not of the latent ``x``).
* Evaluation acts with the Beta **mean** by default (``deterministic=True``): a simulator should
  reproduce the expected driving behaviour, not the exploration noise. Sampling is available with
  ``deterministic=False`` (e.g. to measure the stochastic policy's behaviour).
* Raw traffic features have very different scales (metres, m/s, one-hot lane ids), so every
  network input goes through :class:`RunningNorm`, whose statistics are updated only by the
  training collector and are therefore frozen whenever the policy is merely evaluated.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.distributions import Beta

#: Unit-interval samples are kept this far from 0 and 1: a float32 Beta sample can round to exactly
#: 0 or 1, where ``(alpha - 1) * log(x)`` evaluates to ``0 * -inf = nan`` when alpha == 1.
UNIT_EPS: float = 1e-6


# ---------------------------------------------------------------------------------------------
# Helpers: affine map between the unit interval and the action range
# ---------------------------------------------------------------------------------------------
def unit_to_action(x: torch.Tensor, low: float, high: float) -> torch.Tensor:
    """Map ``x in [0, 1]`` to the action range ``[low, high]``.

    Args:
        x: Unit-interval values, any shape.
        low: Lower action bound.
        high: Upper action bound (``> low``).

    Returns:
        ``low + (high - low) * x``, same shape as ``x``.
    """
    return low + (high - low) * x


def action_to_unit(a: torch.Tensor, low: float, high: float, eps: float = UNIT_EPS) -> torch.Tensor:
    """Map an action in ``[low, high]`` back to the open unit interval.

    The result is clamped to ``[eps, 1 - eps]`` so that log-probabilities stay finite for actions
    at (or numerically beyond) the bounds, e.g. expert speeds exactly at the limit.

    Args:
        a: Actions in environment units, any shape.
        low: Lower action bound.
        high: Upper action bound (``> low``).
        eps: Distance kept from 0 and 1.

    Returns:
        ``(a - low) / (high - low)`` clamped to ``[eps, 1 - eps]``.
    """
    return ((a - low) / (high - low)).clamp(eps, 1.0 - eps)


def beta_action_log_prob(dist: Beta, a: torch.Tensor, low: float, high: float) -> torch.Tensor:
    """Log-density of actions ``a`` (environment units) under a unit-interval Beta.

    For ``a = low + (high - low) x`` with ``x ~ Beta``: ``log p(a) = log p(x) - log(high - low)``.

    Args:
        dist: Beta distribution over the unit interval, batch shape ``[N]``.
        a: Actions in environment units, shape ``[N]``.
        low: Lower action bound.
        high: Upper action bound.

    Returns:
        Log-densities, shape ``[N]``.
    """
    return dist.log_prob(action_to_unit(a, low, high)) - float(np.log(high - low))


def beta_action_entropy(dist: Beta, low: float, high: float) -> torch.Tensor:
    """Differential entropy of the action ``a = low + (high - low) x`` (nats), shape ``[N]``."""
    return dist.entropy() + float(np.log(high - low))


def adam(params: Any, lr: float, weight_decay: float = 0.0) -> torch.optim.Adam:
    """Adam with torch's fused CPU kernel: one call per step, not a Python loop over tensors.

    The minibatch loops of the paper's settings (batch 64, 5 discriminator and 10 critic
    epochs per update) take thousands of tiny steps, where the optimiser's per-tensor overhead
    dominates: fused is ~1.5x faster per step than the default (measured on this project's
    CPU with the 32x32 networks). Same algorithm; floating-point results differ from the
    unfused one in the last bits only.
    """
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=True)


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, out_gain: float) -> nn.Sequential:
    """ReLU MLP with orthogonal initialisation.

    Orthogonal init with gain sqrt(2) on hidden layers keeps activations' scale through ReLUs; the
    small ``out_gain`` on the output layer makes the initial outputs nearly input-independent
    (a near-uniform initial policy, a near-zero initial value), which is the usual recipe for
    policy-gradient methods (Andrychowicz et al. 2021, "What matters in on-policy RL").

    Args:
        in_dim: Input width.
        hidden: Hidden layer widths.
        out_dim: Output width.
        out_gain: Orthogonal gain of the output layer.

    Returns:
        The network.
    """
    layers: list[nn.Module] = []
    width = in_dim
    for h in hidden:
        lin = nn.Linear(width, h)
        nn.init.orthogonal_(lin.weight, gain=float(np.sqrt(2.0)))
        nn.init.zeros_(lin.bias)
        layers += [lin, nn.ReLU()]
        width = h
    out = nn.Linear(width, out_dim)
    nn.init.orthogonal_(out.weight, gain=out_gain)
    nn.init.zeros_(out.bias)
    layers.append(out)
    return nn.Sequential(*layers)


# ---------------------------------------------------------------------------------------------
# Observation normaliser
# ---------------------------------------------------------------------------------------------
class RunningNorm(nn.Module):
    """Running mean/variance observation normaliser (parallel Welford / Chan et al. update).

    Statistics are float64 buffers (part of ``state_dict``). :meth:`forward` never changes them;
    only an explicit :meth:`update` does, which the training collector calls. Hence evaluation
    (``act``, ``log_prob``, discriminator queries) always sees frozen statistics. Fully
    deterministic: no randomness, no thread-dependent reductions beyond numpy's.

    Args:
        dim: Observation width.
        clip: Normalised values are clipped to ``[-clip, clip]`` so a rare extreme feature cannot
            saturate the ReLU nets.
        eps: Variance floor inside the square root (avoids division by zero for a constant
            feature such as an unused one-hot lane, which then normalises to exactly 0). Kept tiny
            so a legitimately small-scale feature (e.g. std 1e-3) is still scaled to unit variance.

    Before the first update the normaliser is the identity (mean 0, var 1); the first batch then
    replaces these placeholders exactly rather than being blended with a pseudo-count prior, which
    would bias the variance of small-scale features.
    """

    mean: torch.Tensor
    var: torch.Tensor
    count: torch.Tensor

    def __init__(self, dim: int, clip: float = 10.0, eps: float = 1e-8) -> None:
        super().__init__()
        self.clip = clip
        self.eps = eps
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(0.0, dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: np.ndarray | torch.Tensor) -> None:
        """Fold a batch ``[N, dim]`` into the running statistics (no-op for ``N == 0``)."""
        xb = (x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)).astype(np.float64)
        xb = xb.reshape(-1, self.mean.numel())
        n = xb.shape[0]
        if n == 0:
            return
        # numpy views share the buffers' memory: cheap in-place updates, called once per env step.
        mean, var, count = self.mean.numpy(), self.var.numpy(), float(self.count)
        b_mean, b_var = xb.mean(0), xb.var(0)
        if count == 0.0:
            mean[:], var[:] = b_mean, b_var
            self.count.fill_(float(n))
            return
        delta = b_mean - mean
        tot = count + n
        # Chan et al. parallel combination of (mean, M2) pairs.
        m2 = var * count + b_var * n + delta**2 * count * n / tot
        mean += delta * n / tot
        var[:] = m2 / tot
        self.count.fill_(tot)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalise ``x`` (float32 out); statistics are not modified."""
        std = torch.sqrt(self.var + self.eps)
        z = (x.to(torch.float64) - self.mean) / std
        return z.clamp(-self.clip, self.clip).to(torch.float32)


# ---------------------------------------------------------------------------------------------
# Actor and critic
# ---------------------------------------------------------------------------------------------
class BetaActor(nn.Module):
    """MLP actor producing a Beta distribution over the unit interval.

    ``alpha = softplus(z_a) + 1`` and ``beta = softplus(z_b) + 1``. Keeping both parameters
    ``>= 1`` makes the Beta unimodal (concave log-density) with a finite density at both ends:
    with ``alpha < 1`` or ``beta < 1`` the density is U-shaped / infinite at a bound, so the policy
    can collapse onto the speed limits and log-probabilities of boundary actions blow up (Chou et
    al. 2017, "Improving Stochastic Policy Gradients in Continuous Control ... Beta Distribution").
    With a near-zero initial output, ``alpha = beta = 1 + log 2 ~ 1.69``: a broad bump centred on
    the middle of the action range, a good exploratory start.

    **Concentration cap** (``max_concentration``, off by default). A Beta fitted to a
    deterministic expert, or driven by a policy gradient, can grow ``alpha + beta`` without
    bound; then actions a few widths from the mode have log-densities of -30 to -60 and are
    never sampled, so the policy cannot discover them (measured on the adversarial learners,
    NOTES.md). With a cap ``K``, ``(alpha - 1, beta - 1)`` are scaled down together whenever
    ``alpha + beta > K``: the mean stays nearly where it was and the spread never falls below
    that of a ``Beta`` of concentration ``K``.

    Args:
        obs_dim: Input width (already normalised observations).
        hidden: Hidden widths; the paper uses two layers of 32.
        max_concentration: Upper bound on ``alpha + beta`` (> 2), or None for none.
    """

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (32, 32),
                 max_concentration: float | None = None) -> None:
        super().__init__()
        if max_concentration is not None and not max_concentration > 2.0:
            raise ValueError(f"max_concentration must exceed 2 (alpha, beta >= 1), got {max_concentration}")
        self.net = mlp(obs_dim, hidden, 2, out_gain=0.01)
        self.max_concentration = max_concentration

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Return ``(alpha, beta)``, each shape ``[N]`` and ``>= 1`` (sum capped if asked)."""
        z = self.net(obs)
        ab = nn.functional.softplus(z) + 1.0
        if self.max_concentration is not None:
            excess = ab - 1.0
            room = self.max_concentration - 2.0
            scale = torch.clamp(room / excess.sum(dim=1, keepdim=True).clamp_min(1e-12), max=1.0)
            ab = 1.0 + excess * scale
        return ab[:, 0], ab[:, 1]

    def dist(self, obs: torch.Tensor) -> Beta:
        """Beta distribution over ``(0, 1)`` for a batch of normalised observations ``[N, obs_dim]``."""
        alpha, beta = self(obs)
        # No argument validation: parameters are >= 1 by construction and callers clamp samples
        # into (0, 1) (see action_to_unit); validation costs more than the forward pass itself.
        return Beta(alpha, beta, validate_args=False)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, deterministic: bool = True) -> torch.Tensor:
        """Unit-interval action ``[N]``: the Beta mean if ``deterministic`` else a sample.

        Sampling here draws from torch's global RNG; the training collector instead samples with
        its own numpy Generator (see ``benchmark.learners.ps_trpo.collect``) so training is reproducible
        independently of other torch consumers.
        """
        d = self.dist(obs)
        x = d.mean if deterministic else d.sample()
        return x.clamp(UNIT_EPS, 1.0 - UNIT_EPS)


class Critic(nn.Module):
    """MLP state-value function ``V(s)`` (two hidden layers of 32 ReLU units by default).

    Args:
        obs_dim: Input width (already normalised observations).
        hidden: Hidden widths.
    """

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (32, 32)) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hidden, 1, out_gain=1.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Values, shape ``[N]``."""
        return self.net(obs).squeeze(-1)


class BetaPolicy(nn.Module):
    """The shared policy: observation normaliser + Beta actor + affine map to the action range.

    This is what every vehicle runs (parameter sharing): a batch of ``N`` agents' raw observations
    goes through one forward pass.

    Args:
        obs_dim: Raw observation width.
        action_low: Lower bound of the scalar action.
        action_high: Upper bound of the scalar action.
        hidden: Actor hidden widths.
        max_concentration: Cap on the Beta's ``alpha + beta`` (:class:`BetaActor`), None for none.
    """

    def __init__(
        self, obs_dim: int, action_low: float, action_high: float, hidden: Sequence[int] = (32, 32),
        max_concentration: float | None = None,
    ) -> None:
        super().__init__()
        if not action_high > action_low:
            raise ValueError(f"action_high ({action_high}) must exceed action_low ({action_low})")
        self.obs_dim = obs_dim
        self.low = float(action_low)
        self.high = float(action_high)
        self.norm = RunningNorm(obs_dim)
        self.actor = BetaActor(obs_dim, hidden, max_concentration)
        #: How an action becomes a speed when the policy drives (``benchmark.learners.action``): None
        #: means the action is the speed itself. Set by whoever builds the policy; not part
        #: of the state dict (it is configuration, stored beside the weights).
        self.speed_window: Any = None
        #: The input encoding the policy reads (``benchmark.learners.features``), as
        #: ``(n_lanes, name)``; None: the observation itself. Configuration, like
        #: ``speed_window``: whoever drives the policy on raw observations encodes them first
        #: (``BetaSpeedPolicy``, ``EncodedEnv``).
        self.encoding: tuple[int, str] | None = None

    def dist(self, obs: torch.Tensor) -> Beta:
        """Unit-interval Beta for raw observations ``[N, obs_dim]``."""
        return self.actor.dist(self.norm(obs))

    def log_prob(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Log-density (action units, Jacobian included) of ``actions [N]`` given raw ``obs``."""
        return beta_action_log_prob(self.dist(obs), actions, self.low, self.high)

    @torch.no_grad()
    def act(
        self,
        obs: np.ndarray,
        deterministic: bool = True,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Actions in environment units for raw observations ``[N, obs_dim]`` (``N`` may be 0).

        Args:
            obs: Raw observations.
            deterministic: Use the Beta mean (the default for evaluation) instead of sampling.
            rng: Generator for sampling; if None, torch's global RNG is used.

        Returns:
            float32 actions, shape ``[N]``, inside ``[low, high]``.
        """
        obs_arr = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        if obs_arr.shape[0] == 0:
            return np.zeros(0, dtype=np.float32)
        if not obs_arr.flags.writeable:  # demonstrations are read-only; torch wants to own it
            obs_arr = obs_arr.copy()
        d = self.dist(torch.from_numpy(obs_arr))
        if deterministic:
            x = d.mean.clamp(UNIT_EPS, 1.0 - UNIT_EPS).numpy()
        elif rng is not None:
            x = np.clip(rng.beta(d.concentration1.numpy(), d.concentration0.numpy()), UNIT_EPS, 1.0 - UNIT_EPS)
        else:
            x = d.sample().clamp(UNIT_EPS, 1.0 - UNIT_EPS).numpy()
        return (self.low + (self.high - self.low) * x).astype(np.float32)
