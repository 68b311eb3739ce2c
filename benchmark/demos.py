"""Expert demonstrations: record, validate, store and load.

A demonstration set is what a method learns from: per vehicle and step the time, vehicle,
lane, route position, speed, the observation the environment gives, and the action (the
speed the expert chose for the next step). It is stored as a versioned folder::

    demos/<name>/manifest.json   scenario hash, expert spec, seed, SUMO version, shapes
    demos/<name>/arrays.npz      the columns below (compressed)

and validated whenever it is constructed (:class:`Demonstrations` is frozen and checks its
arrays in ``__post_init__``), so a corrupt or mismatched file fails loudly at load time.

Rows are ordered by time, then by SUMO's vehicle order. ``terminal`` marks a vehicle's last
row before it left the network; ``truncated`` its last row at the horizon. For those rows the
next-step speed is unknown and ``action`` repeats the current speed (flagged, never hidden).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.env.core import N_FEATURES, feature_index

#: Bump when the stored layout changes.
FORMAT_VERSION = 1

_COLUMNS = ("t", "vehicle", "lane", "position", "speed", "obs", "action", "terminal",
            "truncated")


class DemonstrationError(ValueError):
    """A demonstration set fails validation; the message names the file and the field."""


@dataclass(frozen=True)
class Demonstrations:
    """A validated, immutable set of expert demonstrations.

    Attributes:
        t: ``[K]`` simulation time of the row (s, after the step that produced the state).
        vehicle: ``[K]`` vehicle index into ``vehicle_ids``.
        lane: ``[K]`` index of the vehicle's normal lane in the observation one-hot.
        position: ``[K]`` route position (m driven since insertion).
        speed: ``[K]`` speed (m/s).
        obs: ``[K, D]`` observations (float32).
        action: ``[K]`` next-step speed (m/s).
        terminal: ``[K]`` the vehicle left the network after this row.
        truncated: ``[K]`` the horizon ended after this row.
        meta: Manifest: scenario key, expert, seed, horizon, step length, ids, versions.
        source: Where it was loaded from (for error messages), or "" if in memory.
    """

    t: np.ndarray
    vehicle: np.ndarray
    lane: np.ndarray
    position: np.ndarray
    speed: np.ndarray
    obs: np.ndarray
    action: np.ndarray
    terminal: np.ndarray
    truncated: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        where = self.source or "demonstrations"
        k = len(self.t)
        for name in _COLUMNS:
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray):
                raise DemonstrationError(f"{where}: field {name!r} must be a numpy array")
            if len(arr) != k:
                raise DemonstrationError(
                    f"{where}: field {name!r} has {len(arr)} rows, expected {k} (as 't')")
            arr.setflags(write=False)
        if self.obs.ndim != 2:
            raise DemonstrationError(f"{where}: field 'obs' must be 2-D, got shape {self.obs.shape}")
        d = self.meta.get("obs_dim")
        if d is not None and self.obs.shape[1] != d:
            raise DemonstrationError(
                f"{where}: field 'obs' has {self.obs.shape[1]} columns, manifest says obs_dim={d}")
        for name in ("t", "position", "speed", "obs", "action"):
            arr = getattr(self, name)
            if k and not np.isfinite(arr).all():
                raise DemonstrationError(f"{where}: field {name!r} contains NaN or inf")
        if k and np.any(np.diff(self.t) < 0):
            raise DemonstrationError(f"{where}: field 't' is not sorted")
        if k and (self.speed.min() < -1e-9 or self.action.min() < -1e-9):
            raise DemonstrationError(f"{where}: negative speed or action")
        n_veh = len(self.meta.get("vehicle_ids", [])) or None
        if k and n_veh is not None and (self.vehicle.min() < 0 or self.vehicle.max() >= n_veh):
            raise DemonstrationError(
                f"{where}: field 'vehicle' has indices outside [0, {n_veh}) of vehicle_ids")

    # -- views ---------------------------------------------------------------------------------

    @property
    def n_rows(self) -> int:
        """Number of (vehicle, step) rows."""
        return len(self.t)

    def trajectory(self) -> dict[str, np.ndarray]:
        """Columns in :class:`~benchmark.env.core.TrajectoryLog` layout, for the metrics.

        ``gap`` is read from ``obs`` (its ``gap`` feature, the value the evaluation log stores
        beside it), so that demonstrations recorded before the log had the column serve the
        realism metrics unchanged.
        """
        gap = self.obs[:, feature_index("gap", self.obs.shape[1] - N_FEATURES)] \
            if self.obs.shape[1] >= N_FEATURES else np.full(self.n_rows, np.nan)
        return {"t": self.t, "vehicle": self.vehicle, "position": self.position,
                "speed": self.speed, "lane": self.lane, "gap": gap.astype(np.float64)}

    def transitions(self) -> dict[str, np.ndarray]:
        """Aligned ``(obs, action, next_obs, terminal, truncated)`` per row, for (s, a, s')
        learners.

        ``next_obs`` is the same vehicle's next row; for its last row (terminal or truncated)
        it repeats ``obs``.
        """
        order = np.lexsort((self.t, self.vehicle))
        v = self.vehicle[order]
        has_next = np.r_[v[1:] == v[:-1], False]
        nxt = np.empty(len(order), dtype=np.int64)
        nxt[order] = np.where(has_next, np.r_[order[1:], 0], order)
        return {"obs": self.obs, "action": self.action, "next_obs": self.obs[nxt],
                "terminal": self.terminal, "truncated": self.truncated}

    # -- storage ---------------------------------------------------------------------------------

    def save(self, folder: Path, *, replace: bool = True) -> Path:
        """Write atomically into ``folder`` (manifest.json + arrays.npz); return the folder.

        Args:
            folder: Where to write.
            replace: Replace a set already there (an export). False for a cache folder keyed
                by everything that makes the set: a set another process published there
                first is the same one, and is kept rather than deleted under its readers.
        """
        folder = Path(folder)
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=folder.parent))
        try:
            np.savez_compressed(tmp / "arrays.npz", **{c: getattr(self, c) for c in _COLUMNS})
            meta = dict(self.meta)
            meta["format_version"] = FORMAT_VERSION
            meta["rows"] = self.n_rows
            meta["arrays_sha256"] = _sha_file(tmp / "arrays.npz")
            (tmp / "manifest.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
            if not replace and (folder / "manifest.json").is_file():
                # Another process (a parallel worker or test) published this set first.
                shutil.rmtree(tmp, ignore_errors=True)
                return folder
            if folder.exists():
                shutil.rmtree(folder)
            try:
                os.replace(tmp, folder)
            except OSError:
                if replace or not (folder / "manifest.json").is_file():
                    raise
                shutil.rmtree(tmp, ignore_errors=True)  # published meanwhile: keep theirs
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return folder

    @classmethod
    def load(cls, folder: Path) -> Demonstrations:
        """Load and validate a stored set.

        Raises:
            DemonstrationError: missing files, an unsupported format version, a checksum
                mismatch or any failed validation, naming the file.
        """
        folder = Path(folder)
        mpath, apath = folder / "manifest.json", folder / "arrays.npz"
        if not mpath.is_file() or not apath.is_file():
            raise DemonstrationError(
                f"{folder}: not a demonstration folder (needs manifest.json and arrays.npz); "
                f"rebuild it with `python -m benchmark demos <task>`")
        try:
            meta = json.loads(mpath.read_text())
        except json.JSONDecodeError as exc:
            raise DemonstrationError(f"{mpath}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from exc
        if meta.get("format_version") != FORMAT_VERSION:
            raise DemonstrationError(
                f"{mpath}: format_version {meta.get('format_version')!r} is not supported "
                f"(this code reads {FORMAT_VERSION}); rebuild the demonstrations")
        if _sha_file(apath) != meta.get("arrays_sha256"):
            raise DemonstrationError(
                f"{apath}: sha256 does not match the manifest's arrays_sha256; the file is "
                f"corrupt or was edited. Delete the folder and rebuild it.")
        with np.load(apath) as z:
            missing = [c for c in _COLUMNS if c not in z.files]
            if missing:
                raise DemonstrationError(f"{apath}: missing arrays {missing}")
            arrays = {c: z[c] for c in _COLUMNS}
        return cls(**arrays, meta=meta, source=str(folder))


def _sha_file(p: Path) -> str:
    h = hashlib.sha256()
    with open(p, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def record(sim: Any, policy: Any = None, *, meta: dict[str, Any] | None = None) -> Demonstrations:
    """Run one episode of a :class:`~benchmark.env.core.TrafficSim` and record it.

    Args:
        sim: The environment (not yet reset). Uncontrolled for SUMO experts; controlled with
            ``policy`` for a learned expert.
        policy: ``f(obs [N, D], ids) -> speeds [N]`` when the sim is controlled.
        meta: Extra manifest fields (expert, task ...).
    """
    ids, obs = sim.reset()
    m = len(sim.lane_ids)
    rows: dict[str, list[np.ndarray]] = {c: [] for c in _COLUMNS}
    def add(t: float, cur: dict[str, np.ndarray], o: np.ndarray, action: np.ndarray,
            terminal: np.ndarray, truncated: np.ndarray) -> None:
        rows["t"].append(np.full(len(o), t))
        for c in ("vehicle", "lane", "position", "speed"):
            rows[c].append(np.asarray(cur[c]))
        rows["obs"].append(o.astype(np.float32))
        rows["action"].append(action.astype(np.float32))
        rows["terminal"].append(terminal)
        rows["truncated"].append(truncated)

    while not sim.done:
        acts = policy(obs, ids) if sim.controlled else None
        before_t = sim.time
        cur = sim.current_state()
        b = sim.step(acts)
        n = len(b.prev_ids)
        if n:
            # The action is the speed chosen for the next step; unknown for a vehicle that
            # left during the step, where it repeats the current speed (flagged terminal).
            action = np.where(b.terminated, obs[:, m + 3], b.next_obs[:, m + 3])
            add(before_t, cur, obs, action, b.terminated.copy(), np.zeros(n, dtype=bool))
        ids, obs = b.ids, b.obs
    if len(ids):
        # The state at the horizon: no next step, so the rows are truncated.
        n = len(ids)
        add(sim.time, sim.current_state(), obs, obs[:, m + 3], np.zeros(n, dtype=bool),
            np.ones(n, dtype=bool))
    dims = {"obs": (0, sim.obs_dim)}
    # Any: these are Demonstrations' keyword arguments (its array fields), which mypy cannot
    # tell from its other fields (meta, source) by key.
    arrays: dict[str, Any] = {
        c: (np.concatenate(v) if v else np.zeros(dims.get(c, (0,)))) for c, v in rows.items()}
    arrays["vehicle"] = arrays["vehicle"].astype(np.int32)
    arrays["lane"] = arrays["lane"].astype(np.int32)
    arrays["obs"] = arrays["obs"].astype(np.float32)
    arrays["terminal"] = arrays["terminal"].astype(bool)
    arrays["truncated"] = arrays["truncated"].astype(bool)
    info = {
        "obs_dim": sim.obs_dim, "lane_ids": sim.lane_ids, "v_max": sim.action_high, "vehicle_ids": sim.vehicle_ids,
        "step_length": sim.step_length, "horizon": sim.horizon, "seed": sim.seed,
        "sumo_command": sim.command, "scenario_key": sim.scenario.key,
        "scenario_files": sim.scenario.file_hashes(),
        "stats": {"collisions": sim.stats.collisions,
                  "red_light_violations": sim.stats.red_light_violations,
                  "teleports": sim.stats.teleports, "departed": sim.stats.departed,
                  "arrived": sim.stats.arrived},
    }
    info.update(meta or {})
    return Demonstrations(**arrays, meta=info)
