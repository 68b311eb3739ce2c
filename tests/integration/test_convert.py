"""CityFlow -> SUMO converter: hand-made 1x1 and 1x2 (sparse route) files, and all five datasets."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from benchmark import synthetic
from benchmark.convert import ConversionError, convert, load_cityflow
from benchmark.datasets import DATASETS, DatasetError, get_dataset
from benchmark.env.make import build, validate
from benchmark.scenario import build_from_files

pytestmark = pytest.mark.sumo


def _write(tmp: Path, roadnet: dict, flow: list) -> tuple[Path, Path]:
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "roadnet.json").write_text(json.dumps(roadnet))
    (tmp / "flow.json").write_text(json.dumps(flow))
    return tmp / "roadnet.json", tmp / "flow.json"


def test_1x1_lanes_links_and_signal_program(tmp_path: Path) -> None:
    rn, fl = _write(tmp_path / "in", synthetic.grid(1), synthetic.flow(1, n=30))
    summary = convert(rn, fl, tmp_path / "out")
    assert summary["lanes"] == 16 and summary["signals"] == 1 and summary["vehicles"] == 30
    net = ET.parse(tmp_path / "out" / "net.net.xml").getroot()
    # SUMO lane j is CityFlow lane n-1-j: lefts (CityFlow lane 0) leave from SUMO lane 1.
    cons = [c for c in net.iter("connection") if c.get("from") == "road_0_1_0"
            and not c.get("from").startswith(":")]
    turn_of = {c.get("to"): c.get("fromLane") for c in cons if c.get("via")}
    assert turn_of["road_1_1_1"] == "1"   # left turn north, from SUMO's leftmost lane
    assert turn_of["road_1_1_3"] == "0"   # right turn south, from SUMO's rightmost lane
    tl = net.find("tlLogic")
    phases = tl.findall("phase")
    # 4 CityFlow phases; yellows are inserted where links lose green, cycle length kept.
    assert sum(float(p.get("duration")) for p in phases) == pytest.approx(3 + 25 + 3 + 25)
    assert any("y" in p.get("state") for p in phases)
    mapping = json.loads((tmp_path / "out" / "tl_mapping.json").read_text())
    assert sorted(set(mapping["intersection_1_1"])) == [0, 1, 2, 3]
    assert len(mapping["intersection_1_1"]) == len(phases)


def test_1x2_sparse_route_is_expanded_by_shortest_path(tmp_path: Path) -> None:
    flow = [{"vehicle": dict(synthetic._VEHICLE), "route": ["road_0_1_0", "road_2_1_0"],
             "interval": 1.0, "startTime": 0, "endTime": 4}]
    rn, fl = _write(tmp_path / "in", synthetic.grid(2), flow)
    summary = convert(rn, fl, tmp_path / "out")
    assert summary["repaired_routes"] == 1 and summary["vehicles"] == 5
    routes = ET.parse(tmp_path / "out" / "routes.rou.xml").getroot()
    edges = routes.find("route").get("edges").split()
    assert edges == ["road_0_1_0", "road_1_1_0", "road_2_1_0"]
    sc = build_from_files("sparse", rn, fl, cache=tmp_path / "cache")
    rep = validate(sc)
    assert rep.ok, rep.problems
    assert rep.arrived == 5


def test_output_is_deterministic(tmp_path: Path) -> None:
    rn, fl = _write(tmp_path / "in", synthetic.grid(1), synthetic.flow(1, n=30))
    convert(rn, fl, tmp_path / "a")
    convert(rn, fl, tmp_path / "b")
    for name in ("net.net.xml", "routes.rou.xml", "tl_mapping.json", "net.tll.xml"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_cache_is_keyed_by_inputs(tmp_path: Path) -> None:
    rn, fl = _write(tmp_path / "in", synthetic.grid(1), synthetic.flow(1, n=10))
    a = build_from_files("t", rn, fl, cache=tmp_path / "c")
    again = build_from_files("t", rn, fl, cache=tmp_path / "c")
    assert again.folder == a.folder
    fl.write_text(json.dumps(synthetic.flow(1, n=12)))
    b = build_from_files("t", rn, fl, cache=tmp_path / "c")
    assert b.folder != a.folder and b.summary["vehicles"] == 12


def test_bad_input_names_the_place(tmp_path: Path) -> None:
    flow = synthetic.flow(1, n=3)
    flow[1]["route"] = ["road_0_1_0", "no_such_road"]
    rn, fl = _write(tmp_path / "in", synthetic.grid(1), flow)
    with pytest.raises(ConversionError, match=r"flow\[1\].*'no_such_road' is not in the roadnet"):
        load_cityflow(rn, fl)
    (tmp_path / "in" / "flow.json").write_text('[{"vehicle": ')
    with pytest.raises(ConversionError, match=r"flow.json:1:\d+: invalid JSON"):
        load_cityflow(rn, fl)


def test_checksum_mismatch_is_caught(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import dataclasses

    spec = get_dataset("tiny")
    bad = dataclasses.replace(spec, sha256={"flow.json": "0" * 64})
    with pytest.raises(DatasetError, match=r"checksum mismatch for .*flow.json: expected sha256 0{64}"):
        bad.verify()
    with pytest.raises(DatasetError, match="Did you mean 'hz1'"):
        get_dataset("hz11")


@pytest.mark.integration
@pytest.mark.parametrize("dataset", ["hz1", "hz2", "hz3", "gd", "la"])
def test_paper_datasets_convert_and_flow(dataset: str) -> None:
    """Every vehicle is inserted and arrives under SUMO's own driving: no teleports, no
    collisions (junctions checked), and lane and link counts match the CityFlow source."""
    sc = build(dataset)
    rep = validate(sc)
    assert rep.ok, rep.problems
    assert rep.arrived == rep.vehicles == sum(1 for _ in load_cityflow(
        DATASETS[dataset].roadnet_path, DATASETS[dataset].flow_path).vehicles)
    assert rep.lanes_sumo == rep.lanes_cityflow
    assert rep.links_sumo == rep.links_cityflow


def _uturn_scenario(folder: Path, *, with_link: bool = True) -> tuple[Path, Path]:
    """The tiny intersection plus a u-turn roadLink west -> west (road_0_1_0 back onto
    road_1_1_2), green with the east-west phase, and 8 of 40 vehicles that make it."""
    net = synthetic.grid(1)
    (inter,) = [i for i in net["intersections"] if i["id"] == "intersection_1_1"]
    if with_link:
        inter["roadLinks"].append({
            "type": "turn_left", "startRoad": "road_0_1_0", "endRoad": "road_1_1_2",
            "direction": 0,
            "laneLinks": [{"startLaneIndex": 0, "endLaneIndex": 0, "points": []}]})
        k = len(inter["roadLinks"]) - 1
        inter["trafficLight"]["roadLinkIndices"].append(k)
        inter["trafficLight"]["lightphases"][1]["availableRoadLinks"].append(k)
    flow = synthetic.flow(1, n=32)
    flow += [{"vehicle": dict(synthetic._VEHICLE), "route": ["road_0_1_0", "road_1_1_2"],
              "interval": 1.0, "startTime": 7 + 25 * k, "endTime": 7 + 25 * k}
             for k in range(8)]
    return _write(folder, net, flow)


def test_a_uturn_the_flow_makes_is_kept_and_its_vehicles_arrive(tmp_path: Path) -> None:
    rn, fl = _uturn_scenario(tmp_path / "in")
    summary = convert(rn, fl, tmp_path / "out")
    assert summary["uturns_kept"] == 1 and summary["vehicles"] == 40
    cons = ET.parse(tmp_path / "out" / "net.con.xml").getroot()
    assert any(c.get("from") == "road_0_1_0" and c.get("to") == "road_1_1_2" for c in cons)
    net = ET.parse(tmp_path / "out" / "net.net.xml").getroot()
    uturn = [c for c in net.findall("connection")
             if (c.get("from"), c.get("to")) == ("road_0_1_0", "road_1_1_2")]
    assert uturn and uturn[0].get("dir") == "t" and uturn[0].get("tl") == "intersection_1_1"
    routes = ET.parse(tmp_path / "out" / "routes.rou.xml").getroot()
    assert any(r.get("edges") == "road_0_1_0 road_1_1_2" for r in routes.findall("route"))
    sc = build_from_files("uturn", rn, fl, cache=tmp_path / "cache")
    rep = validate(sc)
    assert rep.ok, rep.problems
    assert rep.arrived == rep.vehicles == 40
    assert rep.links_sumo == rep.links_cityflow  # the kept u-turn is counted on both sides


def test_a_uturn_without_a_roadlink_names_vehicle_movement_and_reason(tmp_path: Path) -> None:
    rn, fl = _uturn_scenario(tmp_path / "in", with_link=False)
    with pytest.raises(ConversionError) as info:
        convert(rn, fl, tmp_path / "out")
    assert str(info.value) == (
        "vehicle flow_32_0: no path in the SUMO net from road 'road_0_1_0' to 'road_1_1_2' "
        "(route road_0_1_0 road_1_1_2): they meet at intersection intersection_1_1, which has "
        "no roadLink for the u-turn road_0_1_0 -> road_1_1_2, and no other way leads from "
        "road_0_1_0 to road_1_1_2")
