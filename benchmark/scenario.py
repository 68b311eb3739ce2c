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
import re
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
        publish_build(tmp, folder, summary, replace=force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return Scenario(name, folder, key, json.loads(done.read_text()))


def publish_build(tmp: Path, folder: Path, summary: dict[str, Any], *,
                  replace: bool = False) -> None:
    """Finish a scenario build made in ``tmp``: write its ``summary.json`` (the marker of a
    complete build) and rename it into ``folder``.

    A complete build already in ``folder`` is kept unless ``replace`` (a forced rebuild): the
    folder name holds the cache key, so another process that finished first published the
    same files, and its readers (SUMO restarts every episode) must not lose them. An
    incomplete folder (no ``summary.json``, a build that died) is replaced."""
    (tmp / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    if (folder / "summary.json").is_file() and not replace:
        shutil.rmtree(tmp, ignore_errors=True)
        return
    if folder.exists():
        shutil.rmtree(folder)
    try:
        os.replace(tmp, folder)
    except OSError:
        # Another process finished the same build first: theirs is identical, keep it.
        shutil.rmtree(tmp, ignore_errors=True)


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


#: A scenario is flagged oversaturated when a vehicle had to wait longer than this to enter
#: the network (s): its entry queue outgrew the road, i.e. demand arrived faster than the
#: junctions serve it. Measured (SUMO 1.28, seed 0), largest insertion delay: tiny 1 s, hz3
#: 6 s, gd 1 s; hz1 1,818 s, hz2 715 s, la 5,193 s (a prototype conversion of LA measured
#: the same: its own fixed plan is oversaturated).
OVERSATURATED_DELAY: float = 120.0

#: A network that needs longer than this to empty after the flow's last departure (s) is
#: reported as slow to drain (a warning): tiny 66 s, hz3 307 s; gd 1,070 s, hz2 1,234 s,
#: hz1 2,282 s, la 5,417 s.
SLOW_DRAIN: float = 900.0

#: The horizons validation reports unfinished vehicles at when no task says otherwise: the
#: shipped profiles' defaults (tasks.yaml).
DEFAULT_HORIZONS: dict[str, float] = {"smoke": 60.0, "ci": 300.0, "paper": 3600.0}

_TELEPORT_RE = re.compile(r"Teleporting vehicle '([^']*)'; (?:waited too long \(([^)]*)\)|([^,]*))")


@dataclass
class ValidationReport:
    """What an uncontrolled run of a scenario showed.

    Besides the counts that check the conversion (``problems``: every vehicle inserted and
    arrived, no teleport, no collision, lanes and links as in the source), it says how
    loaded the scenario is: ``drain_time`` (seconds from the flow's last scheduled departure
    until the network is empty; None if it never emptied), ``unfinished_at`` (per profile:
    vehicles due to depart before its horizon that had not arrived by it, exactly the
    ``unfinished_vehicles`` metric an expert run would score), the insertion backlog at the
    flow's end and the largest insertion delay, teleports by SUMO's cause, and collisions
    inside junctions. ``oversaturated`` flags a scenario in which a vehicle waited more than
    :data:`OVERSATURATED_DELAY` s to enter, or that never emptied; ``warnings`` says so, and
    names a network slower than :data:`SLOW_DRAIN` s to empty after its flow. Neither is a
    conversion problem (``ok`` ignores them), but a horizon that ends before the drain
    leaves vehicles unfinished for every method, the expert included.
    """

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
    last_departure: float = float("nan")
    drain_time: float | None = None
    horizons: dict[str, float] = field(default_factory=dict)
    unfinished_at: dict[str, int] = field(default_factory=dict)
    pending_at_flow_end: int = 0
    running_at_flow_end: int = 0
    max_depart_delay: float = 0.0
    teleports_by_cause: dict[str, int] = field(default_factory=dict)
    junction_collisions: int = 0
    oversaturated: bool = False
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True if no problem was found."""
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for JSON output."""
        return {**asdict(self), "ok": self.ok}


def _schedule(route_file: Path) -> dict[str, float]:
    """Vehicle id -> scheduled departure of a route file."""
    import xml.etree.ElementTree as ET

    return {str(el.get("id")): float(el.get("depart", "0"))
            for _, el in ET.iterparse(route_file) if el.tag == "vehicle"}


def validate_sumo(scenario: Scenario, *, seed: int = 0, max_time: float | None = None,
                  horizons: dict[str, float] | None = None) -> ValidationReport:
    """Run a scenario with SUMO's own driving until every vehicle arrived, and check it.

    Checks: every vehicle is inserted and arrives, no teleports, no collisions (junctions
    included), and lane and edge-pair link counts match the CityFlow source (for a native
    SUMO scenario: its own net) (:func:`benchmark.env.make.validate` picks this or the
    toy's check by the scenario's simulator). Measures how loaded it is (see
    :class:`ValidationReport`): drain time, unfinished vehicles at each of ``horizons``
    (profile -> seconds; default :data:`DEFAULT_HORIZONS`), insertion backlog, teleports by
    cause, junction collisions.
    """
    ls = _sumo.libsumo()
    n_veh = int(scenario.summary["vehicles"])
    cap = max_time or 20000.0
    schedule = _schedule(scenario.route_file)
    last_dep = max(schedule.values(), default=0.0)
    horizons = dict(DEFAULT_HORIZONS if horizons is None else horizons)
    due = {name: sum(1 for d in schedule.values() if d < h) for name, h in horizons.items()}
    unfinished: dict[str, int] = {}
    t0 = time.perf_counter()
    log = Path(tempfile.mkstemp(prefix="learnsim-validate-", suffix=".log")[1])
    # SUMO names each teleport's cause only in its warnings: here they go to a log.
    cmd = sumo_command(scenario, SumoOptions(seed=seed))
    k = cmd.index("--no-warnings")
    cmd[k + 1] = "false"
    cmd += ["--error-log", str(log)]
    ls.start(cmd)
    try:
        departed = arrived = teleports = collisions = junction_collisions = 0
        pending_end = running_end = -1
        max_delay = 0.0
        depart_t: dict[str, float] = {}
        tt: list[float] = []
        while ls.simulation.getMinExpectedNumber() > 0 and ls.simulation.getTime() < cap:
            ls.simulationStep()
            now = ls.simulation.getTime()
            for v in ls.simulation.getDepartedIDList():
                depart_t[v] = now
                max_delay = max(max_delay, now - schedule.get(v, now))
            for v in ls.simulation.getArrivedIDList():
                tt.append(now - depart_t.pop(v, now))
            departed += ls.simulation.getDepartedNumber()
            arrived += ls.simulation.getArrivedNumber()
            teleports += ls.simulation.getStartingTeleportNumber()
            for c in ls.simulation.getCollisions():
                collisions += 1
                junction_collisions += str(getattr(c, "lane", "")).startswith(":")
            for name, h in horizons.items():
                if name not in unfinished and now >= h - 1e-9:
                    unfinished[name] = max(due[name] - arrived, 0)
            if pending_end < 0 and now >= last_dep - 1e-9:
                pending_end = len(ls.simulation.getPendingVehicles())
                running_end = ls.vehicle.getIDCount()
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
    causes: dict[str, int] = {}
    for m in _TELEPORT_RE.finditer(log.read_text(errors="replace")):
        cause = (m.group(2) or m.group(3) or "unknown").strip()
        causes[cause] = causes.get(cause, 0) + 1
    log.unlink(missing_ok=True)
    for name in horizons:  # a horizon after the network emptied: nothing left over
        unfinished.setdefault(name, max(due[name] - arrived, 0))
    drained = arrived == n_veh and sim_end < cap - 1e-9
    rep = ValidationReport(
        dataset=scenario.id, vehicles=n_veh, departed=departed, arrived=arrived,
        teleports=teleports, collisions=collisions, sim_end=sim_end,
        mean_travel_time=(sum(tt) / len(tt)) if tt else float("nan"),
        wall_time=time.perf_counter() - t0,
        lanes_cityflow=int(scenario.summary["lanes"]), lanes_sumo=lanes_sumo,
        links_cityflow=int(scenario.summary["edge_connections"]), links_sumo=len(pairs),
        last_departure=last_dep, drain_time=(sim_end - last_dep) if drained else None,
        horizons=horizons, unfinished_at=unfinished,
        pending_at_flow_end=max(pending_end, 0), running_at_flow_end=max(running_end, 0),
        max_depart_delay=max_delay, teleports_by_cause=causes,
        junction_collisions=junction_collisions,
    )
    source = "the source net" if scenario.summary.get("format") == "sumo" else "CityFlow's"
    if departed != n_veh:
        rep.problems.append(f"{n_veh - departed} of {n_veh} vehicles were never inserted")
    if arrived != n_veh:
        rep.problems.append(f"{n_veh - arrived} of {n_veh} vehicles did not arrive by t={sim_end}")
    if teleports:
        by = ", ".join(f"{n} {c}" for c, n in sorted(causes.items()))
        rep.problems.append(f"{teleports} teleports ({by or 'cause not logged'})")
    if collisions:
        rep.problems.append(f"{collisions} collisions ({junction_collisions} in junctions)")
    if lanes_sumo != rep.lanes_cityflow:
        rep.problems.append(f"lane count {lanes_sumo} != {source} {rep.lanes_cityflow}")
    if rep.links_sumo != rep.links_cityflow:
        what = ("edge-pair links" if source == "the source net"
                else "non-u-turn roadLinks")
        rep.problems.append(
            f"edge-pair links {rep.links_sumo} != {source} {what} {rep.links_cityflow}"
        )
    if rep.drain_time is None or rep.max_depart_delay > OVERSATURATED_DELAY:
        rep.oversaturated = True
        why = (f"the network did not empty by t={sim_end:g} s" if rep.drain_time is None
               else f"a vehicle waited {rep.max_depart_delay:g} s to enter the network "
                    f"(more than {OVERSATURATED_DELAY:g} s)")
        rep.warnings.append(
            f"oversaturated: {why}; at the flow's last departure (t={last_dep:g} s) "
            f"{rep.pending_at_flow_end} vehicles were still waiting to enter and "
            f"{rep.running_at_flow_end} were driving")
    if rep.drain_time is not None and rep.drain_time > SLOW_DRAIN:
        rep.warnings.append(f"slow to drain: the network needs {rep.drain_time:g} s after the "
                            f"flow's last departure to empty (more than {SLOW_DRAIN:g} s)")
    return rep

