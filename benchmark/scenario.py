"""Runnable SUMO scenarios: build (once, cached), describe, validate, and start them.

A :class:`Scenario` is a converted dataset on disk (net, routes, signal mapping) plus the
metadata the environment needs. Builds are cached under ``.cache/scenarios/<id>-<key>/``,
keyed by the sha256 of the CityFlow inputs, the converter version and the SUMO version, so a
changed dataset or converter can never reuse a stale net. Writes are atomic (build in a
temporary folder, then rename).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from benchmark import sumo as _sumo
from benchmark.convert import CONVERTER_VERSION, convert
from benchmark.datasets import DATA_ROOT

#: Root of caches (scenario builds, demonstrations); override with LEARNSIM_CACHE.
CACHE_ROOT = Path(os.environ.get("LEARNSIM_CACHE", DATA_ROOT.parent / ".cache"))


@dataclass(frozen=True)
class Scenario:
    """A converted, runnable scenario.

    Attributes:
        id: Dataset id.
        folder: Build folder with ``net.net.xml``, ``routes.rou.xml``, ``tl_mapping.json``.
        key: Cache key (sha256 prefix of inputs + converter + SUMO version).
        summary: Counts from the conversion (nodes, signals, roads, lanes, vehicles, ...).
        simulator: What simulates it (``benchmark.env.make.make_sim`` dispatches on it):
            ``"sumo"`` (converted and native networks), or ``"toy"`` (the pure-numpy test
            double of :mod:`benchmark.env.toy`; its network is ``network.json``).
    """

    id: str
    folder: Path
    key: str
    summary: dict[str, Any]
    simulator: str = "sumo"

    @property
    def net_file(self) -> Path:
        """The network: SUMO's ``net.net.xml``, or a toy scenario's ``network.json``."""
        return self.folder / ("network.json" if self.simulator == "toy" else "net.net.xml")

    @property
    def route_file(self) -> Path:
        """The SUMO routes (vehicle types, routes, vehicles)."""
        return self.folder / "routes.rou.xml"

    @property
    def additional_files(self) -> list[Path]:
        """Additional files every simulation of the scenario loads, in order (a native SUMO
        scenario's detectors, signal programs ...; none for a CityFlow conversion)."""
        return [self.folder / name for name in self.summary.get("additional_files", ())]

    def file_hashes(self) -> dict[str, str]:
        """sha256 of the net and route files, for manifests."""
        return {p.name: _sha(p.read_bytes()) for p in (self.net_file, self.route_file)}


def _sha(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def cache_key(roadnet: Path, flow: Path) -> str:
    """Cache key of a conversion: inputs, converter version and SUMO version."""
    h = hashlib.sha256()
    for p in (roadnet, flow):
        h.update(_sha(p.read_bytes()).encode())
    h.update(f"converter={CONVERTER_VERSION};sumo={_sumo.sumo_version()}".encode())
    return h.hexdigest()[:16]


def build_from_files(name: str, roadnet: Path, flow: Path, *, cache: Path | None = None,
                     force: bool = False) -> Scenario:
    """Convert any CityFlow roadnet + flow into a cached SUMO scenario.

    Args:
        name: Name used in the cache folder and the Scenario id.
        roadnet: CityFlow roadnet JSON.
        flow: CityFlow flow JSON.
        cache: Cache root (default ``CACHE_ROOT / "scenarios"``).
        force: Rebuild even if a finished build exists.
    """
    cache = cache or CACHE_ROOT / "scenarios"
    key = cache_key(roadnet, flow)
    folder = cache / f"{name}-{key}"
    done = folder / "summary.json"
    if done.is_file() and not force:
        return Scenario(name, folder, key, json.loads(done.read_text()))
    cache.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=cache))
    try:
        summary = convert(roadnet, flow, tmp)
        summary["cache_key"] = key
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
        if folder.exists():
            shutil.rmtree(folder)
        try:
            os.replace(tmp, folder)
        except OSError:
            # Another process finished the same build first: theirs is identical, keep it.
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return Scenario(name, folder, key, json.loads(done.read_text()))


# ---------------------------------------------------------------------------------------------
# The SUMO command line, built explicitly and recorded in every manifest
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SumoOptions:
    """Every SUMO option the benchmark sets, as named fields.

    Attributes:
        seed: SUMO's random seed; always explicit (never SUMO's time-based "random").
        step_length: Simulated seconds per step.
        time_to_teleport: Seconds a vehicle may wait blocked before SUMO teleports it
            (teleports are counted, so a jam is visible, not hidden); -1 disables.
        collision_action: What SUMO does on a collision; "warn" keeps both vehicles so every
            collision is counted and nothing is silently removed.
        check_junctions: Detect collisions inside junctions too (off by default in SUMO).
        extra: Additional raw options, appended last.
    """

    seed: int
    step_length: float = 1.0
    time_to_teleport: float = 300.0
    collision_action: str = "warn"
    check_junctions: bool = True
    extra: tuple[str, ...] = ()


def sumo_command(scenario: Scenario, opts: SumoOptions, *, route_files: list[Path] | None = None,
                 additional: list[Path] | None = None) -> list[str]:
    """Build the complete SUMO command line for a scenario (first item: the binary name).

    The scenario's own additional files (:attr:`Scenario.additional_files`) come first,
    then ``additional``."""
    routes = route_files or [scenario.route_file]
    additional = [*scenario.additional_files, *(additional or [])]
    cmd = [
        "sumo",
        "--net-file", str(scenario.net_file),
        "--route-files", ",".join(str(p) for p in routes),
        "--seed", str(int(opts.seed)),
        "--step-length", repr(float(opts.step_length)),
        "--time-to-teleport", repr(float(opts.time_to_teleport)),
        "--collision.action", opts.collision_action,
        "--collision.check-junctions", "true" if opts.check_junctions else "false",
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--duration-log.disable", "true",
        # Routing stays SUMO's but is fixed by the route file: no rerouting devices.
        "--device.rerouting.probability", "0",
    ]
    if additional:
        cmd += ["--additional-files", ",".join(str(p) for p in additional)]
    return cmd + list(opts.extra)


# ---------------------------------------------------------------------------------------------
# Validation: SUMO's own model drives everything through
# ---------------------------------------------------------------------------------------------


@dataclass
class ValidationReport:
    """What an uncontrolled run of a scenario showed."""

    dataset: str
    vehicles: int
    departed: int
    arrived: int
    teleports: int
    collisions: int
    sim_end: float
    mean_travel_time: float
    wall_time: float
    lanes_cityflow: int
    lanes_sumo: int
    links_cityflow: int
    links_sumo: int
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True if no problem was found."""
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON output."""
        return {**asdict(self), "ok": self.ok}


def validate_sumo(scenario: Scenario, *, seed: int = 0,
                  max_time: float | None = None) -> ValidationReport:
    """Run a scenario with SUMO's own driving until every vehicle arrived, and check it.

    Checks: every vehicle is inserted and arrives, no teleports, no collisions (junctions
    included), and lane and edge-pair link counts match the CityFlow source
    (:func:`benchmark.env.make.validate` picks this or the toy's check by the scenario's
    simulator).
    """
    ls = _sumo.libsumo()
    n_veh = int(scenario.summary["vehicles"])
    cap = max_time or 20000.0
    t0 = time.perf_counter()
    ls.start(sumo_command(scenario, SumoOptions(seed=seed)))
    try:
        departed = arrived = teleports = collisions = 0
        depart_t: dict[str, float] = {}
        tt: list[float] = []
        while ls.simulation.getMinExpectedNumber() > 0 and ls.simulation.getTime() < cap:
            ls.simulationStep()
            now = ls.simulation.getTime()
            for v in ls.simulation.getDepartedIDList():
                depart_t[v] = now
            for v in ls.simulation.getArrivedIDList():
                tt.append(now - depart_t.pop(v, now))
            departed += ls.simulation.getDepartedNumber()
            arrived += ls.simulation.getArrivedNumber()
            teleports += ls.simulation.getStartingTeleportNumber()
            collisions += len(ls.simulation.getCollisions())
        sim_end = ls.simulation.getTime()
        lanes_sumo = sum(1 for ln in ls.lane.getIDList() if not ln.startswith(":"))
        pairs = set()
        for ln in ls.lane.getIDList():
            if ln.startswith(":"):
                continue
            for link in ls.lane.getLinks(ln):
                pairs.add((ln.rsplit("_", 1)[0], link[0].rsplit("_", 1)[0]))
    finally:
        ls.close()
    rep = ValidationReport(
        dataset=scenario.id, vehicles=n_veh, departed=departed, arrived=arrived,
        teleports=teleports, collisions=collisions, sim_end=sim_end,
        mean_travel_time=(sum(tt) / len(tt)) if tt else float("nan"),
        wall_time=time.perf_counter() - t0,
        lanes_cityflow=int(scenario.summary["lanes"]), lanes_sumo=lanes_sumo,
        links_cityflow=int(scenario.summary["edge_connections"]), links_sumo=len(pairs),
    )
    if departed != n_veh:
        rep.problems.append(f"{n_veh - departed} of {n_veh} vehicles were never inserted")
    if arrived != n_veh:
        rep.problems.append(f"{n_veh - arrived} of {n_veh} vehicles did not arrive by t={sim_end}")
    if teleports:
        rep.problems.append(f"{teleports} teleports")
    if collisions:
        rep.problems.append(f"{collisions} collisions")
    if lanes_sumo != rep.lanes_cityflow:
        rep.problems.append(f"lane count {lanes_sumo} != CityFlow's {rep.lanes_cityflow}")
    if rep.links_sumo != rep.links_cityflow:
        rep.problems.append(
            f"edge-pair links {rep.links_sumo} != CityFlow's non-u-turn roadLinks {rep.links_cityflow}"
        )
    return rep
