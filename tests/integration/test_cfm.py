"""CFM-RS and CFM-TS recover a Krauss expert with known parameters (the sanity task).

The expert of ``tiny/krauss-sanity-v0`` is Krauss with accel 1.5, decel 3.5, sigma 0.2,
tau 1.4, minGap 2.0, speedFactor 0.9 (benchmark/experts/sumo_model.py). Its seed-to-seed noise floor is
what the Expert row scores (the same model under another seed). Budget: 120 trials each.

Tolerances, and why:
* CFM-TS searches the grid (coarse, then fine), so it must land within two fine grid steps of
  the truth in every parameter (minGap and decel matter little on a small, mostly free-flowing
  net, so a step or two off is within the objective's noise), and its evaluation RMSE must be
  within 25 % (+0.2 m) of the noise floor.
* CFM-RS samples the 6-D box uniformly: at 120 trials it cannot pin every parameter, so it
  must beat the uncalibrated model, stay within 4x the noise floor, and find the two
  parameters the trajectories are most sensitive to (speedFactor +-0.1, accel +-0.5 m/s^2).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmark.api import FitContext, SumoModel
from benchmark.env.make import build
from benchmark.evaluate import evaluate_trajectory
from benchmark.experts import demonstrations_for, get_expert, task_route_file
from benchmark.learners.cfm import krauss_space
from benchmark.tasks import load_tasks
from methods.cfm_rs import CFMRS
from methods.cfm_ts import CFMTS

pytestmark = [pytest.mark.sumo, pytest.mark.slow]
HORIZON = 240.0
TRUTH = get_expert("krauss-sanity").params


@pytest.fixture(scope="module")
def setting(tmp_path_factory: pytest.TempPathFactory):
    task = load_tasks().get("tiny/krauss-sanity-v0")
    # The budget pays for the 120 trials the searches below are asked for (the harness fails
    # a run that spends more than its sim_steps: FitContext.check_budget).
    prof = task.profile("ci").model_copy(update={"horizon": HORIZON,
                                                 "sim_steps": 120 * int(HORIZON)})
    sc = build(task.dataset)
    demos = demonstrations_for(task, HORIZON, 11, scenario=sc,
                               cache=tmp_path_factory.mktemp("demos"))
    floor = evaluate_trajectory(task, HORIZON, SumoModel("expert", route_file=task_route_file(task, sc)),
                                99, demos, scenario=sc).metrics["rmse_position"]
    default = evaluate_trajectory(task, HORIZON, SumoModel("Krauss", route_file=sc.route_file),
                                  99, demos, scenario=sc).metrics["rmse_position"]
    return task, prof, sc, demos, floor, default, tmp_path_factory.mktemp("work")


def _fit(cls, setting):
    task, prof, sc, demos, _, _, work = setting
    ctx = FitContext(task=task, profile_name="ci", profile=prof, scenario=sc, demos=demos,
                     expert_route_file=task_route_file(task, sc), seed=5, workdir=Path(work))
    m = cls(cls.make_params({"trials": 120}))
    m.fit(ctx)
    assert m.result.n_evaluations <= 120
    rmse = evaluate_trajectory(task, HORIZON, m.policy(), 99, demos, scenario=sc).metrics["rmse_position"]
    return m, rmse, ctx


def test_tabu_search_recovers_the_parameters(setting) -> None:
    _, _, _, _, floor, _, _ = setting
    m, rmse, ctx = _fit(CFMTS, setting)
    space = krauss_space(1.0)
    for name in space.names:
        assert abs(m.best[name] - TRUTH[name]) <= 2 * space[name].step + 1e-9, (name, m.best)
    assert rmse <= 1.25 * floor + 0.2, (rmse, floor)
    assert ctx.sim_steps_used == 120 * int(HORIZON)  # every trial is one simulation


def test_random_search_gets_close(setting) -> None:
    _, _, _, _, floor, default, _ = setting
    m, rmse, _ = _fit(CFMRS, setting)
    assert rmse < default, (rmse, default)
    assert rmse <= 4 * floor, (rmse, floor)
    assert abs(m.best["speedFactor"] - TRUTH["speedFactor"]) <= 0.1
    assert abs(m.best["accel"] - TRUTH["accel"]) <= 0.5


def test_calibrated_models_stay_in_the_tasks_envelope(setting) -> None:
    """The search box and the vType hold a calibrated Krauss to the task's accel / decel, the
    envelope every learned policy is clipped to (no row wins by braking harder)."""
    import numpy as np

    from benchmark.learners.cfm import vtype_params
    from benchmark.tasks import Dynamics

    task, _, sc, demos, _, _, _ = setting
    space = krauss_space(1.0, Dynamics(accel=2.0, decel=4.0))
    assert space["accel"].high == 2.0 and space["decel"].high == 4.0
    assert space["accel"].default <= 2.0 and space["decel"].default <= 4.0
    # The corner of the box that pushes hardest: strongest accel and braking, most dawdling.
    corner = {"accel": 2.0, "decel": 4.0, "sigma": 1.0, "tau": 1.0, "minGap": 0.5,
              "speedFactor": 1.3}
    vt = vtype_params(corner, 4.0)
    assert vt["emergencyDecel"] == 4.0
    res = evaluate_trajectory(task, HORIZON, SumoModel("Krauss", vt), 99, demos, scenario=sc)
    t, v, spd = (res.trajectory[k] for k in ("t", "vehicle", "speed"))
    order = np.lexsort((t, v))
    same = (v[order][1:] == v[order][:-1]) & np.isclose(np.diff(t[order]), 1.0)
    dv = np.diff(spd[order])[same]
    assert len(dv) > 100
    assert dv.max() <= 2.0 + 1e-6 and dv.min() >= -4.0 - 1e-6
