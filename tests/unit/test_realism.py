"""The distributional realism metrics (``benchmark/realism.py``): each distance against a value
known by hand, each feature extractor on a hand-made trajectory, the composite, and the
toy simulation's log against its demonstrations (no SUMO)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

from benchmark import realism
from benchmark.demos import record
from benchmark.env.core import FAR
from benchmark.env.make import build
from benchmark.env.toy import ToySim
from benchmark.metric_registry import METRICS
from benchmark.realism import (
    FEATURES,
    approach_of_lanes,
    composite,
    energy_distance,
    features,
    ks_statistic,
    realism_metrics,
    wasserstein1,
)

# -- distances ---------------------------------------------------------------------------------


@pytest.mark.parametrize("c", [0.0, 0.5, 3.0, -7.25])
def test_w1_of_a_sample_and_its_shift_is_the_shift(c: float) -> None:
    a = np.random.default_rng(0).normal(size=200)
    assert wasserstein1(a, a + c) == pytest.approx(abs(c), abs=1e-12)
    assert wasserstein1(a + c, a) == pytest.approx(abs(c), abs=1e-12)


def test_w1_of_unequal_sizes_by_hand() -> None:
    # [0, 1] against [0]: half the mass moves 1 -> 0.
    assert wasserstein1(np.array([0.0, 1.0]), np.array([0.0])) == pytest.approx(0.5)


def test_ks_of_disjoint_supports_is_one_and_of_a_sample_with_itself_zero() -> None:
    assert ks_statistic(np.array([0.0, 1.0, 2.0]), np.array([5.0, 6.0])) == 1.0
    a = np.array([3.0, 1.0, 2.0, 2.0])
    assert ks_statistic(a, a.copy()) == 0.0
    # [0 1 2 3] vs [2 3 4 5]: at x in [1, 2) F_a = 1/2, F_b = 0.
    assert ks_statistic(np.arange(4.0), np.arange(2.0, 6.0)) == pytest.approx(0.5)


def test_energy_distance_of_small_samples_by_hand() -> None:
    # One point each, 1 apart: 2 E|X-Y| - E|X-X'| - E|Y-Y'| = 2, so the distance is sqrt 2.
    assert energy_distance(np.array([0.0]), np.array([1.0])) == pytest.approx(np.sqrt(2.0))
    # {0, 2} against {1}: E|X-Y| = 1, E|X-X'| = (0 + 2 + 2 + 0) / 4 = 1, E|Y-Y'| = 0 -> 1.
    assert energy_distance(np.array([0.0, 2.0]), np.array([1.0])) == pytest.approx(1.0)
    a = np.array([1.0, 4.0, 4.0])
    assert energy_distance(a, a) == 0.0


def test_distances_agree_with_scipy_on_random_samples() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.gamma(2.0, size=300), rng.normal(1.5, 1.0, size=170)
    assert wasserstein1(a, b) == pytest.approx(scipy.stats.wasserstein_distance(a, b), rel=1e-10)
    assert ks_statistic(a, b) == pytest.approx(scipy.stats.ks_2samp(a, b).statistic, rel=1e-12)
    assert energy_distance(a, b) == pytest.approx(scipy.stats.energy_distance(a, b), rel=1e-10)


def test_an_empty_sample_has_no_distance() -> None:
    for f in (wasserstein1, ks_statistic, energy_distance):
        assert np.isnan(f(np.zeros(0), np.array([1.0])))
        assert np.isnan(f(np.array([1.0]), np.zeros(0)))


# -- feature extractors on a hand-made trajectory ----------------------------------------------

LANES = ["a_0", "a_1", "b_0"]  # edge a (two lanes) ends at a signal, edge b does not


def _traj() -> dict[str, np.ndarray]:
    """Vehicle 0 (t = 1..6) brakes to a halt on a_0, creeps on a_1 (a lane change on the
    approach), moves, halts again, and crosses onto b at t = 6. Vehicle 1 (t = 3..4) drives
    on b at 5 m/s; its row at t = 7 lies past the horizon of 6 s."""
    rows = [  # t, vehicle, speed, lane, gap
        (1, 0, 2.0, 0, 4.0), (2, 0, 0.0, 0, FAR), (3, 0, 0.05, 1, FAR), (4, 0, 3.0, 1, 6.0),
        (5, 0, 0.0, 1, 1.0), (6, 0, 4.0, 2, FAR),
        (3, 1, 5.0, 2, 10.0), (4, 1, 5.0, 2, FAR), (7, 1, 0.0, 2, 3.0),
    ]
    rows.sort(key=lambda r: (r[0], r[1]))  # as a log stores them: by time
    t, v, s, ln, g = (np.array(c) for c in zip(*rows, strict=True))
    return {"t": t.astype(float), "vehicle": v.astype(np.int32), "position": np.zeros(len(t)),
            "speed": s.astype(float), "lane": ln.astype(np.int32), "gap": g.astype(float)}


def _features(cycle: float) -> dict[str, np.ndarray]:
    approach, cycles = approach_of_lanes(LANES, {0: cycle, 1: cycle})
    return features(_traj(), horizon=6.0, step_length=1.0, approach=approach, cycles=cycles)


def test_lanes_of_one_edge_form_one_approach() -> None:
    approach, cycles = approach_of_lanes(LANES, {0: 40.0, 1: 40.0})
    assert approach.tolist() == [0, 0, -1] and cycles.tolist() == [40.0]


def test_travel_time_speed_and_headway() -> None:
    f = _features(10.0)
    # Steps present x step length, the row past the horizon dropped.
    assert sorted(f["travel_time"].tolist()) == [2.0, 6.0]
    assert sorted(f["speed"].tolist()) == sorted([2.0, 0.0, 0.05, 3.0, 0.0, 4.0, 5.0, 5.0])
    # gap / speed where a leader is within FAR and the vehicle moves at >= 1 m/s:
    # 4 / 2 (t=1), 6 / 3 (t=4), 10 / 5 (vehicle 1, t=3); the halted t=5 row is left out.
    np.testing.assert_allclose(np.sort(f["headway"]), [2.0, 2.0, 2.0])


def test_stops_and_stop_time_per_vehicle() -> None:
    f = _features(10.0)
    # Vehicle 0 halts at t = 2-3 (0 and 0.05 m/s: one stop) and at t = 5: two stops, 3 s.
    assert f["stops"].tolist() == [2.0, 0.0]
    assert f["stop_time"].tolist() == [3.0, 0.0]


def test_acceleration_and_jerk_within_each_vehicle() -> None:
    f = _features(10.0)
    acc0 = [-2.0, 0.05, 2.95, -3.0, 4.0]
    np.testing.assert_allclose(np.sort(f["accel"]), np.sort(acc0 + [0.0]))
    np.testing.assert_allclose(np.sort(f["jerk"]), np.sort(np.diff(acc0)))


def test_queue_per_approach_and_step() -> None:
    # Halted on edge a at t = 2 (a_0), 3 (a_1, 0.05 < 0.1 m/s), 5; vehicle 1 is on b.
    assert _features(10.0)["queue"].tolist() == [0.0, 1.0, 1.0, 0.0, 1.0, 0.0]


def test_throughput_per_approach_and_cycle() -> None:
    # Vehicle 0 leaves edge a during the step to t = 6; its lane change a_0 -> a_1 is no
    # departure. A 10 s cycle is longer than the horizon: one short window.
    assert _features(10.0)["throughput"].tolist() == [1.0]
    # 3 s cycles: windows (0, 3] and (3, 6]; the departure falls in the second.
    assert _features(3.0)["throughput"].tolist() == [0.0, 1.0]


def test_no_signal_gives_no_queue_or_throughput_sample() -> None:
    approach, cycles = approach_of_lanes(LANES, {})
    f = features(_traj(), horizon=6.0, step_length=1.0, approach=approach, cycles=cycles)
    assert len(f["queue"]) == 0 and len(f["throughput"]) == 0


# -- the composite and the run's metrics -------------------------------------------------------


def test_composite_is_the_weighted_mean_of_w1_over_scale() -> None:
    w1 = {f.name: f.scale * (i + 1) for i, f in enumerate(FEATURES)}  # feature i: i + 1 scales
    weights = np.array([f.weight for f in FEATURES])
    expected = float(np.sum(weights * np.arange(1, len(FEATURES) + 1)) / weights.sum())
    assert composite(w1) == pytest.approx(expected)
    # A feature the expert has no sample of is left out for everyone.
    has = {f.name: f.name != "queue" for f in FEATURES}
    w1_nan_queue = {**w1, "queue": float("nan")}
    keep = np.array([f.name != "queue" for f in FEATURES])
    expected_wo = float(np.sum((weights * np.arange(1, len(FEATURES) + 1))[keep])
                        / weights[keep].sum())
    assert composite(w1_nan_queue, has) == pytest.approx(expected_wo)
    # A feature the expert has and the run has not: the run cannot be judged.
    assert np.isnan(composite(w1_nan_queue))


def test_a_run_against_itself_scores_zero_and_every_metric_is_registered() -> None:
    out = realism_metrics(_traj(), _traj(), horizon=6.0, step_length=1.0, lane_ids=LANES,
                          signal_cycles={0: 3.0, 1: 3.0})
    assert set(out) <= set(METRICS)
    assert len(out) == len(FEATURES) * len(realism.DISTANCES) + 1
    assert all(v == 0.0 for v in out.values()), out


def test_a_slower_run_is_further_from_the_expert() -> None:
    slow = _traj()
    slow["speed"] = slow["speed"] * 0.5
    out = realism_metrics(_traj(), slow, horizon=6.0, step_length=1.0, lane_ids=LANES,
                          signal_cycles={0: 3.0, 1: 3.0})
    # Mean speed halves: W1 of speeds is the mean of |v - v/2| over the sorted samples.
    assert out["realism_w1_speed"] == pytest.approx(np.mean([2, 0, 0.05, 3, 0, 4, 5, 5]) / 2)
    assert out["realism_score"] > 0.0


def test_no_leader_gap_is_the_observation_cap() -> None:
    assert realism.NO_LEADER_GAP == FAR


def test_toy_log_reads_as_its_demonstrations() -> None:
    """The evaluation log and the demonstrations carry the same columns, with the same values,
    for the same run: what the realism metrics compare is derived in one way for both."""
    scenario = build("toy")
    demos = record(ToySim(scenario, seed=3, horizon=60.0, controlled=False))
    sim = ToySim(scenario, seed=3, horizon=60.0, controlled=False)
    sim.reset()
    while not sim.done:
        sim.step(None)
    log, expert = sim.log.arrays(), demos.trajectory()
    assert set(log) == set(expert)
    for k in log:
        np.testing.assert_array_equal(log[k], expert[k], err_msg=k)
    assert (log["gap"] < FAR).any() and sim.signal_cycles()  # leaders and a signal were seen


def test_fundamental_diagram_by_edies_definitions() -> None:
    # One vehicle on a 100 m lane for the whole 10 s window at 5 m/s: k = 10 s / (100 m x 10 s)
    # = 10 veh/km and q = 50 m / (100 m x 10 s) = 180 veh/h (= k x 18 km/h); a second lane
    # nobody drove on and a lane of unknown length give no point.
    n = 10
    traj = {"t": np.arange(1.0, n + 1), "vehicle": np.zeros(n, dtype=np.int32),
            "speed": np.full(n, 5.0), "lane": np.zeros(n, dtype=np.int32)}
    traj_unknown = {k: np.r_[v, v] for k, v in traj.items()}
    traj_unknown["lane"][n:] = 2
    traj_unknown["vehicle"][n:] = 1
    lengths = np.array([100.0, 50.0, np.nan])
    k, q = realism.fundamental_diagram(traj_unknown, lengths=lengths, horizon=10.0,
                                       step_length=1.0, window=10.0)
    np.testing.assert_allclose(k, [10.0])
    np.testing.assert_allclose(q, [180.0])
    # Two 5 s windows: the same point twice.
    k, q = realism.fundamental_diagram(traj, lengths=lengths, horizon=10.0, step_length=1.0,
                                       window=5.0)
    np.testing.assert_allclose(k, [10.0, 10.0])
    np.testing.assert_allclose(q, [180.0, 180.0])


def test_lane_lengths_from_observations() -> None:
    obs = np.array([[0.0, 120.0], [0.0, 80.0], [0.0, 120.0]])
    out = realism.lane_lengths(obs, np.array([0, 2, 0]), 3, 1)
    assert out[0] == 120.0 and np.isnan(out[1]) and out[2] == 80.0


def test_readme_states_the_composite_scales_and_weights() -> None:
    """The README's table of realism features is the code's: same features, scales, weights."""
    from helpers import REPO

    text = (REPO / "README.md").read_text()
    for f in FEATURES:
        row = next((ln for ln in text.splitlines() if ln.startswith(f"| `{f.name}` |")), None)
        assert row is not None, f"README has no row for realism feature {f.name!r}"
        cells = [c.strip() for c in row.strip("|").split("|")]
        scale = f"{f.scale:g} {f.unit}".strip()
        assert cells[2] == scale and cells[3] == f"{f.weight:g}", (row, scale, f.weight)


def test_a_run_with_no_vehicles_cannot_be_judged() -> None:
    empty = {k: v[:0] for k, v in _traj().items()}
    out = realism_metrics(_traj(), empty, horizon=6.0, step_length=1.0, lane_ids=LANES,
                          signal_cycles={0: 3.0, 1: 3.0})
    # Queue and throughput are still measured (zeros on the approach); the rest has no sample.
    assert np.isnan(out["realism_w1_speed"]) and np.isnan(out["realism_score"])
    assert out["realism_w1_queue"] == pytest.approx(0.5)  # expert: three 1s in six steps
