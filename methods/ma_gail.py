"""MA-GAIL: multi-agent GAIL for traffic simulation (Zheng et al. 2020), parameter-shared.

The PS-TRPO generator drives every vehicle; a state-action discriminator D(s, a) separates
expert from generated transitions, and the generator maximises the surrogate reward
log D - log(1 - D). Everything but the discriminator is shared with PS-AIRL
(:class:`benchmark.learners.adversarial.AdversarialMethod`).
"""

from __future__ import annotations

import numpy as np

from benchmark.learners.adversarial import ZHENG_2020, AdversarialMethod


class MAGAIL(AdversarialMethod):
    name = "MA-GAIL"
    color = "#ff7f0e"
    description = ("Parameter-sharing GAIL: PS-TRPO generator against a state-action "
                   "discriminator D(s, a).")
    cite = ZHENG_2020
    notes = ("Surrogate reward log D - log(1 - D); a vehicle's exit is bootstrapped "
             "(exit_value) so that exit timing does not pay; BC warm start of the generator.")
    discriminator = "gail"

    def learned_reward(self, obs: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        """The surrogate reward logit D(s, a) (default a: the policy's mean action)."""
        return self.trainer.state_reward(obs, act)
