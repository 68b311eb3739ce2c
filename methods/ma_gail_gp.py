"""MA-GAIL-GP: MA-GAIL with the settings that stop its racing in 300 s HZ-3 fits (not the paper's).

The method is MA-GAIL's (``methods/ma_gail.py``); only three defaults differ, each an
option of the shared adversarial core, chosen from the ablations in NOTES.md:

* ``action="accel"``: the policy picks an acceleration, so a stopped vehicle can hold
  exactly 0 (a Beta over speeds never samples exactly 0: sampled vehicles creep through
  red lights);
* ``disc_grad_penalty=1.0``: an R1 gradient penalty keeps the discriminator from
  separating the expert's two modes (cruising, stopped) faster than the generator learns
  the second one; without it the generator collapses onto cruising at v_max;
* ``bc_epochs=20``: a warm start that already stops at red lights (5 epochs races).

Measured (hz3, 30,000-step fits evaluated over 300 s, seeds 0-2): 90 / 88 / 69 m position
RMSE and 8 / 2 / 9 red-light violations, against MA-GAIL's 146 m / 29; more collisions
(19-41). At the paper profile (500k steps, 3600 s) it does not hold: 181 / 154 m, 566 / 267
violations, 99 / 498 collisions on seeds 0 / 1 (MA-GAIL: 197 / 194 m). Unlisted, so default
sweeps and the paper tables keep the paper's MA-GAIL; run it by name::

    python -m benchmark run --profile ci --tasks hz3/trajectory-v0 --methods MA-GAIL-GP
"""

from __future__ import annotations

from dataclasses import dataclass

from methods.ma_gail import MAGAIL, ZHENG_2020, AdversarialParams


@dataclass
class MAGAILGPParams(AdversarialParams):
    """MA-GAIL's parameters with the three defaults above changed."""

    action: str = "accel"
    """An acceleration per step (MA-GAIL: "speed")."""
    disc_grad_penalty: float = 1.0
    """R1 gradient penalty of the discriminator (MA-GAIL: 0)."""
    bc_epochs: int = 20
    """Behavioural-cloning warm start (MA-GAIL: 5)."""


class MAGAILGP(MAGAIL):
    name = "MA-GAIL-GP"
    description = ("MA-GAIL with acceleration actions, an R1 gradient penalty on the "
                   "discriminator and a 20-epoch BC warm start (our variant, not the paper's).")
    cite = ZHENG_2020
    notes = ("Variant of MA-GAIL (methods/ma_gail_gp.py): action=accel, disc_grad_penalty=1, "
             "bc_epochs=20; keeps the generator from collapsing onto cruising at v_max.")
    listed = False

    Params = MAGAILGPParams
