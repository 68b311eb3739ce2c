"""Experts that are SUMO car-following models driving without external control.

An expert is a vehicle type (or one per vehicle, for a heterogeneous population) written into
a variant of the task's route file (:func:`benchmark.vtypes.write_vtype_variant`); SUMO's own
model then drives every vehicle, and the run is recorded as the demonstrations.

* ``idm`` -- the default for the trajectory protocol: a homogeneous, deterministic IDM driver
  (as CityFlow's own model was in the paper), so calibrating Krauss is a model-mismatch
  baseline and a learned policy can in principle match the expert exactly. Its accelerations
  stay inside the tasks' dynamics (2 / 4 m/s^2) because ``accel`` = 2 and ``emergencyDecel`` = 4.
* ``idm-hetero`` -- a harder expert: per-vehicle IDM parameters drawn once, from a fixed seed,
  around published human-driver calibrations (Treiber, Hennecke & Helbing 2000; Kesting &
  Treiber 2008, NGSIM-calibrated IDM: a ~ 1.0-1.5 m/s^2, b ~ 1.5-2.5 m/s^2, T ~ 1.0-1.6 s,
  s0 ~ 1.5-2.5 m), clipped to the task dynamics.
* ``krauss-sanity`` -- Krauss with fixed non-default parameters, for the calibration sanity
  task: a calibrated Krauss should recover them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmark import scenario as _scenario
from benchmark.api import SumoModel
from benchmark.demos import Demonstrations, record
from benchmark.env.make import make_sim
from benchmark.experts.base import Expert
from benchmark.oracles import IdmObsPolicy, IdmParams
from benchmark.scenario import Scenario
from benchmark.tasks import Task
from benchmark.vtypes import write_vtype_variant


@dataclass(frozen=True)
class SumoModelExpert(Expert):
    """A SUMO car-following model as the expert.

    Attributes:
        name: Identifier used in tasks.yaml.
        kind: ``imitation``.
        model: SUMO ``carFollowModel`` ("IDM", "Krauss").
        params: vType attributes set on every vehicle.
        hetero: Per-vehicle parameter distributions ``{attr: (mean, std, low, high)}``
            (normal, clipped), drawn once from ``population_seed``.
        population_seed: Seed of the heterogeneous draw (part of the expert's definition,
            so every task and run sees the same population).
        description: One line for listings and reports.
    """

    kind: str = "imitation"
    model: str = ""
    params: dict[str, float] = field(default_factory=dict)
    hetero: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    population_seed: int = 0
    description: str = ""

    @property
    def is_sumo_model(self) -> bool:
        """True: SUMO's own model drives."""
        return True

    def definition(self) -> dict[str, Any]:
        """Model, parameters and population (the cache key of its routes and demonstrations)."""
        return {"name": self.name, "model": self.model, "params": self.params,
                "hetero": self.hetero, "seed": self.population_seed}

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for manifests."""
        return {"name": self.name, "model": self.model, "params": dict(self.params),
                "hetero": {k: list(v) for k, v in self.hetero.items()},
                "population_seed": self.population_seed, "description": self.description}

    def route_file(self, task: Task, scenario: Scenario) -> Path:
        """The task's vehicles with this model's vType(s)."""
        return expert_route_file(scenario, self)

    @property
    def queryable(self) -> bool:
        """A homogeneous IDM driver: its law is known (:meth:`query_policy`)."""
        return self.model == "IDM" and not self.hetero

    def query_policy(self, task: Task, demos: Demonstrations,
                     expert_policy: Any) -> IdmObsPolicy | None:
        """For a homogeneous IDM expert: its law on the observation (``IDM-obs``, one-step
        MAE 0.01-0.03 m/s against SUMO's own IDM on hz1, hz3 and gd; NOTES.md). Other
        models cannot be queried: a heterogeneous population's parameters are not in the
        observation, and Krauss is stochastic."""
        if not self.queryable:
            return None
        p = self.params
        return IdmObsPolicy(len(demos.meta["lane_ids"]), float(demos.meta.get("v_max", 11.11)),
                            float(task.step_length),
                            IdmParams(accel=p["accel"], decel=p["decel"], tau=p["tau"],
                                      min_gap=p["minGap"], delta=p["delta"],
                                      emergency_decel=float(task.dynamics.decel)))

    def rerun_policy(self, task: Task, scenario: Scenario, expert_policy: Any) -> SumoModel:
        """SUMO's model drives every vehicle with the expert's vTypes."""
        return SumoModel(model="expert", route_file=self.route_file(task, scenario))

    def demonstrations(self, task: Task, horizon: float, seed: int, *, scenario: Scenario,
                       cache: Path | None = None) -> Demonstrations:
        """SUMO's model drives every vehicle, uncontrolled; the run is recorded.

        The cache key covers the scenario build, the expert definition, seed, horizon, step
        length and the recording code (the import closure of this module), so any change
        records anew.
        """
        key = (f"{scenario.key}-{self.spec_hash()}-s{seed}-h{horizon:g}-dt{task.step_length:g}"
               f"-c{self.code_hash()}")
        folder = (cache or _scenario.CACHE_ROOT / "demos") / f"{task.dataset}-{self.name}-{key}"
        if (folder / "manifest.json").is_file():
            return Demonstrations.load(folder)
        sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=task.step_length,
                       accel=task.dynamics.accel, decel=task.dynamics.decel, controlled=False,
                       route_file=self.route_file(task, scenario))
        try:
            demos = record(sim, meta={"expert": self.to_dict(), "dataset": task.dataset,
                                      "task": task.id})
        finally:
            sim.close()
        demos.save(folder, replace=False)
        return Demonstrations.load(folder)


#: The SUMO-model experts (the registry collects ``EXPERTS`` of every module here).
EXPERTS: list[Expert] = [
    SumoModelExpert(
        "idm", model="IDM",
        params={"accel": 2.0, "decel": 2.5, "emergencyDecel": 4.0, "tau": 1.2, "minGap": 2.5,
                "delta": 4.0, "speedFactor": 1.0, "speedDev": 0.0, "sigma": 0.0},
        description="Homogeneous deterministic IDM (a=2, b=2.5, T=1.2 s, s0=2.5 m, delta=4).",
    ),
    SumoModelExpert(
        "idm-hetero", model="IDM",
        params={"emergencyDecel": 4.0, "delta": 4.0, "speedDev": 0.0, "sigma": 0.0},
        hetero={"accel": (1.3, 0.3, 0.6, 2.0), "decel": (2.0, 0.4, 1.2, 3.5),
                "tau": (1.3, 0.25, 0.8, 2.0), "minGap": (2.0, 0.4, 1.0, 3.0),
                "speedFactor": (1.0, 0.06, 0.85, 1.1)},
        population_seed=2008,
        description="Heterogeneous IDM population around NGSIM calibrations (Kesting & Treiber 2008).",
    ),
    SumoModelExpert(
        "krauss-sanity", model="Krauss",
        params={"accel": 1.5, "decel": 3.5, "emergencyDecel": 4.5, "sigma": 0.2, "tau": 1.4,
                "minGap": 2.0, "speedFactor": 0.9, "speedDev": 0.0},
        description="Krauss with known non-default parameters (calibration sanity check).",
    ),
]


def expert_route_file(scenario: Scenario, expert: SumoModelExpert) -> Path:
    """Route file in which SUMO's model drives every vehicle as the expert does."""
    if not isinstance(expert, SumoModelExpert):
        raise ValueError(f"expert {expert.name!r} is not a SUMO model")
    per_vehicle: dict[str, dict[str, float]] | None = None
    if expert.hetero:
        rng = np.random.default_rng(expert.population_seed)
        ids = [el.get("id") for _, el in ET.iterparse(scenario.route_file) if el.tag == "vehicle"]
        per_vehicle = {}
        for vid in ids:
            if vid is None:
                raise ValueError(f"{scenario.route_file}: a <vehicle> has no 'id'")
            per_vehicle[vid] = {
                k: float(np.clip(rng.normal(m, s), lo, hi))
                for k, (m, s, lo, hi) in sorted(expert.hetero.items())
            }
    return write_vtype_variant(scenario, expert.name, expert.model, expert.params, per_vehicle)
