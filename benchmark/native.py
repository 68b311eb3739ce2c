"""Native SUMO scenarios: a net plus routes (and optional additional files and signal
programs) made into the same build folder a CityFlow conversion gives.

What a build does, so that every part of the harness treats it as a converted scenario:

* the net is copied byte for byte to ``net.net.xml`` (its own signal programs stay; the
  environment reads signals from the running programs, lanes and links from the net);
* the route files are normalised by ``duarouter`` into one ``routes.rou.xml``: trips and
  flows become single vehicles with explicit routes, sorted by departure (what SUMO itself
  would simulate, with the routing fixed once at build time, as a CityFlow route is fixed);
  every vehicle type a vehicle uses is written into that file, and a vehicle without a type
  gets ``DEFAULT_VEHTYPE``, written out too, so an expert's car-following model
  (:func:`benchmark.vtypes.write_vtype_variant`) replaces every type the flow uses;
* additional files are copied, with their ``vType`` definitions moved into the routes (SUMO
  refuses a type defined twice), and the signal program file last: every simulation loads
  them in that order (``summary["additional_files"]``, :func:`benchmark.scenario.sumo_command`);
* ``summary.json`` counts the net's nodes, signals, edges, lanes and edge-pair links with
  sumolib, so validation checks the simulation against the source net as it checks a
  conversion against CityFlow.

Builds are cached like conversions: keyed by the sha256 of every input file (with its
role), :data:`NATIVE_VERSION` and the SUMO version; written atomically.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from benchmark import sumo as _sumo
from benchmark.datasets import DatasetSpec, sha256_file
from benchmark.scenario import Scenario, publish_build

#: Bump when a native build's output changes; part of its cache key.
NATIVE_VERSION = "1"


class NativeScenarioError(RuntimeError):
    """A native SUMO scenario cannot be built; the message names the file and the cause."""


def native_key(spec: DatasetSpec) -> str:
    """Cache key of a native build: every input's role and sha256, this builder's version
    and the SUMO version."""
    h = hashlib.sha256()
    roles = ([("net", spec.roadnet), ("routes", spec.flow)]
             + [("routes", r) for r in spec.routes]
             + [("additional", a) for a in spec.additional]
             + ([("signals", spec.signals)] if spec.signals else []))
    for role, name in roles:
        h.update(f"{role}={sha256_file(spec.path / name)};".encode())
    h.update(f"native={NATIVE_VERSION};sumo={_sumo.sumo_version()}".encode())
    return h.hexdigest()[:16]


def _safe_name(i: int, name: str) -> str:
    return f"add{i:02d}_{re.sub(r'[^A-Za-z0-9._-]+', '_', Path(name).name)}"


def _split_types(src: Path, dst: Path) -> bool:
    """Copy an additional file without its vType definitions; True if it had any."""
    tree = ET.parse(src)
    root = tree.getroot()
    types = [el for el in root if el.tag in ("vType", "vTypeDistribution")]
    for el in types:
        root.remove(el)
    if types:
        ET.indent(root, space="    ")
        dst.write_text(ET.tostring(root, encoding="unicode") + "\n", encoding="utf-8")
    else:
        shutil.copyfile(src, dst)
    return bool(types)


def _normalise_routes(spec: DatasetSpec, net: Path, type_files: list[Path], out: Path) -> int:
    """duarouter: every route file into one file of vehicles with explicit routes."""
    routes = [spec.path / spec.flow, *(spec.path / r for r in spec.routes)]
    cmd = [_sumo.tool("duarouter"), "--net-file", str(net),
           "--route-files", ",".join(str(r) for r in routes),
           "--output-file", str(out), "--seed", "0", "--no-step-log", "true",
           "--write-license", "false", "--ignore-errors", "false",
           "--routing-threads", "1"]
    if type_files:
        cmd += ["--additional-files", ",".join(str(p) for p in type_files)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        err = (proc.stderr or proc.stdout).strip().splitlines()
        raise NativeScenarioError(
            f"dataset {spec.id!r}: duarouter cannot route {', '.join(map(str, routes))} on "
            f"{spec.path / spec.roadnet}: {' '.join(err[-3:]).rstrip('.')}. Fix the route file (a trip "
            f"between edges the net does not connect, an unknown edge or type)")
    alt = out.with_name(out.name.replace(".rou.xml", ".rou.alt.xml"))
    alt.unlink(missing_ok=True)
    tree = ET.parse(out)
    root = tree.getroot()
    if root.find("vTypeDistribution") is not None:
        raise NativeScenarioError(
            f"dataset {spec.id!r}: vTypeDistribution is not supported (an expert sets one "
            f"car-following model per vehicle type); give each vehicle a vType")
    types = {vt.get("id") for vt in root.findall("vType")}
    vehicles = root.findall("vehicle")
    untyped = [v for v in vehicles if not v.get("type")]
    for v in untyped:
        v.set("type", "DEFAULT_VEHTYPE")
    if untyped and "DEFAULT_VEHTYPE" not in types:
        root.insert(0, ET.Element("vType", {"id": "DEFAULT_VEHTYPE"}))
    for v in vehicles:
        if v.get("type") not in types | {"DEFAULT_VEHTYPE"}:
            raise NativeScenarioError(f"dataset {spec.id!r}: vehicle {v.get('id')!r} has type "
                                      f"{v.get('type')!r}, which no file of the dataset defines")
    others = sorted({el.tag for el in root} - {"vType", "vehicle", "route"})
    if others:
        raise NativeScenarioError(
            f"dataset {spec.id!r}: the routes hold {', '.join(others)} after routing; only "
            f"vehicles (with vTypes and routes) can be agents")
    if not vehicles:
        raise NativeScenarioError(f"dataset {spec.id!r}: the route files define no vehicle")
    ET.indent(root, space="    ")
    out.write_text('<?xml version="1.0" encoding="UTF-8"?>\n'
                   + ET.tostring(root, encoding="unicode") + "\n", encoding="utf-8")
    return len(vehicles)


def _net_counts(net: Path) -> dict[str, int]:
    """Counts of the net as validation compares them: nodes, signals, normal edges and
    lanes, and distinct (from edge, to edge) pairs of lane links."""
    n = _sumo.sumolib().net.readNet(str(net), withInternal=False, withPrograms=False)
    edges = [e for e in n.getEdges(withInternal=False) if e.getFunction() != "internal"]
    pairs = {(e.getID(), o.getID()) for e in edges for o in e.getOutgoing()}
    return {"nodes": len(n.getNodes()), "signals": len(n.getTrafficLights()),
            "roads": len(edges), "lanes": sum(e.getLaneNumber() for e in edges),
            "edge_connections": len(pairs)}


def build_native(spec: DatasetSpec, *, cache: Path, force: bool = False) -> Scenario:
    """Build (once, cached) a native SUMO dataset into a scenario folder.

    Raises:
        NativeScenarioError: if the routes cannot be routed or use what an agent cannot be.
    """
    key = native_key(spec)
    folder = cache / f"{spec.id}-{key}"
    done = folder / "summary.json"
    if done.is_file() and not force:
        return Scenario(spec.id, folder, key, json.loads(done.read_text()))
    cache.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{spec.id}-", dir=cache))
    try:
        net = tmp / "net.net.xml"
        shutil.copyfile(spec.path / spec.roadnet, net)
        additional: list[str] = []
        type_sources: list[Path] = []
        inputs = [*spec.additional, *([spec.signals] if spec.signals else [])]
        for i, name in enumerate(inputs):
            dst = tmp / _safe_name(i, name)
            if _split_types(spec.path / name, dst):
                type_sources.append(spec.path / name)
            additional.append(dst.name)
        n_veh = _normalise_routes(spec, net, type_sources, tmp / "routes.rou.xml")
        summary: dict[str, Any] = {
            **_net_counts(net), "vehicles": n_veh, "format": "sumo", "cache_key": key,
            "additional_files": additional,
            "sources": {name: sha256_file(spec.path / name) for name in spec.file_names()},
        }
        publish_build(tmp, folder, summary, replace=force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return Scenario(spec.id, folder, key, json.loads(done.read_text()))
