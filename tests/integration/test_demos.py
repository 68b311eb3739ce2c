"""Expert demonstrations: recording, validation, storage, determinism; trajectory metrics."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from benchmark.demos import DemonstrationError, Demonstrations, record
from benchmark.env.core import N_FEATURES, TrafficSim
from benchmark.experts import get_expert
from benchmark.experts.sumo_model import expert_route_file
from benchmark.metrics import trajectory_rmse


def _demos(sc, expert: str, seed: int, horizon: float = 120.0) -> Demonstrations:
    sim = TrafficSim(sc, seed=seed, horizon=horizon, controlled=False,
                     route_file=expert_route_file(sc, get_expert(expert)))
    try:
        return record(sim, meta={"expert": expert})
    finally:
        sim.close()


def _digest(folder: Path) -> str:
    return hashlib.sha256((folder / "arrays.npz").read_bytes()).hexdigest()


@pytest.mark.sumo
def test_same_seed_gives_identical_files(tiny_scenario, tmp_path: Path) -> None:
    a = _demos(tiny_scenario, "krauss-sanity", seed=7).save(tmp_path / "a")
    b = _demos(tiny_scenario, "krauss-sanity", seed=7).save(tmp_path / "b")
    c = _demos(tiny_scenario, "krauss-sanity", seed=8).save(tmp_path / "c")
    assert _digest(a) == _digest(b)
    assert _digest(a) != _digest(c)  # Krauss's sigma makes the seed matter


@pytest.mark.sumo
def test_a_cache_save_keeps_a_set_published_first(tiny_scenario, tmp_path: Path) -> None:
    # Two workers that record the same (keyed) set: the second keeps the first's files,
    # so a reader of the first is never left without them; an export replaces.
    first = _demos(tiny_scenario, "krauss-sanity", seed=7).save(tmp_path / "d")
    stamp = (first / "manifest.json").stat().st_mtime_ns
    other = _demos(tiny_scenario, "krauss-sanity", seed=8)
    assert other.save(tmp_path / "d", replace=False) == first
    assert (first / "manifest.json").stat().st_mtime_ns == stamp
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no tmp left
    other.save(tmp_path / "d")
    assert Demonstrations.load(first).n_rows == other.n_rows


@pytest.mark.sumo
def test_rows_are_consistent(tiny_scenario) -> None:
    d = _demos(tiny_scenario, "idm", seed=1)
    m = len(d.meta["lane_ids"])
    assert d.obs.shape == (d.n_rows, N_FEATURES + m)
    np.testing.assert_allclose(d.obs[:, m + 3], d.speed, atol=1e-5)
    tr = d.transitions()
    inner = ~d.terminal & ~d.truncated
    # The action is the next row's speed of the same vehicle.
    np.testing.assert_allclose(tr["next_obs"][inner, m + 3], d.action[inner], atol=1e-5)
    # Every vehicle's last row is terminal (left) or truncated (horizon), nothing else.
    last = np.zeros(d.n_rows, dtype=bool)
    order = np.lexsort((d.t, d.vehicle))
    v = d.vehicle[order]
    last[order[np.r_[v[1:] != v[:-1], True]]] = True
    assert np.array_equal(last, d.terminal | d.truncated)
    # The expert stays inside the tasks' dynamics (accel 2, decel 4 m/s^2).
    dv = d.action[inner] - d.speed[inner]
    assert dv.max() <= 2.0 + 1e-4 and dv.min() >= -4.0 - 1e-4


@pytest.mark.sumo
def test_deterministic_idm_expert_has_zero_noise_floor(tiny_scenario) -> None:
    a, b = _demos(tiny_scenario, "idm", seed=1), _demos(tiny_scenario, "idm", seed=2)
    r = trajectory_rmse(a.trajectory(), b.trajectory(), horizon=120, step_length=1.0,
                        n_vehicles=len(a.meta["vehicle_ids"]))
    assert r["rmse_position"] == 0.0 and r["rmse_speed"] == 0.0 and r["rmse_steps"] > 100


@pytest.mark.sumo
def test_load_validates(tiny_scenario, tmp_path: Path) -> None:
    folder = _demos(tiny_scenario, "idm", seed=1).save(tmp_path / "d")
    assert Demonstrations.load(folder).n_rows > 0
    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    (broken / "arrays.npz").write_bytes((broken / "arrays.npz").read_bytes()[:-10])
    with pytest.raises(DemonstrationError, match="sha256 does not match"):
        Demonstrations.load(broken)
    with pytest.raises(DemonstrationError, match="not a demonstration folder"):
        Demonstrations.load(tmp_path)


def test_container_checks_at_construction() -> None:
    k = 3
    good = dict(t=np.arange(k, dtype=float), vehicle=np.zeros(k, np.int32),
                lane=np.zeros(k, np.int32), position=np.zeros(k), speed=np.ones(k),
                obs=np.zeros((k, 12), np.float32), action=np.ones(k, np.float32),
                terminal=np.zeros(k, bool), truncated=np.zeros(k, bool))
    d = Demonstrations(**good, meta={"obs_dim": 12, "vehicle_ids": ["a"]})
    with pytest.raises(ValueError):
        d.speed[0] = 5.0  # frozen arrays
    with pytest.raises(DemonstrationError, match="field 'speed' has 2 rows, expected 3"):
        Demonstrations(**{**good, "speed": np.ones(2)})
    with pytest.raises(DemonstrationError, match="field 'action' contains NaN"):
        Demonstrations(**{**good, "action": np.array([1, np.nan, 1], np.float32)})
    with pytest.raises(DemonstrationError, match="obs_dim=13"):
        Demonstrations(**good, meta={"obs_dim": 13})
    with pytest.raises(DemonstrationError, match="'t' is not sorted"):
        Demonstrations(**{**good, "t": np.array([2.0, 1.0, 3.0])})


def test_rmse_counts_vehicles_present_in_one_run_only() -> None:
    """Exact values on a tiny hand-made pair of runs (see benchmark.metrics' docstring)."""
    # Expert: vehicle 0 at t=1..3 (pos 0, 10, 20), vehicle 1 at t=2..3 (pos 0, 5).
    exp = {"t": np.array([1, 2, 2, 3, 3.0]), "vehicle": np.array([0, 0, 1, 0, 1]),
           "position": np.array([0, 10, 0, 20, 5.0]), "speed": np.array([10, 10, 5, 10, 5.0])}
    # Sim: vehicle 0 identical; vehicle 1 never inserted (blocked at its entry).
    sim = {"t": np.array([1, 2, 3.0]), "vehicle": np.array([0, 0, 0]),
           "position": np.array([0, 10, 20.0]), "speed": np.array([10, 10, 10.0])}
    r = trajectory_rmse(exp, sim, horizon=3, step_length=1.0, n_vehicles=2)
    # t=1: 1 vehicle, error 0; t=2: 2 vehicles, pos errors (0, 0) speed (0, 5);
    # t=3: pos errors (0, 5), speed (0, 5).
    assert r["rmse_steps"] == 3
    assert r["rmse_position"] == pytest.approx((0 + 0 + np.sqrt(25 / 2)) / 3)
    assert r["rmse_speed"] == pytest.approx((0 + np.sqrt(25 / 2) + np.sqrt(25 / 2)) / 3)
    # A vehicle that left keeps its final position with speed 0.
    exp2 = {"t": np.array([1, 2.0]), "vehicle": np.array([0, 0]),
            "position": np.array([0, 10.0]), "speed": np.array([10, 10.0])}
    sim2 = {"t": np.array([1, 2, 3.0]), "vehicle": np.array([0, 0, 0]),
            "position": np.array([0, 10, 16.0]), "speed": np.array([10, 10, 6.0])}
    r2 = trajectory_rmse(exp2, sim2, horizon=3, step_length=1.0, n_vehicles=1)
    assert r2["rmse_position"] == pytest.approx(6 / 3)
    assert r2["rmse_speed"] == pytest.approx(6 / 3)
