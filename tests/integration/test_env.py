"""Tests of the traffic environment: the engine (TrafficSim) and its PettingZoo view.

Every test that simulates closes its simulation before returning (libsumo runs one
simulation per process), through ``contextlib.closing``.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import re
import subprocess
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO, TESTS
from helpers import sim as _sim
from pettingzoo.test import parallel_api_test

from benchmark import sumo as _sumo
from benchmark.env.core import FAR, FEATURE_NAMES, N_FEATURES, StepBatch, TrafficSim, feature_index
from benchmark.env.make import build
from benchmark.env.parallel import TrafficParallelEnv, make_parallel_env
from benchmark.scenario import Scenario

TOL = 1e-6

#: ``policy(ids, obs, rng, sim) -> actions`` for the agents of the last returned ids.
Policy = Callable[[list[str], np.ndarray, np.random.Generator, TrafficSim], np.ndarray]

# PettingZoo warns when the episode ends with vehicles of the flow not yet departed; that is
# what a horizon shorter than the flow means, not an API problem.
_EXPECTED_API_WARNING = "No agents present but not all possible_agents are terminated or truncated"


@pytest.fixture(scope="module")
def hz1_scenario() -> Scenario:
    """The built ``hz1`` scenario (one signalised intersection, 1848 vehicles)."""
    return build("hz1")


def _random_policy(ids: list[str], obs: np.ndarray, rng: np.random.Generator,
                   sim: TrafficSim) -> np.ndarray:
    return rng.uniform(0.0, sim.v_max, len(ids))


def _absurd_policy(ids: list[str], obs: np.ndarray, rng: np.random.Generator,
                   sim: TrafficSim) -> np.ndarray:
    # Far outside the action space on both sides: only the dynamics clipping can keep this sane.
    return rng.choice([0.0, 100.0], len(ids))


def _zero_policy(ids: list[str], obs: np.ndarray, rng: np.random.Generator,
                 sim: TrafficSim) -> np.ndarray:
    return np.zeros(len(ids))


def _full_speed_policy(ids: list[str], obs: np.ndarray, rng: np.random.Generator,
                       sim: TrafficSim) -> np.ndarray:
    return np.full(len(ids), sim.v_max)


def _episode(sim: TrafficSim, policy: Policy | None, action_seed: int = 0
             ) -> tuple[list[np.ndarray], dict[str, np.ndarray]]:
    """Run one episode to its end; return the observation batch of every step and the log."""
    rng = np.random.default_rng(action_seed)
    ids, obs = sim.reset()
    seq = [obs]
    while not sim.done:
        batch = sim.step(policy(ids, obs, rng, sim) if policy is not None else None)
        ids, obs = batch.ids, batch.obs
        seq.append(obs)
    return seq, sim.log.arrays()


def _digest(seq: list[np.ndarray], log: dict[str, np.ndarray]) -> str:
    """sha256 of an observation sequence and a trajectory log (values, dtypes and shapes)."""
    h = hashlib.sha256()
    for obs in seq:
        h.update(f"{obs.dtype}{obs.shape}".encode())
        h.update(np.ascontiguousarray(obs).tobytes())
    for name in sorted(log):
        h.update(f"{name}{log[name].dtype}{log[name].shape}".encode())
        h.update(np.ascontiguousarray(log[name]).tobytes())
    return h.hexdigest()


def episode_digest(dataset_id: str, seed: int, horizon: float, controlled: bool) -> str:
    """Digest of one episode (seeded random actions if controlled); also run in a subprocess."""
    with _sim(build(dataset_id), seed=seed, horizon=horizon, controlled=controlled) as sim:
        return _digest(*_episode(sim, _random_policy if controlled else None, action_seed=seed))


def _speed_steps(log: dict[str, np.ndarray], dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Speed changes between consecutive steps of the same vehicle, and every speed."""
    order = np.lexsort((log["t"], log["vehicle"]))
    veh, t, spd = log["vehicle"][order], log["t"][order], log["speed"][order]
    consecutive = (veh[1:] == veh[:-1]) & np.isclose(t[1:] - t[:-1], dt)
    return (spd[1:] - spd[:-1])[consecutive], spd


# -- the PettingZoo view --------------------------------------------------------------------------


@pytest.mark.sumo
@pytest.mark.parametrize("dataset_id, horizon", [("tiny", 60.0), ("hz1", 120.0), ("gd", 60.0)])
def test_parallel_api(dataset_id: str, horizon: float) -> None:
    with contextlib.closing(make_parallel_env(dataset_id, seed=0, horizon=horizon)) as env:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            parallel_api_test(env, num_cycles=int(horizon) + 10)
        unexpected = [str(w.message) for w in caught if _EXPECTED_API_WARNING not in str(w.message)]
        assert not unexpected
        # The API test never checks observations against the space: do it for a random episode.
        obs, _ = env.reset(seed=1)
        seen_agents = 0
        while env.agents or not seen_agents:
            actions = {a: env.action_space(a).sample() for a in env.agents}
            obs, *_ = env.step(actions)
            seen_agents = max(seen_agents, len(obs))
            for agent, o in obs.items():
                assert env.observation_space(agent).contains(o), (agent, o)
        assert seen_agents > 0
        assert env.observation_space("x").shape == (env.sim.obs_dim,)
        assert env.action_space("x").high[0] == np.float32(env.sim.v_max)


@pytest.mark.sumo
def test_parallel_terminations_truncations_and_arrivals(tiny_scenario: Scenario) -> None:
    horizon = 200.0
    env = TrafficParallelEnv(tiny_scenario, seed=0, horizon=horizon)
    with contextlib.closing(env):
        obs, infos = env.reset()
        assert env.possible_agents == env.sim.vehicle_ids
        assert set(obs) == set(infos) == set(env.agents)
        last = dict(obs)
        done: set[str] = set()
        n_term = n_trunc = 0
        while env.agents:
            prev = list(env.agents)
            actions = {a: np.array([env.sim.v_max], dtype=np.float32) for a in prev}
            obs, rew, term, trunc, info = env.step(actions)
            keys = set(obs)
            assert keys == set(rew) == set(term) == set(trunc) == set(info)
            assert set(prev) <= keys and not (keys & done)
            for agent in keys - set(prev):  # newly inserted: fresh, not done
                assert not term[agent]
            for agent in prev:
                if term[agent]:
                    # Left the network: its last observation before leaving, and gone.
                    np.testing.assert_array_equal(obs[agent], last[agent])
                    assert agent not in env.agents
                    n_term += 1
            if not env.agents:
                assert math.isclose(env.sim.time, horizon)
                n_trunc = sum(trunc.values())
                assert n_trunc == sum(not term[a] for a in keys)
            else:
                assert not any(trunc.values())
            done |= {a for a in keys if term[a] or trunc[a]}
            last.update(obs)
        assert n_term == env.sim.stats.arrived > 0
        assert n_trunc > 0
        with pytest.raises(RuntimeError):
            env.step({})


@pytest.mark.sumo
def test_parallel_missing_actions_keep_speed(tiny_scenario: Scenario) -> None:
    env = TrafficParallelEnv(tiny_scenario, seed=0, horizon=100.0)
    speed = feature_index("speed", len(env.sim.lane_ids))
    rng = np.random.default_rng(0)
    with contextlib.closing(env):
        obs, _ = env.reset()
        for _ in range(30):
            obs, *_ = env.step({a: rng.uniform(0, env.sim.v_max, 1) for a in env.agents})
        silent = env.agents[::2]
        acting = env.agents[1::2]
        before = {a: obs[a][speed] for a in silent}
        obs, _, term, _, _ = env.step({a: np.zeros(1) for a in acting})
        kept = [a for a in silent if not term[a]]
        assert kept
        for agent in kept:
            assert obs[agent][speed] == before[agent], agent


@pytest.mark.sumo
def test_parallel_reset_replays_and_one_env_at_a_time(tiny_scenario: Scenario) -> None:
    def run(env: TrafficParallelEnv, seed: int | None) -> list[dict[str, np.ndarray]]:
        obs, _ = env.reset(seed=seed)
        out = [obs]
        while env.agents:
            obs, *_ = env.step({a: np.array([5.0]) for a in env.agents})
            out.append(obs)
        return out

    env = make_parallel_env("tiny", seed=3, horizon=40.0, controlled=False)
    with contextlib.closing(env):
        first = run(env, None)
        again = run(env, None)  # no seed: replays the same episode
        assert len(first) == len(again)
        for a, b in zip(first, again, strict=True):
            assert a.keys() == b.keys()
            for k in a:
                np.testing.assert_array_equal(a[k], b[k])
        other = TrafficParallelEnv(tiny_scenario, seed=0, horizon=40.0)
        with pytest.raises(RuntimeError, match="close"):
            other.reset()
    # Once the first is closed the second may run.
    with contextlib.closing(other):
        obs, _ = other.reset()
        assert obs


@pytest.mark.sumo
def test_parallel_vehicle_that_reappears_stays_done(tiny_scenario: Scenario,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    # SUMO can take a vehicle off the network while it teleports and put it back later; the
    # engine then reports it terminated and later present again. Scripted engine steps stand
    # in for that (rare, slow to provoke) case.
    env = TrafficParallelEnv(tiny_scenario, seed=0, horizon=10.0)
    d = env.sim.obs_dim
    sent: list[np.ndarray | None] = []

    def batch(prev: list[str], terminated: list[bool], ids: list[str], done: bool) -> StepBatch:
        return StepBatch(prev, np.zeros((len(prev), d), np.float32),
                         np.zeros(len(prev), np.float32), np.array(terminated, dtype=bool), ids,
                         np.ones((len(ids), d), np.float32), done)

    script = iter([batch(["a", "b"], [False, True], ["a"], False),   # b vanishes
                   batch(["a"], [False], ["a", "b"], False),         # b is back
                   batch(["a", "b"], [False, False], ["a", "b", "c"], True)])  # horizon
    monkeypatch.setattr(env.sim, "step", lambda actions: (sent.append(actions), next(script))[1])
    monkeypatch.setattr(_sumo.libsumo().vehicle, "getSpeed", lambda vid: 3.0)
    env.agents, env._sim_ids, env._running, env._episode_over = ["a", "b"], ["a", "b"], True, False

    obs, _, term, trunc, _ = env.step({"a": 1.0, "b": 2.0})
    assert term == {"a": False, "b": True} and env.agents == ["a"]
    obs, _, term, _, _ = env.step({"a": 1.0})
    assert set(obs) == set(term) == {"a"} and env.agents == ["a"]
    with pytest.raises(ValueError, match="'b'"):
        env.step({"b": 1.0})
    obs, _, term, trunc, _ = env.step({"a": 1.0})
    # The hidden vehicle was driven at its current speed; nothing about it (or about c, born
    # in the last step) is reported; a is truncated.
    assert sent[-1] is not None and sent[-1].tolist() == [1.0, 3.0]
    assert set(obs) == {"a"} and trunc == {"a": True} and term == {"a": False}
    assert env.agents == []


# -- determinism ----------------------------------------------------------------------------------


@pytest.mark.sumo
@pytest.mark.parametrize("controlled", [True, False], ids=["seeded-actions", "uncontrolled"])
def test_same_seed_is_bit_identical_in_process(hz1_scenario: Scenario, controlled: bool) -> None:
    runs = []
    for _ in range(2):
        with _sim(hz1_scenario, seed=7, horizon=150.0, controlled=controlled) as sim:
            runs.append(_episode(sim, _random_policy if controlled else None, action_seed=7))
    (seq_a, log_a), (seq_b, log_b) = runs
    assert len(seq_a) == len(seq_b)
    for a, b in zip(seq_a, seq_b, strict=True):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    assert log_a.keys() == log_b.keys()
    for name in log_a:
        assert log_a[name].tobytes() == log_b[name].tobytes(), name
    assert len(log_a["t"]) > 0
    if not controlled:
        # The seed really reaches SUMO (its drivers dawdle randomly): another seed differs.
        with _sim(hz1_scenario, seed=8, horizon=150.0, controlled=False) as sim:
            assert _digest(*_episode(sim, None)) != _digest(seq_a, log_a)


@pytest.mark.sumo
def test_same_seed_is_bit_identical_across_processes() -> None:
    args = ("hz1", 11, 120.0, True)
    code = ("import importlib.util, sys\n"
            f"spec = importlib.util.spec_from_file_location('_test_env', {str(Path(__file__))!r})\n"
            "m = importlib.util.module_from_spec(spec)\n"
            "spec.loader.exec_module(m)\n"
            f"print('DIGEST', m.episode_digest(*{args!r}))\n")
    # The repository and tests/ (this module imports the shared test helpers), as pytest has.
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(REPO), str(TESTS), *filter(None, [os.environ.get("PYTHONPATH")])])}
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True,
                         text=True, timeout=120, check=True).stdout
    # libsumo may print its own notices to stdout: take our marked line only.
    theirs = [ln.split()[1] for ln in out.splitlines() if ln.startswith("DIGEST ")]
    assert theirs == [episode_digest(*args)]


# -- the dynamics and who drives ------------------------------------------------------------------


@pytest.mark.sumo
@pytest.mark.parametrize("accel, decel", [(2.0, 4.0), (5.0, 5.0)])
def test_dynamics_are_enforced(tiny_scenario: Scenario, accel: float, decel: float) -> None:
    dt = 1.0
    with _sim(tiny_scenario, seed=0, horizon=150.0, step_length=dt, accel=accel,
              decel=decel) as sim:
        _, log = _episode(sim, _absurd_policy)
        v_max = sim.v_max
    dv, spd = _speed_steps(log, dt)
    assert len(dv) > 100
    assert dv.min() >= -decel * dt - TOL and dv.max() <= accel * dt + TOL
    assert spd.min() >= -TOL and spd.max() <= v_max + TOL
    # The bounds are reached (the policy pushes against them), so they are the ones set here.
    assert dv.min() <= -decel * dt + TOL and dv.max() >= accel * dt - TOL


@pytest.mark.sumo
@pytest.mark.parametrize("decel", [4.0, 100.0])
def test_zero_speed_policy_stops_everyone(tiny_scenario: Scenario, decel: float) -> None:
    dt = 1.0
    with _sim(tiny_scenario, seed=0, horizon=100.0, decel=decel) as sim:
        _, log = _episode(sim, _zero_policy)
        stats = sim.stats
        v_max = sim.v_max
    assert stats.departed > 0 and stats.arrived == 0
    # Inserted at SUMO's departure speed, then braking as hard as allowed until standing.
    for v in np.unique(log["vehicle"]):
        s = log["speed"][log["vehicle"] == v]
        expected = np.maximum(s[0] - decel * dt * np.arange(len(s)), 0.0)
        np.testing.assert_allclose(s, expected, rtol=0, atol=TOL)
        assert np.all(s[math.ceil(v_max / (decel * dt)):] == 0.0)
    if decel >= v_max / dt:
        assert np.all(_speed_steps(log, dt)[0] <= 0.0)


@pytest.mark.sumo
def test_reckless_policy_runs_red_lights(tiny_scenario: Scenario) -> None:
    with _sim(tiny_scenario, seed=0, horizon=200.0) as sim:
        _episode(sim, _full_speed_policy)
        stats = sim.stats
    print(f"full speed on tiny, 200 s: {stats.red_light_violations} red-light violations, "
          f"{stats.collisions} collisions, {stats.arrived}/{stats.departed} arrived")
    assert stats.red_light_violations > 0
    assert stats.collisions >= 0
    assert stats.arrived > 0


@pytest.mark.sumo
def test_ran_red_flags_the_violations_and_reaches_the_reward(tiny_scenario: Scenario) -> None:
    """StepBatch.ran_red names exactly the crossings SimStats counts; the reward sees them."""
    seen: list[np.ndarray] = []

    def reward_fn(obs, act, next_obs, terminated, ran_red):  # noqa: ANN001, ANN202
        seen.append(ran_red.copy())
        return np.zeros(len(obs))

    flagged = 0
    with _sim(tiny_scenario, seed=0, horizon=200.0) as sim:
        sim.reward_fn = reward_fn
        ids, _ = sim.reset()
        done = False
        while not done:
            b = sim.step(np.full(len(ids), sim.v_max))
            assert b.ran_red is not None and b.ran_red.shape == (len(b.prev_ids),)
            assert not (b.ran_red & b.terminated).any()
            flagged += int(b.ran_red.sum())
            ids, done = b.ids, b.done
        count = sim.stats.red_light_violations
    assert count > 0 and flagged == count
    assert sum(int(r.sum()) for r in seen) == count


@pytest.mark.sumo
def test_random_policy_collisions_are_counted(tiny_scenario: Scenario) -> None:
    # Speed mode 32 switches SUMO's safety off: random speeds must produce counted collisions.
    with _sim(tiny_scenario, seed=0, horizon=150.0) as sim:
        _episode(sim, _absurd_policy)
        stats = sim.stats
    print(f"0-or-100 m/s on tiny, 150 s: {stats.collisions} collisions, "
          f"{stats.red_light_violations} red-light violations")
    assert stats.collisions > 0


@pytest.mark.sumo
def test_sumo_model_is_clean(tiny_scenario: Scenario) -> None:
    with _sim(tiny_scenario, seed=0, horizon=3600.0, controlled=False) as sim:
        _episode(sim, None)
        stats = sim.stats
    n = int(tiny_scenario.summary["vehicles"])
    assert stats.collisions == 0 and stats.red_light_violations == 0 and stats.teleports == 0
    assert stats.departed == stats.arrived == n
    assert stats.sim_seconds < 3600.0  # ended because everyone arrived


# -- observations and trajectories ----------------------------------------------------------------


@pytest.mark.sumo
def test_observation_sanity(hz1_scenario: Scenario) -> None:
    ls = _sumo.libsumo()
    with _sim(hz1_scenario, seed=0, horizon=200.0, controlled=False) as sim:
        ids, obs = sim.reset()
        m = len(sim.lane_ids)  # known once the net is read (obs_dim or reset)
        col = {name: feature_index(name, m) for name in ("speed", "lane_position",
               "leader_position", "gap", "is_leader", "exiting", "signal")}
        all_obs, all_ids, checked_gaps = [obs], [ids], 0
        while not sim.done:
            batch = sim.step()
            ids, obs = batch.ids, batch.obs
            all_obs.append(obs)
            all_ids.append(ids)
            # Cross-check same-lane gaps with SUMO's own leader (its gap excludes minGap).
            on_lane = (obs[:, col["is_leader"]] == 0) & (obs[:, col["exiting"]] == 0)
            for j in np.flatnonzero(on_lane).tolist():
                leader = ls.vehicle.getLeader(ids[j], 0.0)
                assert leader is not None and leader[0] in ids, ids[j]
                gap = min(leader[1] + ls.vehicle.getMinGap(ids[j]), FAR)
                assert abs(obs[j, col["gap"]] - gap) < 1e-3, ids[j]
                checked_gaps += 1
        log = sim.log.arrays()
    assert checked_gaps > 100
    obs = np.concatenate(all_obs)
    assert obs.shape[1] == N_FEATURES + 16 == m + N_FEATURES and len(obs) > 1000
    onehot = obs[:, :m]
    assert np.all((onehot == 0) | (onehot == 1)) and np.all(onehot.sum(axis=1) == 1)
    for flag in ("is_leader", "exiting"):
        assert set(np.unique(obs[:, col[flag]]).tolist()) <= {0.0, 1.0}
    assert set(np.unique(obs[:, col["signal"]]).tolist()) <= {0.0, 0.5, 1.0}
    follower = obs[:, col["is_leader"]] == 0
    assert follower.any()
    assert np.all(obs[follower, col["gap"]] >= -TOL)
    assert np.all(obs[follower, col["leader_position"]] >= obs[follower, col["lane_position"]])
    # The log has one row per observation row, in the same order.
    assert np.array_equal(log["vehicle"], np.concatenate(
        [[sim.vehicle_ids.index(v) for v in ids] for ids in all_ids]).astype(np.int32))
    assert np.array_equal(obs[:, col["speed"]], log["speed"].astype(np.float32))
    assert np.array_equal(onehot.argmax(axis=1), log["lane"])


def _odometer_vs_sumo(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Log position, SUMO's getDistance and the log position at insertion, per sampled row."""
    ls = _sumo.libsumo()
    with _sim(scenario, seed=0, horizon=150.0, controlled=False) as sim:
        sim.reset()
        sumo_dist: dict[tuple[float, int], float] = {}
        while not sim.done:
            ids = sim.step().ids
            now = sim.time
            for vid in ids[:6]:  # a few vehicles per step
                sumo_dist[(now, sim.vehicle_ids.index(vid))] = ls.vehicle.getDistance(vid)
        log = sim.log.arrays()
    first: dict[int, float] = {}
    ours: dict[tuple[float, int], float] = {}
    for t, v, p in zip(log["t"].tolist(), log["vehicle"].tolist(), log["position"].tolist(), strict=True):
        first.setdefault(v, p)
        ours[(t, v)] = p
    keys = sorted(sumo_dist)
    assert len({v for _, v in keys}) >= 5
    return (np.array([ours[k] for k in keys]), np.array([sumo_dist[k] for k in keys]),
            np.array([first[k[1]] for k in keys]))


@pytest.mark.sumo
def test_odometer_increments_match_sumo(tiny_scenario: Scenario) -> None:
    ours, sumo_dist, at_insertion = _odometer_vs_sumo(tiny_scenario)
    np.testing.assert_allclose(ours - at_insertion, sumo_dist, rtol=0, atol=TOL)


@pytest.mark.sumo
def test_odometer_matches_sumo_distance(tiny_scenario: Scenario) -> None:
    ours, sumo_dist, _ = _odometer_vs_sumo(tiny_scenario)
    np.testing.assert_allclose(ours, sumo_dist, rtol=0, atol=TOL)


# -- bad input ------------------------------------------------------------------------------------


@pytest.mark.sumo
def test_bad_actions_raise_naming_the_vehicle(tiny_scenario: Scenario) -> None:
    with _sim(tiny_scenario, seed=0, horizon=60.0) as sim:
        ids, _ = sim.reset()
        for _ in range(10):
            ids = sim.step(np.full(len(ids), 5.0)).ids
        assert len(ids) >= 2
        with pytest.raises(ValueError, match=f"expected {len(ids)} actions"):
            sim.step(np.full(len(ids) + 1, 5.0))
        a = np.full(len(ids), 5.0)
        a[1] = np.nan
        with pytest.raises(ValueError, match=re.escape(repr(ids[1]))):
            sim.step(a)
        sim.step(np.full(len(ids), 5.0))  # the bad calls changed nothing

    env = TrafficParallelEnv(tiny_scenario, seed=0, horizon=60.0)
    with contextlib.closing(env):
        env.reset()
        for _ in range(10):
            env.step({a: np.array([5.0]) for a in env.agents})
        first, second = env.agents[:2]
        t = env.sim.time
        for bad in ({first: np.array([5.0, 5.0])}, {second: np.array([np.nan])},
                    {first: np.array([np.inf])}):
            (agent,) = bad
            with pytest.raises(ValueError, match=re.escape(repr(agent))):
                env.step({**{a: np.array([5.0]) for a in env.agents}, **bad})
        with pytest.raises(ValueError, match="not_a_vehicle"):
            env.step({"not_a_vehicle": np.array([1.0])})
        assert env.sim.time == t
        env.step({a: np.array([5.0]) for a in env.agents})


def test_sumo_tools_are_found_when_sumo_home_points_at_data_only(tmp_path: Path,
                                                                 monkeypatch) -> None:
    """libsumo 1.28 sets SUMO_HOME to the `sumo-data` package (no bin/) when it is installed;
    netconvert must still be found, in the eclipse-sumo package."""
    (tmp_path / "data").mkdir()
    monkeypatch.setenv("SUMO_HOME", str(tmp_path))
    _sumo.sumo_home.cache_clear()
    try:
        assert _sumo.sumo_home() == tmp_path
        found = Path(_sumo.tool("netconvert"))
        assert found.is_file() and found.name == "netconvert"
        assert tmp_path not in found.parents
    finally:
        _sumo.sumo_home.cache_clear()


@pytest.mark.sumo
def test_signal_feature_is_the_state_the_next_step_meets(tiny_scenario: Scenario) -> None:
    """SUMO switches a signal at the start of a step: the observation must show the state
    that will govern the next move, so a vehicle waiting at the line never moves off on an
    observed red (before the fix, HZ-3's demonstrations had 388 such rows)."""
    from benchmark.demos import record
    from benchmark.experts import get_expert
    from benchmark.experts.sumo_model import expert_route_file

    rf = expert_route_file(tiny_scenario, get_expert("idm"))
    with _sim(tiny_scenario, seed=0, horizon=240.0, controlled=False, route_file=rf) as sim:
        d = record(sim)
        m = len(sim.lane_ids)
    f = d.obs[:, m:]
    # Standing at the stop position: SUMO stops 1 m before a closed line (IDM creeps up to it).
    waiting = ((f[:, FEATURE_NAMES.index("speed")] < 0.1)
               & (f[:, FEATURE_NAMES.index("signal_distance")] <= 1.05) & ~d.terminal
               & ~d.truncated)
    on_red = waiting & (f[:, FEATURE_NAMES.index("signal")] == 0.0)
    on_green = waiting & (f[:, FEATURE_NAMES.index("signal")] == 1.0)
    assert on_red.sum() > 20 and on_green.sum() > 0
    assert np.all(d.action[on_red] == 0.0)
    # ... and each green the waiting queue sees is one it moves off on at once.
    assert np.all(d.action[on_green] > 0.0)


@pytest.mark.sumo
def test_turn_next_limit_and_yield_features(tiny_scenario: Scenario) -> None:
    """The route's next turn, the next lane's speed limit and the give-way flag, on the tiny
    flow's six routes (route k % 6 of vehicle flow_k_0, benchmark/synthetic.py): 0-3 go
    straight, 4 turns left (a permissive green), 5 turns right."""
    from benchmark.demos import record

    with _sim(tiny_scenario, seed=0, horizon=240.0, controlled=False) as sim:
        d = record(sim)
        m, ids = len(sim.lane_ids), list(sim.vehicle_ids)
    f = d.obs[:, m:]
    col = {n: FEATURE_NAMES.index(n) for n in FEATURE_NAMES}
    route = np.array([int(ids[i].split("_")[1]) % 6 for i in d.vehicle])
    approach = (f[:, col["exiting"]] < 0.5) & (f[:, col["signal_distance"]] < FAR)
    for r, want in [(0, 0.0), (1, 0.0), (2, 0.0), (3, 0.0), (4, -1.0), (5, 1.0)]:
        sel = approach & (route == r)
        assert sel.sum() > 50
        assert set(np.unique(f[sel, col["turn"]]).tolist()) == {want}
        limit, nxt = f[sel, col["speed_limit"]], f[sel, col["next_speed_limit"]]
        if want == 0.0:
            np.testing.assert_allclose(nxt, limit)
        else:  # a turn's junction-internal lane is slower than the road
            assert np.all(nxt < limit - 1.0)
    left = approach & (route == 4)
    assert 0 < f[left, col["yield"]].sum() < left.sum()  # gives way on 'g', not on 'G' or red
    assert np.all(f[~approach & (f[:, col["exiting"]] > 0.5), col["yield"]] == 0.0)


@pytest.mark.sumo
def test_leader_look_ahead_follows_the_route_past_the_next_edge() -> None:
    """On LA's short segments the leader is often two or more edges ahead: a look-ahead of
    one edge missed 37 % of the leaders SUMO itself sees within 150 m (measured at 200 s).
    Following each vehicle's route (and every connection to the next edge), the observation
    must see nearly all of them."""
    ls = _sumo.libsumo()
    with _sim(build("la"), seed=0, horizon=150.0, controlled=False) as sim:
        ids, obs = sim.reset()
        m = len(sim.lane_ids)
        gap_c, head_c, junc_c = (feature_index(n, m) for n in ("gap", "is_leader", "exiting"))
        checked = missed = 0
        while not sim.done:
            b = sim.step()
            ids, obs = b.ids, b.obs
            for j in np.flatnonzero((obs[:, head_c] == 1) & (obs[:, junc_c] == 0)).tolist():
                leader = ls.vehicle.getLeader(ids[j], 150.0)
                if not leader or not leader[0]:
                    continue
                if leader[1] + ls.vehicle.getMinGap(ids[j]) > 150.0:
                    continue
                checked += 1
                missed += bool(obs[j, gap_c] >= FAR - 1e-6)
    assert checked > 500
    assert missed <= 0.05 * checked, (missed, checked)
