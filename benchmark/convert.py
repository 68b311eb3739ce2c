"""CityFlow to SUMO conversion: roadnet and flow to a SUMO net, routes and signal programs.

The route is the one measured to work on all five paper datasets (see ``NOTES.md``):

1. Plain XML nodes/edges/connections through ``netconvert``. CityFlow lane 0 is the leftmost
   lane and SUMO lane 0 the rightmost, so SUMO lane ``j`` is CityFlow lane ``n - 1 - j``.
   Connections are written per *edge pair* (one per CityFlow roadLink; a u-turn roadLink
   only if some vehicle's route makes that u-turn, as a turnaround connection) and
   netconvert picks the lanes: copying CityFlow's all-to-all laneLinks makes crossing
   connections of one edge foes and jams the net.
2. Signal programs: one SUMO phase per CityFlow phase, 'G' for links whose roadLink is
   available, else 'r'; 'G' becomes 'g' where SUMO's response matrix says the link yields to
   another link green at the same time; the last 3 s of a phase become yellow for links that
   lose green at the next phase (so the cycle length stays CityFlow's).
3. Flows to vehicles: CityFlow's startTime/endTime/interval expanded to single vehicles named
   ``flow_<i>_<k>`` as CityFlow names them; sparse routes (consecutive roads not adjacent) are
   expanded by a shortest path.

Everything written is deterministic: inputs are iterated in file order, floats are printed
with fixed precision, and SUMO's generated-on header comments are stripped.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import subprocess
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from benchmark import sumo as _sumo

#: Bump when the converter's output changes; part of the scenario cache key. "2": u-turns a
#: route makes are kept (before, they were dropped and such a route detoured or failed); the
#: output for a flow without u-turns (every shipped dataset) is byte for byte version 1's.
CONVERTER_VERSION = "2"

#: Seconds of yellow taken from the end of a phase for links that lose green next.
YELLOW_TIME = 3.0

NETCONVERT_OPTIONS = [
    # Only the u-turns a route makes are kept, as explicit connections (which the flag leaves
    # alone); without the flag netconvert adds a turnaround at every node.
    "--no-turnarounds", "true",
    # Keep CityFlow coordinates (no shift by the net offset), so positions compare 1:1.
    "--offset.disable-normalization", "true",
    "--no-warnings", "true",
    "--output.street-names", "false",
]


class ConversionError(RuntimeError):
    """The CityFlow input cannot be converted; the message says where and why."""


# ---------------------------------------------------------------------------------------------
# CityFlow model
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CfRoad:
    """A CityFlow road (a SUMO edge)."""

    id: str
    start: str
    end: str
    points: tuple[tuple[float, float], ...]
    lane_speeds: tuple[float, ...]
    lane_widths: tuple[float, ...]


@dataclass(frozen=True)
class CfRoadLink:
    """A CityFlow roadLink: a movement from one road to another through an intersection."""

    index: int
    type: str
    start_road: str
    end_road: str
    lane_links: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class CfIntersection:
    """A CityFlow intersection (a SUMO node)."""

    id: str
    x: float
    y: float
    virtual: bool
    road_links: tuple[CfRoadLink, ...]
    #: (duration, available roadLink indices) per phase; empty for none.
    phases: tuple[tuple[float, tuple[int, ...]], ...]

    @property
    def signalised(self) -> bool:
        """CityFlow treats a node with at most one phase as unsignalised."""
        return (not self.virtual) and len(self.phases) >= 2


@dataclass(frozen=True)
class CfVehicle:
    """One vehicle expanded from a CityFlow flow entry."""

    id: str
    depart: float
    route: tuple[str, ...]
    vtype: str


@dataclass
class CfScenario:
    """A parsed CityFlow roadnet plus flow."""

    intersections: dict[str, CfIntersection]
    roads: dict[str, CfRoad]
    vtypes: dict[str, dict[str, float]]
    vehicles: list[CfVehicle] = field(default_factory=list)

    @property
    def n_lanes(self) -> int:
        """Total number of lanes over all roads."""
        return sum(len(r.lane_speeds) for r in self.roads.values())


def _req(obj: dict[str, Any], key: str, where: str) -> Any:
    if key not in obj:
        raise ConversionError(f"{where}: missing field {key!r}")
    return obj[key]


def parse_roadnet(path: Path) -> tuple[dict[str, CfIntersection], dict[str, CfRoad]]:
    """Parse a CityFlow roadnet file.

    Raises:
        ConversionError: on malformed content, naming the file and the element.
    """
    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ConversionError(f"{path}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from exc
    roads: dict[str, CfRoad] = {}
    for k, r in enumerate(_req(data, "roads", str(path))):
        where = f"{path}: roads[{k}]"
        lanes = _req(r, "lanes", where)
        if not lanes:
            raise ConversionError(f"{where} ({r.get('id')}): a road needs at least one lane")
        pts = tuple((float(p["x"]), float(p["y"])) for p in _req(r, "points", where))
        if len(pts) < 2:
            raise ConversionError(f"{where} ({r.get('id')}): a road needs at least 2 points")
        roads[str(_req(r, "id", where))] = CfRoad(
            id=str(r["id"]),
            start=str(_req(r, "startIntersection", where)),
            end=str(_req(r, "endIntersection", where)),
            points=pts,
            lane_speeds=tuple(float(ln["maxSpeed"]) for ln in lanes),
            lane_widths=tuple(float(ln.get("width", 3.2)) for ln in lanes),
        )
    inters: dict[str, CfIntersection] = {}
    for k, i in enumerate(_req(data, "intersections", str(path))):
        where = f"{path}: intersections[{k}] ({i.get('id')})"
        links = []
        for j, rl in enumerate(i.get("roadLinks", []) or []):
            for road_key in ("startRoad", "endRoad"):
                if rl[road_key] not in roads:
                    raise ConversionError(
                        f"{where}: roadLinks[{j}].{road_key} = {rl[road_key]!r} is not a road"
                    )
            links.append(CfRoadLink(
                index=j, type=str(rl.get("type", "")), start_road=str(rl["startRoad"]),
                end_road=str(rl["endRoad"]),
                lane_links=tuple((int(ll["startLaneIndex"]), int(ll["endLaneIndex"]))
                                 for ll in rl.get("laneLinks", [])),
            ))
        tl = i.get("trafficLight") or {}
        phases = tuple(
            (float(p["time"]), tuple(int(x) for x in p.get("availableRoadLinks", [])))
            for p in tl.get("lightphases", []) or []
        )
        pt = _req(i, "point", where)
        inters[str(i["id"])] = CfIntersection(
            id=str(i["id"]), x=float(pt["x"]), y=float(pt["y"]),
            virtual=bool(i.get("virtual", False)), road_links=tuple(links), phases=phases,
        )
    for r in roads.values():
        for node in (r.start, r.end):
            if node not in inters:
                raise ConversionError(f"{path}: road {r.id!r} refers to unknown intersection {node!r}")
    return inters, roads


_VTYPE_KEYS = ("length", "width", "maxPosAcc", "maxNegAcc", "usualPosAcc", "usualNegAcc",
               "minGap", "maxSpeed", "headwayTime")


def parse_flow(path: Path, roads: dict[str, CfRoad]) -> tuple[dict[str, dict[str, float]], list[CfVehicle]]:
    """Parse a CityFlow flow file into vehicle types and single vehicles.

    A flow entry makes vehicles at ``startTime, startTime + interval, ...`` up to ``endTime``
    (CityFlow's rule); vehicles are named ``flow_<entry>_<k>`` like CityFlow names them.

    Raises:
        ConversionError: on malformed entries or unknown roads, naming the entry.
    """
    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise ConversionError(f"{path}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from exc
    vtypes: dict[str, dict[str, float]] = {}
    key_to_type: dict[tuple[float, ...], str] = {}
    vehicles: list[CfVehicle] = []
    for k, entry in enumerate(data):
        where = f"{path}: flow[{k}]"
        veh = _req(entry, "vehicle", where)
        params = {p: float(veh[p]) for p in _VTYPE_KEYS if p in veh}
        key = tuple(params.get(p, math.nan) for p in _VTYPE_KEYS)
        if key not in key_to_type:
            key_to_type[key] = f"cf{len(key_to_type)}"
            vtypes[key_to_type[key]] = params
        route = tuple(str(x) for x in _req(entry, "route", where))
        if not route:
            raise ConversionError(f"{where}: empty route")
        for rd in route:
            if rd not in roads:
                raise ConversionError(f"{where}: route road {rd!r} is not in the roadnet")
        start = float(_req(entry, "startTime", where))
        end = float(entry.get("endTime", start))
        if end < 0:  # CityFlow uses endTime -1 for "forever": cap at the start only
            end = start
        interval = float(entry.get("interval", 1.0))
        if interval <= 0:
            raise ConversionError(f"{where}: interval must be > 0, got {interval}")
        t, n = start, 0
        while t <= end + 1e-9:
            vehicles.append(CfVehicle(f"flow_{k}_{n}", t, route, key_to_type[key]))
            n += 1
            t = start + n * interval
    # SUMO needs departures sorted; keep file order within a second (stable sort).
    vehicles.sort(key=lambda v: v.depart)
    return vtypes, vehicles


def load_cityflow(roadnet: Path, flow: Path) -> CfScenario:
    """Parse a CityFlow roadnet and flow pair."""
    inters, roads = parse_roadnet(roadnet)
    vtypes, vehicles = parse_flow(flow, roads)
    return CfScenario(inters, roads, vtypes, vehicles)


# ---------------------------------------------------------------------------------------------
# Plain XML writing
# ---------------------------------------------------------------------------------------------


def _f(x: float) -> str:
    """Fixed, platform-independent float formatting for XML attributes."""
    s = f"{x:.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _is_uturn(rl: CfRoadLink, roads: dict[str, CfRoad]) -> bool:
    a, b = roads[rl.start_road], roads[rl.end_road]
    return a.start == b.end and a.end == b.start


def _write(path: Path, root: ET.Element) -> None:
    ET.indent(root, space="    ")
    path.write_text(ET.tostring(root, encoding="unicode") + "\n")


def used_uturns(sc: CfScenario) -> set[tuple[str, str]]:
    """The u-turn roadLinks some vehicle's route makes: consecutive roads of a route that are
    each other's reverse, joined by a roadLink of the (non-virtual) intersection between."""
    links = {(rl.start_road, rl.end_road): i for i in sc.intersections.values() if not i.virtual
             for rl in i.road_links}
    out: set[tuple[str, str]] = set()
    for route in {v.route for v in sc.vehicles}:
        for a, b in itertools.pairwise(route):
            ra, rb = sc.roads[a], sc.roads[b]
            if ra.start == rb.end and ra.end == rb.start and (a, b) in links:
                out.add((a, b))
    return out


def write_plain_xml(sc: CfScenario, out: Path,
                    keep_uturns: set[tuple[str, str]] | None = None) -> dict[str, Path]:
    """Write nodes, edges and connections as SUMO plain XML into ``out``.

    Args:
        sc: The parsed scenario.
        out: Output folder.
        keep_uturns: U-turn roadLinks (from road, to road) to write as connections (the ones
            routes make, :func:`used_uturns`); every other u-turn is dropped.
    """
    keep = keep_uturns or set()
    nodes = ET.Element("nodes")
    for i in sc.intersections.values():
        attrs = {"id": i.id, "x": _f(i.x), "y": _f(i.y)}
        if i.signalised:
            attrs.update(type="traffic_light", tl=i.id)
        else:
            attrs["type"] = "priority"
        ET.SubElement(nodes, "node", attrs)
    edges = ET.Element("edges")
    for r in sc.roads.values():
        n = len(r.lane_speeds)
        e = ET.SubElement(edges, "edge", {
            "id": r.id, "from": r.start, "to": r.end, "numLanes": str(n),
            "speed": _f(max(r.lane_speeds)),
            "shape": " ".join(f"{_f(x)},{_f(y)}" for x, y in r.points),
            "spreadType": "right",
        })
        for j in range(n):
            cf = n - 1 - j  # SUMO lane j is CityFlow lane n-1-j
            ET.SubElement(e, "lane", {"index": str(j), "speed": _f(r.lane_speeds[cf]),
                                      "width": _f(r.lane_widths[cf])})
    cons = ET.Element("connections")
    seen: set[tuple[str, str]] = set()
    for i in sc.intersections.values():
        if i.virtual:
            continue  # CityFlow ignores roadLinks of virtual nodes; so do we
        for rl in i.road_links:
            pair = (rl.start_road, rl.end_road)
            if (_is_uturn(rl, sc.roads) and pair not in keep) or pair in seen:
                continue
            seen.add(pair)
            ET.SubElement(cons, "connection", {"from": rl.start_road, "to": rl.end_road})
    paths = {"nod": out / "net.nod.xml", "edg": out / "net.edg.xml", "con": out / "net.con.xml"}
    _write(paths["nod"], nodes)
    _write(paths["edg"], edges)
    _write(paths["con"], cons)
    return paths


_HEADER_RE = re.compile(r"<!-- generated on .*?-->\s*", re.S)


def _strip_header(path: Path) -> None:
    """Remove SUMO's 'generated on <date>' comment (and config echo) for deterministic files."""
    text = path.read_text()
    path.write_text(_HEADER_RE.sub("", text, count=1))


def _netconvert(args: list[str], cwd: Path) -> None:
    cmd = [_sumo.tool("netconvert"), *args, *NETCONVERT_OPTIONS]
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise ConversionError(
            f"netconvert failed (exit {proc.returncode}) in {cwd}:\n{proc.stderr.strip()}\n"
            f"command: {' '.join(cmd)}"
        )


# ---------------------------------------------------------------------------------------------
# Signals
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Link:
    index: int
    from_edge: str
    to_edge: str


def _attr(el: ET.Element, key: str, net_xml: Path) -> str:
    """An attribute netconvert always writes on ``el``; its absence means a broken net."""
    value = el.get(key)
    if value is None:
        raise ConversionError(f"{net_xml}: a <{el.tag}> element has no {key!r} attribute "
                              f"({dict(el.attrib)})")
    return value


def _tls_links(net_xml: Path) -> dict[str, list[_Link]]:
    """Read each traffic light's controlled links (linkIndex -> from/to edge) from a net."""
    out: dict[str, dict[int, _Link]] = {}
    for _, el in ET.iterparse(net_xml):
        tl = el.get("tl")
        if el.tag == "connection" and tl is not None:
            idx = int(_attr(el, "linkIndex", net_xml))
            out.setdefault(tl, {})[idx] = _Link(idx, _attr(el, "from", net_xml),
                                                _attr(el, "to", net_xml))
    return {tl: [d[i] for i in sorted(d)] for tl, d in out.items()}


def _responses(net_xml: Path) -> dict[str, list[str]]:
    """Read junction response strings: ``resp[node][i][-1 - j] == '1'`` if link i yields to j."""
    out: dict[str, list[str]] = {}
    for _, el in ET.iterparse(net_xml):
        if el.tag == "junction" and el.get("type") != "internal":
            reqs = sorted(el.findall("request"), key=lambda r: int(_attr(r, "index", net_xml)))
            if reqs:
                out[_attr(el, "id", net_xml)] = [_attr(r, "response", net_xml) for r in reqs]
    return out


def _phase_states(i: CfIntersection, links: list[_Link], resp: list[str] | None) -> list[list[str]]:
    """One 'G'/'g'/'r' state per CityFlow phase for the SUMO links of a signal."""
    by_pair = {(rl.start_road, rl.end_road): rl.index for rl in i.road_links}
    states = []
    for _, avail in i.phases:
        green = set(avail)
        st = ["G" if by_pair.get((ln.from_edge, ln.to_edge)) in green else "r" for ln in links]
        if resp is not None:
            for a in range(len(links)):
                if st[a] != "G" or a >= len(resp):
                    continue
                r = resp[a]
                # response is read right to left: character -1-b is link b
                if any(st[b] in "Gg" and b != a and len(r) > b and r[-1 - b] == "1"
                       for b in range(len(links))):
                    st[a] = "g"
        states.append(st)
    return states


def write_tls(
    sc: CfScenario, net_xml: Path, out: Path, *, permissive: bool
) -> dict[str, list[int]]:
    """Write a tlLogic file with CityFlow's fixed-time plan for every signalised node.

    Args:
        sc: The parsed scenario.
        net_xml: A net built from the plain XML, to read link indices (and responses).
        out: Output file.
        permissive: Apply the response-based 'G' to 'g' downgrade (needs a net that already
            has the CityFlow programs loaded, since the response depends on them).

    Returns:
        Per signal, the CityFlow phase index of every SUMO phase (yellows belong to the phase
        they end), since inserted yellows shift SUMO's phase indices.
    """
    links = _tls_links(net_xml)
    resp = _responses(net_xml) if permissive else {}
    root = ET.Element("additional")
    mapping: dict[str, list[int]] = {}
    for i in sc.intersections.values():
        if not i.signalised or i.id not in links:
            continue
        states = _phase_states(i, links[i.id], resp.get(i.id))
        tl = ET.SubElement(root, "tlLogic", {"id": i.id, "type": "static", "programID": "0",
                                              "offset": "0"})
        n = len(states)
        m = mapping.setdefault(i.id, [])
        for k, ((dur, _), st) in enumerate(zip(i.phases, states, strict=True)):
            nxt = states[(k + 1) % n]
            losing = [a for a, s in enumerate(st) if s in "Gg" and nxt[a] == "r"]
            y = min(YELLOW_TIME, dur - 1.0) if losing and dur > 1.0 else 0.0
            if dur - y > 0:
                ET.SubElement(tl, "phase", {"duration": _f(dur - y), "state": "".join(st)})
                m.append(k)
            if y > 0:
                ys = ["y" if a in losing else s for a, s in enumerate(st)]
                ET.SubElement(tl, "phase", {"duration": _f(y), "state": "".join(ys)})
                m.append(k)
    _write(out, root)
    return mapping


# ---------------------------------------------------------------------------------------------
# Routes
# ---------------------------------------------------------------------------------------------


def _no_path_reason(sc: CfScenario, a: str, b: str) -> str:
    """Why the SUMO net has no path from road ``a`` to road ``b`` (for the error message)."""
    ra, rb = sc.roads[a], sc.roads[b]
    node = sc.intersections.get(ra.end)
    links = {(rl.start_road, rl.end_road) for rl in node.road_links} if node else set()
    if ra.end == rb.start:
        if node is not None and node.virtual:
            return (f"they meet at {ra.end}, a virtual intersection (the net's edge, where "
                    "vehicles enter and leave): CityFlow lets no vehicle pass one")
        kind = "the u-turn" if ra.start == rb.end else "the movement"
        if (a, b) not in links:
            return (f"they meet at intersection {ra.end}, which has no roadLink for "
                    f"{kind} {a} -> {b}, and no other way leads from {a} to {b}")
        return (f"intersection {ra.end} has a roadLink for {kind}, but SUMO built no "
                "connection for it (check its lanes and laneLinks)")
    return (f"{a} ends at {ra.end} and {b} starts at {rb.start}, and no chain of roadLinks "
            f"leads from one to the other")


def _expand_route(route: tuple[str, ...], net: Any, where: str,
                  sc: CfScenario | None = None) -> tuple[list[str], bool]:
    """Join non-adjacent consecutive roads with a shortest path in the SUMO net.

    Raises:
        ConversionError: naming ``where`` (the vehicle), the movement and why no path exists.
    """
    full = [route[0]]
    repaired = False
    for a, b in itertools.pairwise(route):
        ea, eb = net.getEdge(a), net.getEdge(b)
        if eb in ea.getOutgoing():
            full.append(b)
            continue
        path, _cost = net.getShortestPath(ea, eb)
        if not path:
            why = f": {_no_path_reason(sc, a, b)}" if sc is not None else ""
            raise ConversionError(f"{where}: no path in the SUMO net from road {a!r} to "
                                  f"{b!r} (route {' '.join(route)}){why}")
        full.extend(e.getID() for e in path[1:])
        repaired = True
    return full, repaired


def write_routes(sc: CfScenario, net_xml: Path, out: Path) -> dict[str, int]:
    """Write vehicle types, routes and vehicles; return counts (vehicles, repaired routes)."""
    net = _sumo.sumolib().net.readNet(str(net_xml), withInternal=False)
    root = ET.Element("routes")
    for tid, p in sc.vtypes.items():
        attrs = {"id": tid, "vClass": "passenger", "carFollowModel": "Krauss"}
        mapping = {"length": "length", "width": "width", "minGap": "minGap",
                   "maxSpeed": "maxSpeed", "usualPosAcc": "accel", "usualNegAcc": "decel",
                   "maxNegAcc": "emergencyDecel", "headwayTime": "tau"}
        for cf_key, sumo_key in mapping.items():
            if cf_key in p:
                attrs[sumo_key] = _f(p[cf_key])
        ET.SubElement(root, "vType", attrs)
    routes: dict[tuple[str, ...], str] = {}
    repaired = 0
    vehicles = []
    for v in sc.vehicles:
        if v.route not in routes:
            edges, rep = _expand_route(v.route, net, f"vehicle {v.id}", sc)
            repaired += rep
            rid = f"r{len(routes)}"
            routes[v.route] = rid
            ET.SubElement(root, "route", {"id": rid, "edges": " ".join(edges)})
        vehicles.append((v, routes[v.route]))
    for v, rid in vehicles:
        ET.SubElement(root, "vehicle", {"id": v.id, "type": v.vtype, "route": rid,
                                        "depart": _f(v.depart), "departLane": "best",
                                        "departSpeed": "max"})
    _write(out, root)
    return {"vehicles": len(vehicles), "routes": len(routes), "repaired_routes": repaired}


# ---------------------------------------------------------------------------------------------
# The whole conversion
# ---------------------------------------------------------------------------------------------


def convert(roadnet: Path, flow: Path, out: Path) -> dict[str, Any]:
    """Convert a CityFlow scenario into ``out`` (net.net.xml, routes.rou.xml, tl_mapping.json).

    Three netconvert passes: A (plain XML, default programs) gives the link indices; B loads
    CityFlow's programs with all greens 'G' so the response matrix is the one under that plan;
    C loads the final programs with 'g' where a green link yields to a simultaneous green.

    Returns:
        A summary: counts of nodes, edges, lanes, signals, vehicles, routes and repairs, and
        the CityFlow-to-SUMO phase mapping.
    """
    out.mkdir(parents=True, exist_ok=True)
    sc = load_cityflow(roadnet, flow)
    uturns = used_uturns(sc)
    plain = write_plain_xml(sc, out, uturns)
    net_a = out / "passA.net.xml"
    _netconvert(["-n", plain["nod"].name, "-e", plain["edg"].name, "-x", plain["con"].name,
                 "-o", net_a.name], out)
    tll_b = out / "passB.tll.xml"
    write_tls(sc, net_a, tll_b, permissive=False)
    net_b = out / "passB.net.xml"
    _netconvert(["-s", net_a.name, "-i", tll_b.name, "-o", net_b.name], out)
    tll = out / "net.tll.xml"
    mapping = write_tls(sc, net_b, tll, permissive=True)
    net = out / "net.net.xml"
    _netconvert(["-s", net_b.name, "-i", tll.name, "-o", net.name], out)
    for p in (net_a, net_b, tll_b):
        p.unlink()
    _strip_header(net)
    counts = write_routes(sc, net, out / "routes.rou.xml")
    (out / "tl_mapping.json").write_text(json.dumps(mapping, indent=1, sort_keys=True) + "\n")
    return {
        "nodes": len(sc.intersections),
        "signals": sum(i.signalised for i in sc.intersections.values()),
        "roads": len(sc.roads),
        "lanes": sc.n_lanes,
        "road_links": sum(len(i.road_links) for i in sc.intersections.values() if not i.virtual),
        "edge_connections": _count_edge_pairs(sc, uturns),
        **counts,
        **({"uturns_kept": len(uturns)} if uturns else {}),
    }


def _count_edge_pairs(sc: CfScenario, kept: set[tuple[str, str]] | None = None) -> int:
    pairs = {(rl.start_road, rl.end_road) for i in sc.intersections.values() if not i.virtual
             for rl in i.road_links
             if not _is_uturn(rl, sc.roads) or (rl.start_road, rl.end_road) in (kept or set())}
    return len(pairs)
