"""PettingZoo ``ParallelEnv`` view of :class:`~benchmark.env.core.TrafficSim`.

Every vehicle of the flow is an agent. Agents appear when SUMO inserts them and leave when
they reach the end of their route, so ``agents`` changes from step to step while
``possible_agents`` is every vehicle id of the route file, in file order.

Step semantics (the PettingZoo Parallel API, with agents that come and go):

* The five dicts returned by :meth:`TrafficParallelEnv.step` have the same keys: the agents
  that acted in this step (``agents`` before the call) plus the vehicles SUMO inserted during
  it. A newly inserted vehicle gets its first observation, reward 0 and both flags False.
* An agent that left the network during the step gets ``terminations[agent] = True`` with
  its last observation before leaving, and is removed from ``agents``.
* When the horizon is reached every agent still present gets ``truncations[agent] = True``
  and ``agents`` becomes empty. Vehicles SUMO inserts in that last step are not reported:
  they never were agents and can never act (PettingZoo's API test flags an agent that first
  shows up already done). The episode also ends (with terminations only) when SUMO has
  nothing left to simulate.
* An agent that is present but given no action keeps its current speed (the action used is
  its current speed as SUMO reports it, which the dynamics clipping leaves unchanged).
  Actions for vehicles that are not in ``agents`` are an error, so a mistyped or stale id is
  never silently ignored.
* An action is the speed (m/s) for the next step, shape ``(1,)`` (a scalar is accepted too).
  Values outside ``action_space`` are not an error: the engine clips every action to the
  task's dynamics (``[v - decel*dt, v + accel*dt]`` and ``[0, max speed]``). Non-finite values
  and actions of the wrong size raise :class:`ValueError` naming the vehicle.
* With ``controlled=False`` SUMO's own model drives and actions are ignored (but still
  checked), which is how expert demonstrations are produced through this interface.

Agents never come back once done. SUMO can take a vehicle off the network while it teleports
out of a jam and put it back later; such a vehicle was reported terminated when it vanished,
and if it reappears it is driven at its current speed without being exposed again.

Seeding: ``reset(seed=s)`` sets the SUMO seed for this and later episodes; ``reset()`` reuses
the last seed, so it replays the same episode for the same actions. Action spaces are not
reseeded (they are only used for sampling, e.g. by PettingZoo's API test).

Only one SUMO simulation can run per process (libsumo is a process-wide singleton), so only
one environment may be open at a time: :meth:`TrafficParallelEnv.reset` refuses to start a
second one while another is running; :meth:`TrafficParallelEnv.close` the first.
"""

from __future__ import annotations

import math
import weakref
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from benchmark import sumo as _sumo
from benchmark.env.core import FAR, N_FEATURES, StepBatch, TrafficSim

#: SUMO's default vehicle length (m), used when a vType sets none.
from benchmark.env.make import build, make_sim
from benchmark.scenario import Scenario

#: SUMO's default vehicle length (m), used when a vType sets none.
_SUMO_DEFAULT_LENGTH = 5.0

# The environment whose simulation is running in this process, if any (libsumo singleton).
_RUNNING: weakref.ref[TrafficParallelEnv] | None = None


class TrafficParallelEnv(ParallelEnv[str, np.ndarray, np.ndarray]):
    """Every vehicle of a SUMO scenario as a PettingZoo parallel agent.

    Args:
        scenario: The built scenario.
        seed: SUMO seed (always explicit, as for :class:`TrafficSim`).
        horizon: Simulated seconds per episode.
        step_length: Seconds per step.
        accel: Max acceleration the policy may use (m/s^2).
        decel: Max deceleration the policy may use (m/s^2).
        controlled: If False, SUMO's own car-following model drives and actions are ignored.
        route_file: Route file to use instead of the scenario's.
        record: Keep a :class:`~benchmark.env.core.TrajectoryLog` (``env.sim.log``).
        reward_fn: Optional ``f(obs_before, actions, obs_after, terminated, ran_red) -> rewards``.
        extra_sumo_options: Raw SUMO options appended to the command line.
        control: ``"ceiling"`` or ``"direct"`` (see :mod:`benchmark.env.core`).

    Attributes:
        sim: The wrapped engine (stats, trajectory log, feature layout).
        possible_agents: Every vehicle id of the flow, in route-file order.
        agents: The vehicles in the network now that have not terminated.
    """

    metadata: dict[str, Any] = {"name": "learnsim_traffic_v0", "render_modes": []}
    render_mode: str | None = None

    def __init__(self, scenario: Scenario, *, seed: int, horizon: float,
                 step_length: float = 1.0, accel: float = 2.0, decel: float = 4.0,
                 controlled: bool = True, route_file: Path | None = None, record: bool = True,
                 reward_fn: Any = None, extra_sumo_options: tuple[str, ...] = (),
                 control: str = "direct") -> None:
        self.sim = make_sim(scenario, seed=seed, horizon=horizon, step_length=step_length,
                              accel=accel, decel=decel, controlled=controlled,
                              route_file=route_file, record=record, reward_fn=reward_fn,
                              extra_sumo_options=extra_sumo_options, control=control)
        self.possible_agents: list[str] = list(self.sim.vehicle_ids)
        self.agents: list[str] = []
        # One shared space object per kind: every agent has the same spaces, and PettingZoo
        # requires observation_space(agent) to return the identical object on every call.
        self._obs_space = _observation_space(self.sim, route_file or scenario.route_file)
        self._act_space = spaces.Box(low=np.float32(self.sim.action_low),
                                     high=np.float32(self.sim.action_high), shape=(1,),
                                     dtype=np.float32)
        self._running = False
        self._episode_over = True
        # The engine's agent order of the last step: it needs an action for every vehicle
        # present, exposed or not.
        self._sim_ids: list[str] = []
        self._finished: set[str] = set()

    # -- spaces -------------------------------------------------------------------------------

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of any agent (the same object for all).

        Bounds are physical: 0 or the gap's ``-max vehicle length`` (two vehicles overlap after
        a collision) below; 1 for the one-hot and flags, ``FAR`` for capped distances, the
        flow's max vehicle speed for the own speed, and ``inf`` where the net sets the bound.
        """
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        """``Box(0, v_max, (1,), float32)``: the speed for the next step (m/s)."""
        return self._act_space

    @property
    def num_agents(self) -> int:
        """Number of agents present now."""
        return len(self.agents)

    @property
    def max_num_agents(self) -> int:
        """Number of vehicles in the flow."""
        return len(self.possible_agents)

    # -- episode control ------------------------------------------------------------------------

    def reset(self, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray],
                                                             dict[str, dict[str, Any]]]:
        """Start (or reload) the simulation and return the agents present after the first step.

        Args:
            seed: New SUMO seed for this and later episodes; None keeps the current one.
            options: Accepted for API compatibility; unused.

        Returns:
            ``(observations, infos)`` keyed by the agents present. On scenarios whose first
            vehicle departs after ``t = 0`` this can be empty: the network fills up in the
            following steps.

        Raises:
            RuntimeError: if another environment's simulation is running in this process.
        """
        global _RUNNING
        other = _RUNNING() if _RUNNING is not None else None
        if other is not None and other is not self and other._running:
            raise RuntimeError("another TrafficParallelEnv is running in this process; libsumo "
                               "runs one simulation per process: close() it first")
        ids, obs = self.sim.reset(seed=seed)
        self._running = True
        _RUNNING = weakref.ref(self)
        self._finished = set()
        self._sim_ids = ids
        self._sync_possible_agents()
        self._episode_over = self.sim.done
        # A horizon of one step ends the episode here already: then there are no agents.
        self.agents = [] if self._episode_over else list(ids)
        observations = {a: obs[i] for i, a in enumerate(ids) if not self._episode_over}
        return observations, {a: {} for a in observations}

    def step(self, actions: dict[str, Any]) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        """Apply next-step speeds and advance the simulation one step.

        Args:
            actions: Speed (m/s) per agent, shape ``(1,)`` or scalar. Agents left out keep
                their current speed.

        Returns:
            ``(observations, rewards, terminations, truncations, infos)``, each keyed by the
            agents that acted plus the vehicles inserted during the step (see module doc).

        Raises:
            ValueError: for an action of the wrong size, a non-finite action, or an action
                for a vehicle that is not an agent now; the message names the vehicle.
            RuntimeError: if the episode is over or :meth:`reset` was never called.
        """
        if not self._running or self._episode_over:
            raise RuntimeError("episode is over (or never started): call reset() before step()")
        live = set(self.agents)
        for agent in actions:
            if agent not in live:
                raise ValueError(f"action given for vehicle {agent!r}, which is not an agent "
                                 f"now (not in the network, or already done)")
        speeds = np.empty(len(self._sim_ids), dtype=np.float64)
        get_speed = _sumo.libsumo().vehicle.getSpeed
        for i, agent in enumerate(self._sim_ids):
            if agent in actions:
                speeds[i] = _action_value(agent, actions[agent])
            elif self.sim.controlled:
                # No action: keep the current speed, read exactly from SUMO (the observation
                # holds it only to float32 precision).
                speeds[i] = get_speed(agent)
        batch = self.sim.step(speeds if self.sim.controlled else None)
        return self._collect(batch)

    def close(self) -> None:
        """Close the simulation (a later :meth:`reset` starts a new one)."""
        global _RUNNING
        self.sim.close()
        self._running = False
        self._episode_over = True
        self.agents = []
        if _RUNNING is not None and _RUNNING() is self:
            _RUNNING = None

    def render(self) -> None:
        """No rendering (``render_modes`` is empty); use SUMO's GUI on the scenario instead."""
        return None

    def __enter__(self) -> TrafficParallelEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ------------------------------------------------------------------------------

    def _collect(self, batch: StepBatch) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        """Turn an engine step into the five Parallel API dicts and update ``agents``."""
        finished = self._finished
        obs: dict[str, np.ndarray] = {}
        rew: dict[str, float] = {}
        term: dict[str, bool] = {}
        trunc: dict[str, bool] = {}
        infos: dict[str, dict[str, Any]] = {}
        reward = batch.reward.tolist()
        terminated = batch.terminated.tolist()
        for i, agent in enumerate(batch.prev_ids):
            if agent in finished:  # a reappeared (teleported) vehicle: not exposed again
                continue
            obs[agent] = batch.next_obs[i]
            rew[agent] = float(reward[i])
            term[agent] = bool(terminated[i])
            trunc[agent] = False
            infos[agent] = {}
            if terminated[i]:
                finished.add(agent)
        self._sim_ids = batch.ids
        self._sync_possible_agents()
        if batch.done:
            # Horizon: truncate the agents still present. Vehicles inserted in this very step
            # are left out: they never were agents and can never act.
            for agent in batch.ids:
                if agent in obs and not term[agent]:
                    trunc[agent] = True
                    finished.add(agent)
            self.agents = []
            self._episode_over = True
            return obs, rew, term, trunc, infos
        for j, agent in enumerate(batch.ids):
            if agent in obs or agent in finished:
                continue
            # Inserted during this step: first observation, nothing earned yet.
            obs[agent] = batch.obs[j]
            rew[agent] = 0.0
            term[agent] = False
            trunc[agent] = False
            infos[agent] = {}
        self.agents = [a for a in batch.ids if a not in finished]
        return obs, rew, term, trunc, infos

    def _sync_possible_agents(self) -> None:
        """Follow the engine when it met a vehicle that is not in the route file."""
        ids = self.sim.vehicle_ids
        if len(ids) > len(self.possible_agents):
            self.possible_agents.extend(ids[len(self.possible_agents):])


def _action_value(agent: str, action: Any) -> float:
    """One agent's action as a finite float; raise ``ValueError`` naming the vehicle."""
    try:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action for vehicle {agent!r} is not a number: {action!r}") from exc
    if a.shape[0] != 1:
        raise ValueError(f"expected 1 action value (the next speed) for vehicle {agent!r}, "
                         f"got {a.shape[0]}")
    v = float(a[0])
    if not math.isfinite(v):
        raise ValueError(f"non-finite action {v!r} for vehicle {agent!r}")
    return v


def _max_vehicle_length(route_file: Path) -> float:
    """Largest vType length of a route file (SUMO's default 5 m where unset)."""
    lengths = [float(el.get("length", _SUMO_DEFAULT_LENGTH))
               for _, el in ET.iterparse(route_file) if el.tag == "vType"]
    return max(lengths, default=_SUMO_DEFAULT_LENGTH)


def _observation_space(sim: TrafficSim, route_file: Path) -> spaces.Box:
    """Bounds that contain every observation the engine builds (see the table in core)."""
    # obs_dim first: it reads the net (lane_ids is empty before that).
    m = sim.obs_dim - N_FEATURES
    inf = np.inf
    # Per feature, in FEATURE_NAMES order. Gap: the follower's front is at or behind the
    # leader's front (the engine sorts by position), so it is >= -(leader length).
    low = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -_max_vehicle_length(route_file), 0.0, 0.0,
           0.0, -1.0, 0.0]
    # Own speed: actions are clipped to the vehicle's max speed and SUMO's model never exceeds
    # it. Leader speed can be a lane's speed limit and leader position a lane position, both
    # set by the net, hence inf.
    high = [inf, inf, 1.0, sim.action_high, inf, FAR, inf, inf, FAR, 1.0, 1.0, inf, 1.0, 1.0]
    assert len(low) == len(high) == N_FEATURES
    lo = np.concatenate([np.zeros(m), low]).astype(np.float32)
    hi = np.concatenate([np.ones(m), high]).astype(np.float32)
    return spaces.Box(low=lo, high=hi, dtype=np.float32)


def make_parallel_env(dataset_id: str, **kwargs: Any) -> TrafficParallelEnv:
    """Build (cached) the scenario of a registered dataset and wrap it as a ParallelEnv.

    Args:
        dataset_id: A registered dataset id (``tiny``, ``hz1``, ``gd`` ...).
        **kwargs: Keyword arguments of :class:`TrafficParallelEnv` (``seed`` and ``horizon``
            are required).
    """
    return TrafficParallelEnv(build(dataset_id), **kwargs)


__all__ = ["TrafficParallelEnv", "make_parallel_env"]
