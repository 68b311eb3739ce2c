"""PS-AIRL: parameter-sharing adversarial inverse reinforcement learning (Zheng et al. 2021).

The paper's method. A PS-TRPO generator drives every vehicle; the AIRL discriminator
D = sigmoid(f(s, a, s') - log pi(a|s)) with f = r_theta(s) + gamma h_phi(s') - h_phi(s)
separates expert from generated transitions; the generator maximises log D - log(1 - D).
``r_theta`` is a state-only reward, disentangled from the dynamics: the reward-recovery and
dynamics-transfer protocols use it (``learned_reward``; saved as ``artifacts/reward.pt``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmark.plugins import FitContext, Method
from methods._adversarial import fit_adversarial, save_adversarial
from methods._learned import BetaSpeedPolicy
from methods.ma_gail import AdversarialParams

ZHENG_2021 = """@inproceedings{zheng2021objective,
  title     = {Objective-aware Traffic Simulation via Inverse Reinforcement Learning},
  author    = {Zheng, Guanjie and Liu, Hanyang and Xu, Kai and Li, Zhenhui},
  booktitle = {Proceedings of the Thirtieth International Joint Conference on Artificial Intelligence (IJCAI)},
  pages     = {3771--3777},
  year      = {2021}
}"""


class PSAIRL(Method):
    name = "PS-AIRL"
    description = ("Parameter-sharing AIRL: PS-TRPO generator against an AIRL discriminator "
                   "with a state-only reward r(s) and a shaping term h(s).")
    cite = ZHENG_2021
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")
    notes = ("h(s') = 0 at an exit (absorbing state of value 0); the generator's value is "
             "bootstrapped at exits (exit_value) so exit timing does not pay; BC warm start of "
             "the generator; evaluation by the Beta mode.")

    Params = AdversarialParams
    smoke = {"bc_epochs": 1, "update_period": 10, "disc_epochs": 1, "generator_epochs": 1}

    def fit(self, ctx: FitContext) -> None:
        self.trainer = fit_adversarial(self, ctx, "airl")
        self._seed = ctx.seed

    def learned_reward(self, obs: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        """The learned state-only reward r_theta(s) (actions are ignored)."""
        return self.trainer.state_reward(obs)

    def save(self, folder: Path) -> None:
        save_adversarial(self.trainer, folder)

    def policy(self) -> BetaSpeedPolicy:
        return BetaSpeedPolicy(self.trainer.algo.policy, mode=self.params.eval_mode,
                               seed=self._seed)
