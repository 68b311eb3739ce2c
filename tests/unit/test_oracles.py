"""The IDM-on-observation oracle and the one-step diagnostic (pure numpy: no SUMO)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmark.env.core import FAR, FEATURE_NAMES
from benchmark.oracles import (
    STATE_CLASSES,
    IdmParams,
    idm_on_observation,
    one_step_error,
    state_classes,
)

M = 3  # lanes in the one-hot


def _obs(**feats: float) -> np.ndarray:
    base = {"lane_length": 300.0, "speed_limit": 11.11, "signal": 1.0, "speed": 10.0,
            "lane_position": 100.0, "signal_distance": FAR, "leader_speed": 11.11,
            "leader_position": FAR, "gap": FAR, "is_leader": 1.0, "exiting": 0.0,
            "next_speed_limit": 11.11, "turn": 0.0, "yield": 0.0}
    base.update(feats)
    o = np.zeros((1, M + len(FEATURE_NAMES)), dtype=np.float32)
    o[0, 0] = 1.0
    o[0, M:] = [base[n] for n in FEATURE_NAMES]
    return o


def _next(**feats: float) -> float:
    return float(idm_on_observation(_obs(**feats), M, 11.11)[0])


def test_free_road_accelerates_by_at_most_a_and_never_past_the_limit() -> None:
    # Four 0.25 s sub-steps: the (v/v0)^4 term already bites a little after the first.
    assert 1.999 < _next(speed=0.0) <= 2.0
    assert 10.0 < _next(speed=10.0) < 11.11
    assert _next(speed=11.11) <= 11.11


def test_red_light_is_a_stopped_obstacle_and_the_vehicle_stands_at_the_line() -> None:
    # Far from a red: IDM toward an obstacle it can reach; at the line it stands.
    assert _next(speed=10.0, signal=0.0, signal_distance=30.0) < 10.0
    assert _next(speed=0.5, signal=0.0, signal_distance=0.3) == 0.0
    assert _next(speed=0.0, signal=0.0, signal_distance=1.0) == 0.0
    # Green: the stop line does not matter.
    assert _next(speed=10.0, signal=1.0, signal_distance=5.0) > 10.0


def test_yellow_stops_only_when_it_can() -> None:
    # v^2 / 2b = 20 m at 10 m/s and b = 2.5: 60 m ahead it stops, 10 m ahead it goes on.
    assert _next(speed=10.0, signal=0.5, signal_distance=60.0) < 10.0
    assert _next(speed=10.0, signal=0.5, signal_distance=10.0) > 10.0


def test_follows_a_leader_and_brakes_no_harder_than_emergency_decel() -> None:
    close = _next(speed=10.0, gap=5.0, leader_speed=0.0, is_leader=0.0)
    assert close == pytest.approx(6.0, abs=1e-9)  # v - 4 m/s^2 * 1 s
    far = _next(speed=10.0, gap=150.0, leader_speed=10.0, is_leader=0.0)
    assert far > 10.0
    gentle = IdmParams(emergency_decel=2.0)
    o = _obs(speed=10.0, gap=5.0, leader_speed=0.0, is_leader=0.0)
    assert float(idm_on_observation(o, M, 11.11, params=gentle)[0]) == pytest.approx(8.0)


def test_a_slower_turn_ahead_is_braked_for_as_sumo_does() -> None:
    # SUMO's IDM freeSpeed: while faster than the next lane's limit, its start is a standing
    # obstacle at max(distance, the limit's secure gap); closer than that gap, at most it.
    near = dict(speed=9.0, lane_length=300.0, lane_position=290.0, next_speed_limit=6.0)
    assert _next(**near) <= 6.0 + 1e-9
    far = dict(near, speed=11.0, lane_position=100.0)
    assert 10.0 < _next(**far) < 11.11  # 200 m away: barely matters
    mid = dict(near, speed=11.0, lane_position=250.0)
    assert _next(**mid) < 11.0  # 50 m away at 11 m/s: already braking
    # Inside the junction (already on the slow lane) and with the paper's 11 features only,
    # the next limit is not braked for.
    o = _obs(**near)
    assert float(idm_on_observation(o, M, 11.11, use_next_limit=False)[0]) > 9.0
    assert _next(**dict(near, exiting=1.0)) > 9.0


def test_state_classes_and_one_step_error_have_known_answers() -> None:
    obs = np.concatenate([
        _obs(speed=10.0),                                            # free
        _obs(speed=8.0, gap=20.0, is_leader=0.0),                    # following
        _obs(speed=8.0, signal=0.0, signal_distance=30.0),           # signal
        _obs(speed=0.0, gap=3.0, is_leader=0.0),                     # queued
        _obs(speed=5.0, exiting=1.0),                                # junction
    ])
    assert state_classes(obs, M).tolist() == list(range(len(STATE_CLASSES)))
    pred = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    target = np.array([1.5, 2.0, 2.0, 4.0, 8.0])
    out = one_step_error(pred, target, obs, M)
    assert out["onestep_mae"] == pytest.approx((0.5 + 0 + 1 + 0 + 3) / 5)
    assert out["onestep_mae_junction"] == pytest.approx(3.0)
    assert out["onestep_share_free"] == pytest.approx(0.2)
    # Invalid rows (terminal / truncated) are left out.
    keep = np.array([True, True, True, True, False])
    assert one_step_error(pred, target, obs, M, keep)["onestep_mae"] == pytest.approx(1.5 / 4)
    assert np.isnan(one_step_error(pred, target, obs, M, keep)["onestep_mae_junction"])


def test_every_state_class_has_a_registered_metric() -> None:
    # metric_registry spells the classes out (it imports no numpy); they must be these.
    from benchmark.metric_registry import METRICS

    assert {n for n in METRICS if n.startswith("onestep_mae_")} == {
        f"onestep_mae_{c}" for c in STATE_CLASSES}
