"""Datasets of your own: the plugin contract for scenarios, and their checksums.

A dataset is declared under ``datasets:`` in a task file (paths relative to that file) and is
one of two kinds::

    datasets:
      mynet:                       # an id: lowercase letters, digits and '-'
        cityflow: mynet/           # a CityFlow folder: its config.json (roadnetFile,
                                   # flowFile), else the one *roadnet*.json and the one other
                                   # *.json in it; or {roadnet: FILE, flow: FILE}
        description: "..."         # optional, one line for listings
      mygrid:
        sumo:                      # a native SUMO scenario
          net: grid/grid.net.xml
          routes: grid/grid.rou.xml          # or a list; trips and flows are fine
          additional: [grid/types.add.xml]   # optional: vTypes, detectors, ...
          signals: grid/tls.add.xml          # optional: signal programs that replace the net's
        # or: sumo: grid/  (the one *.net.xml, every *.rou.xml, every *.add.xml in it)

The file is read without SUMO. On the first build of a dataset the sha256 of each of its
files is recorded in the task file's lock file (``<task file stem>.lock.json`` beside it);
every later build verifies them, so a silently edited file cannot change a result. A
``sha256: {file: hash}`` mapping in the declaration pins the hashes instead (as the shipped
datasets are pinned in :mod:`benchmark.datasets`).

:func:`spec_from_path` makes the same spec from a folder or file given on the command line
(``python -m benchmark scenarios PATH --build --validate``); nothing is pinned then.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmark.datasets import DatasetError, DatasetSpec

#: Dataset ids: the prefix of task ids (``<dataset>/<name>-v<N>``).
DATASET_ID_PATTERN = r"^[a-z0-9][a-z0-9-]*$"
_ID_RE = re.compile(DATASET_ID_PATTERN)


class DeclarationError(ValueError):
    """A dataset declaration is wrong; ``where`` is the field below the declaration
    (e.g. ``("sumo", "net")``) so the task loader can name the line."""

    def __init__(self, message: str, *where: str) -> None:
        super().__init__(message)
        self.message = message
        self.where: tuple[str, ...] = where


# ---------------------------------------------------------------------------------------------
# Finding the files
# ---------------------------------------------------------------------------------------------


def _rel(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` (with ``..`` if outside it), so that a lock file and a
    task file move together with the data."""
    return Path(os.path.relpath(path.resolve(), root.resolve())).as_posix()


def _existing(root: Path, name: str, what: str, *where: str) -> Path:
    p = (root / name) if not Path(name).is_absolute() else Path(name)
    if not p.is_file():
        hint = " (it is a folder; name a file)" if p.is_dir() else ""
        raise DeclarationError(f"{what} {p} does not exist{hint}", *where)
    return p


def cityflow_files(folder: Path, *where: str) -> tuple[Path, Path]:
    """The roadnet and flow of a CityFlow folder: those its ``config.json`` names, else the
    one ``*roadnet*.json`` and the one other ``*.json`` (``config*.json`` aside).

    Raises:
        DeclarationError: if the folder is missing or the files are not found or ambiguous,
            naming what was found and how to say it explicitly.
    """
    if not folder.is_dir():
        raise DeclarationError(f"CityFlow folder {folder} does not exist", *where)
    config = folder / "config.json"
    if config.is_file():
        try:
            cfg = json.loads(config.read_text())
            base = folder / str(cfg.get("dir", "") or "")
            roadnet, flow = base / str(cfg["roadnetFile"]), base / str(cfg["flowFile"])
        except (ValueError, KeyError, TypeError) as exc:
            raise DeclarationError(f"{config}: not a CityFlow config with roadnetFile and "
                                   f"flowFile ({type(exc).__name__}: {exc})", *where) from None
        if not roadnet.is_file() or not flow.is_file():
            # CityFlow's "dir" is often relative to where CityFlow ran, not to the config.
            roadnet, flow = folder / Path(cfg["roadnetFile"]).name, folder / Path(cfg["flowFile"]).name
        for p in (roadnet, flow):
            if not p.is_file():
                raise DeclarationError(f"{config} names {p.name}, which is not in {folder}",
                                       *where)
        return roadnet, flow
    jsons = sorted(p for p in folder.glob("*.json") if not p.name.startswith("config"))
    roadnets = [p for p in jsons if "roadnet" in p.name.lower()]
    others = [p for p in jsons if p not in roadnets]
    if len(roadnets) == 1 and len(others) == 1:
        return roadnets[0], others[0]
    found = ", ".join(p.name for p in jsons) or "no .json file"
    raise DeclarationError(
        f"cannot tell the roadnet and flow apart in {folder} (found: {found}); a CityFlow "
        f"folder holds one *roadnet*.json and one flow .json, or a config.json naming them. "
        f"Else name them: cityflow: {{roadnet: FILE, flow: FILE}}", *where)


def sumo_files(folder: Path, *where: str) -> tuple[Path, list[Path], list[Path]]:
    """The net, route files and additional files of a native SUMO folder: the one
    ``*.net.xml``, every ``*.rou.xml`` and every ``*.add.xml`` (sorted by name)."""
    if not folder.is_dir():
        raise DeclarationError(f"SUMO folder {folder} does not exist", *where)
    nets = sorted(folder.glob("*.net.xml"))
    routes = sorted(folder.glob("*.rou.xml"))
    adds = sorted(folder.glob("*.add.xml"))
    if len(nets) != 1 or not routes:
        raise DeclarationError(
            f"a SUMO folder holds one *.net.xml and at least one *.rou.xml; {folder} has "
            f"{len(nets)} net file(s) and {len(routes)} route file(s). Else name them: "
            f"sumo: {{net: FILE, routes: FILE}}", *where)
    return nets[0], routes, adds


def _as_list(value: str | Sequence[str] | None) -> list[str]:
    if value is None:
        return []
    return [value] if isinstance(value, str) else list(value)


def spec_from_declaration(dataset_id: str, decl: dict[str, Any], base: Path, *,
                          declared_in: str = "", lock_file: Path | None = None) -> DatasetSpec:
    """A :class:`DatasetSpec` from one ``datasets:`` entry (already type-checked by the task
    models: exactly one of ``cityflow`` / ``sumo``), with every file found and checked to
    exist. Paths are relative to ``base`` (the task file's folder).

    Raises:
        DeclarationError: naming the field, for a bad id or a missing or ambiguous file.
    """
    if not _ID_RE.match(dataset_id):
        raise DeclarationError(
            f"invalid dataset id {dataset_id!r}: use lowercase letters, digits and '-' "
            f"(pattern {DATASET_ID_PATTERN}); it is the prefix of the dataset's task ids")
    common: dict[str, Any] = {
        "description": str(decl.get("description") or ""),
        "sha256": dict(decl.get("sha256") or {}),
        "declared_in": declared_in, "lock_file": str(lock_file) if lock_file else "",
    }
    root = base.resolve()
    cf = decl.get("cityflow")
    if cf is not None:
        if isinstance(cf, str):
            roadnet, flow = cityflow_files(root / cf, "cityflow")
        else:
            roadnet = _existing(root, cf["roadnet"], "roadnet", "cityflow", "roadnet")
            flow = _existing(root, cf["flow"], "flow", "cityflow", "flow")
        spec = DatasetSpec(dataset_id, "", "", _rel(roadnet, root), _rel(flow, root),
                           source=f"CityFlow files {roadnet.resolve().parent}", format="cityflow",
                           root=str(root), **common)
    else:
        sm = decl["sumo"]
        if isinstance(sm, str):
            net, routes, adds = sumo_files(root / sm, "sumo")
            signals = None
        else:
            net = _existing(root, sm["net"], "net", "sumo", "net")
            rlist = _as_list(sm.get("routes"))
            if not rlist:
                raise DeclarationError("give at least one route file", "sumo", "routes")
            routes = [_existing(root, r, "route file", "sumo", "routes") for r in rlist]
            adds = [_existing(root, a, "additional file", "sumo", "additional")
                    for a in _as_list(sm.get("additional"))]
            signals = (_existing(root, sm["signals"], "signal program", "sumo", "signals")
                       if sm.get("signals") else None)
        spec = DatasetSpec(dataset_id, "", "", _rel(net, root), _rel(routes[0], root),
                           source=f"SUMO files {net.resolve().parent}", format="sumo", root=str(root),
                           routes=tuple(_rel(r, root) for r in routes[1:]),
                           additional=tuple(_rel(a, root) for a in adds),
                           signals=_rel(signals, root) if signals else "", **common)
    unknown = sorted(set(spec.sha256) - set(spec.file_names()))
    if unknown:
        raise DeclarationError(f"sha256 names {', '.join(map(repr, unknown))}, not a file of "
                               f"this dataset ({', '.join(spec.file_names())})", "sha256")
    return spec


def spec_from_path(path: Path) -> DatasetSpec:
    """A dataset straight from a folder or file on the command line: a CityFlow folder or
    roadnet file (its flow beside it), or a SUMO folder or ``.net.xml`` (the route and
    additional files beside it). The id is the folder's name, made id-safe; nothing is
    pinned (no lock file).

    Raises:
        DatasetError: if the path is neither kind.
    """
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    dataset_id = re.sub(r"[^a-z0-9-]+", "-", folder.resolve().name.lower()).strip("-") or "scenario"
    decl: dict[str, Any]
    if path.is_file() and path.name.endswith(".net.xml"):
        _net, routes, adds = sumo_files(folder)
        decl = {"sumo": {"net": path.name, "routes": [r.name for r in routes],
                         "additional": [a.name for a in adds]}}
    elif path.is_file() and path.suffix == ".json":
        if "roadnet" not in path.name.lower():
            raise DatasetError(f"{path}: give the CityFlow roadnet file (or its folder)")
        others = [p for p in sorted(folder.glob("*.json"))
                  if p != path and not p.name.startswith("config") and "roadnet" not in p.name]
        if len(others) != 1:
            raise DatasetError(f"{path}: expected one flow .json beside it in {folder}, found "
                               f"{', '.join(p.name for p in others) or 'none'}")
        decl = {"cityflow": {"roadnet": path.name, "flow": others[0].name}}
    elif path.is_dir() and any(path.glob("*.net.xml")):
        decl = {"sumo": "."}
    elif path.is_dir():
        decl = {"cityflow": "."}
    else:
        raise DatasetError(f"{path} does not exist: give a dataset id, a CityFlow folder or "
                           "roadnet file, or a SUMO folder or .net.xml file")
    try:
        return spec_from_declaration(dataset_id, decl, folder,
                                     declared_in=f"{path} (command line)")
    except DeclarationError as exc:
        raise DatasetError(f"{path}: {exc.message}") from None


# ---------------------------------------------------------------------------------------------
# Checksums: recorded on first build, verified after
# ---------------------------------------------------------------------------------------------


def lock_path(tasks_file: Path) -> Path:
    """The lock file of a task file: ``<stem>.lock.json`` beside it."""
    return tasks_file.with_name(f"{tasks_file.stem}.lock.json")
