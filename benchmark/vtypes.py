"""Route-file variants with every vehicle type set to one car-following model: how a SUMO
expert, a calibrated Krauss (the CFM rows) or any :class:`~benchmark.api.SumoModel` policy
drives a task's vehicles."""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from benchmark.scenario import Scenario


def _fmt(x: float) -> str:
    return f"{float(x):.6g}"


def write_vtype_variant(scenario: Scenario, tag: str, model: str, params: dict[str, float],
                        per_vehicle: dict[str, dict[str, float]] | None = None,
                        folder: Path | None = None, base: Path | None = None) -> Path:
    """Write a copy of the scenario's routes with every vType set to a car-following model.

    The flow's own vehicle attributes (length, width, maxSpeed, ...) are kept; ``params``
    override them. With ``per_vehicle``, each vehicle gets its own vType.
    Writes atomically and reuses an identical existing file.

    Args:
        scenario: The built scenario.
        tag: Short name for the file (e.g. the expert name).
        model: SUMO carFollowModel.
        params: vType attributes for every vehicle.
        per_vehicle: Optional vehicle id -> attribute overrides.
        folder: Where to write (default: the scenario's build folder).
        base: Route file to start from (default: the scenario's flow; an NGSIM task passes
            its own vehicles).

    Returns:
        The route file path (its name contains a hash of the content).
    """
    tree = ET.parse(base or scenario.route_file)
    root = tree.getroot()
    base_types = {vt.get("id"): vt for vt in root.findall("vType")}
    for vt in base_types.values():
        vt.set("carFollowModel", model)
        for k, v in params.items():
            vt.set(k, _fmt(v))
    if per_vehicle:
        insert_at = len(base_types)
        for veh in root.findall("vehicle"):
            vid = veh.get("id")
            over = per_vehicle.get(vid) if vid is not None else None
            if not over:
                continue
            base_vt = base_types.get(veh.get("type"))
            if base_vt is None:
                raise ValueError(f"{base or scenario.route_file}: vehicle {vid!r} has type "
                                 f"{veh.get('type')!r}, not a vType of the file: cannot "
                                 "give it its own vType")
            vt_id = f"{base_vt.get('id')}_{vid}"
            nt = ET.Element("vType", dict(base_vt.attrib))
            nt.set("id", vt_id)
            for k, v in over.items():
                nt.set(k, _fmt(v))
            root.insert(insert_at, nt)
            insert_at += 1
            veh.set("type", vt_id)
    ET.indent(root, space="    ")
    text = ET.tostring(root, encoding="unicode") + "\n"
    h = hashlib.sha256(text.encode()).hexdigest()[:12]
    out_dir = folder or scenario.folder
    out = out_dir / f"routes.{tag}-{h}.rou.xml"
    if not out.is_file():
        tmp = out.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, out)
    return out
