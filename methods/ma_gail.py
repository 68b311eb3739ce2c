"""MA-GAIL: multi-agent GAIL for traffic simulation (Zheng et al. 2020), parameter-shared.

The PS-TRPO generator drives every vehicle; a state-action discriminator D(s, a) separates
expert from generated transitions, and the generator maximises the surrogate reward
log D - log(1 - D). Shares everything but the discriminator with PS-AIRL
(``methods/_adversarial.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmark.plugins import FitContext, Method
from methods._adversarial import fit_adversarial, save_adversarial
from methods._learned import BetaSpeedPolicy

ZHENG_2020 = """@inproceedings{zheng2020learning,
  title     = {Learning to Simulate Vehicle Trajectories from Demonstrations},
  author    = {Zheng, Guanjie and Liu, Hanyang and Xu, Kai and Li, Zhenhui},
  booktitle = {IEEE 36th International Conference on Data Engineering (ICDE)},
  pages     = {1822--1825},
  year      = {2020}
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
    max_kl: float = 0.01
    """TRPO trust-region size."""
    bc_epochs: int = 5
    """Behavioural-cloning warm start of the generator (our choice: the paper is silent; 0
    switches it off)."""
    train_steps: int = 0
    """Simulation steps of adversarial training; 0 spends the profile's whole sim_steps budget."""
    exit_value: str = "bootstrap"
    """Value after a vehicle leaves the network, for the generator's advantages: "bootstrap"
    (V of its last state, as if it kept driving) or "zero" (a true terminal). Bootstrap is the
    default because the surrogate reward is learned: with "zero" a discriminator that wins
    makes the per-step reward negative, so leaving the network early pays (the termination
    bias of Kostrikov et al. 2019; see methods/_ps_trpo.py). Measured on hz3 at the paper
    profile, PS-AIRL seed 0: "zero" 198 m RMSE, 616 red-light violations, mean travel time
    60 s (expert 118 s); "bootstrap" 190 m, 595, 64 s. So this bias is not what makes the
    generator race; see NOTES.md for the cause found."""
    action: str = "speed"
    """Action parameterisation (methods/_action.py): "speed" (the next-step speed itself, the
    paper's wording, clipped by the environment; default), "window" (a point of the speeds
    the dynamics allow from the current one; measured no better) or "accel" (an
    acceleration; a stopped vehicle can hold exactly 0)."""
    eval_mode: str = "mode"
    """How the policy acts in evaluation: "mode" (most likely action), "mean" or "sample"."""
    ent_coef: float = 0.0
    """Entropy bonus in the generator's TRPO surrogate (0: the paper's plain TRPO)."""
    max_concentration: float = 0.0
    """Cap on the generator Beta's alpha + beta (methods/_nets.py, BetaActor); 0: no cap."""
    disc_grad_penalty: float = 0.0
    """Weight of an R1 gradient penalty on the discriminator's expert inputs (0: the paper's
    plain discriminator). Measured on hz3 (NOTES.md): 1.0 with action="accel" and
    bc_epochs=20 keeps MA-GAIL from racing (69-90 m, 2-9 red-light violations over 3 seeds
    at 30,000 steps, against 146 m / 29). Trains the discriminator in torch (~2x slower)."""


class MAGAIL(Method):
    name = "MA-GAIL"
    description = ("Parameter-sharing GAIL: PS-TRPO generator against a state-action "
                   "discriminator D(s, a).")
    cite = ZHENG_2020
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")
    notes = ("Surrogate reward log D - log(1 - D); a vehicle's exit is bootstrapped "
             "(exit_value) so that exit timing does not pay; BC warm start of the generator.")

    Params = AdversarialParams
    smoke = {"bc_epochs": 1, "update_period": 10, "disc_epochs": 1, "generator_epochs": 1}

    def fit(self, ctx: FitContext) -> None:
        self.trainer = fit_adversarial(self, ctx, "gail")
        self._seed = ctx.seed

    def learned_reward(self, obs: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        """The surrogate reward logit D(s, a) (default a: the policy's mean action)."""
        return self.trainer.state_reward(obs, act)

    def save(self, folder: Path) -> None:
        save_adversarial(self.trainer, folder)

    def policy(self) -> BetaSpeedPolicy:
        return BetaSpeedPolicy(self.trainer.algo.policy, mode=self.params.eval_mode,
                               seed=self._seed)
