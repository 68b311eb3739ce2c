"""Tests of the toy simulation (``benchmark/env/toy.py``), the SUMO-free test double.

None of these tests needs SUMO: they run in ``nox -s quick``'s environment without libsumo.
Small purpose-made scenarios (a single vehicle at a red light, a stopped leader) pin the
semantics of both controls; the shipped ``toy`` dataset pins the observation layout,
determinism and the vType-driven models that SumoModel rows and calibrations rely on.
"""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import REPO

from benchmark.env.core import FAR, FEATURE_NAMES, N_FEATURES, StepBatch, TrafficSim, feature_index
from benchmark.env.make import build, make_sim, sim_class, validate
from benchmark.env.toy import ToySim, build_toy
from benchmark.experts import get_expert
from benchmark.experts.sumo_model import expert_route_file
from benchmark.scenario import Scenario
from benchmark.vtypes import write_vtype_variant

M = 3  # lanes of the shipped toy chain
VT = ('<vType id="cf0" carFollowModel="Krauss" length="5" minGap="2.5" maxSpeed="11.11" '
      'accel="2" decel="4.5" emergencyDecel="4.5" tau="1" sigma="0" speedDev="0" />')


def col(name: str) -> int:
    return feature_index(name, M)


@pytest.fixture(scope="module")
def toy() -> Scenario:
    return build("toy")


def _scenario(tmp_path: Path, *, edges: list[tuple[str, float, float]],
              phases: list[tuple[str, float]] | None, vehicles: list[str],
              vtype: str = VT) -> Scenario:
    """A toy scenario of its own: a chain of ``(id, length, speed)`` edges, a signal with
    ``phases`` at the end of the first edge, and ``vehicles`` (``<vehicle>`` lines)."""
    net: dict[str, Any] = {"format": "learnsim-toy/1",
                           "edges": [{"id": e, "length": ln, "speed": sp} for e, ln, sp in edges],
                           "signals": []}
    if phases:
        net["signals"].append({"id": "tl", "edge": edges[0][0],
                               "phases": [{"state": s, "duration": d} for s, d in phases]})
    src = tmp_path / "src"
    src.mkdir(exist_ok=True)
    (src / "network.json").write_text(json.dumps(net))
    route = " ".join(e for e, _, _ in edges)
    (src / "routes.rou.xml").write_text(
        f'<routes>\n    {vtype}\n    <route id="r" edges="{route}" />\n'
        + "".join(f"    {v}\n" for v in vehicles) + "</routes>\n")
    return build_toy("case", src / "network.json", src / "routes.rou.xml",
                     cache=tmp_path / "cache")


def _run(sim: Any, policy: Any = None) -> list[tuple[float, list[str], np.ndarray, StepBatch]]:
    """One episode; per step (time before it, ids, obs, batch). ``policy(ids, obs, sim)``."""
    out = []
    ids, obs = sim.reset()
    while not sim.done:
        t = sim.time
        a = policy(ids, obs, sim) if sim.controlled else None
        b = sim.step(a)
        out.append((t, ids, obs, b))
        ids, obs = b.ids, b.obs
    return out


def _vmax(ids: list[str], obs: np.ndarray, sim: Any) -> np.ndarray:
    return np.full(len(ids), sim.v_max)


# ---------------------------------------------------------------------------------------------
# Interface and scenario
# ---------------------------------------------------------------------------------------------


def test_toy_scenario_needs_no_sumo_and_dispatches_to_toysim(toy: Scenario) -> None:
    assert toy.simulator == "toy" and toy.net_file.name == "network.json"
    assert set(toy.file_hashes()) == {"network.json", "routes.rou.xml"}
    assert toy.summary["vehicles"] == 30 and toy.summary["lanes"] == M
    assert sim_class(toy) is ToySim
    assert isinstance(make_sim(toy, seed=0, horizon=5.0), ToySim)
    # A fresh interpreter builds, simulates and records demonstrations without loading SUMO.
    code = textwrap.dedent("""
        import sys
        from benchmark.experts import demonstrations_for
        from benchmark.env.make import build
        from benchmark.tasks import load_tasks
        task = load_tasks(sys.argv[1]).get("toy/trajectory-v1")
        d = demonstrations_for(task, 20.0, 7, scenario=build("toy"))
        assert d.n_rows > 0 and d.meta["sumo_command"][0] == "toysim"
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("libsumo", "sumolib", "traci"))
        assert not loaded, loaded
        print("ok")
    """)
    proc = subprocess.run([sys.executable, "-c", code, str(REPO / "tests" / "toy_tasks.yaml")],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_toysim_has_the_public_interface_of_trafficsim(toy: Scenario) -> None:
    def public(cls: type) -> set[str]:
        return {n for n, _ in inspect.getmembers(cls) if not n.startswith("_")}

    assert public(TrafficSim) <= public(ToySim)
    assert (inspect.signature(ToySim.__init__).parameters.keys()
            == inspect.signature(TrafficSim.__init__).parameters.keys())
    sim = ToySim(toy, seed=0, horizon=5.0)
    for attr in ("scenario", "seed", "horizon", "step_length", "accel", "decel", "controlled",
                 "control", "route_file", "record", "reward_fn", "vehicle_ids", "v_max",
                 "stats", "log", "command"):
        assert hasattr(sim, attr), attr


def test_toy_dataset_validates(toy: Scenario) -> None:
    rep = validate(toy)
    assert rep.ok, rep.problems
    assert rep.arrived == rep.departed == rep.vehicles == 30 and rep.collisions == 0


def test_bad_inputs_raise(toy: Scenario, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no SUMO options"):
        ToySim(toy, seed=0, horizon=5.0, extra_sumo_options=("--foo",))
    with pytest.raises(ValueError, match="unknown control"):
        ToySim(toy, seed=0, horizon=5.0, control="cruise")
    sim = ToySim(toy, seed=0, horizon=30.0)
    ids, _ = sim.reset()
    with pytest.raises(ValueError, match=f"non-finite action .*nan.* for vehicle '{ids[0]}'"):
        sim.step(np.full(len(ids), np.nan))
    with pytest.raises(ValueError, match="expected 1 actions"):
        sim.step(np.zeros(3))
    bad = write_vtype_variant(toy, "bad", "Wiedemann", {}, folder=tmp_path)
    with pytest.raises(ValueError, match="carFollowModel 'Wiedemann' is not modelled"):
        ToySim(toy, seed=0, horizon=5.0, route_file=bad)


# ---------------------------------------------------------------------------------------------
# Observations and determinism
# ---------------------------------------------------------------------------------------------


def test_observation_layout(toy: Scenario) -> None:
    rf = expert_route_file(toy, get_expert("idm"))
    sim = ToySim(toy, seed=3, horizon=120.0, controlled=False, route_file=rf)
    assert sim.obs_dim == N_FEATURES + M == len(FEATURE_NAMES) + M
    assert sim.lane_ids == ["in_0", "mid_0", "out_0"]
    steps = _run(sim)
    assert len(steps) == 119  # reset() took the first step (t = 0 -> 1)
    seen_sig = set()
    n_followers = 0
    for _, ids, obs, _ in steps:
        assert obs.shape == (len(ids), sim.obs_dim) and obs.dtype == np.float32
        assert np.isfinite(obs).all()
        onehot = obs[:, :M]
        assert (onehot.sum(1) == 1).all()
        lane = onehot.argmax(1)
        pos, ll = obs[:, col("lane_position")], obs[:, col("lane_length")]
        assert ((pos >= 0) & (pos <= ll + 1e-4)).all()
        np.testing.assert_allclose(ll, np.array([150.0, 100.0, 100.0])[lane])
        np.testing.assert_allclose(obs[:, col("speed_limit")], np.array([11.11, 11.11, 8.33])[lane],
                                   rtol=1e-6)
        sig = obs[:, col("signal")]
        seen_sig |= set(sig[lane == 0].tolist())
        assert (sig[lane != 0] == 1.0).all()  # only `in` ends at a signal
        sd = obs[:, col("signal_distance")]
        np.testing.assert_allclose(sd[lane == 0], 150.0 - pos[lane == 0], atol=1e-4)
        assert (sd[lane != 0] == FAR).all()
        # Next speed limit: `in` leads to `mid`; `mid` to the slower `out` (route r0) or, at
        # the end of route r1, nowhere (its own limit).
        nl = obs[:, col("next_speed_limit")]
        np.testing.assert_allclose(nl[lane == 0], 11.11, rtol=1e-6)
        assert np.isin(nl[lane == 1].astype(np.float64).round(2), [8.33, 11.11]).all()
        np.testing.assert_allclose(nl[lane == 2], 8.33, rtol=1e-6)
        assert (obs[:, col("exiting")] == 0).all() and (obs[:, col("turn")] == 0).all()
        # Same-lane followers: the gap is the leader's position minus its length minus ours.
        order = np.argsort(-(lane * 1000 + pos))
        for a, b in zip(order[:-1], order[1:], strict=True):
            if lane[a] == lane[b]:
                n_followers += 1
                assert obs[b, col("is_leader")] == 0.0
                assert obs[b, col("gap")] == pytest.approx(pos[a] - 5.0 - pos[b], abs=1e-3)
                assert obs[b, col("leader_speed")] == obs[a, col("speed")]
                assert obs[b, col("leader_position")] == obs[a, col("lane_position")]
        front = order[0]  # nothing ahead of the front vehicle: the FAR defaults
        assert obs[front, col("gap")] == FAR and obs[front, col("leader_position")] == FAR
        assert obs[front, col("leader_speed")] == obs[front, col("speed_limit")]
    assert seen_sig == {0.0, 0.5, 1.0} and n_followers > 100
    # The IDM expert stops at the red line (about 1 m before it) and never collides.
    assert sim.stats.collisions == 0 and sim.stats.red_light_violations == 0
    assert sim.stats.teleports == 0 and sim.stats.arrived > 10


def test_signal_feature_is_the_state_the_next_step_meets(toy: Scenario) -> None:
    """The cycle is 20 s G, 3 s y, 17 s r from t = 0: at t = 20 the next step meets yellow."""
    sim = ToySim(toy, seed=0, horizon=45.0, controlled=False)
    on_in: dict[float, float] = {}
    for t, _ids, obs, _ in _run(sim):
        rows = obs[:, 0] == 1.0
        if rows.any():
            on_in[t] = float(obs[rows, col("signal")][0])
    assert on_in[19.0] == 1.0 and on_in[20.0] == 0.5 and on_in[22.0] == 0.5
    assert on_in[23.0] == 0.0 and on_in[39.0] == 0.0 and on_in[40.0] == 1.0


def test_same_seed_is_identical_and_krauss_noise_follows_the_seed(toy: Scenario) -> None:
    def traj(seed: int, rf: Path | None = None) -> dict[str, np.ndarray]:
        sim = ToySim(toy, seed=seed, horizon=100.0, controlled=False, route_file=rf)
        _run(sim)
        return sim.log.arrays()

    a, b, c = traj(5), traj(5), traj(6)  # the flow's own Krauss, sigma 0.5 (SUMO's default)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert not np.array_equal(a["position"], c["position"])
    # The deterministic IDM expert gives the same trajectory under any seed.
    rf = expert_route_file(toy, get_expert("idm"))
    d, e = traj(5, rf), traj(6, rf)
    for k in d:
        np.testing.assert_array_equal(d[k], e[k], err_msg=k)


def test_vtypes_of_a_route_file_change_the_uncontrolled_driving(toy: Scenario,
                                                                tmp_path: Path) -> None:
    """What a SumoModel row or a calibration trial writes into the routes is what drives."""
    def run(model: str, params: dict[str, float]) -> ToySim:
        rf = write_vtype_variant(toy, "t", model, params, folder=tmp_path)
        sim = ToySim(toy, seed=1, horizon=100.0, controlled=False, route_file=rf)
        _run(sim)
        return sim

    slow = run("Krauss", {"maxSpeed": 6.0, "sigma": 0.0, "speedDev": 0.0})
    fast = run("Krauss", {"sigma": 0.0, "speedDev": 0.0})
    idm = run("IDM", {"sigma": 0.0, "speedDev": 0.0, "tau": 1.2, "accel": 2.0, "decel": 2.5})
    sluggish = run("IDM", {"speedDev": 0.0, "tau": 1.2, "accel": 0.8, "decel": 2.5})
    assert slow.log.arrays()["speed"].max() <= 6.0 + 1e-9
    assert fast.log.arrays()["speed"].max() > 10.0
    assert np.mean(slow.stats.travel_times) > np.mean(fast.stats.travel_times)
    # A gentler accel fills the road more slowly: less distance driven in the same time.
    assert sluggish.log.arrays()["position"].sum() < idm.log.arrays()["position"].sum()
    # IDM's acceleration stays within a, Krauss's within accel (the step's speed change).
    for sim, a in ((idm, 2.0), (sluggish, 0.8), (fast, 2.0)):
        logs = sim.log.arrays()
        for v in np.unique(logs["vehicle"]):
            spd = logs["speed"][logs["vehicle"] == v]
            assert np.diff(spd).max(initial=0.0) <= a + 1e-9
    for sim in (slow, fast, idm, sluggish):
        assert sim.stats.collisions == 0 and sim.stats.red_light_violations == 0


# ---------------------------------------------------------------------------------------------
# Control semantics: direct vs ceiling
# ---------------------------------------------------------------------------------------------


def test_red_light_direct_runs_it_ceiling_stops(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, edges=[("a", 100.0, 11.11), ("b", 100.0, 11.11)],
                   phases=[("r", 1000.0)],
                   vehicles=['<vehicle id="v" type="cf0" route="r" depart="0" departSpeed="max" />'])
    direct = ToySim(sc, seed=0, horizon=40.0, controlled=True, control="direct")
    steps = _run(direct, _vmax)
    flagged = [t for t, _, _, b in steps if b.ran_red.any()]
    assert direct.stats.red_light_violations == 1 and len(flagged) == 1
    assert direct.stats.safety_cut_steps == 0  # direct: the command is what it drives
    ceiling = ToySim(sc, seed=0, horizon=40.0, controlled=True, control="ceiling")
    steps = _run(ceiling, _vmax)
    assert ceiling.stats.red_light_violations == 0 and ceiling.stats.arrived == 0
    _, _, _, last = steps[-1]
    pos = last.obs[0, feature_index("lane_position", 2)]
    assert last.obs[0, feature_index("speed", 2)] == 0.0 and 98.0 <= pos <= 100.0
    # The layer cut the command (v_max) on the approach and at the line, never sped it up.
    assert ceiling.stats.safety_cut_steps > 0
    assert all((b.applied <= ceiling.v_max + 1e-9).all() for _, _, _, b in steps)


def test_stopped_leader_direct_collides_ceiling_keeps_its_distance(tmp_path: Path) -> None:
    """A leader that stands (its action is 0) and a follower commanded at v_max."""
    sc = _scenario(tmp_path, edges=[("a", 400.0, 11.11)], phases=None, vehicles=[
        '<vehicle id="lead" type="cf0" route="r" depart="0" departSpeed="max" />',
        '<vehicle id="follow" type="cf0" route="r" depart="4" departSpeed="max" />'])

    def policy(ids: list[str], obs: np.ndarray, sim: Any) -> np.ndarray:
        # The leader drives on for 6 s, then brakes to a stand and stays there.
        return np.array([0.0 if i == "lead" and sim.time >= 6.0 else sim.v_max for i in ids])

    results = {}
    for control in ("direct", "ceiling"):
        sim = ToySim(sc, seed=0, horizon=40.0, controlled=True, control=control)
        steps = _run(sim, policy)
        # Either vehicle's gap: under direct control the follower may pass the leader's front.
        gaps = [float(b.obs[:, feature_index("gap", 1)].min()) for _, _, _, b in steps
                if len(b.ids) == 2]
        results[control] = (sim.stats, min(gaps))
    direct, ceiling = results["direct"], results["ceiling"]
    # Direct: nothing stops the follower; it drives into (and, a toy on one lane, through)
    # the standing leader: one collision, counted once.
    assert direct[0].collisions == 1 and direct[1] < 0 and direct[0].safety_cut_steps == 0
    assert ceiling[0].collisions == 0 and ceiling[1] >= 0.0
    assert ceiling[0].safety_cut_steps > 0


def test_ceiling_never_raises_a_command_and_direct_applies_it(toy: Scenario) -> None:
    rng = np.random.default_rng(0)

    def rand(ids: list[str], obs: np.ndarray, sim: Any) -> np.ndarray:
        return rng.uniform(0.0, sim.v_max, len(ids))

    for control in ("direct", "ceiling"):
        sim = ToySim(toy, seed=2, horizon=100.0, controlled=True, control=control)
        for _, _ids, obs, b in _run(sim, rand):
            v = obs[:, col("speed")].astype(np.float64)
            lo = np.maximum(v - 4.0, 0.0)  # the task's decel bounds every control
            present = ~b.terminated
            assert (b.applied[present] >= lo[present] - 1e-4).all()
            assert (b.applied[present] <= v[present] + 2.0 + 1e-4).all()
        if control == "ceiling":
            assert sim.stats.collisions == 0 and sim.stats.red_light_violations == 0
            assert 0 < sim.stats.safety_cut_steps < sim.stats.commanded_steps
        else:
            assert sim.stats.safety_cut_steps == 0


def test_reward_fn_sees_the_red_light_flags(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, edges=[("a", 50.0, 11.11), ("b", 100.0, 11.11)],
                   phases=[("r", 1000.0)],
                   vehicles=['<vehicle id="v" type="cf0" route="r" depart="0" departSpeed="max" />'])
    calls: list[np.ndarray] = []

    def reward(o0: np.ndarray, a: np.ndarray, o1: np.ndarray, term: np.ndarray,
               ran_red: np.ndarray) -> np.ndarray:
        calls.append(ran_red.copy())
        return -ran_red.astype(np.float64)

    sim = ToySim(sc, seed=0, horizon=20.0, controlled=True, control="direct", reward_fn=reward)
    total = sum(float(b.reward.sum()) for _, _, _, b in _run(sim, _vmax))
    assert total == -1.0 and sum(int(c.sum()) for c in calls) == 1
