"""Ceiling control: each of the safety layer's checks, in SUMO on the tiny scenario.

Under ``control="ceiling"`` a policy's speed is a ceiling: SUMO's speed-mode bits 0-4 (safe
speed to the leader, max acceleration, max deceleration, right of way, red lights) cap it, as
CityFlow's ``Vehicle::getNextSpeed`` caps a custom speed in the paper. Each test drives the
policy that most wants to break a rule (always the maximum speed, or a vehicle that stands
still in front of others) under both controls: under ``ceiling`` the rule holds, under
``direct`` it is broken, so the test shows the check is the safety layer's doing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from helpers import sim as _sim

from benchmark import sumo as _sumo
from benchmark.env.core import TrafficSim, feature_index, safety_type_params
from benchmark.scenario import Scenario

TOL = 1e-6


def _speed_changes(log: dict[str, np.ndarray], dt: float) -> np.ndarray:
    order = np.lexsort((log["t"], log["vehicle"]))
    veh, t, spd = log["vehicle"][order], log["t"][order], log["speed"][order]
    consecutive = (veh[1:] == veh[:-1]) & np.isclose(t[1:] - t[:-1], dt)
    return (spd[1:] - spd[:-1])[consecutive]


def _stops_at_signals(sim: TrafficSim, ids: list[str]) -> dict[str, int]:
    """Vehicles standing within 3 m of their next signal, by that signal link's state."""
    ls = _sumo.libsumo()
    out: dict[str, int] = {}
    for vid in ids:
        nxt = ls.vehicle.getNextTLS(vid)
        if nxt and ls.vehicle.getSpeed(vid) < 0.1 and nxt[0][2] < 3.0:
            out[nxt[0][3]] = out.get(nxt[0][3], 0) + 1
    return out


def _full_speed_episode(scenario: Scenario, control: str, **kwargs: Any
                        ) -> tuple[Any, dict[str, int], dict[str, np.ndarray]]:
    stops: dict[str, int] = {}
    with _sim(scenario, seed=0, horizon=240.0, control=control, **kwargs) as sim:
        ids, _ = sim.reset()
        while not sim.done:
            for state, n in _stops_at_signals(sim, ids).items():
                stops[state] = stops.get(state, 0) + n
            b = sim.step(np.full(len(ids), sim.v_max))
            assert b.applied is not None
            ids = b.ids
        return sim.stats, stops, sim.log.arrays()


@pytest.mark.sumo
def test_red_stop_line_holds_under_ceiling_only(tiny_scenario: Scenario) -> None:
    ceiling, stops, _ = _full_speed_episode(tiny_scenario, "ceiling")
    direct, direct_stops, _ = _full_speed_episode(tiny_scenario, "direct")
    # Bit 4: the always-v_max policy stops at every red (hundreds of vehicle-steps standing
    # at a red stop line) and crosses none; without the layer it never stops and runs reds.
    assert ceiling.red_light_violations == 0
    assert stops.get("r", 0) > 100
    assert direct.red_light_violations > 0
    assert direct_stops.get("r", 0) == 0


@pytest.mark.sumo
def test_permissive_left_yields_to_oncoming_traffic(tiny_scenario: Scenario) -> None:
    # The tiny plan's left turns are permissive greens ('g') with oncoming straight traffic:
    # bit 3 (right of way) makes a left-turner wait at the line on green for a gap.
    ceiling, stops, _ = _full_speed_episode(tiny_scenario, "ceiling")
    direct, direct_stops, _ = _full_speed_episode(tiny_scenario, "direct")
    assert stops.get("g", 0) > 0
    assert direct_stops.get("g", 0) == 0
    assert ceiling.collisions == 0


@pytest.mark.sumo
@pytest.mark.parametrize("control", ["ceiling", "direct"])
def test_stopped_leader_is_not_rear_ended_under_ceiling(tiny_scenario: Scenario,
                                                        control: str) -> None:
    # Bit 0 (safe speed): the first vehicle stands still where it was inserted; everyone
    # behind it commands v_max. Under ceiling they stop behind it, at the flow's minGap.
    m = None
    held: str | None = None
    queued_gaps: list[float] = []
    with _sim(tiny_scenario, seed=0, horizon=120.0, control=control) as sim:
        ids, obs = sim.reset()
        m = len(sim.lane_ids)
        gap_col, spd_col = feature_index("gap", m), feature_index("speed", m)
        lead_spd_col = feature_index("leader_speed", m)
        while not sim.done:
            if held is None and ids:
                held = ids[0]
            a = np.full(len(ids), sim.v_max)
            a[[i for i, v in enumerate(ids) if v == held]] = 0.0
            b = sim.step(a)
            ids, obs = b.ids, b.obs
            stopped_behind = ((obs[:, spd_col] < 0.1) & (obs[:, lead_spd_col] < 0.1)
                              & (obs[:, gap_col] < 20.0))
            queued_gaps += obs[stopped_behind, gap_col].tolist()
        stats = sim.stats
    if control == "ceiling":
        assert stats.collisions == 0
        assert queued_gaps, "nobody queued behind the stopped vehicle"
        # Krauss keeps its minGap (the flow's 2.5 m) to a standing leader.
        assert min(queued_gaps) >= 2.5 - 0.1
    else:
        assert stats.collisions > 0


@pytest.mark.sumo
@pytest.mark.parametrize("accel, decel", [(2.0, 4.0), (5.0, 5.0)])
def test_accel_decel_envelope_holds_when_the_layer_brakes(tiny_scenario: Scenario,
                                                          accel: float, decel: float) -> None:
    # Bits 1-2 and emergencyDecel = decel: even when the layer brakes for a red or a leader
    # (it cuts the v_max command on many steps), no vehicle leaves the task's envelope.
    stats, _, log = _full_speed_episode(tiny_scenario, "ceiling", accel=accel, decel=decel)
    dv = _speed_changes(log, 1.0)
    assert len(dv) > 100
    assert dv.min() >= -decel - TOL and dv.max() <= accel + TOL
    assert dv.min() < -1.0  # it did brake
    assert stats.commanded_steps > 0 and stats.safety_cut_steps > 0
    assert stats.collisions == 0 and stats.red_light_violations == 0


@pytest.mark.sumo
def test_applied_speed_is_what_sumo_drove(tiny_scenario: Scenario) -> None:
    with _sim(tiny_scenario, seed=0, horizon=100.0, control="ceiling") as sim:
        ids, _ = sim.reset()
        m = len(sim.lane_ids)
        cuts = 0
        while not sim.done:
            cmd = sim.clip_actions(np.full(len(ids), sim.v_max))
            b = sim.step(cmd)
            assert b.applied is not None
            here = ~b.terminated
            np.testing.assert_allclose(b.applied[here], b.next_obs[here, feature_index("speed", m)],
                                       atol=1e-5)
            assert np.all(b.applied <= cmd + 1e-5)
            cuts += int((b.applied[here] < cmd[here] - 1e-6).sum())
            ids = b.ids
        assert cuts == sim.stats.safety_cut_steps > 0


@pytest.mark.sumo
def test_safety_type_is_the_flows_geometry_with_the_tasks_brakes(tiny_scenario: Scenario) -> None:
    with _sim(tiny_scenario, seed=0, horizon=20.0, control="ceiling", accel=2.0,
              decel=4.0) as sim:
        ids, _ = sim.reset()
        while not ids:
            ids = sim.step(np.zeros(0)).ids
        ls = _sumo.libsumo()
        tid = ls.vehicle.getTypeID(ids[0])
        want = safety_type_params(length=5.0, width=2.0, max_speed=11.11, min_gap=2.5,
                                  accel=2.0, decel=4.0, step_length=1.0)
        got = {"length": ls.vehicletype.getLength(tid), "width": ls.vehicletype.getWidth(tid),
               "maxSpeed": ls.vehicletype.getMaxSpeed(tid),
               "minGap": ls.vehicletype.getMinGap(tid), "accel": ls.vehicletype.getAccel(tid),
               "decel": ls.vehicletype.getDecel(tid),
               "emergencyDecel": ls.vehicletype.getEmergencyDecel(tid),
               "apparentDecel": ls.vehicletype.getApparentDecel(tid),
               "tau": ls.vehicletype.getTau(tid), "sigma": ls.vehicletype.getImperfection(tid),
               "speedDev": ls.vehicletype.getSpeedDeviation(tid)}
        assert got == pytest.approx(want)
        assert ls.vehicle.getSpeedMode(ids[0]) == 31
        assert ls.vehicle.getSpeedFactor(ids[0]) == 1.0


def test_unknown_control_is_an_error(tiny_scenario: Scenario) -> None:
    with pytest.raises(ValueError, match="unknown control 'cieling'; expected one of ceiling"):
        TrafficSim(tiny_scenario, seed=0, horizon=10.0, control="cieling")
