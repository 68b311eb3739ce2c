"""Tests of benchmark.ngsim_map: NGSIM Lankershim tracks on the LA net, replayed as demos.

Every test runs on a small synthetic CSV in the NGSIM schema written by
``tests/ngsim_synth.write_lankershim_scene``: vehicles through two intersections (and a few
through one, turning), with the public file's quirks (duplicates, a Vehicle_ID reused in the
second period, shuffled rows, rows of other locations, gaps) and one vehicle per reason a
track cannot be mapped. Expected routes are written out edge by edge here, from the mapping
table in the module docstring, not computed by the code under test.
"""

from __future__ import annotations

import dataclasses
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ngsim_synth import SCENE_VEHICLES, write_lankershim_scene

import benchmark.ngsim_map as nm
import benchmark.ngsim_map.routes as nm_routes
from benchmark.demos import Demonstrations
from benchmark.ngsim import DOWNLOAD_HELP, NGSIM_ENV_VAR, read_ngsim
from benchmark.tasks import Task, load_tasks

TASK_ID = "la-ngsim/trajectory-v0"
#: Horizon of the end-to-end replay: covers the second period's vehicle (entry 960 s).
E2E_HORIZON = 975.0
#: Largest replayed-vs-recorded route position difference accepted (m). The synthetic
#: accelerations stay inside the task dynamics, so the replay should match to rounding.
REPLAY_TOL_M = 1e-3

#: Expected SUMO routes of the mappable scene vehicles (see the mapping table).
EXPECTED_ROUTES: dict[str, tuple[str, ...]] = {
    # NB through Int 2 and Int 3: from section 2's last edge to section 4's first.
    "101": ("-405366771", "-405366764", "-518178646", "-518178745", "-405366766", "-405366763",
            "-405366770", "-405366773", "-405367634"),
    # SB, left at Int 3 -> Int 3 east leg.
    "102": ("405367634", "-313036847"),
    # NB, left at Int 4 -> west leg branch b (D_Zone 208, node gneJ0).
    "114": ("-405367639", "506148923#0", "-209921197.0"),
    # Int 2 west leg, left onto Lankershim NB, through Int 3.
    "103": ("508815228", "-405366764", "-518178646", "-518178745", "-405366766", "-405366763",
            "-405366770", "-405366773", "-405367634"),
    # NB through Int 3.
    "104#0": ("-405366773", "-405367634"),
    # SB, right at Int 2 -> Int 2 west leg.
    "104#1": ("405366764", "508815234"),
    # NB through Int 3, first seen 200 ft before it (two edges of section 3).
    "109": ("-405366770", "-405366773", "-405367634"),
}
#: Index in the route of the edge at the first stop line, per vehicle.
APPROACH_END = {"101": 0, "102": 0, "114": 0, "103": 0, "104#0": 0, "104#1": 0, "109": 1}

pytestmark = pytest.mark.sumo  # the mapping reads the SUMO net (sumolib) of the LA scenario


# ---------------------------------------------------------------------------------------------
# Fixtures
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The synthetic CSV, its ground truth, and a private cache for this module."""
    folder = tmp_path_factory.mktemp("ngsim")
    path = folder / "lankershim.csv"
    truth = write_lankershim_scene(path)
    return {"path": path, "cache": folder / "cache", **truth}


@pytest.fixture(autouse=True)
def _private_cache(scene: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> None:
    # Mapping and demonstration caches of these tests live in tmp, never in .cache.
    # Set where it is read: the package only re-exports names, a copy there is never seen.
    monkeypatch.setattr(nm_routes, "CACHE_DIR", scene["cache"])


@pytest.fixture(scope="module")
def la() -> Any:
    from conftest import libsumo_unavailable_reason

    reason = libsumo_unavailable_reason()
    if reason is not None:
        pytest.skip(f"SUMO unavailable: {reason}")
    from benchmark.env.make import build

    return build("la-ngsim")


@pytest.fixture(scope="module")
def geo(la: Any) -> nm.NetGeometry:
    return nm.NetGeometry.from_net(la.net_file)


@pytest.fixture(scope="module")
def mapping(scene: dict[str, Any], geo: nm.NetGeometry
            ) -> tuple[dict[str, nm.MappedTrack], nm.MappingReport]:
    tracks, report = read_ngsim(scene["path"])
    mapped, mrep = nm.map_tracks(tracks, geo, t0_ms=report.period_start_ms[0])
    return {m.track_id: m for m in mapped}, mrep


@pytest.fixture(scope="module")
def task() -> Task:
    return load_tasks().get(TASK_ID)


# ---------------------------------------------------------------------------------------------
# The mapping table against the net
# ---------------------------------------------------------------------------------------------


def test_mapping_table_matches_the_net_geometry(la: Any, geo: nm.NetGeometry) -> None:
    """Int_ID 1-4 are the 4 signals, south to north, and each section chain runs between
    the right ones (what is checkable here; the NGSIM side of the table is not)."""
    from benchmark import sumo as _sumo

    net = _sumo.sumolib().net.readNet(str(la.net_file))
    tls = {t.getID() for t in net.getTrafficLights()}
    assert set(nm.INTERSECTION_NODES.values()) == tls
    ys = [net.getNode(nm.INTERSECTION_NODES[k]).getCoord()[1] for k in (1, 2, 3, 4)]
    assert ys == sorted(ys), "Int_ID 1-4 must run south (small y) to north"
    for k in (1, 2, 3, 4):
        node = nm.INTERSECTION_NODES[k]
        assert net.getEdge(nm.NB_SECTIONS[k][-1]).getToNode().getID() == node
        assert net.getEdge(nm.NB_SECTIONS[k + 1][0]).getFromNode().getID() == node
        assert net.getEdge(nm.SB_SECTIONS[k + 1][-1]).getToNode().getID() == node
        assert net.getEdge(nm.SB_SECTIONS[k][0]).getFromNode().getID() == node
    for (k, _side), leg in nm.CROSS_LEGS.items():
        node = nm.INTERSECTION_NODES[k]
        for chain in leg["in"].values():
            assert net.getEdge(chain[-1]).getToNode().getID() == node
        for chain in leg["out"].values():
            assert net.getEdge(chain[0]).getFromNode().getID() == node
    # Sections 1 and 5 are the net's own ends (single road to a fringe node).
    assert geo.chain_length(nm.NB_SECTIONS[3]) > 100.0


def test_zones_cover_each_leg_both_ways() -> None:
    origins = {z.leg for n, z in nm.ZONES.items() if n // 100 == 1}
    destinations = {z.leg for n, z in nm.ZONES.items() if n // 100 == 2}
    legs = {"S", "N", *nm.CROSS_LEGS}
    assert origins == destinations == legs
    for n in range(1, 11):
        assert nm.ZONES[100 + n] == nm.ZONES[200 + n]


# ---------------------------------------------------------------------------------------------
# Mapping known vehicles
# ---------------------------------------------------------------------------------------------


def test_routes_of_known_vehicles(mapping: tuple[dict[str, nm.MappedTrack], Any]) -> None:
    mapped, _ = mapping
    assert set(mapped) == set(EXPECTED_ROUTES)
    for tid, edges in EXPECTED_ROUTES.items():
        assert mapped[tid].edges == edges, tid
    assert [v.describe() for v in mapped["101"].visits] == [
        "Int 2 NB through -> NB", "Int 3 NB through -> NB"]
    assert [v.describe() for v in mapped["103"].visits] == [
        "Int 2 EB left -> NB", "Int 3 NB through -> NB"]
    assert [v.describe() for v in mapped["102"].visits] == ["Int 3 SB left -> EB"]
    assert [v.describe() for v in mapped["104#1"].visits] == ["Int 2 SB right -> WB"]


def test_entry_times_positions_and_speeds_exact(
        scene: dict[str, Any], mapping: tuple[dict[str, nm.MappedTrack], Any]) -> None:
    mapped, _ = mapping
    truth = scene["tracks"]
    # Both periods on one clock: 104#1 (second period, first frame of that period) enters
    # 15 min + 60 s after the first period's first frame.
    assert mapped["101"].entry_time == 0.0
    assert mapped["102"].entry_time == 4.0
    assert mapped["103"].entry_time == 30.0
    assert mapped["104#0"].entry_time == 60.0
    assert mapped["104#1"].entry_time == 960.0
    for tid, m in mapped.items():
        t = truth[tid]
        assert m.entry_time == t["entry_time"], tid
        np.testing.assert_allclose(m.speed, t["speed_mps"], rtol=0, atol=1e-12, err_msg=tid)
        # Route position: from the recorded speeds, Euler as SUMO, 0 at the first frame.
        np.testing.assert_allclose(m.position, t["position_m"], rtol=0, atol=1e-9, err_msg=tid)
        assert m.position[0] == 0.0
    assert mapped["109"].filled_frames == 3
    assert sum(m.filled_frames for m in mapped.values()) == 3


def test_depart_and_arrival_positions(
        scene: dict[str, Any], geo: nm.NetGeometry,
        mapping: tuple[dict[str, nm.MappedTrack], Any]) -> None:
    """departPos: the SUMO distance to the first stop line is the recorded distance to the
    first intersection. arrivalPos: the SUMO route from departPos is the recorded distance
    long, unless the last movement needs more (extension) or the route is too short."""
    mapped, _ = mapping
    for tid, m in mapped.items():
        t = scene["tracks"][tid]
        j = APPROACH_END[tid]
        to_stop = geo.chain_length(m.edges[: j + 1]) - m.depart_pos
        assert to_stop == pytest.approx(t["position_m"][t["entries"][0]], abs=1e-9), tid
        assert m.depart_shortfall == 0.0 and m.arrival_overshoot == 0.0, tid
        driven = geo.chain_length(m.edges) - geo.edge_length[m.edges[-1]] + m.arrival_pos \
            - m.depart_pos
        assert driven == pytest.approx(t["position_m"][-1] + nm.ARRIVAL_MARGIN
                                       + m.arrival_extension, abs=1e-9), tid
    # One intersection: the recorded distance fits exactly. Two: SUMO's section 3 and
    # junctions are longer than the scene's, so the route runs on past the record.
    for tid in ("114", "104#0", "109", "104#1"):
        assert mapped[tid].arrival_extension == 0.0, tid
    for tid in ("101", "103"):
        assert mapped[tid].arrival_extension > 1.0, tid


def test_unmappable_vehicles_are_reported_with_their_reason(
        scene: dict[str, Any], mapping: tuple[dict[str, nm.MappedTrack], nm.MappingReport]
) -> None:
    mapped, report = mapping
    truth = scene["tracks"]
    expected = {tid: t["expect"] for tid, t in truth.items() if t["expect"] != "mapped"}
    got = {u.track_id: u.reason for u in report.unmapped}
    assert got == expected
    # Nothing is lost: every track read is either mapped or reported.
    assert report.tracks == len(truth) == report.mapped + len(report.unmapped)
    assert report.reasons == {r: 1 for r in expected.values()}
    detail = {u.track_id: u.detail for u in report.unmapped}
    assert detail["105"] == "O_Zone 999 is not in the mapping table (ZONES)"
    assert detail["106"] == ("Int 1 NB left -> WB: the net has no Int 1 west leg to leave "
                             "Int 1 by")
    assert detail["107"] == "5 frame(s), fewer than 10"
    assert detail["108"].startswith("20 missing frames (2 s) after frame ")
    assert detail["110"] == ("NB in section 3 then Int 2: a NB approach to Int 2 comes from "
                             "section 2")
    assert detail["111"].startswith("D_Zone 203 (Int 2 west leg) cannot be reached after")
    assert "summary" not in report.to_dict()
    assert report.summary().startswith("7 of 14 NGSIM tracks mapped to the LA net; not mapped:")


def test_reader_quirks_do_not_reach_the_mapping(
        scene: dict[str, Any], mapping: tuple[dict[str, nm.MappedTrack], Any]) -> None:
    mapped, _ = mapping
    # The reused Vehicle_ID 104 became two vehicles, one per period; duplicates and other
    # locations' rows left no trace (frame counts equal the truth's).
    assert mapped["104#0"].period == 0 and mapped["104#1"].period == 1
    assert mapped["104#0"].vehicle_id == mapped["104#1"].vehicle_id == 104
    for tid, m in mapped.items():
        assert m.n_frames == len(scene["tracks"][tid]["speed_mps"]), tid


def test_zone_picks_the_branch_of_a_leg(
        scene: dict[str, Any], geo: nm.NetGeometry) -> None:
    tracks, report = read_ngsim(scene["path"])
    track = next(t for t in tracks if t.track_id == "114")
    t0 = report.period_start_ms[0]
    b = nm.map_track(track, geo, t0_ms=t0)
    a = nm.map_track(dataclasses.replace(track, d_zone=207), geo, t0_ms=t0)
    assert b.edges[-1] == "-209921197.0" and a.edges[-1] == "506148923#1"
    with pytest.raises(nm.UnmappableTrack, match="cannot be reached after") as info:
        nm.map_track(dataclasses.replace(track, d_zone=209), geo, t0_ms=t0)
    assert info.value.reason == "zone contradicts path"


def test_unlocated_frames_bridged_only_inside_one_place(
        scene: dict[str, Any], geo: nm.NetGeometry) -> None:
    tracks, report = read_ngsim(scene["path"])
    track = next(t for t in tracks if t.track_id == "101")
    t0 = report.period_start_ms[0]
    entry = scene["tracks"]["101"]["entries"][0]
    # Two frames with an empty Int_ID inside section 3: the vehicle was there all along.
    inside = track.int_id.copy()
    inside[entry + 40 : entry + 42] = -1
    m = nm.map_track(dataclasses.replace(track, int_id=inside), geo, t0_ms=t0)
    assert m.edges == EXPECTED_ROUTES["101"]
    # The same across the boundary of section 2 and Int 2: where it was is unknown.
    across = track.int_id.copy()
    across[entry - 1 : entry + 1] = -1
    with pytest.raises(nm.UnmappableTrack, match="locate no part of the arterial") as info:
        nm.map_track(dataclasses.replace(track, int_id=across), geo, t0_ms=t0)
    assert info.value.reason == "unknown location"


def test_periods_can_be_selected(scene: dict[str, Any], geo: nm.NetGeometry) -> None:
    tracks, report = read_ngsim(scene["path"])
    mapped, rep = nm.map_tracks(tracks, geo, t0_ms=report.period_start_ms[0], periods=[0])
    assert "104#1" not in {m.track_id for m in mapped}
    assert rep.reasons["other period"] == 1


def test_route_file(tmp_path: Path, mapping: tuple[dict[str, nm.MappedTrack], Any]) -> None:
    mapped, _ = mapping
    path = nm.write_routes(list(mapped.values()), tmp_path / "r.rou.xml")
    root = ET.parse(path).getroot()
    vehicles = root.findall("vehicle")
    assert [v.get("id") for v in vehicles] == ["101", "102", "114", "103", "104#0", "109",
                                              "104#1"]
    departs = [float(v.get("depart")) for v in vehicles]
    assert departs == sorted(departs)
    v = vehicles[0]
    assert v.find("route").get("edges") == " ".join(EXPECTED_ROUTES["101"])
    assert float(v.get("departSpeed")) == pytest.approx(mapped["101"].speed[0], abs=1e-6)
    assert float(v.get("departPos")) == pytest.approx(mapped["101"].depart_pos, abs=1e-3)
    assert v.get("insertionChecks") == "none" and v.get("departLane") == "best"
    types = {t.get("id"): t for t in root.findall("vType")}
    t = types[v.get("type")]
    assert float(t.get("length")) == pytest.approx(15.5 * 0.3048, abs=1e-3)
    assert float(t.get("maxSpeed")) == nm.V_MAX


# ---------------------------------------------------------------------------------------------
# Replay and demonstrations
# ---------------------------------------------------------------------------------------------


def test_replay_policy_open_loop_follows_the_record() -> None:
    table = {"a": (0.0, np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.2, 0.5]))}
    pol = nm.ReplayPolicy(table)
    obs = np.zeros((1, 4))
    assert [float(pol(obs, ["a"])[0]) for _ in range(4)] == [2.0, 3.0, 3.0, 3.0]
    with pytest.raises(KeyError, match="not an NGSIM track"):
        pol(obs, ["b"])
    # With positions it steers onto the recorded position (here 0.1 m behind: +1 m/s).
    pol = nm.ReplayPolicy(table, positions=lambda: np.array([0.0]))
    pol(obs, ["a"])
    assert float(pol.act(obs, ["a"])[0]) == pytest.approx((0.5 - 0.0) / 0.1)


def test_end_to_end_demonstrations(scene: dict[str, Any], la: Any, task: Task,
                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """Replay at 0.1 s in SUMO: validated demonstrations whose positions/speeds/actions are
    the record, the replay within REPLAY_TOL_M of it, cached on the second call."""
    from benchmark.experts import demonstrations_for, task_route_file

    monkeypatch.setenv(NGSIM_ENV_VAR, str(scene["path"]))
    demos = demonstrations_for(task, E2E_HORIZON, 7, scenario=la)
    assert isinstance(demos, Demonstrations) and demos.source  # loaded and validated
    meta = demos.meta
    ids = meta["vehicle_ids"]
    assert ids == ["101", "102", "114", "103", "104#0", "109", "104#1"]
    assert meta["step_length"] == pytest.approx(0.1) and meta["expert"]["name"] == "ngsim"
    assert task_route_file(task, la).name == "routes.rou.xml"
    assert nm.task_base_route_file(task, la) == task_route_file(task, la)
    assert nm.task_base_route_file(load_tasks().get("la/trajectory-v0"), la) == la.route_file
    truth = scene["tracks"]
    for i, tid in enumerate(ids):
        rows = demos.vehicle == i
        t = demos.t[rows]
        k = np.rint((t - truth[tid]["entry_time"]) / 0.1).astype(int) - 1
        assert k[0] == 0, tid  # on time: frame 0 one step after depart
        pos = np.asarray(truth[tid]["position_m"])
        spd = np.asarray(truth[tid]["speed_mps"])
        np.testing.assert_allclose(demos.position[rows], pos[k], atol=1e-12, err_msg=tid)
        np.testing.assert_allclose(demos.speed[rows], spd[k], atol=1e-12, err_msg=tid)
        nxt = np.minimum(k + 1, len(spd) - 1)
        np.testing.assert_allclose(demos.action[rows], spd[nxt], atol=1e-5, err_msg=tid)
        assert demos.terminal[rows][-1] and not demos.terminal[rows][:-1].any()
    replay = meta["ngsim"]["replay"]
    assert replay["position_error_max"] <= REPLAY_TOL_M
    assert replay["speed_error_max"] <= 1e-5
    assert replay["vehicles_replayed"] == 7 and replay["stats"]["teleports"] == 0
    assert replay["replayed_rows_before_record"] == 0
    # The SUMO routes are not the real street lengths: some records outlast the SUMO route,
    # some are outlasted by it; both are counted, and nearly every frame is replayed.
    assert replay["rows"] == demos.n_rows
    assert replay["rows"] + replay["recorded_frames_not_replayed"] == \
        replay["recorded_frames_due"]
    assert replay["recorded_frames_not_replayed"] == 0  # no SUMO route is too short here
    assert replay["replayed_rows_after_record"] > 0  # 101 and 103 drive on past theirs
    assert meta["ngsim"]["unmapped_reasons"]["unknown zone"] == 1
    # Observations are the environment's: the speed feature is the replayed speed.
    n_lanes = len(meta["lane_ids"])
    np.testing.assert_allclose(demos.obs[:, n_lanes + 3], demos.speed, atol=1e-4)
    # Cached: the second call loads the same folder.
    again = demonstrations_for(task, E2E_HORIZON, 7, scenario=la)
    assert again.source == demos.source
    report = json.loads(Path(meta["ngsim"]["mapping_report"]).read_text())
    assert {u["track_id"] for u in report["unmapped"]} == {
        tid for tid, t in truth.items() if t["expect"] != "mapped"}


def test_cache_keys_hash_the_code_that_makes_them() -> None:
    # The mapping cache is keyed on the import closure of routes.py, the demonstrations on
    # that of replay.py: every module that shapes them must be in it, or an edit there
    # would not invalidate them.
    from benchmark.versioning import module_closure

    folder = Path(nm.__file__).resolve().parent
    names = lambda f: {p.relative_to(folder.parent).as_posix()  # noqa: E731
                       for p in module_closure(folder / f)}
    assert {"ngsim.py", "ngsim_map/mapping.py", "ngsim_map/routes.py"} <= names("routes.py")
    assert {"ngsim.py", "ngsim_map/mapping.py", "ngsim_map/routes.py", "ngsim_map/replay.py",
            "demos.py", "env/core.py"} <= names("replay.py")


def test_prepare_is_cached_per_file(scene: dict[str, Any], la: Any,
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    first = nm.prepare(la, path=scene["path"])

    def no_read(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the CSV was read again")

    monkeypatch.setattr("benchmark.ngsim.read_ngsim", no_read)
    second = nm.prepare(la, path=scene["path"])
    assert second.folder == first.folder and set(second.table) == set(EXPECTED_ROUTES)
    assert first.source["size"] == scene["path"].stat().st_size


# ---------------------------------------------------------------------------------------------
# The task and its availability
# ---------------------------------------------------------------------------------------------


def test_the_task(task: Task) -> None:
    assert (task.dataset, task.protocol, task.expert) == ("la-ngsim", "trajectory", "ngsim")
    assert task.step_length == pytest.approx(0.1)
    assert [task.profile(p).horizon for p in ("smoke", "ci", "paper")] == [10, 60, 1800]
    assert [task.horizon_steps(p) for p in ("smoke", "ci", "paper")] == [100, 600, 18000]
    # The paper profile's 9 seeds (tasks.yaml): the fewest that can decide a table's claims.
    assert [task.profile(p).seeds for p in ("smoke", "ci", "paper")] == [1, 2, 9]
    default_la = load_tasks().get("la/trajectory-v0")
    assert default_la.expert == "idm" and default_la.step_length == 1.0


@pytest.mark.parametrize("change, message", [
    # (the reward protocols' own check fires first; ngsim's guards future protocols)
    ({"protocol": "reward-recovery"}, "needs expert 'reward-optimal'"),
    ({"dataset": "la", "id": "la/x-v0"}, "expert 'ngsim' needs dataset 'la-ngsim'"),
    ({"step_length": 1.0}, "step_length must be 0.1"),
])
def test_ngsim_expert_is_validated(task: Task, change: dict[str, Any], message: str) -> None:
    data = {**task.model_dump(mode="json"), **change}
    with pytest.raises(ValueError, match=message):
        Task.model_validate(data)


def test_unavailable_without_the_file(task: Task, scene: dict[str, Any], tmp_path: Path,
                                      la: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    from benchmark.experts import demonstrations_for
    from benchmark.ngsim import NgsimDataMissing

    monkeypatch.delenv(NGSIM_ENV_VAR, raising=False)
    why = nm.ngsim_task_unavailable_reason(task)
    assert why.startswith(f"no NGSIM CSV given and {NGSIM_ENV_VAR} is not set.")
    assert DOWNLOAD_HELP in why
    # Run anyway, it fails at once with the same help (never with an empty result).
    with pytest.raises(NgsimDataMissing, match="data.transportation.gov"):
        demonstrations_for(task, 10.0, 1, scenario=la)
    monkeypatch.setenv(NGSIM_ENV_VAR, str(tmp_path / "missing.csv"))
    assert DOWNLOAD_HELP in nm.ngsim_task_unavailable_reason(task)
    monkeypatch.setenv(NGSIM_ENV_VAR, str(scene["path"]))
    assert nm.ngsim_task_unavailable_reason(task) == ""
    # A path option wins over the variable.
    assert nm.ngsim_task_unavailable_reason(task, path=tmp_path / "nope.csv") != ""
    assert nm.ngsim_task_unavailable_reason(load_tasks().get("la/trajectory-v0")) == ""


# ---------------------------------------------------------------------------------------------
# One method through the runner
# ---------------------------------------------------------------------------------------------


def _plan(**kwargs: Any) -> tuple[list[Any], list[Any]]:
    """runner.plan() plus the availability check the runner will call (not wired yet)."""
    from benchmark.run.plan import plan
    from benchmark.run.spec import SkippedCell

    runs, skipped = plan(**kwargs)
    registry = kwargs["registry"]
    keep = []
    for r in runs:
        why = nm.ngsim_task_unavailable_reason(registry.get(r.spec.task_id))
        if why:
            skipped.append(SkippedCell(r.spec.task_id, r.spec.method, why))
        else:
            keep.append(r)
    return keep, skipped


@pytest.fixture
def _restore_process_state(restore_process_state_each: None) -> None:
    """execute() sets SIGALRM, the global numpy seed and torch's threads: undo them
    (tests/conftest.py)."""


@pytest.mark.usefixtures("_restore_process_state")
def test_bc_smoke_run_through_the_runner(scene: dict[str, Any], la: Any, tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from benchmark.plugins import discover
    from benchmark.run.worker import execute

    args = {"registry": load_tasks(), "plugins": discover(), "profile": "smoke",
            "tasks": [TASK_ID], "methods": ["BC"], "results": tmp_path / "results"}
    monkeypatch.delenv(NGSIM_ENV_VAR, raising=False)
    runs, skipped = _plan(**args)
    assert runs == [] and len(skipped) == 1 and DOWNLOAD_HELP in skipped[0].reason

    monkeypatch.setenv(NGSIM_ENV_VAR, str(scene["path"]))
    runs, skipped = _plan(**args)
    assert len(runs) == 1 and skipped == []
    man = execute(runs[0].spec)
    assert man["status"] == "finished", man.get("traceback") or man.get("error")
    m = man["metrics"]
    assert math.isfinite(m["rmse_position"]) and math.isfinite(m["rmse_speed"])
    assert man["demonstrations"]["rows"] > 0
    assert man["demonstrations"]["source"].startswith(str(scene["cache"]))
    # The evaluation drove the NGSIM vehicles (the scene's first 10 s: 101, 102, 114).
    traj = np.load(Path(runs[0].spec.run_dir) / "trajectory.npz")
    assert set(np.unique(traj["vehicle"]).tolist()) == {0, 1, 2}
    assert len(SCENE_VEHICLES) == 14
