"""The batched traffic environment: one SUMO simulation, every vehicle an agent.

:class:`TrafficSim` is the engine under every other view (the PettingZoo ``ParallelEnv``, the
learners' batched interface, expert demonstrations, evaluation). One step is: apply each
vehicle's next-step speed, advance SUMO one step, read every vehicle's state with plain
libsumo getters (faster than subscriptions under libsumo), and build all observations at
once with numpy.

Observation of a vehicle (``11 + M`` float32 values, physical units, no normalisation here;
learners normalise with running statistics):

======  =====================  ======  ===================================================
index   feature                unit    definition
======  =====================  ======  ===================================================
0..M-1  lane one-hot           --      1 at the vehicle's current normal lane (on a
                                       junction-internal lane: the lane it came from)
M+0     lane length            m       length of that lane
M+1     speed limit            m/s     speed limit of that lane
M+2     signal                 --      state of the signal link the vehicle will use at
                                       the end of its lane *during the next step* (the
                                       one its action meets; SUMO switches signals at
                                       the start of a step): 1 green, 0.5 yellow, 0 red;
                                       1 if that link has no signal or the vehicle is
                                       already inside the junction
M+3     speed                  m/s     own speed
M+4     position in lane       m       distance of the front bumper from the lane start
M+5     distance to signal     m       distance to the stop line if the lane ends at a
                                       signal, else ``FAR`` (200 m)
M+6     leader speed           m/s     speed of the vehicle ahead (same lane, else the
                                       first vehicle on the lanes the route takes next);
                                       own speed limit if there is none within ``FAR``
M+7     leader position        m       that vehicle's position in its own lane (``FAR``
                                       if none)
M+8     gap                    m       bumper-to-bumper distance to it (``FAR`` if none)
M+9     is leader              0/1     1 if no vehicle is ahead on the same lane
M+10    exiting                0/1     1 while the vehicle is inside a junction
M+11    next speed limit       m/s     speed limit of the next lane the route takes (the
                                       junction-internal lane of its next turn, slower
                                       than the road on a turn); own speed limit if none
M+12    turn                   --      direction of the route's next turn: -1 left (or
                                       U-turn), 0 straight, +1 right; 0 if none
M+13    yield                  0/1     1 if the link ahead gives way during the next step
                                       (permissive green ``g``, or an unsignalised minor
                                       link); 0 inside a junction
======  =====================  ======  ===================================================

The first 11 physical features are the paper's; ``next speed limit``, ``turn`` and ``yield``
were added because the expert brakes for them and no other feature shows them (measured with
the expert's own formula on the observation, ``benchmark/oracles.py``: NOTES.md).

Action: the speed for the next step in ``[0, v_max]`` (m/s). The environment clips it to the
task's dynamics, ``[v - decel * dt, v + accel * dt]``, and to the vehicle's own maximum
speed. What SUMO then does with it is the task's ``control``:

* ``ceiling`` (the paper's semantics, CityFlow's ``Vehicle::getNextSpeed``): the action is a
  *ceiling*. SUMO applies ``min(action, safe speed)`` where the safe speed comes from a
  minimal safety layer that is the same for every method and differs from every expert:
  each controlled vehicle is switched, right after insertion, to a Krauss vehicle type with
  ``tau`` = step length, ``sigma`` = 0, ``accel``/``decel``/``emergencyDecel`` = the task's
  dynamics, and the flow's own length, width, maxSpeed and minGap (see
  :func:`safety_type_params`), under speed mode 31 (SUMO's bits 0-4: safe speed to the
  leader, max acceleration, max deceleration, right of way at junctions, stop at red
  lights). Krauss with ``tau = dt`` is SUMO's closest equivalent of CityFlow's
  ``getNoCollisionSpeed``: the largest speed from which the vehicle can still stop behind
  its leader if the leader brakes at its own maximum deceleration, with a reaction time of
  one step (CityFlow's ``interval``). So a policy cannot run a red light, rear-end its
  leader or ignore right of way; the environment counts the steps on which the layer cut
  the commanded speed (:attr:`RunStats.safety_cut_steps`), so a method that only works
  because the layer saves it shows it.
* ``direct`` (harder, beyond the paper: "learned safety"): speed mode 32 switches off all
  of SUMO's own checks (safe speed, right of way, red lights): the policy really drives,
  and collisions (junctions included) and red-light violations are counted, not prevented.

Lane changes and routes stay SUMO's under both.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmark import sumo as _sumo
from benchmark.control import CONTROLS
from benchmark.scenario import Scenario, SumoOptions, sumo_command

#: Cap for distances and gaps when nothing is ahead (m).
FAR = 200.0
#: Number of non-one-hot features.
N_FEATURES = 14
FEATURE_NAMES = ("lane_length", "speed_limit", "signal", "speed", "lane_position",
                 "signal_distance", "leader_speed", "leader_position", "gap", "is_leader",
                 "exiting", "next_speed_limit", "turn", "yield")
#: The paper's features (the first 11 of :data:`FEATURE_NAMES`).
PAPER_FEATURES = FEATURE_NAMES[:11]
#: Speed mode with every SUMO safety check off (bit 5 set: disregard right of way in junctions).
SPEED_MODE_UNCHECKED = 32
#: Speed mode of ceiling control: bits 0-4 on (safe speed, max accel, max decel, right of way,
#: red lights): a commanded speed is capped by SUMO's checks, as CityFlow caps a custom speed.
SPEED_MODE_CEILING = 31
#: Speeds closer than this count as equal when asking whether the safety layer cut a command.
CUT_TOL = 1e-6
_SIGNAL_VALUE = {"G": 1.0, "g": 1.0, "y": 0.5, "Y": 0.5, "r": 0.0, "R": 0.0, "s": 0.0,
                 "u": 0.5, "o": 1.0, "O": 1.0}
#: Direction of a connection (sumolib's letters) as the ``turn`` feature.
_TURN_VALUE = {"s": 0.0, "l": -1.0, "L": -1.0, "t": -1.0, "T": -1.0, "r": 1.0, "R": 1.0}
#: Static link states of unsignalised junctions that give way (SUMO's net format).
_MINOR_STATES = frozenset("m=swZ")


@dataclass(frozen=True)
class StepBatch:
    """What one environment step returns (the learners' batched interface).

    Attributes:
        prev_ids: The agents that just acted, in the order of the actions given.
        next_obs: ``[len(prev_ids), obs_dim]``: each acting agent's observation after the
            step; for an agent that left the network, its last observation before leaving.
        reward: ``[len(prev_ids)]`` environment reward (zeros unless a reward function is set).
        terminated: ``[len(prev_ids)]`` True where the agent left the network this step.
        ids: Agents present now, that act next (includes newly inserted ones).
        obs: ``[len(ids), obs_dim]`` their observations.
        done: The episode is over (horizon reached or nothing left to simulate); agents still
            present are truncated, not terminated.
        ran_red: ``[len(prev_ids)]`` True where the agent crossed its stop line on red this
            step (the events counted in :attr:`SimStats.red_light_violations`); None from
            environments that do not track signals.
        applied: ``[len(prev_ids)]`` the speed each acting agent really drove at in this step
            (SUMO's speed after it; for an agent that left, its command). Under ``ceiling``
            control this is ``min(command, safe speed)``, which is what a discriminator or a
            reward should see; None from environments that do not report it.
    """

    prev_ids: list[str]
    next_obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    ids: list[str]
    obs: np.ndarray
    done: bool
    ran_red: np.ndarray | None = None
    applied: np.ndarray | None = None


class _Getters:
    """The per-vehicle libsumo calls of the hot path, bound once.

    libsumo's Python layer wraps every C++ function in a small Python function; calling the
    underlying ``_libsumo`` builtins directly halves the per-call cost (measured: about 0.7 vs
    0.35 us per call on gd). Falls back to the public functions if the layout ever changes.
    """

    def __init__(self, ls: Any) -> None:
        raw = getattr(ls, "_libsumo", None)
        veh = ls.vehicle
        self.ids = getattr(raw, "vehicle_getIDList", veh.getIDList)
        self.lane = getattr(raw, "vehicle_getLaneID", veh.getLaneID)
        self.pos = getattr(raw, "vehicle_getLanePosition", veh.getLanePosition)
        self.speed = getattr(raw, "vehicle_getSpeed", veh.getSpeed)
        self.set_speed = getattr(raw, "vehicle_setSpeed", veh.setSpeed)


@dataclass
class RunStats:
    """Counters of one episode."""

    collisions: int = 0
    collision_steps: int = 0
    red_light_violations: int = 0
    teleports: int = 0
    departed: int = 0
    arrived: int = 0
    travel_times: list[float] = field(default_factory=list)
    steps: int = 0
    vehicle_steps: int = 0
    sim_seconds: float = 0.0
    #: Vehicle-steps on which a controlled vehicle's command was applied and read back.
    commanded_steps: int = 0
    #: Of those, the steps on which SUMO drove slower than commanded (under ``ceiling``: the
    #: safety layer cut the command; under ``direct``: a collision or the end of a lane).
    safety_cut_steps: int = 0


class TrajectoryLog:
    """Per step and vehicle: time, vehicle index, route position, speed, lane index, gap.

    Route position is the distance driven since insertion (SUMO's odometer, integrated from
    the speeds of the Euler update, which is exact for SUMO's default integration). ``gap``
    is the observation's ``gap`` feature (bumper-to-bumper distance to the leader, ``FAR``
    if none), kept so that the realism metrics (:mod:`benchmark.realism`) read headways
    from an evaluation run exactly as from the demonstrations, which carry it in ``obs``.
    """

    def __init__(self) -> None:
        self._t: list[np.ndarray] = []
        self._v: list[np.ndarray] = []
        self._pos: list[np.ndarray] = []
        self._spd: list[np.ndarray] = []
        self._lane: list[np.ndarray] = []
        self._gap: list[np.ndarray] = []

    def add(self, t: float, vidx: np.ndarray, pos: np.ndarray, spd: np.ndarray,
            lane: np.ndarray, gap: np.ndarray) -> None:
        """Append one step (arrays are copied)."""
        n = len(vidx)
        self._t.append(np.full(n, t, dtype=np.float64))
        self._v.append(vidx.astype(np.int32, copy=True))
        self._pos.append(pos.astype(np.float64, copy=True))
        self._spd.append(spd.astype(np.float64, copy=True))
        self._lane.append(lane.astype(np.int32, copy=True))
        self._gap.append(gap.astype(np.float64, copy=True))

    def arrays(self) -> dict[str, np.ndarray]:
        """Concatenated columns: ``t, vehicle, position, speed, lane, gap``."""
        def cat(xs: list[np.ndarray], dt: Any) -> np.ndarray:
            return np.concatenate(xs) if xs else np.zeros(0, dtype=dt)
        return {"t": cat(self._t, np.float64), "vehicle": cat(self._v, np.int32),
                "position": cat(self._pos, np.float64), "speed": cat(self._spd, np.float64),
                "lane": cat(self._lane, np.int32), "gap": cat(self._gap, np.float64)}


class TrafficSim:
    """One SUMO simulation in which a policy (or SUMO's own model) drives every vehicle.

    Args:
        scenario: The built scenario.
        seed: SUMO seed (always explicit).
        horizon: Simulated seconds per episode.
        step_length: Seconds per step.
        accel: Max acceleration the policy may use (m/s^2).
        decel: Max deceleration the policy may use (m/s^2).
        controlled: If False, SUMO's own car-following model drives (experts) and actions are
            ignored; observations and trajectories are still produced.
        control: What a controlled vehicle's action means: ``"ceiling"`` (the paper's: a
            ceiling under SUMO's safety layer) or ``"direct"`` (applied as is, SUMO's checks
            off). The default is ``"direct"`` only so that callers that predate the key keep
            their behaviour; tasks always pass their own (``Task.control``).
        route_file: Route file to use instead of the scenario's (e.g. an expert's vTypes).
        record: Keep a :class:`TrajectoryLog`.
        reward_fn: Optional ``f(obs_before, actions, obs_after, terminated, ran_red) -> rewards``
            used for :attr:`StepBatch.reward` (e.g. the hand-crafted reward); ``ran_red`` flags
            the agents that crossed a stop line on red during the step.
        extra_sumo_options: Raw SUMO options appended to the command line.
    """

    def __init__(self, scenario: Scenario, *, seed: int, horizon: float, step_length: float = 1.0,
                 accel: float = 2.0, decel: float = 4.0, controlled: bool = True,
                 route_file: Path | None = None, record: bool = True,
                 reward_fn: Any = None, extra_sumo_options: tuple[str, ...] = (),
                 control: str = "direct") -> None:
        if control not in CONTROLS:
            raise ValueError(f"unknown control {control!r}; expected one of "
                             f"{', '.join(CONTROLS)}")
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
        self.extra_sumo_options = tuple(extra_sumo_options)
        self._ls = _sumo.libsumo()
        self._getters = _Getters(self._ls)
        self._started = False
        self._net_ready = False
        # Filled from the network at first start.
        self._lane_ids: list[str] = []
        self.vehicle_ids: list[str] = _vehicle_ids(route_file or scenario.route_file)
        self._vindex = {v: i for i, v in enumerate(self.vehicle_ids)}
        self.v_max = 0.0
        self.stats = RunStats()
        self.log = TrajectoryLog()
        self.command: list[str] = []
        self.time_in_sumo = 0.0

    # -- static network data ----------------------------------------------------------------

    @property
    def lane_ids(self) -> list[str]:
        """Ids of the network's normal lanes, in the order of the observation one-hot."""
        if not self._net_ready:
            self._read_net_static()
        return self._lane_ids

    @property
    def obs_dim(self) -> int:
        """Observation length: 11 + number of (normal) lanes."""
        if not self._net_ready:
            self._read_net_static()
        return N_FEATURES + len(self.lane_ids)

    @property
    def action_low(self) -> float:
        """Lower action bound (m/s)."""
        return 0.0

    @property
    def action_high(self) -> float:
        """Upper action bound: the largest vehicle max speed of the flow (m/s)."""
        if not self._net_ready:
            self._read_net_static()
        return self.v_max

    def _read_net_static(self) -> None:
        """Precompute lane, link and signal tables from the net (sumolib; no simulation).

        The hot path then works on integer "combos": one per (lane, next route edge) pair,
        each with its signal link (as an offset into the concatenated signal states of a step)
        and its chain of successor lanes (for the leader look-ahead). A vehicle's combo only
        changes when its lane changes, which is rare per step.
        """
        net = _sumo.sumolib().net.readNet(str(self.scenario.net_file), withInternal=True,
                                          withPrograms=False)
        normal = [ln for e in net.getEdges(withInternal=False) for ln in e.getLanes()]
        self._lane_ids = [ln.getID() for ln in normal]
        internal = [ln for e in net.getEdges(withInternal=True) if e.getFunction() == "internal"
                    for ln in e.getLanes()]
        all_lanes = normal + internal
        self._lane_key = {ln.getID(): k for k, ln in enumerate(all_lanes)}
        self._n_normal = len(normal)
        self._lane_len = np.array([ln.getLength() for ln in all_lanes], dtype=np.float64)
        self._lane_speed = np.array([ln.getSpeed() for ln in all_lanes], dtype=np.float64)
        edges = sorted({ln.getEdge().getID() for ln in all_lanes})
        self._edge_key = {e: i for i, e in enumerate(edges)}
        self._lane_edge = np.array([self._edge_key[ln.getEdge().getID()] for ln in all_lanes],
                                   dtype=np.int64)
        tls_ids = sorted({c.getTLSID() for ln in normal for c in ln.getOutgoing() if c.getTLSID()})
        self._tls_ids = tls_ids
        # Normal lane -> the signal at its end (the realism metrics' signalised approaches).
        self._lane_tls = {self._lane_key[ln.getID()]: c.getTLSID()
                          for ln in normal for c in ln.getOutgoing() if c.getTLSID()}
        tls_len: dict[str, int] = {}
        for ln in normal:
            for c in ln.getOutgoing():
                if c.getTLSID():
                    tls_len[c.getTLSID()] = max(tls_len.get(c.getTLSID(), 0), c.getTLLinkIndex() + 1)
        tls_off, off = {}, 0
        for tl in tls_ids:
            tls_off[tl] = off
            off += tls_len[tl]
        # combo 0: no next link known (route end); then one per (lane, to-edge) connection.
        self._combo: dict[tuple[int, int], int] = {}
        chains: list[list[int]] = [[]]
        alt: dict[int, list[int]] = {}  # combo -> its second connection's chain, if any
        sig_off: list[int] = [-1]
        turn: list[float] = [0.0]
        minor: list[bool] = [False]
        for ln in all_lanes:
            k = self._lane_key[ln.getID()]
            for con in ln.getOutgoing():
                to_lane = con.getToLane()
                to_edge = -1 if k >= self._n_normal else self._edge_key[to_lane.getEdge().getID()]
                chain = []
                via = con.getViaLaneID()
                while via:
                    chain.append(self._lane_key[via])
                    nxt = net.getLane(via).getOutgoing()
                    via = nxt[0].getViaLaneID() if nxt else ""
                chain.append(self._lane_key[to_lane.getID()])
                if (k, to_edge) in self._combo:
                    alt.setdefault(self._combo[(k, to_edge)], chain)
                    continue
                self._combo[(k, to_edge)] = len(chains)
                chains.append(chain)
                tl = con.getTLSID()
                sig_off.append(tls_off[tl] + con.getTLLinkIndex() if tl and k < self._n_normal else -1)
                turn.append(_TURN_VALUE.get(con.getDirection(), 0.0))
                minor.append(not tl and k < self._n_normal and con.getState() in _MINOR_STATES)
        width = max(len(c) for c in chains) if chains else 1
        self._chain = np.full((len(chains), max(width, 1)), -1, dtype=np.int64)
        for i, c in enumerate(chains):
            self._chain[i, :len(c)] = c
        self._sig_off = np.array(sig_off, dtype=np.int64)
        # Last lane of each chain (on the next edge): where a look-ahead continues.
        self._chain_end = np.array([c[-1] if c else -1 for c in chains], dtype=np.int64)
        wide = max([len(c) for c in alt.values()], default=0)
        self._chain_alt = np.full((len(chains) if alt else 0, max(wide, 1)), -1, dtype=np.int64)
        for i, c in alt.items():
            self._chain_alt[i, :len(c)] = c
        self._combo_turn = np.array(turn, dtype=np.float64)
        self._combo_minor = np.array(minor, dtype=bool)
        # The next lane a combo leads onto (first of its chain; -1 for "none").
        self._combo_next = self._chain[:, 0].copy()
        self.v_max = _max_speed(self.route_file or self.scenario.route_file)
        # The safety layer takes minGap from the flow (the scenario's own vehicle types), never
        # from an expert's route file, whose minGap is a parameter of the expert. Only ceiling
        # control needs it, so only it parses the flow again.
        ceiling = self.controlled and self.control == "ceiling"
        self._flow_min_gap = _flow_min_gaps(Path(self.scenario.route_file)) if ceiling else {}
        self._net_ready = True

    # -- episode control ----------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> tuple[list[str], np.ndarray]:
        """Start (or restart) the simulation; return the ids and observations of agents present."""
        if seed is not None:
            self.seed = int(seed)
        if not self._net_ready:
            self._read_net_static()
        opts = SumoOptions(seed=self.seed, step_length=self.step_length,
                           extra=self.extra_sumo_options)
        self.command = sumo_command(self.scenario, opts,
                                    route_files=[self.route_file] if self.route_file else None)
        if self._started:
            self._ls.load(self.command[1:])
        else:
            self._ls.start(self.command)
            self._started = True
        self.stats = RunStats()
        self.log = TrajectoryLog()
        self.time_in_sumo = 0.0
        self._tls_cycle = self._read_cycles()
        self._alloc(len(self.vehicle_ids))
        self._ids: list[str] = []
        self._vidx = np.zeros(0, dtype=np.int64)
        self._cur: dict[str, np.ndarray] = {}
        self._colliding: set[tuple[str, str]] = set()
        self._safety_types: dict[tuple[float, ...], str] = {}  # dynamic types die with load()
        self._tls_phases: dict[tuple[str, str], list[str]] = {}
        self._obs = np.zeros((0, self.obs_dim), dtype=np.float32)
        self._speed = np.zeros(0)
        self._done = False
        # The network is empty at t=0 until the first step inserts vehicles.
        self._advance()
        return list(self._ids), self._obs.copy()

    def _read_cycles(self) -> dict[str, float]:
        """Cycle length (s) of each signal's running program at the start of the episode."""
        tl = self._ls.trafficlight
        out: dict[str, float] = {}
        for tls in self._tls_ids:
            prog = tl.getProgram(tls)
            logic = next((lg for lg in tl.getAllProgramLogics(tls) if lg.programID == prog), None)
            out[tls] = float(sum(ph.duration for ph in logic.phases)) if logic is not None else 0.0
        return out

    def signal_cycles(self) -> dict[int, float]:
        """Normal lane index -> cycle length (s) of the signal at its end, for every lane that
        ends at a signal (read at the last :meth:`reset`; still valid after :meth:`close`)."""
        cycles = getattr(self, "_tls_cycle", {})
        return {lane: cycles.get(tls, 0.0) for lane, tls in sorted(self._lane_tls.items())}

    def close(self) -> None:
        """Close the simulation."""
        if self._started:
            self._ls.close()
            self._started = False

    @property
    def time(self) -> float:
        """Current simulation time (s)."""
        return float(self._ls.simulation.getTime())

    @property
    def done(self) -> bool:
        """Whether the episode is over."""
        return self._done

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
        if self.controlled:
            if actions is None:
                raise ValueError("a controlled TrafficSim needs actions for every agent")
            a = np.asarray(actions, dtype=np.float64).reshape(-1)
            if a.shape[0] != len(prev_ids):
                raise ValueError(f"expected {len(prev_ids)} actions (one per agent), got {a.shape[0]}")
            bad = ~np.isfinite(a)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"non-finite action {a[i]!r} for vehicle {prev_ids[i]!r}")
            applied = self.clip_actions(a)
            # SUMO keeps a speed set by setSpeed until it is set again, so only changed commands
            # are sent (exactly equal values are skipped; queues and free flow repeat a lot).
            changed = applied != self._commanded[self._vidx]
            if changed.all():
                any(map(self._getters.set_speed, prev_ids, applied.tolist()))
            elif changed.any():
                idx = np.flatnonzero(changed)
                any(map(self._getters.set_speed, [prev_ids[i] for i in idx.tolist()],
                        applied[idx].tolist()))
            self._commanded[self._vidx] = applied
        else:
            applied = None
        prev_vidx = self._vidx
        self._advance()
        # Map each acting agent to its row now (vectorised through the per-vehicle slot table).
        slot = self._slot
        slot[self._vidx] = np.arange(len(self._vidx))
        j = slot[prev_vidx]
        slot[self._vidx] = -1
        terminated = j < 0
        next_obs = np.where(terminated[:, None], prev_obs, self._obs[np.maximum(j, 0)]) \
            if len(prev_vidx) and len(self._obs) else prev_obs.copy()
        n_prev = len(prev_ids)
        speed_now = np.where(terminated, 0.0, self._speed[np.maximum(j, 0)]) \
            if n_prev and len(self._speed) else np.zeros(n_prev)
        if applied is not None:
            # What SUMO really drove (for a vehicle that left: its command, as nothing else is
            # known); the share of cut commands is the safety layer's part in a method's score.
            present = ~terminated
            drove = np.where(present, speed_now, applied)
            self.stats.commanded_steps += int(present.sum())
            self.stats.safety_cut_steps += int((present & (speed_now < applied - CUT_TOL)).sum())
        else:
            drove = np.where(terminated, 0.0, speed_now)
        ran_red = (self._ran_red[np.maximum(j, 0)] & ~terminated) \
            if n_prev and len(self._ran_red) else np.zeros(n_prev, dtype=bool)
        if self.reward_fn is not None and n_prev:
            # Uncontrolled (expert) runs: the action is the speed SUMO chose for the step.
            acts = applied if applied is not None else next_obs[:, len(self.lane_ids) + 3]
            reward = np.asarray(self.reward_fn(prev_obs, acts, next_obs, terminated, ran_red),
                                dtype=np.float32)
        else:
            reward = np.zeros(n_prev, dtype=np.float32)
        return StepBatch(list(prev_ids), next_obs, reward, terminated, list(self._ids),
                         self._obs.copy(), self._done, ran_red, drove)

    def current_state(self) -> dict[str, np.ndarray]:
        """Vehicle index, lane, route position and speed of the current agents (ids order)."""
        return self._cur

    def clip_actions(self, a: np.ndarray) -> np.ndarray:
        """Clip speeds to the dynamics: ``[v - decel*dt, v + accel*dt]``, ``[0, max speed]``."""
        dt = self.step_length
        lo = np.maximum(self._speed - self.decel * dt, 0.0)
        hi = np.minimum(self._speed + self.accel * dt, self._vmax_now)
        return np.minimum(np.maximum(a, lo), np.maximum(hi, lo))

    # -- the hot path -------------------------------------------------------------------------

    def _new_vehicle(self, vid: str, now: float) -> None:
        """Read a newly inserted vehicle's static data once."""
        veh = self._ls.vehicle
        i = self._vindex.get(vid)
        if i is None:  # not in the route file (e.g. added by a test): extend the tables
            i = len(self.vehicle_ids)
            self.vehicle_ids.append(vid)
            self._vindex[vid] = i
            self._grow(i + 1)
        self._route[i] = [self._edge_key[e] for e in veh.getRoute(vid)]
        self._route_ptr[i] = 0
        self._length[i] = veh.getLength(vid)
        self._vmax[i] = veh.getMaxSpeed(vid)
        self._odo[i] = 0.0
        self._last_lane[i] = -1
        self._last_normal[i] = 0
        self._combo_of[i] = 0
        self._turn_combo[i] = 0
        self._app_off[i] = -1
        self._depart[i] = now - self.step_length
        self._commanded[i] = -1.0
        if not self.controlled:
            return
        if self.control == "direct":
            veh.setSpeedMode(vid, SPEED_MODE_UNCHECKED)
            return
        # Ceiling: switch to the safety layer's type after insertion, so insertion itself
        # (which SUMO decides with the vehicle's type) is exactly the expert run's.
        min_gap = self._flow_min_gap.get(vid)
        if min_gap is None:  # a vehicle of another route file (NGSIM, tests): its own minGap
            min_gap = veh.getMinGap(vid)
        key = (round(self._length[i], 6), round(veh.getWidth(vid), 6),
               round(self._vmax[i], 6), round(float(min_gap), 6))
        tid = self._safety_types.get(key)
        if tid is None:
            tid = f"learnsim_safety_{len(self._safety_types)}"
            vt = self._ls.vehicletype
            vt.copy("DEFAULT_VEHTYPE", tid)
            p = safety_type_params(length=key[0], width=key[1], max_speed=key[2],
                                   min_gap=key[3], accel=self.accel, decel=self.decel,
                                   step_length=self.step_length)
            for attr, value in p.items():
                getattr(vt, _VTYPE_SETTER[attr])(tid, value)
            self._safety_types[key] = tid
        veh.setType(vid, tid)
        # The speed factor was drawn at insertion from the old type: make it exactly 1, so
        # the lane's speed limit caps a command as CityFlow's drivable->getMaxSpeed() does.
        veh.setSpeedFactor(vid, 1.0)
        veh.setSpeedMode(vid, SPEED_MODE_CEILING)

    def _alloc(self, n: int) -> None:
        """Per-vehicle state tables, indexed by the vehicle's index in the route file."""
        self._route: list[list[int]] = [[] for _ in range(n)]
        self._route_ptr = np.zeros(n, dtype=np.int64)
        self._length = np.zeros(n)
        self._vmax = np.zeros(n)
        self._odo = np.zeros(n)
        self._last_lane = np.full(n, -1, dtype=np.int64)
        self._last_normal = np.zeros(n, dtype=np.int64)
        self._combo_of = np.zeros(n, dtype=np.int64)
        self._turn_combo = np.zeros(n, dtype=np.int64)
        self._app_off = np.full(n, -1, dtype=np.int64)
        self._app_edge = np.full(n, -1, dtype=np.int64)
        self._depart = np.zeros(n)
        self._slot = np.full(n, -1, dtype=np.int64)
        self._commanded = np.full(n, -1.0)

    def _grow(self, n: int) -> None:
        old = len(self._length)
        if n <= old:
            return
        extra = n - old
        self._route += [[] for _ in range(extra)]
        for name, fill in (("_route_ptr", 0), ("_length", 0.0), ("_vmax", 0.0), ("_odo", 0.0),
                           ("_last_lane", -1), ("_last_normal", 0), ("_combo_of", 0),
                           ("_turn_combo", 0),
                           ("_app_off", -1), ("_app_edge", -1), ("_depart", 0.0), ("_slot", -1),
                           ("_commanded", -1.0)):
            arr = getattr(self, name)
            setattr(self, name, np.concatenate([arr, np.full(extra, fill, dtype=arr.dtype)]))

    def _update_combo(self, i: int, k: int) -> None:
        """Recompute a vehicle's route pointer and (lane, next edge) combo after a lane change."""
        self._last_lane[i] = k
        if k >= self._n_normal:
            self._combo_of[i] = self._combo.get((k, -1), 0)
            return
        self._last_normal[i] = k
        route = self._route[i]
        e = int(self._lane_edge[k])
        p = int(self._route_ptr[i])
        if p >= len(route) or route[p] != e:
            try:
                p = route.index(e, p)
            except ValueError:
                p = route.index(e) if e in route else p
            self._route_ptr[i] = p
        nxt = route[p + 1] if p + 1 < len(route) else None
        self._combo_of[i] = self._combo.get((k, nxt), 0) if nxt is not None else 0
        # Inside the junction the turn feature keeps the movement the vehicle is making.
        self._turn_combo[i] = self._combo_of[i]

    def _look_further(self, heads: np.ndarray, found: np.ndarray, dist: np.ndarray,
                      vidx: np.ndarray, combo: np.ndarray, rear: np.ndarray, pos: np.ndarray,
                      lengths: np.ndarray, spd: np.ndarray, gap: np.ndarray,
                      lead_spd: np.ndarray, lead_pos: np.ndarray) -> None:
        """Continue the leader look-ahead past the next edge, along each vehicle's route.

        A combo's chain ends on the next edge; on a net of short edges (LA's segments are
        50-100 m) the leader is often further on while still within ``FAR``: a look-ahead
        of one edge missed 37 % of the leaders SUMO itself sees within 150 m on LA (hz3 3 %,
        gd 6 %). Only heads with nothing found yet are walked, in Python: they are few.
        """
        todo = np.flatnonzero(~found & (dist < FAR) & (gap[heads] >= FAR))
        for t in todo.tolist():
            h = int(heads[t])
            i = int(vidx[h])
            route = self._route[i]
            lane = int(self._chain_end[combo[h]])
            q = int(self._route_ptr[i]) + 1  # the chain ends on the route's next edge
            d = float(dist[t])
            while lane >= 0 and d < FAR and q + 1 < len(route):
                c2 = self._combo.get((lane, route[q + 1]))
                if c2 is None:
                    break
                for lane_c in self._chain[c2].tolist():
                    if lane_c < 0:
                        break
                    j = int(rear[lane_c])
                    if j >= 0:
                        g = d + pos[j] - lengths[j]
                        if g < FAR:
                            gap[h], lead_spd[h], lead_pos[h] = g, spd[j], pos[j]
                        d = FAR  # found (or beyond reach): stop walking
                        break
                    d += float(self._lane_len[lane_c])
                    if d >= FAR:
                        break
                lane = int(self._chain_end[c2])
                q += 1

    def _signal_ahead(self, current: list[str], now: float) -> list[str]:
        """Each signal's state during the next step: its next phase's if it switches now.

        Reads the running programs' phases once per episode (signal plans are static here);
        a program that was changed through TraCI is re-read when its id changes.
        """
        tl = self._ls.trafficlight
        out = list(current)
        for k, tls in enumerate(self._tls_ids):
            if tl.getNextSwitch(tls) > now + 1e-9:
                continue
            prog = tl.getProgram(tls)
            phases = self._tls_phases.get((tls, prog))
            if phases is None:
                logic = next((lg for lg in tl.getAllProgramLogics(tls) if lg.programID == prog),
                             None)
                phases = [ph.state for ph in logic.phases] if logic is not None else []
                self._tls_phases[(tls, prog)] = phases
            if phases:
                nxt = phases[(tl.getPhase(tls) + 1) % len(phases)]
                if len(nxt) == len(current[k]):
                    out[k] = nxt
        return out

    def _advance(self) -> list[str]:
        """One SUMO step, then read every vehicle and rebuild all observations (vectorised)."""
        ls = self._ls
        t0 = time.perf_counter()
        ls.simulationStep()
        self.time_in_sumo += time.perf_counter() - t0
        sim = ls.simulation
        now = sim.getTime()
        st = self.stats
        st.steps += 1
        st.sim_seconds = now
        st.teleports += sim.getStartingTeleportNumber()
        # Colliding vehicles stay where they are (collision.action warn), so a pair can overlap
        # for several steps: count a collision once, when the pair starts colliding.
        pairs = {(c.collider, c.victim) for c in sim.getCollisions()}
        st.collisions += len(pairs - self._colliding)
        st.collision_steps += len(pairs)
        self._colliding = pairs
        arrived = sim.getArrivedIDList()
        if arrived:
            vi = self._vindex
            for vid in arrived:
                i = vi[vid]
                st.arrived += 1
                st.travel_times.append(now - self._depart[i])
        departed = sim.getDepartedIDList()
        for vid in departed:
            st.departed += 1
            self._new_vehicle(vid, now)
        g = self._getters
        ids = g.ids()
        n = len(ids)
        vidx = np.fromiter(map(self._vindex.__getitem__, ids), dtype=np.int64, count=n)
        lk = np.fromiter(map(self._lane_key.__getitem__, map(g.lane, ids)), dtype=np.int64,
                         count=n)
        pos = np.fromiter(map(g.pos, ids), dtype=np.float64, count=n)
        spd = np.fromiter(map(g.speed, ids), dtype=np.float64, count=n)
        # Lane changes are rare per step: only those vehicles update their route state.
        for j in np.flatnonzero(lk != self._last_lane[vidx]).tolist():
            self._update_combo(int(vidx[j]), int(lk[j]))
        dt = self.step_length
        # SUMO's Euler update moves a vehicle by its new speed; one inserted in this step has
        # not moved yet (its odometer stays 0, as libsumo's getDistance says).
        moved = spd * dt
        if departed:
            just_in = np.fromiter(map(self._vindex.__getitem__, departed), dtype=np.int64,
                                  count=len(departed))
            moved = np.where(np.isin(vidx, just_in), 0.0, moved)
        self._odo[vidx] += moved
        combo = self._combo_of[vidx]
        normal_lane = self._last_normal[vidx]
        n_normal = self._n_normal
        in_junction = lk >= n_normal

        # Signals: one concatenated state string per step, read through precomputed offsets.
        # ``states`` governed the step just taken (SUMO switches a signal at the start of a
        # step, before vehicles move): red-light violations are judged by it. The observation
        # shows ``ahead``, the state that will govern the *next* step, i.e. the one the
        # policy's action meets (else a vehicle at a red that turns green this instant sees
        # red one step too long, and one approaching a light that turns yellow sees green).
        if self._tls_ids:
            gs = ls.trafficlight.getRedYellowGreenState
            cur = list(map(gs, self._tls_ids))
            states = np.frombuffer("".join(cur).encode(), dtype=np.uint8)
            ahead = np.frombuffer("".join(self._signal_ahead(cur, now)).encode(), dtype=np.uint8)
        else:
            states = ahead = np.zeros(1, dtype=np.uint8)
        off = self._sig_off[combo]
        has_sig = off >= 0
        ch = np.where(has_sig, ahead[np.maximum(off, 0)], ord("G"))
        signal = _SIGNAL_LUT[ch]
        gives_way = np.where(has_sig, ch == ord("g"), self._combo_minor[combo]) & ~in_junction
        nxt_lane = self._combo_next[combo]
        next_limit = np.where(nxt_lane >= 0, self._lane_speed[np.maximum(nxt_lane, 0)],
                              self._lane_speed[lk])
        turn = self._combo_turn[self._turn_combo[vidx]]
        lane_len = self._lane_len[lk]
        sig_dist = np.where(has_sig, np.minimum(lane_len - pos, FAR), FAR)
        # Red-light violation: a vehicle that approached a signal link at the last step is
        # past its stop line now (on another edge or inside the junction; a lane change on the
        # approach is not a crossing), and that link is red. The state read after a step is the
        # one that governed its movement (SUMO switches signals at the start of a step).
        app_off = self._app_off[vidx]
        crossed = (app_off >= 0) & (self._lane_edge[lk] != self._app_edge[vidx])
        ran_red = np.zeros(n, dtype=bool)
        if crossed.any():
            ran_red[crossed] = _IS_RED[states[app_off[crossed]]]
            st.red_light_violations += int(ran_red.sum())
        self._ran_red = ran_red  # rows of the current agents; read by step()
        self._app_off[vidx] = np.where(has_sig, off, -1)
        self._app_edge[vidx] = self._lane_edge[lk]

        # Leaders: sort by (lane, position); the next vehicle on the same lane leads.
        lengths = self._length[vidx]
        lead_spd = self._lane_speed[lk].copy()
        lead_pos = np.full(n, FAR)
        gap = np.full(n, FAR)
        is_leader = np.ones(n, dtype=np.float64)
        if n:
            order = np.lexsort((pos, lk))
            lk_s = lk[order]
            same = lk_s[1:] == lk_s[:-1]
            follower = order[:-1][same]
            leader = order[1:][same]
            lead_spd[follower] = spd[leader]
            lead_pos[follower] = pos[leader]
            gap[follower] = pos[leader] - lengths[leader] - pos[follower]
            is_leader[follower] = 0.0
            # Rearmost vehicle of every occupied lane, for the look-ahead along the route.
            first = np.ones(n, dtype=bool)
            first[1:] = ~same
            rear = np.full(len(self._lane_len), -1, dtype=np.int64)
            rear[lk_s[first]] = order[first]
            heads = np.flatnonzero(is_leader)
            # Along each of the combo's chains (a lane may reach the next edge by more than
            # one connection, e.g. onto two of its lanes: 16 of 152 on LA), the nearest
            # vehicle wins, as CityFlow checks every lane link from the same lane.
            primary: tuple[np.ndarray, np.ndarray] | None = None
            for chains in (self._chain, self._chain_alt):
                if chains.shape[0] == 0 or not (chains[combo[heads], 0] >= 0).any():
                    continue
                chain = chains[combo[heads]]
                dist = self._lane_len[lk[heads]] - pos[heads]
                found = np.zeros(len(heads), dtype=bool)
                for c in range(chain.shape[1]):
                    lane_c = chain[:, c]
                    valid = (lane_c >= 0) & ~found & (dist < FAR)
                    rear_c = np.where(valid, rear[np.maximum(lane_c, 0)], -1)
                    hit = valid & (rear_c >= 0)
                    if hit.any():
                        h = heads[hit]
                        jj = rear_c[hit]
                        gap_c = dist[hit] + pos[jj] - lengths[jj]
                        ok = (gap_c < FAR) & (gap_c < gap[h])
                        lead_spd[h[ok]] = spd[jj[ok]]
                        lead_pos[h[ok]] = pos[jj[ok]]
                        gap[h[ok]] = gap_c[ok]
                        found |= hit
                    dist = dist + np.where(valid & ~hit, self._lane_len[np.maximum(lane_c, 0)],
                                           0.0)
                if primary is None:
                    primary = (found, dist)
            if primary is not None:
                self._look_further(heads, primary[0], primary[1], vidx, combo, rear, pos,
                                   lengths, spd, gap, lead_spd, lead_pos)

        m = len(self.lane_ids)
        obs = np.zeros((n, m + N_FEATURES), dtype=np.float32)
        if n:
            obs[np.arange(n), normal_lane] = 1.0
            feats = obs[:, m:]
            feats[:, 0] = self._lane_len[normal_lane]
            feats[:, 1] = self._lane_speed[normal_lane]
            feats[:, 2] = signal
            feats[:, 3] = spd
            feats[:, 4] = pos
            feats[:, 5] = sig_dist
            feats[:, 6] = lead_spd
            feats[:, 7] = lead_pos
            feats[:, 8] = np.minimum(gap, FAR)
            feats[:, 9] = is_leader
            feats[:, 10] = in_junction
            feats[:, 11] = next_limit
            feats[:, 12] = turn
            feats[:, 13] = gives_way
        self._ids = list(ids)
        self._vidx = vidx
        self._obs = obs
        self._speed = spd
        self._vmax_now = self._vmax[vidx]
        st.vehicle_steps += n
        self._cur = {"vehicle": vidx.astype(np.int32), "lane": normal_lane.astype(np.int32),
                     "position": self._odo[vidx], "speed": spd}
        if self.record and n:
            self.log.add(now, vidx, self._cur["position"], spd, normal_lane,
                         obs[:, feature_index("gap", m)])
        if now >= self.horizon - 1e-9 or sim.getMinExpectedNumber() <= 0:
            self._done = True
        return list(arrived)


_SIGNAL_LUT = np.zeros(256, dtype=np.float64)
for _c, _v in _SIGNAL_VALUE.items():
    _SIGNAL_LUT[ord(_c)] = _v
_IS_RED = np.zeros(256, dtype=bool)
for _c in "rRs":
    _IS_RED[ord(_c)] = True


def _vehicle_ids(route_file: Path) -> list[str]:
    """Vehicle ids of a route file in file order (the ``possible_agents``)."""
    import xml.etree.ElementTree as ET

    ids: list[str] = []
    for _, el in ET.iterparse(route_file):
        if el.tag == "vehicle":
            vid = el.get("id")
            if vid is None:
                raise ValueError(f"{route_file}: a <vehicle> has no 'id' ({dict(el.attrib)})")
            ids.append(vid)
    return ids


def _max_speed(route_file: Path) -> float:
    """Largest vType maxSpeed in a route file (SUMO's default 55.56 m/s if unset)."""
    import xml.etree.ElementTree as ET

    speeds = [float(el.get("maxSpeed", "55.56")) for _, el in ET.iterparse(route_file)
              if el.tag == "vType"]
    return max(speeds) if speeds else 55.56


#: libsumo ``vehicletype`` setter of each vType attribute of :func:`safety_type_params`.
_VTYPE_SETTER = {"length": "setLength", "width": "setWidth", "maxSpeed": "setMaxSpeed",
                 "minGap": "setMinGap", "accel": "setAccel", "decel": "setDecel",
                 "emergencyDecel": "setEmergencyDecel", "apparentDecel": "setApparentDecel",
                 "tau": "setTau", "sigma": "setImperfection", "speedDev": "setSpeedDeviation"}


def safety_type_params(*, length: float, width: float, max_speed: float, min_gap: float,
                       accel: float, decel: float, step_length: float) -> dict[str, float]:
    """The vehicle type of ceiling control's safety layer (SUMO vType attributes).

    Krauss (SUMO's DEFAULT_VEHTYPE model) with ``tau`` = one step and no dawdling, so its
    safe speed is a no-collision speed with a one-step reaction, as CityFlow's
    ``getNoCollisionSpeed`` is for a custom speed. Its brake limits are the task's: it never
    brakes harder than ``decel`` (``emergencyDecel`` = ``decel``, as CityFlow floors a speed at
    ``v - maxNegAcc * dt``), and it assumes a leader brakes at ``decel`` too
    (``apparentDecel``). Geometry and top speed are the flow's own.
    """
    return {"length": float(length), "width": float(width), "maxSpeed": float(max_speed),
            "minGap": float(min_gap), "accel": float(accel), "decel": float(decel),
            "emergencyDecel": float(decel), "apparentDecel": float(decel),
            "tau": float(step_length), "sigma": 0.0, "speedDev": 0.0}


def _flow_min_gaps(route_file: Path) -> dict[str, float]:
    """Vehicle id -> minGap of its vType in a route file (SUMO's default 2.5 m if unset)."""
    import xml.etree.ElementTree as ET

    gaps: dict[str, float] = {}
    out: dict[str, float] = {}
    for _, el in ET.iterparse(route_file):
        if el.tag == "vType":
            gaps[el.get("id", "")] = float(el.get("minGap", "2.5"))
        elif el.tag == "vehicle":
            out[el.get("id", "")] = gaps.get(el.get("type", "DEFAULT_VEHTYPE"), 2.5)
    return out


def feature_index(name: str, n_lanes: int) -> int:
    """Column of a named feature in an observation with ``n_lanes`` one-hot lanes."""
    return n_lanes + FEATURE_NAMES.index(name)


__all__ = ["TrafficSim", "StepBatch", "TrajectoryLog", "RunStats", "FEATURE_NAMES", "FAR",
           "N_FEATURES", "PAPER_FEATURES", "CONTROLS", "feature_index", "safety_type_params"]
