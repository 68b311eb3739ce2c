"""BC: behavioural cloning (Michie et al. 1990) of the shared Beta policy.

The same Beta actor as the adversarial methods (two hidden layers of 32, ReLU: the paper's
size) fitted by maximum likelihood to the demonstrations' (observation, next-step speed)
pairs, with no simulation during training. It acts by the Beta mode (see
benchmark/learners/learned.py).

The network and the Beta likelihood are the paper's; three choices the paper leaves open
are set by measurement (issue #20; NOTES.md has the tables, ``scripts/probe_bc_fit.py`` and
``scripts/ablate_learner.py`` reproduce them): the input is the ``kinematic`` encoding of the
observation without the lane one-hot (benchmark/learners/features.py), the Beta is over an
acceleration (``action="accel"``, benchmark/learners/action.py), and the fit runs 100 epochs.
With the one-hot, speed actions and 20 epochs (the previous default) BC's one-step error
was 10-17x that of IDM on the observation and its closed-loop position RMSE 35-126 m at
``ci``; with these, 2-3x and 2.6-10 m, on a par with IDM-obs on hz3 and gd. Only rows with
a real next speed are fitted (``bc_rows``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from benchmark.api import FitContext, Method
from benchmark.learners.features import check_features
from benchmark.learners.learned import BetaSpeedPolicy, bc_rows, clone, policy_record
from benchmark.learners.nets import BetaPolicy

MICHIE_1990 = """@inproceedings{michie1990cognitive,
  title     = {Cognitive models from subcognitive skills},
  author    = {Michie, Donald and Bain, Michael and Hayes-Michie, Jean},
  booktitle = {Knowledge-Based Systems in Industrial Control},
  pages     = {71--99},
  year      = {1990}
}"""


class BC(Method):
    name = "BC"
    color = "#2ca02c"
    description = "Behavioural cloning: the Beta policy fitted by maximum likelihood to the demonstrations."
    cite = MICHIE_1990
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")
    notes = "No simulation during training (uses none of the sim_steps budget)."

    @dataclass
    class Params:
        epochs: int = 100
        """Passes over the demonstrations (the paper gives none; 20 underfits: NOTES.md)."""
        batch_size: int = 64
        """Minibatch size (paper: 64)."""
        lr: float = 1e-3
        """Adam learning rate (paper: 0.001)."""
        hidden: tuple[int, ...] = (32, 32)
        """Hidden widths of the actor (paper: FC(32), FC(32))."""
        action: str = "accel"
        """Action parameterisation (benchmark/learners/action.py): "accel" (default: an
        acceleration, so the Beta is over the feasible change of speed), "speed" (the
        next-step speed over [0, v_max]) or "window"."""
        eval_mode: str = "mode"
        """How the policy acts in evaluation: "mode" (most likely action), "mean" or "sample"."""
        features: str = "kinematic"
        """Policy input (benchmark/learners/features.py): "kinematic" (default: the physical
        features and six kinematic quantities, closing speed, inverse gaps, stopping
        decelerations, all computed from the observation), "physical" (without the lane
        one-hot) or "all" (the observation as the environment gives it, one-hot included).
        NOTES.md measures each (issue #20)."""

    smoke = {"epochs": 2}

    def fit(self, ctx: FitContext) -> None:
        check_features(self.params.features)
        self._lanes = len(ctx.demos.meta["lane_ids"])
        obs, speeds = bc_rows(ctx.demos)
        self.net = clone(obs, speeds, n_lanes=self._lanes,
                         v_max=float(ctx.demos.meta.get("v_max", 11.11)), params=self.params,
                         ctx=ctx)
        self._seed = ctx.seed

    def save(self, folder: Path) -> None:
        torch.save(policy_record(self.net), Path(folder) / "model.pt")

    def policy(self) -> BetaSpeedPolicy:
        return BetaSpeedPolicy(self.net, mode=self.params.eval_mode, seed=self._seed)

    def warm_start(self) -> BetaPolicy:
        """The fitted actor (with its input encoding): retraining starts from it."""
        return self.net
