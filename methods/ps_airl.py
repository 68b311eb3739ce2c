"""PS-AIRL: parameter-sharing adversarial inverse reinforcement learning (Zheng et al. 2021).

The paper's method. A PS-TRPO generator drives every vehicle; the AIRL discriminator
D = sigmoid(f(s, a, s') - log pi(a|s)) with f = r_theta(s) + gamma h_phi(s') - h_phi(s)
separates expert from generated transitions; the generator maximises log D - log(1 - D).
``r_theta`` is a state-only reward, disentangled from the dynamics: the reward-recovery and
dynamics-transfer protocols use it (``learned_reward``; saved as ``artifacts/reward.pt``).
"""

from __future__ import annotations

import numpy as np

from benchmark.learners.adversarial import ZHENG_2021, AdversarialMethod


class PSAIRL(AdversarialMethod):
    name = "PS-AIRL"
    color = "#1f77b4"
    description = ("Parameter-sharing AIRL: PS-TRPO generator against an AIRL discriminator "
                   "with a state-only reward r(s) and a shaping term h(s).")
    cite = ZHENG_2021
    notes = ("h(s') = 0 at an exit (absorbing state of value 0); the generator's value is "
             "bootstrapped at exits (exit_value) so exit timing does not pay; BC warm start of "
             "the generator; evaluation by the Beta mode.")
    discriminator = "airl"

    def learned_reward(self, obs: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        """The learned state-only reward r_theta(s) (actions are ignored)."""
        return self.trainer.state_reward(obs)
