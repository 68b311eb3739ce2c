"""The SUMO route file of the mapped NGSIM tracks: written, prepared once per file, cached.

:func:`write_routes` writes one SUMO vehicle per mapped track (id = track id, ``depart`` =
entry time, ``departPos``/``departSpeed``/``arrivalPos`` from the track); :func:`prepare`
reads the NGSIM file, maps it (:mod:`benchmark.ngsim_map.mapping`) and writes the routes once
per file and scenario, into a cache below :data:`CACHE_DIR` that the demonstrations
(:mod:`benchmark.ngsim_map.replay`) share.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmark import ngsim as _ngsim
from benchmark import scenario as _scenario
from benchmark.ngsim import resolve_ngsim_path
from benchmark.ngsim_map.availability import is_ngsim_task
from benchmark.ngsim_map.mapping import (
    MAPPING_VERSION,
    MAX_FILL_FRAMES,
    MIN_FRAMES,
    V_MAX,
    MappedTrack,
    NetGeometry,
    NgsimMappingError,
    map_tracks,
)
from benchmark.versioning import closure_hash

#: Root of the NGSIM caches (mappings and demonstrations); None means
#: ``<benchmark.scenario.CACHE_ROOT>/ngsim``.
CACHE_DIR: Path | None = None


# ---------------------------------------------------------------------------------------------
# The SUMO route file
# ---------------------------------------------------------------------------------------------

_VCLASS = {1: "motorcycle", 2: "passenger", 3: "truck"}


def write_routes(mapped: Sequence[MappedTrack], path: Path) -> Path:
    """Write one SUMO vehicle per mapped track (atomically).

    Each vehicle has its own vType (NGSIM length, width and class; ``maxSpeed`` =
    :data:`V_MAX`; SUMO's defaults otherwise, so a SUMO model driving these routes is SUMO's
    uncalibrated Krauss). ``insertionChecks="none"`` inserts every vehicle exactly at its
    recorded time, place and speed (SUMO would otherwise delay vehicles recorded closer than
    its own safe gap, e.g. those standing in a queue when the recording starts), and
    ``departLane="best"`` lets SUMO choose the lane (NGSIM lane numbers do not match the net's
    lanes, and the LA notes show that other choices cause wrong-lane teleports).
    """
    root = ET.Element("routes")
    for m in mapped:
        ET.SubElement(root, "vType", {
            "id": f"ngsim_{m.track_id}", "vClass": _VCLASS.get(m.v_class, "passenger"),
            "length": f"{m.length_m:.3f}", "width": f"{m.width_m:.3f}",
            "maxSpeed": f"{V_MAX:g}",
        })
    for m in sorted(mapped, key=lambda m: (m.entry_time, m.track_id)):
        veh = ET.SubElement(root, "vehicle", {
            "id": m.track_id, "type": f"ngsim_{m.track_id}", "depart": f"{m.entry_time:.1f}",
            "departLane": "best", "departPos": f"{m.depart_pos:.3f}",
            "departSpeed": f"{float(m.speed[0]):.6f}", "arrivalPos": f"{m.arrival_pos:.3f}",
            "insertionChecks": "none",
        })
        ET.SubElement(veh, "route", {"edges": " ".join(m.edges)})
    ET.indent(root, space="    ")
    text = ET.tostring(root, encoding="unicode") + "\n"
    path = Path(path)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


# ---------------------------------------------------------------------------------------------
# Preparation (read + map + routes), cached
# ---------------------------------------------------------------------------------------------


def _cache_root() -> Path:
    if CACHE_DIR is not None:
        return Path(CACHE_DIR)
    return _scenario.CACHE_ROOT / "ngsim"


def file_identity(path: Path) -> dict[str, Any]:
    """What identifies the NGSIM file in cache keys: resolved path, size and mtime.

    Hashing the 1.5 GB file on every run would cost seconds; any edit or replacement changes
    size or mtime.
    """
    st = path.stat()
    return {"path": str(path.resolve()), "size": int(st.st_size), "mtime_ns": int(st.st_mtime_ns)}


@dataclass(frozen=True)
class PreparedNgsim:
    """The mapped NGSIM data for one scenario build, as cached on disk.

    Attributes:
        key: Cache key.
        folder: Cache folder (``routes.rou.xml``, ``tracks.npz``, ``report.json``).
        source: :func:`file_identity` of the CSV.
        report: The mapping report (dict) plus the reader's summary.
        table: Track id -> ``(entry time, speeds, route positions)``.
    """

    key: str
    folder: Path
    source: dict[str, Any]
    report: dict[str, Any]
    table: dict[str, tuple[float, np.ndarray, np.ndarray]]

    @property
    def route_file(self) -> Path:
        """The SUMO route file of the mapped tracks."""
        return self.folder / "routes.rou.xml"


def _map_key(source: dict[str, Any], scenario: Any, params: dict[str, Any]) -> str:
    blob = json.dumps({"source": source, "mapping": MAPPING_VERSION, "scenario": scenario.key,
                       "code": closure_hash(Path(__file__)), "params": params},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def prepare(scenario: Any, *, path: str | os.PathLike[str] | None = None,
            periods: Sequence[int] | None = None) -> PreparedNgsim:
    """Read, map and write routes for the NGSIM file (once per file and scenario; cached).

    Args:
        scenario: The built LA scenario (``la-ngsim``).
        path: The NGSIM CSV; default :data:`~benchmark.ngsim.NGSIM_ENV_VAR`.
        periods: Recording periods to keep (None: all).

    Raises:
        NgsimDataMissing: the file is not there (the message says how to get it).
        NgsimMappingError: the mapping table does not fit the scenario's net, or no track
            could be mapped (the message gives the reasons).
    """
    csv_path = resolve_ngsim_path(path)
    source = file_identity(csv_path)
    params = {"min_frames": MIN_FRAMES, "max_fill_frames": MAX_FILL_FRAMES,
              "periods": list(periods) if periods is not None else None, "v_max": V_MAX}
    key = _map_key(source, scenario, params)
    root = _cache_root()
    folder = root / f"map-{scenario.id}-{key}"
    if not (folder / "report.json").is_file():
        tracks, read_report = _ngsim.read_ngsim(csv_path)
        geo = NetGeometry.from_net(Path(scenario.net_file))
        t0 = read_report.period_start_ms[0] if read_report.period_start_ms else None
        mapped, report = map_tracks(tracks, geo, t0_ms=t0, periods=periods)
        if not mapped:
            raise NgsimMappingError(
                f"{csv_path}: none of the {report.tracks} Lankershim tracks could be mapped "
                f"to the LA net ({report.summary()}). Check the mapping table in "
                f"benchmark/ngsim_map/mapping.py against the file.")
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".map-{key}-", dir=root))
        try:
            write_routes(mapped, tmp / "routes.rou.xml")
            offsets = np.cumsum([0] + [m.n_frames for m in mapped])
            np.savez_compressed(
                tmp / "tracks.npz", ids=np.array([m.track_id for m in mapped]),
                entry=np.array([m.entry_time for m in mapped]), offsets=offsets,
                speed=np.concatenate([m.speed for m in mapped]),
                position=np.concatenate([m.position for m in mapped]))
            info = {"source": source, "key": key, "mapping_version": MAPPING_VERSION,
                    "scenario_key": scenario.key, "params": params,
                    "reader": read_report.summary(),
                    "reader_dropped": [list(d) for d in read_report.dropped],
                    "summary": report.summary(), **report.to_dict(),
                    "mapped_tracks": [{"track_id": m.track_id, "entry_time": m.entry_time,
                                       "edges": list(m.edges), "depart_pos": m.depart_pos,
                                       "arrival_pos": m.arrival_pos,
                                       "depart_shortfall": m.depart_shortfall,
                                       "arrival_overshoot": m.arrival_overshoot,
                                       "arrival_extension": m.arrival_extension,
                                       "filled_frames": m.filled_frames,
                                       "visits": [v.describe() for v in m.visits]}
                                      for m in mapped]}
            (tmp / "report.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")
            if folder.exists():
                shutil.rmtree(folder)
            try:
                os.replace(tmp, folder)
            except OSError:  # another process finished the same preparation first
                shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    report = json.loads((folder / "report.json").read_text())
    with np.load(folder / "tracks.npz") as z:
        ids, entry, offsets = z["ids"], z["entry"], z["offsets"]
        speed, position = z["speed"], z["position"]
    table = {str(tid): (float(entry[i]), speed[offsets[i]:offsets[i + 1]],
                        position[offsets[i]:offsets[i + 1]]) for i, tid in enumerate(ids)}
    return PreparedNgsim(key, folder, source, report, table)


def ngsim_route_file(scenario: Any, *, path: str | os.PathLike[str] | None = None) -> Path:
    """The route file of the mapped NGSIM tracks (prepared and cached on first use)."""
    return prepare(scenario, path=path).route_file


def task_base_route_file(task: Any, scenario: Any) -> Path:
    """The vehicles every run of a task must simulate: the NGSIM routes for an NGSIM task,
    else the scenario's own flow.

    For the harness code that starts from ``scenario.route_file`` (SUMO-model methods and
    their vType variants, the ``unfinished_vehicles`` count): on an NGSIM task that file is
    the CityFlow flow, whose vehicles are not the demonstrations' vehicles.
    """
    return ngsim_route_file(scenario) if is_ngsim_task(task) else Path(scenario.route_file)
