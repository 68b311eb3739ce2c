"""MA-GAIL-GP: MA-GAIL with the settings that stop its racing in 300 s HZ-3 fits (not the paper's).

The method is MA-GAIL's (a GAIL discriminator on the shared adversarial core,
:class:`benchmark.learners.adversarial.AdversarialMethod`); only three defaults differ, each
an option of that core, chosen from the ablations in NOTES.md ("MA-GAIL-GP"):

* ``action="accel"``: the policy picks an acceleration, so a stopped vehicle can hold
  exactly 0 (a Beta over speeds never samples exactly 0: sampled vehicles creep through
  red lights);
* ``disc_grad_penalty=1.0``: an R1 gradient penalty keeps the discriminator from
  separating the expert's two modes (cruising, stopped) faster than the generator learns
  the second one; without it the generator collapses onto cruising at v_max;
* ``bc_epochs=20``: a warm start that already stops at red lights (5 epochs races).

Unlisted, so default sweeps and the paper tables keep the paper's MA-GAIL; run it by name::

    python -m benchmark run --profile ci --tasks hz3/trajectory-v0 --methods MA-GAIL-GP
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmark.learners.adversarial import ZHENG_2020, AdversarialMethod, AdversarialParams


@dataclass
class MAGAILGPParams(AdversarialParams):
    """MA-GAIL's parameters with the three defaults above changed."""

    action: str = "accel"
    """An acceleration per step (MA-GAIL: "speed")."""
    disc_grad_penalty: float = 1.0
    """R1 gradient penalty of the discriminator (MA-GAIL: 0)."""
    bc_epochs: int = 20
    """Behavioural-cloning warm start (MA-GAIL: 5)."""


class MAGAILGP(AdversarialMethod):
    name = "MA-GAIL-GP"
    description = ("MA-GAIL with acceleration actions, an R1 gradient penalty on the "
                   "discriminator and a 20-epoch BC warm start (our variant, not the paper's).")
    cite = ZHENG_2020
    notes = ("Variant of MA-GAIL (methods/ma_gail_gp.py): action=accel, disc_grad_penalty=1, "
             "bc_epochs=20; keeps the generator from collapsing onto cruising at v_max.")
    listed = False
    discriminator = "gail"
    Params = MAGAILGPParams

    def learned_reward(self, obs: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        """The surrogate reward logit D(s, a) (default a: the policy's mean action)."""
        return self.trainer.state_reward(obs, act)
