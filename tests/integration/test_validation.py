"""Honest validation (issue #22, item 4): ``scenarios --validate`` reports the drain time
against the flow's end, unfinished vehicles at each profile's horizon (3,600 s for paper),
teleports by cause and junction collisions, and flags an oversaturated scenario, which
driving on until 20,000 s would let pass."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from helpers import REPO, cli

from benchmark import sumo as _sumo
from benchmark import synthetic

pytestmark = pytest.mark.sumo


def _validate(*args: str) -> tuple[int, dict]:
    r = cli("scenarios", *args, "--validate", "--json")
    assert r.returncode in (0, 1), r.stdout + r.stderr
    (row,) = json.loads(r.stdout)
    return r.returncode, row["validation"]


def test_an_oversaturated_scenario_is_flagged(tmp_path: Path) -> None:
    """The tiny intersection with 15 times its demand (1200 vehicles in 240 s): every vehicle
    still arrives in the end, so the conversion is fine, but most of them only long after
    the flow: flagged, with the figures that show it."""
    folder = tmp_path / "over"
    folder.mkdir()
    (folder / "roadnet.json").write_text(json.dumps(synthetic.grid(1)))
    (folder / "flow.json").write_text(json.dumps(synthetic.flow(1, n=1200, period=240.0)))
    code, v = _validate(str(folder))
    assert code == 0 and v["ok"]  # not a conversion problem
    assert v["arrived"] == v["vehicles"] == 1200
    assert v["last_departure"] == 239.0
    assert v["drain_time"] == v["sim_end"] - 239.0 and v["drain_time"] > 900
    assert v["horizons"] == {"smoke": 60.0, "ci": 300.0, "paper": 3600.0}
    assert v["unfinished_at"]["ci"] > 600  # due before 300 s, not arrived by it
    assert v["unfinished_at"]["paper"] == 0
    assert v["pending_at_flow_end"] > 500 and v["max_depart_delay"] > 120
    assert v["oversaturated"] is True
    assert v["warnings"][0].startswith("oversaturated: a vehicle waited ")
    r = cli("scenarios", str(folder), "--validate")
    assert "      OVERSATURATED: a vehicle waited " in r.stdout, r.stdout
    assert "unfinished vehicles at each profile's horizon (due before it, not arrived by it): " \
           "smoke 60 s: " in r.stdout


def test_a_shipped_scenario_reports_its_load_at_its_tasks_horizons() -> None:
    code, v = _validate("tiny")
    assert code == 0 and v["ok"] and not v["oversaturated"] and not v["warnings"]
    assert v["last_departure"] == 237.0 and v["drain_time"] == v["sim_end"] - 237.0 < 120
    # tiny's tasks cap their horizons at the flow's 240 s (tasks.yaml): the longest per profile.
    assert v["horizons"] == {"smoke": 30.0, "ci": 240.0, "paper": 240.0}
    assert v["junction_collisions"] == 0 and v["teleports_by_cause"] == {}


def test_teleports_are_counted_by_cause(tmp_path: Path) -> None:
    """A vehicle stopping 700 s on a one-lane road: the two behind it wait past SUMO's
    time-to-teleport (300 s) and are teleported, cause "blocked"."""
    folder = tmp_path / "blocked"
    folder.mkdir()
    subprocess.run([_sumo.tool("netgenerate"), "--grid", "--grid.number", "2",
                    "--grid.length", "150", "--grid.attach-length", "100",
                    "--default.lanenumber", "1", "--no-turnarounds", "true",
                    "-o", str(folder / "line.net.xml")], check=True, capture_output=True)
    (folder / "r.rou.xml").write_text(
        '<routes>\n    <route id="r" edges="left0A0 A0B0 B0right0"/>\n'
        '    <vehicle id="blocker" route="r" depart="0">\n'
        '        <stop lane="A0B0_0" endPos="100" duration="700"/>\n    </vehicle>\n'
        '    <vehicle id="f1" route="r" depart="5"/>\n'
        '    <vehicle id="f2" route="r" depart="10"/>\n</routes>\n')
    code, v = _validate(str(folder))
    assert code == 1 and v["teleports"] == 2
    assert v["teleports_by_cause"] == {"blocked": 2}
    assert "2 teleports (2 blocked)" in v["problems"]
    assert v["unfinished_at"]["ci"] == 3


def test_example_sumo_scenario_is_not_oversaturated() -> None:
    code, v = _validate(str(REPO / "examples" / "sumo-grid2x2"))
    assert code == 0 and v["ok"] and not v["oversaturated"], v
