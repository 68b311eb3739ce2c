"""A small pure-numpy traffic simulation with the batched interface of ``TrafficSim``.

:class:`ToySim` is a **test double for the harness's contracts**, not a SUMO replacement: it
lets the contract suite, the runner and the report code run end to end in seconds where SUMO
is not installed. No number it produces is a benchmark result, and nothing in the benchmark's
own task registry (``tasks.yaml``) uses it; its tasks live in ``tests/toy_tasks.yaml``.

What it models
    * A **chain of single-lane edges** (``network.json``, format ``learnsim-toy/1``): each
      edge has a length and a speed limit; an edge may end at a **fixed-time signal** (a cycle
      of one-character states ``G g y r`` with durations and an offset). One lane per edge, so
      the lane one-hot of the observation is one entry per edge (lane ids ``<edge>_0``).
    * A route file in SUMO's ``.rou.xml`` format (vTypes, routes, vehicles), read with
      ElementTree exactly as the harness reads SUMO's (``write_vtype_variant`` writes expert
      and calibration variants of it). Every route starts on the chain's first edge and runs
      along it (it may end early). Vehicles are inserted at their ``depart`` time at the start
      of the first edge (back bumper at 0, as SUMO's ``departPos="base"``), when the vehicle
      behind which they enter is at least ``minGap`` away, at ``departSpeed`` (``max``: the
      largest speed that is safe behind that vehicle); they arrive when the front bumper
      passes the end of the route.
    * **Uncontrolled vehicles** (``controlled=False``: experts, SumoModel rows, calibration
      trials) drive by their vType's ``carFollowModel``: ``IDM`` (SUMO's form: Euler sub-steps
      of 0.25 s, standstill gap ``minGap``, desired headway ``tau``, ``accel``, ``decel``,
      ``delta``) or ``Krauss`` (safe speed with reaction time ``tau``, ``accel``, ``decel``,
      dawdling ``sigma`` drawn from the run's seeded generator). Both stop about 1 m before a
      red stop line, and before a yellow one if they can at ``decel``; IDM brakes for a
      slower next edge. Braking is bounded by ``emergencyDecel``; the desired speed is
      ``min(maxSpeed, speed limit * speed factor)``, the factor drawn at insertion from
      ``speedFactor`` and ``speedDev`` (SUMO's defaults for attributes a vType leaves out).
    * **Controlled vehicles** follow the action as SUMO does under the task's ``control``:
      ``direct``: the applied speed is the action clipped to the dynamics envelope
      (:meth:`ToySim.clip_actions`), with no other check (collisions and red-light crossings
      are counted, not prevented); ``ceiling``: ``min(action, safe speed, stop speed at a red
      (or stoppable yellow) line, speed limit)``, never below the envelope's lower bound, the
      safe speed being the safety layer's (Krauss with ``tau`` = one step, the task's decel,
      the flow's ``minGap``, as :func:`benchmark.env.core.safety_type_params`). So an action
      is a ceiling and the cut share is reported as in SUMO.
    * The **observation layout** of :mod:`benchmark.env.core`: the lane one-hot, then the
      ``N_FEATURES`` physical features in :data:`~benchmark.env.core.FEATURE_NAMES` order
      (use :func:`~benchmark.env.core.feature_index`). The signal feature is the state that
      governs the next step; leaders are looked up along the vehicle's route within ``FAR``.
    * Counters in :class:`~benchmark.env.core.RunStats` (collisions as overlapping pairs, red
      crossings, departures, arrivals, travel times, safety cuts) and the trajectory log.

What it does not model
    Junction-internal lanes (``exiting`` is always 0; ``turn`` is 0: the chain goes
    straight), lane changes, more than one lane, branching networks, right of way and
    ``yield`` beyond a permissive ``g`` state, teleports (always 0), SUMO's insertion
    details beyond the gap check, speed deviations of controlled vehicles, any SUMO option
    (``extra_sumo_options`` must be empty). Its IDM and Krauss follow SUMO's formulas closely
    enough for the harness's tests (an IDM expert is smooth and collision-free, a Krauss one
    noisy), not to reproduce SUMO's numbers.

Everything is deterministic for a seed: the only randomness (Krauss dawdling, speed factors)
comes from ``numpy.random.default_rng(seed)``, drawn in a fixed order.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.control import CONTROLS
from benchmark.env.core import (
    CUT_TOL,
    FAR,
    N_FEATURES,
    RunStats,
    StepBatch,
    TrajectoryLog,
    _flow_min_gaps,
    _max_speed,
    _vehicle_ids,
    feature_index,
)
from benchmark.oracles import IDM_STEPPING, STOPLINE_MARGIN
from benchmark.scenario import Scenario, ValidationReport

#: Format tag of a toy network file.
TOY_FORMAT = "learnsim-toy/1"
#: The files of a toy scenario, in its dataset folder and its build folder.
NETWORK_FILE = "network.json"
ROUTE_FILE = "routes.rou.xml"
#: Signal states a toy signal may show, and their value in the ``signal`` feature (as core's).
SIGNAL_VALUE: dict[str, float] = {"G": 1.0, "g": 1.0, "y": 0.5, "Y": 0.5, "r": 0.0, "R": 0.0}
_RED = frozenset("rR")
_YELLOW = frozenset("yY")

#: SUMO's vType defaults (passenger class) for attributes a route file leaves out.
VTYPE_DEFAULTS: dict[str, float] = {
    "length": 5.0, "minGap": 2.5, "maxSpeed": 55.56, "accel": 2.6, "decel": 4.5,
    "emergencyDecel": 9.0, "tau": 1.0, "sigma": 0.5, "delta": 4.0, "speedFactor": 1.0,
    "speedDev": 0.1,
}
#: Car-following models the toy implements (SUMO's ``carFollowModel`` names).
MODELS: tuple[str, ...] = ("IDM", "Krauss")
#: SUMO's bounds of a drawn speed factor (its default distribution's cut-offs).
SPEED_FACTOR_BOUNDS = (0.2, 2.0)


# ---------------------------------------------------------------------------------------------
# The network and the route file
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ToySignal:
    """A fixed-time signal at the end of one edge.

    Attributes:
        id: Signal id.
        edge: Index of the edge whose end it controls.
        states: One state character per phase (``G g y r``).
        durations: Seconds per phase.
        offset: Seconds added to the time before looking up the phase.
    """

    id: str
    edge: int
    states: tuple[str, ...]
    durations: tuple[float, ...]
    offset: float = 0.0

    def state_at(self, t: float) -> str:
        """The state of the phase running at time ``t`` (a phase starting at ``t`` counts)."""
        cum = np.cumsum(self.durations)
        u = (float(t) + self.offset) % float(cum[-1])
        # The small epsilon keeps a switch at t (e.g. 40.0 % 40.0 read as 39.99999) on time.
        k = int(np.searchsorted(cum, u + 1e-9, side="right"))
        return self.states[min(k, len(self.states) - 1)]


@dataclass(frozen=True)
class ToyNetwork:
    """A chain of single-lane edges with optional fixed-time signals at edge ends.

    Attributes:
        edges: Edge ids, in driving order.
        lengths: ``[E]`` edge lengths (m).
        speeds: ``[E]`` speed limits (m/s).
        signals: The signals (at most one per edge end).
    """

    edges: tuple[str, ...]
    lengths: np.ndarray
    speeds: np.ndarray
    signals: tuple[ToySignal, ...]

    @property
    def starts(self) -> np.ndarray:
        """``[E]`` position of each edge's start along the chain (m)."""
        return np.r_[0.0, np.cumsum(self.lengths)[:-1]]

    @property
    def ends(self) -> np.ndarray:
        """``[E]`` position of each edge's end along the chain (m)."""
        return np.cumsum(self.lengths)

    @classmethod
    def load(cls, path: Path) -> ToyNetwork:
        """Read and check a ``network.json``.

        Raises:
            ValueError: naming the file and the field at fault.
        """
        path = Path(path)
        try:
            spec = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from exc
        if spec.get("format") != TOY_FORMAT:
            raise ValueError(f"{path}: 'format' must be {TOY_FORMAT!r}, got {spec.get('format')!r}")
        edges = spec.get("edges") or []
        if not edges:
            raise ValueError(f"{path}: 'edges' must list at least one edge")
        ids = tuple(str(e["id"]) for e in edges)
        if len(set(ids)) != len(ids):
            raise ValueError(f"{path}: edge ids must be unique, got {list(ids)}")
        lengths = np.array([float(e["length"]) for e in edges])
        speeds = np.array([float(e["speed"]) for e in edges])
        if (lengths <= 0).any() or (speeds <= 0).any():
            raise ValueError(f"{path}: every edge needs a positive 'length' and 'speed'")
        signals = []
        for s in spec.get("signals", []):
            if s["edge"] not in ids:
                raise ValueError(f"{path}: signal {s['id']!r} is on unknown edge {s['edge']!r}")
            states = tuple(str(p["state"]) for p in s["phases"])
            bad = [c for c in states if c not in SIGNAL_VALUE]
            if bad or not states:
                raise ValueError(f"{path}: signal {s['id']!r}: states must be one of "
                                 f"{''.join(SIGNAL_VALUE)}, got {list(states)}")
            durations = tuple(float(p["duration"]) for p in s["phases"])
            if min(durations) <= 0:
                raise ValueError(f"{path}: signal {s['id']!r}: durations must be positive")
            signals.append(ToySignal(str(s["id"]), ids.index(s["edge"]), states, durations,
                                     float(s.get("offset", 0.0))))
        if len({s.edge for s in signals}) != len(signals):
            raise ValueError(f"{path}: at most one signal per edge end")
        return cls(ids, lengths, speeds, tuple(signals))


@dataclass(frozen=True)
class _Flow:
    """The vehicles of a route file, as per-vehicle arrays (index = file order)."""

    ids: list[str]
    depart: np.ndarray
    route_end: np.ndarray   # route length along the chain (m)
    last_edge: np.ndarray   # index of the route's last edge
    depart_speed: list[str]
    params: dict[str, np.ndarray]  # vType attribute -> per-vehicle value
    model: np.ndarray       # index into MODELS


def _read_flow(route_file: Path, net: ToyNetwork) -> _Flow:
    """Parse a SUMO route file against the chain.

    Raises:
        ValueError: for a route that does not start on the first edge and run along the chain,
            or an unknown car-following model.
    """
    root = ET.parse(route_file).getroot()
    vtypes: dict[str, dict[str, str]] = {"DEFAULT_VEHTYPE": {}}
    routes: dict[str, list[str]] = {}
    for el in root:
        if el.tag == "vType":
            vtypes[el.get("id", "")] = dict(el.attrib)
        elif el.tag == "route":
            routes[el.get("id", "")] = el.get("edges", "").split()
    ends = net.ends
    ids: list[str] = []
    depart, route_end, last_edge, dspeed, models = [], [], [], [], []
    params: dict[str, list[float]] = {k: [] for k in VTYPE_DEFAULTS}
    for el in root.iter("vehicle"):
        vid = el.get("id", "")
        inline = el.find("route")
        edges = (inline.get("edges", "").split() if inline is not None
                 else routes.get(el.get("route", ""), []))
        if not edges or tuple(edges) != net.edges[:len(edges)]:
            raise ValueError(f"{route_file}: vehicle {vid!r}: route {edges} must start on the "
                             f"toy chain's first edge and follow it ({list(net.edges)})")
        vt = vtypes.get(el.get("type", "DEFAULT_VEHTYPE"))
        if vt is None:
            raise ValueError(f"{route_file}: vehicle {vid!r} has unknown type {el.get('type')!r}")
        model = vt.get("carFollowModel", "Krauss")
        if model not in MODELS:
            raise ValueError(f"{route_file}: vType {vt.get('id')!r}: carFollowModel {model!r} is "
                             f"not modelled by the toy simulation (it has {', '.join(MODELS)})")
        ids.append(vid)
        depart.append(float(el.get("depart", "0")))
        last_edge.append(len(edges) - 1)
        route_end.append(float(ends[len(edges) - 1]))
        dspeed.append(el.get("departSpeed", "0"))
        models.append(MODELS.index(model))
        for k, default in VTYPE_DEFAULTS.items():
            params[k].append(float(vt.get(k, default)))
    return _Flow(ids, np.array(depart, dtype=np.float64), np.array(route_end),
                 np.array(last_edge, dtype=np.int64), dspeed,
                 {k: np.array(v, dtype=np.float64) for k, v in params.items()},
                 np.array(models, dtype=np.int64))


# ---------------------------------------------------------------------------------------------
# Car following (vectorised over vehicles; every parameter may be a per-vehicle array)
# ---------------------------------------------------------------------------------------------


def krauss_safe_speed(gap: np.ndarray, v_lead: np.ndarray, decel: Any, tau: Any) -> np.ndarray:
    """Krauss's safe speed: the largest speed from which the vehicle can still stop behind a
    leader that brakes at ``decel``, reacting after ``tau`` (``inf`` where ``gap`` is inf)."""
    g = np.maximum(gap, 0.0)
    tb = tau * decel
    with np.errstate(invalid="ignore"):
        out = -tb + np.sqrt(tb * tb + v_lead * v_lead + 2.0 * decel * g)
    return np.where(np.isfinite(gap), out, np.inf)


def idm_speed(v: np.ndarray, v0: np.ndarray, gap: np.ndarray, v_lead: np.ndarray, *,
              accel: Any, decel: Any, tau: Any, min_gap: Any, delta: Any, dt: float,
              with_min_gap: bool = True) -> np.ndarray:
    """SUMO's IDM update: Euler sub-steps of ``IDM_STEPPING`` seconds of the IDM acceleration
    towards an obstacle ``gap`` metres ahead moving at ``v_lead`` (``inf``: none)."""
    n = max(1, int(dt / IDM_STEPPING + 0.5))
    h = dt / n
    two_sqrt_ab = 2.0 * np.sqrt(accel * decel)
    s0 = min_gap if with_min_gap else 0.0
    finite = np.isfinite(gap)
    g = np.where(finite, gap, 1.0)
    speed = np.asarray(v, dtype=np.float64).copy()
    for _ in range(n):
        s_star = s0 + np.maximum(0.0, speed * tau + speed * (speed - v_lead) / two_sqrt_ab)
        inter = np.where(finite, (s_star / np.maximum(g, 1e-6)) ** 2, 0.0)
        acc = accel * (1.0 - (speed / np.maximum(v0, 1e-6)) ** delta - inter)
        new = np.maximum(speed + acc * h, 0.0)
        # At the obstacle the law's interaction term vanishes without a standstill gap and it
        # would drive on: stand there, as SUMO's IDM stopSpeed does.
        new = np.where(finite & (g <= 0.0), 0.0, new)
        g = np.where(finite, g - (0.5 * (speed + new) - v_lead) * h, g)
        speed = new
    return speed


# ---------------------------------------------------------------------------------------------
# The simulation
# ---------------------------------------------------------------------------------------------


class ToySim:
    """A toy simulation in which a policy (or the route file's model) drives every vehicle.

    Same constructor keywords, attributes and methods as
    :class:`benchmark.env.core.TrafficSim` as the harness uses them (see the module docstring
    for what is and is not modelled).

    Args:
        scenario: A toy scenario (``scenario.build("toy")``).
        seed: Seed of the run's generator (Krauss dawdling, speed factors).
        horizon: Simulated seconds per episode.
        step_length: Seconds per step.
        accel: Max acceleration the policy may use (m/s^2).
        decel: Max deceleration the policy may use (m/s^2).
        controlled: If False, the route file's car-following models drive and actions are
            ignored.
        control: ``"ceiling"`` or ``"direct"`` (see the module docstring).
        route_file: Route file to use instead of the scenario's (e.g. an expert's vTypes).
        record: Keep a :class:`~benchmark.env.core.TrajectoryLog`.
        reward_fn: Optional ``f(obs_before, actions, obs_after, terminated, ran_red)``.
        extra_sumo_options: Must be empty: there is no SUMO to pass options to.
    """

    def __init__(self, scenario: Scenario, *, seed: int, horizon: float, step_length: float = 1.0,
                 accel: float = 2.0, decel: float = 4.0, controlled: bool = True,
                 route_file: Path | None = None, record: bool = True,
                 reward_fn: Any = None, extra_sumo_options: tuple[str, ...] = (),
                 control: str = "direct") -> None:
        if control not in CONTROLS:
            raise ValueError(f"unknown control {control!r}; expected one of "
                             f"{', '.join(CONTROLS)}")
        if extra_sumo_options:
            raise ValueError(f"the toy simulation takes no SUMO options, got "
                             f"{list(extra_sumo_options)}")
        self.control = control
        self.scenario = scenario
        self.seed = int(seed)
        self.horizon = float(horizon)
        self.step_length = float(step_length)
        self.accel = float(accel)
        self.decel = float(decel)
        self.controlled = controlled
        self.route_file = route_file
        self.record = record
        self.reward_fn = reward_fn
        self.extra_sumo_options: tuple[str, ...] = ()
        self.net = ToyNetwork.load(scenario.net_file)
        rf = Path(route_file or scenario.route_file)
        self._flow = _read_flow(rf, self.net)
        self.vehicle_ids: list[str] = _vehicle_ids(rf)
        self._lane_ids = [f"{e}_0" for e in self.net.edges]
        # The action space's upper bound, as core's: the largest vType maxSpeed of the file.
        self.v_max = _max_speed(rf)
        # The safety layer's minGap is the flow's (the scenario's vehicle types), never an
        # expert's, as in core; only ceiling control reads it.
        gaps = (_flow_min_gaps(Path(scenario.route_file))
                if controlled and control == "ceiling" else {})
        self._layer_min_gap = np.array([gaps.get(v, self._flow.params["minGap"][i])
                                        for i, v in enumerate(self.vehicle_ids)])
        self._sig_of_edge = {s.edge: s for s in self.net.signals}
        self.stats = RunStats()
        self.log = TrajectoryLog()
        self.command: list[str] = []
        self.time_in_sumo = 0.0  # time spent in the simulation step itself (as core's name)
        self._now = 0.0
        self._done = True
        self._ids: list[str] = []
        self._vidx = np.zeros(0, dtype=np.int64)
        self._obs = np.zeros((0, self.obs_dim), dtype=np.float32)
        self._speed = np.zeros(0)
        self._cur: dict[str, np.ndarray] = {}

    # -- static data ----------------------------------------------------------------------------

    @property
    def lane_ids(self) -> list[str]:
        """Ids of the lanes (one per edge), in the order of the observation one-hot."""
        return self._lane_ids

    @property
    def obs_dim(self) -> int:
        """Observation length: ``N_FEATURES`` + number of lanes."""
        return N_FEATURES + len(self._lane_ids)

    @property
    def action_low(self) -> float:
        """Lower action bound (m/s)."""
        return 0.0

    @property
    def action_high(self) -> float:
        """Upper action bound: the largest vehicle max speed of the flow (m/s)."""
        return self.v_max

    # -- episode control ------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> tuple[list[str], np.ndarray]:
        """Start (or restart) the episode; return the ids and observations of agents present."""
        if seed is not None:
            self.seed = int(seed)
        rf = Path(self.route_file or self.scenario.route_file)
        self.command = ["toysim", "--net-file", str(self.scenario.net_file), "--route-files",
                        str(rf), "--seed", str(self.seed), "--step-length",
                        repr(self.step_length), "--control",
                        self.control if self.controlled else "uncontrolled"]
        n = len(self.vehicle_ids)
        self._rng = np.random.default_rng(self.seed)
        self.stats = RunStats()
        self.log = TrajectoryLog()
        self.time_in_sumo = 0.0
        self._now = 0.0
        self._done = False
        self._x = np.zeros(n)            # front bumper along the chain (m)
        self._v = np.zeros(n)
        self._odo = np.zeros(n)
        self._sf = np.ones(n)            # speed factor, drawn at insertion
        self._state = np.zeros(n, dtype=np.int8)  # 0 pending, 1 running, 2 arrived
        self._t_depart = np.zeros(n)
        self._commanded = np.full(n, -1.0)
        self._present = np.zeros(0, dtype=np.int64)
        self._colliding: set[tuple[int, int]] = set()
        self._ids = []
        self._vidx = np.zeros(0, dtype=np.int64)
        self._obs = np.zeros((0, self.obs_dim), dtype=np.float32)
        self._speed = np.zeros(0)
        self._ran_red = np.zeros(0, dtype=bool)
        # Dynamics inputs of the present vehicles at the current time (true gaps, not capped).
        self._dyn: dict[str, np.ndarray] = {}
        # As in SUMO, the network is empty at t=0 until the first step inserts vehicles.
        self._advance()
        return list(self._ids), self._obs.copy()

    def close(self) -> None:
        """Nothing to release (kept for the interface)."""

    def signal_cycles(self) -> dict[int, float]:
        """Lane index -> cycle length (s) of the signal at its end (as ``TrafficSim``'s)."""
        return {e: float(sum(sig.durations)) for e, sig in sorted(self._sig_of_edge.items())}

    @property
    def time(self) -> float:
        """Current simulation time (s)."""
        return float(self._now)

    @property
    def done(self) -> bool:
        """Whether the episode is over."""
        return self._done

    def current_state(self) -> dict[str, np.ndarray]:
        """Vehicle index, lane, route position and speed of the current agents (ids order)."""
        return self._cur

    def clip_actions(self, a: np.ndarray) -> np.ndarray:
        """Clip speeds to the dynamics: ``[v - decel*dt, v + accel*dt]``, ``[0, max speed]``."""
        dt = self.step_length
        lo = np.maximum(self._speed - self.decel * dt, 0.0)
        hi = np.minimum(self._speed + self.accel * dt, self._flow.params["maxSpeed"][self._vidx])
        return np.minimum(np.maximum(a, lo), np.maximum(hi, lo))

    def step(self, actions: np.ndarray | None = None) -> StepBatch:
        """Apply next-step speeds for the current agents and advance one step.

        Args:
            actions: ``[len(ids)]`` speeds in m/s for the agents of the last returned ids (in
                that order). Ignored when ``controlled`` is False. Non-finite values raise.

        Raises:
            ValueError: on a wrong shape or a NaN/inf action (say which agent).
            RuntimeError: when stepping an episode that is over.
        """
        if self._done:
            raise RuntimeError("episode is over: call reset() before step()")
        prev_ids = self._ids
        prev_obs = self._obs
        prev_vidx = self._vidx
        applied: np.ndarray | None
        if self.controlled:
            if actions is None:
                raise ValueError("a controlled ToySim needs actions for every agent")
            a = np.asarray(actions, dtype=np.float64).reshape(-1)
            if a.shape[0] != len(prev_ids):
                raise ValueError(f"expected {len(prev_ids)} actions (one per agent), got {a.shape[0]}")
            bad = ~np.isfinite(a)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"non-finite action {a[i]!r} for vehicle {prev_ids[i]!r}")
            applied = self.clip_actions(a)
            self._commanded[prev_vidx] = applied
        else:
            applied = None
        self._advance()
        # Each acting agent's row now (-1: it left the network during the step).
        slot = np.full(len(self.vehicle_ids), -1, dtype=np.int64)
        slot[self._vidx] = np.arange(len(self._vidx))
        j = slot[prev_vidx]
        terminated = j < 0
        n_prev = len(prev_ids)
        if n_prev and len(self._obs):
            next_obs = np.where(terminated[:, None], prev_obs, self._obs[np.maximum(j, 0)])
            speed_now = np.where(terminated, 0.0, self._speed[np.maximum(j, 0)])
            ran_red = self._ran_red[np.maximum(j, 0)] & ~terminated
        else:
            next_obs = prev_obs.copy()
            speed_now = np.zeros(n_prev)
            ran_red = np.zeros(n_prev, dtype=bool)
        if applied is not None:
            present = ~terminated
            drove = np.where(present, speed_now, applied)
            self.stats.commanded_steps += int(present.sum())
            self.stats.safety_cut_steps += int((present & (speed_now < applied - CUT_TOL)).sum())
        else:
            drove = np.where(terminated, 0.0, speed_now)
        if self.reward_fn is not None and n_prev:
            acts = applied if applied is not None else next_obs[:, len(self.lane_ids) + 3]
            reward = np.asarray(self.reward_fn(prev_obs, acts, next_obs, terminated, ran_red),
                                dtype=np.float32)
        else:
            reward = np.zeros(n_prev, dtype=np.float32)
        return StepBatch(list(prev_ids), next_obs, reward, terminated, list(self._ids),
                         self._obs.copy(), self._done, ran_red, drove)

    # -- one step -------------------------------------------------------------------------------

    def _next_speeds(self, idx: np.ndarray) -> np.ndarray:
        """The speed each present vehicle drives during the step starting now."""
        d = self._dyn
        v = self._v[idx]
        dt = self.step_length
        if self.controlled:
            cmd = self._commanded[idx]
            if self.control == "direct":
                return cmd
            # Ceiling: the safety layer's Krauss (tau = dt, the task's decel, the flow's
            # minGap) caps the command; it never brakes harder than the task's decel.
            b = self.decel
            safe = krauss_safe_speed(d["gap"] - self._layer_min_gap[idx], d["lead_v"], b, dt)
            stop = self._stop_speed(v, b, lambda gap: krauss_safe_speed(gap, np.zeros_like(gap), b, dt))
            lo = np.maximum(v - b * dt, 0.0)
            cap = np.minimum.reduce([cmd, safe, stop, d["limit"]])
            return np.maximum(cap, lo)
        p = {k: arr[idx] for k, arr in self._flow.params.items()}
        model = self._flow.model[idx]
        v0 = np.minimum(p["maxSpeed"], d["limit"] * self._sf[idx])
        lo = np.maximum(v - p["emergencyDecel"] * dt, 0.0)
        out = np.zeros(len(idx))
        idm = model == MODELS.index("IDM")
        if idm.any():
            q = {k: a[idm] for k, a in p.items()}
            kw = dict(accel=q["accel"], decel=q["decel"], tau=q["tau"], delta=q["delta"], dt=dt)
            vi, v0i = v[idm], v0[idm]
            follow = idm_speed(vi, v0i, d["gap"][idm], d["lead_v"][idm], min_gap=q["minGap"],
                               **kw)
            stop = self._stop_speed(
                vi, q["decel"],
                lambda gap: np.where(gap < 0.01, 0.0, idm_speed(
                    vi, v0i, gap, np.zeros_like(gap), min_gap=0.0, with_min_gap=False, **kw)),
                rows=idm)
            nxt = np.minimum(follow, stop)
            # A slower next edge: brake towards its limit before it, as SUMO's IDM freeSpeed.
            v_next = d["next_limit"][idm] * self._sf[idx][idm]
            slower = (v_next < v0i - 1e-6) & (vi > v_next)
            if slower.any():
                secure = v_next * q["tau"] + v_next ** 2 / (2.0 * q["decel"])
                to_end = d["to_end"][idm]
                brake = idm_speed(vi, v0i, np.where(slower, np.maximum(to_end, secure), np.inf),
                                  np.zeros_like(vi), min_gap=0.0, with_min_gap=False, **kw)
                brake = np.where(to_end < secure, np.minimum(brake, v_next), brake)
                nxt = np.minimum(nxt, np.where(slower, brake, np.inf))
            hi = np.minimum(vi + q["accel"] * dt, v0i)
            out[idm] = np.clip(nxt, lo[idm], np.maximum(hi, lo[idm]))
        kr = ~idm
        if kr.any():
            q = {k: a[kr] for k, a in p.items()}
            vk = v[kr]
            safe = krauss_safe_speed(d["gap"][kr] - q["minGap"], d["lead_v"][kr], q["decel"],
                                     q["tau"])
            stop = self._stop_speed(
                vk, q["decel"],
                lambda gap: krauss_safe_speed(gap, np.zeros_like(gap), q["decel"], q["tau"]), rows=kr)
            vmax = np.minimum.reduce([vk + q["accel"] * dt, v0[kr], safe, stop])
            # Dawdling: one uniform draw per Krauss vehicle and step, in vehicle order.
            u = self._rng.random(len(vk))
            dawdled = np.maximum(vmax - q["sigma"] * q["accel"] * dt * u, 0.0)
            out[kr] = np.maximum(dawdled, lo[kr])
        return out

    def _stop_speed(self, v: np.ndarray, decel: Any, law: Any,
                    rows: np.ndarray | None = None) -> np.ndarray:
        """Speed limit from the stop line ahead: ``law(gap)`` where the line is red, or yellow
        and reachable at ``decel``; ``inf`` elsewhere. ``rows`` selects the vehicles."""
        d = self._dyn
        dist = d["stop_dist"] if rows is None else d["stop_dist"][rows]
        state = d["stop_state"] if rows is None else d["stop_state"][rows]
        can_stop = v * v / (2.0 * decel) <= dist - STOPLINE_MARGIN
        stop_line = np.isfinite(dist) & ((state == 0) | ((state == 1) & can_stop))
        gap = np.where(stop_line, np.maximum(dist - STOPLINE_MARGIN, 0.0), np.inf)
        return np.where(stop_line, law(gap), np.inf)

    def _advance(self) -> None:
        """One step: move, count crossings and arrivals, insert, then build observations."""
        t0 = time.perf_counter()
        dt = self.step_length
        st = self.stats
        t = self._now
        net = self.net
        idx = self._present
        crossed_red = np.zeros(len(self.vehicle_ids), dtype=bool)
        if len(idx):
            v_new = self._next_speeds(idx)
            x_old = self._x[idx]
            x_new = x_old + v_new * dt  # SUMO's Euler update moves a vehicle by its new speed
            # Red-light crossings: the front passed a stop line that was red during the step
            # (the state observed at its start is the one that governs it).
            line = self._dyn["line_x"]
            crossed = np.isfinite(line) & (x_new > line) & (self._dyn["stop_state"] == 0)
            crossed_red[idx[crossed]] = True
            st.red_light_violations += int(crossed.sum())
            self._v[idx] = v_new
            self._x[idx] = x_new
            self._odo[idx] += v_new * dt
            done = x_new >= self._flow.route_end[idx]
            for i in idx[done].tolist():
                self._state[i] = 2
                st.arrived += 1
                st.travel_times.append(t + dt - self._t_depart[i])
            idx = idx[~done]
        # Insertion, in file order among the due vehicles, behind the rearmost running one.
        due = np.flatnonzero((self._state == 0) & (self._flow.depart <= t + 1e-9))
        due = due[np.argsort(self._flow.depart[due], kind="stable")]
        fp = self._flow.params
        for i in due.tolist():
            length = fp["length"][i]
            if len(idx):
                r = idx[np.argmin(self._x[idx])]
                gap = self._x[r] - fp["length"][r] - length
                if gap < fp["minGap"][i]:
                    break  # blocked: it and every later vehicle wait, as on one lane in SUMO
                v_safe = float(krauss_safe_speed(np.array([gap - fp["minGap"][i]]),
                                                 np.array([self._v[r]]), fp["decel"][i],
                                                 fp["tau"][i])[0])
            else:
                v_safe = np.inf
            sf = fp["speedFactor"][i]
            if fp["speedDev"][i] > 0:
                sf = float(np.clip(self._rng.normal(sf, fp["speedDev"][i]),
                                   *SPEED_FACTOR_BOUNDS))
            if self.controlled and self.control == "ceiling":
                sf = 1.0  # the safety layer's speed factor is exactly 1, as in core
            self._sf[i] = sf
            v_des = min(fp["maxSpeed"][i], float(net.speeds[0]) * sf)
            ds = self._flow.depart_speed[i]
            if ds in ("max", "desired", "speedLimit"):
                v_ins = min(v_des, v_safe)
            elif ds == "random":
                v_ins = min(float(self._rng.uniform(0.0, v_des)), v_safe)
            else:
                v_ins = min(float(ds), v_safe)
            self._x[i] = length  # back bumper at the start (SUMO's departPos="base")
            self._v[i] = max(v_ins, 0.0)
            self._odo[i] = 0.0
            self._state[i] = 1
            self._t_depart[i] = t
            self._commanded[i] = -1.0
            st.departed += 1
            idx = np.r_[idx, i]
        idx = np.sort(idx)
        self._present = idx
        now = round((st.steps + 1) * dt, 9)
        self._now = now
        st.steps += 1
        st.sim_seconds = now
        self._observe(idx, crossed_red, now)
        st.vehicle_steps += len(idx)
        if self.record and len(idx):
            gap = self._obs[:, feature_index("gap", len(self._lane_ids))]
            self.log.add(now, idx, self._odo[idx], self._v[idx], self._cur["lane"], gap)
        if now >= self.horizon - 1e-9 or not (self._state < 2).any():
            self._done = True
        self.time_in_sumo += time.perf_counter() - t0

    def _observe(self, idx: np.ndarray, crossed_red: np.ndarray, now: float) -> None:
        """Observations, leaders, signals and collisions of the present vehicles at ``now``."""
        net = self.net
        n = len(idx)
        fp = self._flow.params
        x, v, length = self._x[idx], self._v[idx], fp["length"][idx]
        last = self._flow.last_edge[idx]
        edge = np.minimum(np.searchsorted(net.ends, x - 1e-9, side="left"), last)
        pos = x - net.starts[edge]
        lane_len = net.lengths[edge]
        limit = net.speeds[edge]
        has_next = edge < last
        next_limit = np.where(has_next, net.speeds[np.minimum(edge + 1, len(net.edges) - 1)],
                              limit)
        # Signals: the state at `now` governs the next step (the one the action meets).
        sig_val = np.ones(n)
        gives_way = np.zeros(n)
        stop_state = np.full(n, 2, dtype=np.int8)  # 0 red, 1 yellow, 2 go
        line_x = np.full(n, np.inf)
        for e, sig in self._sig_of_edge.items():
            on = (edge == e) & has_next  # a route ending on the edge meets no link
            if not on.any():
                continue
            ch = sig.state_at(now)
            sig_val[on] = SIGNAL_VALUE[ch]
            gives_way[on] = float(ch == "g")
            stop_state[on] = 0 if ch in _RED else (1 if ch in _YELLOW else 2)
            line_x[on] = net.ends[e]
        has_sig = np.isfinite(line_x)
        to_end = lane_len - pos
        sig_dist = np.where(has_sig, np.minimum(to_end, FAR), FAR)
        # Leaders: the next vehicle ahead along the chain, if it is still on this one's route.
        gap = np.full(n, np.inf)
        lead_v = np.zeros(n)
        f_gap = np.full(n, FAR)
        f_lead_v = limit.copy()
        f_lead_pos = np.full(n, FAR)
        is_leader = np.ones(n)
        pairs: set[tuple[int, int]] = set()
        if n > 1:
            order = np.lexsort((idx, x))
            fol, lea = order[:-1], order[1:]
            on_route = edge[lea] <= last[fol]
            fol, lea = fol[on_route], lea[on_route]
            g = x[lea] - length[lea] - x[fol]
            gap[fol] = g
            lead_v[fol] = v[lea]
            same = edge[lea] == edge[fol]
            seen = same | (g < FAR)
            f_gap[fol[seen]] = np.minimum(g[seen], FAR)
            f_lead_v[fol[seen]] = v[lea[seen]]
            f_lead_pos[fol[seen]] = pos[lea[seen]]
            is_leader[fol[same]] = 0.0
            overlap = g < 0.0
            pairs = {(int(idx[a]), int(idx[b])) for a, b in zip(fol[overlap], lea[overlap],
                                                                   strict=True)}
        st = self.stats
        st.collisions += len(pairs - self._colliding)
        st.collision_steps += len(pairs)
        self._colliding = pairs
        m = len(self._lane_ids)
        obs = np.zeros((n, m + N_FEATURES), dtype=np.float32)
        if n:
            obs[np.arange(n), edge] = 1.0
            feats = obs[:, m:]
            feats[:, 0] = lane_len
            feats[:, 1] = limit
            feats[:, 2] = sig_val
            feats[:, 3] = v
            feats[:, 4] = pos
            feats[:, 5] = sig_dist
            feats[:, 6] = f_lead_v
            feats[:, 7] = f_lead_pos
            feats[:, 8] = f_gap
            feats[:, 9] = is_leader
            feats[:, 10] = 0.0  # no junction-internal lanes
            feats[:, 11] = next_limit
            feats[:, 12] = 0.0  # the chain goes straight
            feats[:, 13] = gives_way
        self._dyn = {"gap": gap, "lead_v": lead_v, "limit": limit, "next_limit": next_limit,
                     "to_end": to_end, "stop_dist": np.where(has_sig, to_end, np.inf),
                     "stop_state": stop_state, "line_x": line_x}
        self._ids = [self.vehicle_ids[i] for i in idx.tolist()]
        self._vidx = idx
        self._obs = obs
        self._speed = v.copy()
        self._ran_red = crossed_red[idx]
        self._cur = {"vehicle": idx.astype(np.int32), "lane": edge.astype(np.int32),
                     "position": self._odo[idx].copy(), "speed": v.copy()}


# ---------------------------------------------------------------------------------------------
# The toy scenario: build (cached, no SUMO) and validate
# ---------------------------------------------------------------------------------------------


def _sha(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def toy_code_hash() -> str:
    """sha256 prefix of this module's source: part of a toy build's key, so demonstrations
    recorded by an older toy model are never reused (SUMO builds' keys are untouched)."""
    return _sha(Path(__file__).read_bytes())[:12]


def build_toy(dataset_id: str, network: Path, routes: Path, *, cache: Path,
              force: bool = False) -> Scenario:
    """The toy scenario of a dataset: its two files copied into a cached build folder.

    The copy keeps the dataset folder read-only for the harness (expert and calibration
    route variants are written beside the build's routes, as for SUMO builds). The key covers
    both files and this module's code; no SUMO version, no netconvert.

    Raises:
        ValueError: if the network or the route file is invalid for the toy simulation.
    """
    net = ToyNetwork.load(network)
    flow = _read_flow(routes, net)
    h = hashlib.sha256()
    for p in (network, routes):
        h.update(_sha(Path(p).read_bytes()).encode())
    h.update(f"toy={toy_code_hash()}".encode())
    key = h.hexdigest()[:16]
    folder = cache / f"{dataset_id}-{key}"
    done = folder / "summary.json"
    if done.is_file() and not force:
        return Scenario(dataset_id, folder, key, json.loads(done.read_text()), simulator="toy")
    summary = {"simulator": "toy", "cache_key": key, "vehicles": len(flow.ids),
               "lanes": len(net.edges), "roads": len(net.edges), "nodes": len(net.edges) + 1,
               "signals": len(net.signals), "edge_connections": len(net.edges) - 1,
               "horizon_s": float(flow.depart.max(initial=0.0))}
    cache.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dataset_id}-", dir=cache))
    try:
        shutil.copyfile(network, tmp / NETWORK_FILE)
        shutil.copyfile(routes, tmp / ROUTE_FILE)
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
    return Scenario(dataset_id, folder, key, json.loads(done.read_text()), simulator="toy")


def validate_toy(scenario: Scenario, *, seed: int = 0, max_time: float | None = None) -> Any:
    """:func:`benchmark.env.make.validate` for a toy scenario: the route file's own model
    drives everything through; every vehicle must be inserted and arrive, with no collision.
    """
    t0 = time.perf_counter()
    sim = ToySim(scenario, seed=seed, horizon=max_time or 20000.0, controlled=False,
                 record=False)
    sim.reset()
    while not sim.done:
        sim.step(None)
    st = sim.stats
    n_veh = len(sim.vehicle_ids)
    lanes = len(sim.lane_ids)
    rep = ValidationReport(
        dataset=scenario.id, vehicles=n_veh, departed=st.departed, arrived=st.arrived,
        teleports=0, collisions=st.collisions, sim_end=sim.time,
        mean_travel_time=float(np.mean(st.travel_times)) if st.travel_times else float("nan"),
        wall_time=time.perf_counter() - t0, lanes_cityflow=int(scenario.summary["lanes"]),
        lanes_sumo=lanes, links_cityflow=int(scenario.summary["edge_connections"]),
        links_sumo=lanes - 1)
    if st.departed != n_veh:
        rep.problems.append(f"{n_veh - st.departed} of {n_veh} vehicles were never inserted")
    if st.arrived != n_veh:
        rep.problems.append(f"{n_veh - st.arrived} of {n_veh} vehicles did not arrive by "
                            f"t={sim.time:g}")
    if st.collisions:
        rep.problems.append(f"{st.collisions} collisions")
    return rep


__all__ = ["ToySim", "ToyNetwork", "ToySignal", "build_toy", "validate_toy", "idm_speed",
           "krauss_safe_speed", "MODELS", "TOY_FORMAT", "VTYPE_DEFAULTS"]
