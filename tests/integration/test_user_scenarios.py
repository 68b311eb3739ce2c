"""Bring your own scenario (issue #22): a CityFlow folder and a native SUMO scenario that
live outside the repository, declared only in a user's task file, run end to end at the
smoke profile by the Expert, CFM-default and a learned method (BC), in worker processes,
without a file of ``benchmark/`` or ``datasets/`` changing; each manifest records the
dataset's source and checksums, and its command reproduces the run."""

from __future__ import annotations

import json
import shlex
import shutil
from pathlib import Path

import pytest
from helpers import REPO, cli

pytestmark = pytest.mark.sumo

USER_TASKS = """\
schema_version: 1
extends: builtin
datasets:
  mine-cf:
    cityflow: cf/
    description: "A CityFlow folder of a user's"
  mine-sumo:
    sumo:
      net: grid/grid.net.xml
      routes: grid/routes.rou.xml
      additional: [grid/detectors.add.xml]
tasks:
  mine-cf/trajectory-v1:
    dataset: mine-cf
    protocol: trajectory
    expert: idm
    description: "A user's CityFlow scenario."
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
  mine-sumo/trajectory-v1:
    dataset: mine-sumo
    protocol: trajectory
    expert: idm
    description: "A user's native SUMO scenario."
    profiles:
      smoke: {horizon: 30, sim_steps: 150}
"""

# An additional file of the user's: a detector, and a vehicle type defined there rather than
# in the routes (it is moved into the build's routes, so the expert's model replaces it).
DETECTORS = """\
<additional>
    <vType id="car" length="5.0" width="1.8" minGap="2.5" maxSpeed="13.89" accel="2.0" decel="4.0" sigma="0.5"/>
    <inductionLoop id="det0" lane="A0A1_0" pos="10" period="60" file="NUL"/>
</additional>
"""


def _tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts}


@pytest.fixture
def user_folder(tmp_path: Path) -> Path:
    """A user's folder outside the repository: the tiny CityFlow files, the SUMO example."""
    folder = tmp_path / "mine"
    shutil.copytree(REPO / "datasets" / "tiny", folder / "cf")
    shutil.copytree(REPO / "examples" / "sumo-grid2x2", folder / "grid")
    (folder / "grid" / "detectors.add.xml").write_text(DETECTORS)
    routes = folder / "grid" / "routes.rou.xml"
    lines = routes.read_text().splitlines(keepends=True)
    (vtype,) = [ln for ln in lines if "<vType" in ln]
    routes.write_text("".join(ln for ln in lines if ln is not vtype))
    (folder / "my_tasks.yaml").write_text(USER_TASKS)
    return folder


def test_user_datasets_run_end_to_end(user_folder: Path, tmp_path: Path) -> None:
    before = {"benchmark": _tree(REPO / "benchmark"), "datasets": _tree(REPO / "datasets")}
    tasks = user_folder / "my_tasks.yaml"
    results = tmp_path / "results"
    r = cli("--tasks-file", str(tasks), "run", "--profile", "smoke",
            "--tasks", "mine-cf/*", "mine-sumo/*", "--methods", "Expert", "CFM-default", "BC",
            "--results", str(results), timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "6 finished, 0 cached, 0 failed" in r.stdout, r.stdout
    lock = json.loads((user_folder / "my_tasks.lock.json").read_text())
    assert set(lock["datasets"]) == {"mine-cf", "mine-sumo"}
    assert set(lock["datasets"]["mine-sumo"]["sha256"]) == {
        "grid/grid.net.xml", "grid/routes.rou.xml", "grid/detectors.add.xml"}
    for ds, n_vehicles in (("mine-cf", 80), ("mine-sumo", 100)):
        for method in ("Expert", "CFM-default", "BC"):
            run = results / "smoke" / f"{ds}__trajectory-v1" / method / "rep0"
            man = json.loads((run / "manifest.json").read_text())
            assert man["status"] == "finished"
            assert man["scenario"]["vehicles"] == n_vehicles
            d = man["dataset"]
            assert d["id"] == ds and d["user"] is True
            assert d["sha256"] == lock["datasets"][ds]["sha256"]
            assert d["declared_in"].endswith("my_tasks.yaml:4" if ds == "mine-cf"
                                             else "my_tasks.yaml:7")
            assert all(Path(f).is_relative_to(user_folder) for f in d["files"].values())
            cmd = shlex.split(man["command"])
            assert cmd[3:5] == ["--tasks-file", str(tasks)]
            metrics = man["metrics"]
            if method == "Expert":
                assert metrics["rmse_position"] == 0.0
            assert metrics["collisions"] == 0
    sumo_man = json.loads((results / "smoke" / "mine-sumo__trajectory-v1" / "Expert" / "rep0"
                           / "manifest.json").read_text())
    assert sumo_man["scenario"]["format"] == "sumo"
    assert sumo_man["scenario"]["additional_files"] == ["add00_detectors.add.xml"]
    r = cli("--tasks-file", str(tasks), "scenarios", "mine-sumo", "--build", "--json")
    build = Path(json.loads(r.stdout)[0]["folder"])
    # The user's vType moved from the additional file into the routes, where an expert's
    # car-following model replaces it; the detector stays in the additional file.
    assert '<vType id="car"' in (build / "routes.rou.xml").read_text()
    add = (build / "add00_detectors.add.xml").read_text()
    assert "vType" not in add and "inductionLoop" in add
    # The manifest's command alone reproduces a run of a user's dataset: the same numbers.
    bc = results / "smoke" / "mine-sumo__trajectory-v1" / "BC" / "rep0"
    first = (bc / "metrics.csv").read_bytes()
    r = cli(*shlex.split(json.loads((bc / "manifest.json").read_text())["command"])[3:],
            cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (bc / "metrics.csv").read_bytes() == first
    after = {"benchmark": _tree(REPO / "benchmark"), "datasets": _tree(REPO / "datasets")}
    assert after == before


def test_scenarios_builds_and_validates_a_folder_directly(user_folder: Path) -> None:
    for path in (user_folder / "cf", user_folder / "cf" / "roadnet.json",
                 REPO / "examples" / "sumo-grid2x2"):
        r = cli("scenarios", str(path), "--build", "--validate", "--json")
        assert r.returncode == 0, r.stdout + r.stderr
        (row,) = json.loads(r.stdout)
        v = row["validation"]
        assert v["ok"] and v["arrived"] == v["vehicles"] == row["vehicles"], v
    assert not (REPO / "examples" / "sumo-grid2x2.lock.json").exists()


def test_a_changed_user_file_is_refused(user_folder: Path) -> None:
    tasks = user_folder / "my_tasks.yaml"
    r = cli("--tasks-file", str(tasks), "scenarios", "mine-sumo", "--build")
    assert r.returncode == 0, r.stdout + r.stderr
    routes = user_folder / "grid" / "routes.rou.xml"
    routes.write_text(routes.read_text().replace('depart="0.00"', 'depart="1.00"', 1))
    r = cli("--tasks-file", str(tasks), "scenarios", "mine-sumo", "--build")
    assert r.returncode == 2
    assert r.stderr.startswith(f"error: dataset 'mine-sumo': checksum mismatch for {routes}: "
                               "its first build recorded sha256 "), r.stderr


def test_native_routes_are_normalised_for_the_harness(tmp_path: Path) -> None:
    """Trips without a type become vehicles with explicit routes and DEFAULT_VEHTYPE written
    out (so an expert's model replaces it); a trip the net cannot route names the cause."""
    from benchmark.env.make import build, validate
    from benchmark.native import NativeScenarioError
    from benchmark.userdata import spec_from_path

    folder = tmp_path / "trips"
    folder.mkdir()
    shutil.copy(REPO / "examples" / "sumo-grid2x2" / "grid.net.xml", folder)
    trips = "".join(f'    <trip id="t{i}" depart="{2 * i}" from="left0A0" to="B1top1"/>\n'
                    for i in range(10))
    (folder / "t.rou.xml").write_text(f"<routes>\n{trips}</routes>\n")
    sc = build(spec_from_path(folder))
    text = sc.route_file.read_text()
    assert '<vType id="DEFAULT_VEHTYPE"' in text and "<trip" not in text
    assert text.count('type="DEFAULT_VEHTYPE"') == 10 and text.count("<route edges=") == 10
    rep = validate(sc)
    assert rep.ok and rep.arrived == 10, rep.problems
    (folder / "t.rou.xml").write_text(
        '<routes>\n    <trip id="bad" depart="0" from="B1top1" to="left0A0"/>\n</routes>\n')
    with pytest.raises(NativeScenarioError, match=r"dataset 'trips': duarouter cannot route "
                       r".*t\.rou\.xml.*Mandatory edge 'left0A0' not reachable by "
                       r"vehicle 'bad'"):
        build(spec_from_path(folder))


def test_native_observation_and_a_signal_program_of_the_user(tmp_path: Path) -> None:
    """A native scenario's observation is the environment's features plus its 48 lanes
    one-hot; the signal feature and the stop-line distance come from the programs that run,
    here one the user's signals file puts in place of the net's own at junction A0 (red for
    the first 200 s: every vehicle approaching A0 sees red, and stops before the line)."""
    import numpy as np
    from helpers import sim

    from benchmark.env.core import FAR, N_FEATURES, feature_index
    from benchmark.env.make import build
    from benchmark.userdata import spec_from_declaration

    folder = tmp_path / "grid"
    shutil.copytree(REPO / "examples" / "sumo-grid2x2", folder)
    # Junction A0 all red for 200 s: nobody crosses it meanwhile.
    (folder / "tls.add.xml").write_text(
        '<additional>\n    <tlLogic id="A0" type="static" programID="user" offset="0">\n'
        '        <phase duration="200" state="rrrrrrrrrrrrrrrr"/>\n'
        '        <phase duration="5" state="GGGgGGGgGGGgGGGg"/>\n    </tlLogic>\n</additional>\n')
    spec = spec_from_declaration("grid-sig", {"sumo": {"net": "grid.net.xml",
                                                       "routes": "routes.rou.xml",
                                                       "signals": "tls.add.xml"}}, folder)
    sc = build(spec)
    assert sc.summary["additional_files"] == ["add00_tls.add.xml"]
    with sim(sc, seed=0, horizon=60, controlled=False) as s:
        ids, obs = s.reset()
        assert s.obs_dim == N_FEATURES + 48 and len(s.lane_ids) == 48
        assert s._ls.trafficlight.getProgram("A0") == "user"
        sig, dist = feature_index("signal", 48), feature_index("signal_distance", 48)
        seen_red_close = False
        for _ in range(59):
            b = s.step(None)
            roads = [s._ls.vehicle.getRoadID(v) for v in b.ids]
            assert not [r for r in roads if r.startswith(("A0", ":A0"))], roads  # none crossed
            if len(b.ids):
                lanes = b.obs[:, :48]
                assert np.allclose(lanes.sum(axis=1), 1.0)  # one-hot
                on_a0 = np.array([s._ls.vehicle.getRoadID(v).endswith("A0") and
                                  not s._ls.vehicle.getRoadID(v).startswith(":")
                                  for v in b.ids])
                close = on_a0 & (b.obs[:, dist] < FAR)
                if close.any():
                    assert (b.obs[close, sig] == 0.0).all()  # red, from the user's program
                    seen_red_close = True
        assert seen_red_close
