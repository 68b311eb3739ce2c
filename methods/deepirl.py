"""DeepIRL: maximum-entropy deep IRL (Wulfmeier et al. 2015) on a spectral-clustering abstraction.

The PS-AIRL paper (App. "Baselines") runs DeepIRL on a tabular abstraction: "Since it is unable
to deal with large state space, we use spectral clustering to discretize the state extracted
from the environment into 64 states as the input of DeepIRL." This plugin builds that
abstraction from the demonstrations and trains the reward network with the simulator-free
core of ``benchmark/learners/maxent_irl.py``:

1. **States.** Each observation is reduced to clustering features (below), a seeded subsample
   of the distinct rows is clustered into ``n_clusters`` (64) states by spectral clustering
   (:class:`~benchmark.learners.maxent_irl.StateClusterer`), and every observation, in the
   demonstrations and while driving, is assigned to a state by the clusterer's documented
   out-of-sample rule (majority vote of its 5 nearest subsample points). All downstream code
   uses ``n_clusters_`` (the clusterer may produce fewer states than requested).
2. **Actions.** The action is discretised into ``n_action_bins`` bins
   (:class:`~benchmark.learners.maxent_irl.ActionBinner`).
3. **Model.** ``P[s, a, s']`` is counted from the demonstrations' ``(s, a, s')`` transitions
   (:func:`~benchmark.learners.maxent_irl.estimate_transitions`) with the absorbing exit state
   ``n_clusters_`` for vehicles that left the network.
4. **Reward.** A ReLU MLP over the cluster centroids is trained by the MaxEnt gradient
   ``mu_E - E[mu]`` (:class:`~benchmark.learners.maxent_irl.MaxEntDeepIRL`); the expert and model
   visitation frequencies use the same ``gamma`` and horizon.
5. **Policy.** A vehicle acts by the soft-optimal action of its current cluster, mapped back to
   a speed and clipped into ``[0, v_max]`` (the environment then applies the task's
   acceleration limits).

Decisions (and why):

* **Clustering features: the 11 non-one-hot features, no lane one-hot, distances on a log
  scale.** The ``M`` lane one-hot columns (16 on HZ, 240 on GD) would dominate the
  standardised Euclidean geometry: a standardised one-hot column with frequency ``p`` takes
  the value ``sqrt((1-p)/p)`` (about 4 for 1 of 16 lanes), so two vehicles on different lanes
  are further apart than any two driving situations on one lane, the k-NN affinity graph
  falls apart by lane, and the 64 states are spent on telling lanes apart instead of driving
  situations. Measured at the ci horizon (2000-point subsample, 10-NN graph): with the
  one-hot, the graph has 20 components on HZ-1 and 50 on LA, and 97 % / 95 % of the 64
  clusters hold a single lane; without it, 3 components (from the binary features) and
  0 % / 2 % single-lane clusters. Car following (the expert is a homogeneous IDM) does
  not depend on the lane's identity, and its geometry (lane length, distance to the signal)
  is in the 11 features. A single "lane index" column was rejected as well: lane ids are
  unordered, so an integer index adds a spurious metric. The distances that saturate at
  ``FAR`` = 200 m (gap, distance to the signal, leader position) go through ``log1p``: the
  behaviour changes at short distances (braking for a leader 10 m ahead vs 20 m), not
  between 150 and 200 m, and on a linear scale most of the spectral embedding's resolution
  would go to the long, behaviourally identical distances (measured as for the action below,
  before the 5 % action share was introduced: mean position RMSE 100 vs 108 m with log
  scaling, and a lower speed RMSE on each of the five tasks).
* **Action: the absolute next speed (the environment's own action), in 13 bins.** The
  obvious worry is that absolute speed bins make the action nearly a function of the state
  (``|v' - v| <= 4`` m/s), with most transitions self-loops. Measured on the demonstrations
  (64 clusters, ci horizon), the self-loop share is a property of the state abstraction, not
  of the action encoding: ``s' == s`` for 56 % (tiny) and 82 % (HZ-1) of the transitions
  under *both* encodings, and the "keep the current speed" bin holds 63 % / 82 % of the
  actions as absolute speeds vs 57 % / 79 % as speed changes. What differs is the closed
  loop. One speed *change* per cluster is an integrator without a restoring force: a stopped
  vehicle in a cluster whose action is "0 m/s change" never starts again, and a cruising one
  in a "+0.5" cluster keeps accelerating until it leaves the cluster; one *target speed* per
  cluster, approached within the task's accel/decel limits, is a bounded controller (free
  road: go to the limit; queue at a red light: go to 0). Over tiny, HZ-1/2/3 and LA at the
  ci profile (4 seeds each, otherwise identical settings) the absolute encoding had a mean
  position RMSE of 83.5 m vs 121.3 m and speed RMSE of 3.81 vs 4.23 m/s, with fewer
  collisions on every network. ``action="delta"`` keeps the speed-change variant (bins
  ``linspace(-decel*dt, accel*dt, n)``, 13 bins: one every 0.5 m/s and exactly 0) for
  ablations. Speed bins are ``linspace(0, v_max, 13)``: stop and the limit are exact, one bin
  every 0.93 m/s at ``v_max`` = 11.11 m/s.
* **Terminal and truncated rows.** A truncated row (recording ended) has no next state and is
  left out of the model. A terminal row's next-step speed is unknown (the demonstrations
  repeat the current speed, i.e. a speed change of 0); it is counted as a move to the exit
  under that bin, as recorded.
* **Visitation horizon.** Episodes are per-vehicle state sequences starting at insertion.
  A vehicle still in the network when the recording ends is under-counted relative to the
  model, so the expert frequencies are computed over a horizon ``H`` and only from episodes
  fully observed for their first ``H`` steps (terminated, or at least ``H`` long); the same
  ``H`` and ``gamma`` are used for the model's frequencies. With ``svf_horizon = 0``, ``H`` is
  the length that maximises the number of counted steps (short horizons count only the start
  of each episode, long ones drop many truncated episodes; on GD at the ci horizon nearly
  every vehicle is still driving when the recording ends).
* **Model from the demonstrations only (no policy rollouts).** As in the paper, DeepIRL learns
  offline ("with no control during training, we simply use all trajectories"); its training
  uses no simulator steps. Rollouts of the learned policy would add transitions for actions
  the expert never took in a cluster, but the soft policy then changes the data the model is
  counted from (a moving target) and each ci rollout costs about as much wall time as the
  evaluation itself. The gap they would fill is handled at the policy instead (next point).
* **Acting: restricted to well-demonstrated actions, argmax by default.** An action the expert
  never (or hardly ever) took in a cluster has no (or a few) transitions: its model row is the
  self-loop fallback ("an untried action changes nothing") or noise, which the soft planner
  can exploit, e.g. to linger in a high-reward cluster by an absurd speed. The policy
  therefore chooses only among actions that make up at least ``min_action_share`` (5 %) of
  the cluster's demonstrated actions (all actions if none does). Among them it takes the
  most probable action of the soft policy (``action_rule="argmax"``, deterministic;
  ``"mean"``, the soft policy's expected speed, is deterministic too but is pulled towards
  the middle of the allowed actions by the entropy term). Measured as above (mean position
  RMSE over the five tasks): no restriction 120 m, any demonstrated action 100 m, 5 % share
  83.5 m; ``"mean"`` with the 5 % share 92 m. The threshold is a share, not a count, so it
  means the same at the ci and paper horizons (12x more rows).
* **Budget of the reward training.** The comparisons above ran 300 Adam steps at lr 1e-3;
  150 steps at 2e-3 (the defaults) measured 78.6 m / 3.80 m/s, the same within the seed
  noise, at half the cost, which keeps a ci run well inside its wall-time cap (25 s on tiny)
  when two runs share the two cores. Soft value iteration is warm-started across steps and
  stops at a sup-norm change of 1e-3 (values are O(100) at gamma 0.99; a tighter tolerance
  gave the same policies at twice the sweeps).
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmark.api import FitContext, Method
from benchmark.env.core import FEATURE_NAMES, PAPER_FEATURES, feature_index
from benchmark.learners.maxent_irl import (
    ActionBinner,
    MaxEntDeepIRL,
    StateClusterer,
    empirical_svf,
    estimate_transitions,
    initial_distribution,
)

WULFMEIER_2015 = """@article{wulfmeier2015maximum,
  title   = {Maximum Entropy Deep Inverse Reinforcement Learning},
  author  = {Wulfmeier, Markus and Ondruska, Peter and Posner, Ingmar},
  journal = {arXiv preprint arXiv:1507.04888},
  year    = {2015}
}"""

#: Distance features that saturate at ``FAR``; they are clustered on a log scale.
LOG_FEATURES = ("signal_distance", "leader_position", "gap")


class StateFeatures:
    """Observation -> clustering features: chosen non-one-hot columns, distances on log scale.

    Attributes:
        names: Feature names (from ``benchmark.env.core.FEATURE_NAMES``), in column order.
        columns: Their indices in the observation.
        log_mask: Which of them go through ``log1p``.
    """

    def __init__(self, names: tuple[str, ...], n_lanes: int, log_distances: bool) -> None:
        """Resolve feature names to observation columns.

        Args:
            names: Feature names; unknown names raise.
            n_lanes: ``M``, the number of lanes of the one-hot (the features follow it).
            log_distances: Apply ``log1p`` to the saturating distance features.

        Raises:
            ValueError: On an unknown or repeated feature name, or no features.
        """
        unknown = [n for n in names if n not in FEATURE_NAMES]
        if unknown or not names or len(set(names)) != len(names):
            raise ValueError(f"features must be distinct names from {FEATURE_NAMES}, got {names}")
        self.names = tuple(names)
        self.columns = np.array([feature_index(n, n_lanes) for n in names], dtype=np.int64)
        self.log_mask = np.array([log_distances and n in LOG_FEATURES for n in names])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Features of ``obs`` ``[N, D]`` as float64 ``[N, len(names)]``."""
        x = np.asarray(obs, dtype=np.float64)[:, self.columns]
        # Distances are >= 0 by construction; the clip only guards log1p against round-off.
        x[:, self.log_mask] = np.log1p(np.maximum(x[:, self.log_mask], 0.0))
        return x


class ClusterPolicy:
    """Drive every vehicle by the action chosen for its current cluster.

    Attributes:
        cluster_action: ``[n_clusters_]`` speed change (``mode="delta"``) or next speed
            (``mode="speed"``) per cluster, m/s.
    """

    def __init__(self, features: StateFeatures, clusterer: StateClusterer,
                 cluster_action: np.ndarray, mode: str, speed_col: int, v_max: float) -> None:
        """Store what :meth:`act` needs.

        Args:
            features: The clustering feature map.
            clusterer: The fitted clusterer (its ``predict`` assigns a cluster).
            cluster_action: Per-cluster speed change or speed (see ``mode``).
            mode: ``"delta"`` (add the action to the own speed) or ``"speed"`` (use it as is).
            speed_col: Column of the own speed in the observation.
            v_max: Upper bound of the action space (m/s).
        """
        self.features, self.clusterer = features, clusterer
        self.cluster_action = np.asarray(cluster_action, dtype=np.float64)
        self.mode, self.speed_col, self.v_max = mode, int(speed_col), float(v_max)

    def clusters(self, obs: np.ndarray) -> np.ndarray:
        """Cluster index of each observation row."""
        return self.clusterer.predict(self.features(obs))

    def act(self, obs: np.ndarray, ids: list[str]) -> np.ndarray:
        """Next-step speeds ``[N]`` in ``[0, v_max]`` for observations ``[N, D]``."""
        obs = np.asarray(obs)
        if len(obs) == 0:
            return np.zeros(0)
        a = self.cluster_action[self.clusters(obs)]
        v = obs[:, self.speed_col].astype(np.float64) + a if self.mode == "delta" else a
        return np.clip(v, 0.0, self.v_max)


class DeepIRL(Method):
    name = "DeepIRL"
    color = "#9467bd"
    description = ("Maximum-entropy deep IRL on 64 spectral-clustering states of the "
                   "demonstrations; each vehicle drives at its cluster's soft-optimal speed.")
    cite = WULFMEIER_2015
    protocols = ("trajectory", "reward-recovery", "dynamics-transfer")
    notes = ("Offline: the tabular model is counted from the demonstrations, no simulator "
             "steps are used. Clusters the 11 non-one-hot features (log-scaled distances); "
             "actions are 13 next-speed bins; acts by the argmax of the soft policy among the "
             "actions making up >= 5 % of the cluster's demonstrations.")

    @dataclass
    class Params:
        n_clusters: int = 64
        """Number of discrete states (paper: 64)."""
        cluster_subsample: int = 2000
        """Distinct observations given to spectral clustering (its cost is super-linear)."""
        features: str = "all"
        """Comma-separated clustering features from FEATURE_NAMES, or "all" (the paper's 11,
        ``PAPER_FEATURES``: the paper's DeepIRL row clusters the paper's observation)."""
        log_distances: bool = True
        """Cluster gap, signal distance and leader position on a log1p scale."""
        action: str = "speed"
        """Discretised action: "speed" (absolute next speed) or "delta" (speed change)."""
        n_action_bins: int = 13
        """Number of discrete actions (13 speeds from 0 to v_max: one every 0.93 m/s)."""
        transition_prior: float = 0.01
        """Pseudo-count of the self-loop fallback in the transition model."""
        hidden: tuple[int, ...] = (32, 32)
        """Hidden widths of the reward MLP."""
        lr: float = 2e-3
        """Adam learning rate of the reward network."""
        weight_decay: float = 1e-4
        """L2 penalty on the reward network's weights."""
        gamma: float = 0.99
        """Discount of soft value iteration and of both visitation frequencies."""
        svf_horizon: int = 0
        """Steps of the visitation frequencies; 0 chooses it from the episode lengths."""
        irl_iters: int = 150
        """MaxEnt gradient steps."""
        vi_tol: float = 1e-3
        """Tolerance of the (warm-started) soft value iteration inside each step."""
        action_rule: str = "argmax"
        """Action of a cluster: "argmax" or "mean" of the (restricted) soft policy."""
        min_action_count: int = 1
        """Act only with actions demonstrated at least this often in the cluster (0: all)..."""
        min_action_share: float = 0.05
        """...and that make up at least this share of the cluster's demonstrated actions."""

    smoke = {"n_clusters": 16, "cluster_subsample": 300, "irl_iters": 20}

    # -- fitting -------------------------------------------------------------------------------

    def fit(self, ctx: FitContext) -> None:
        """Cluster, discretise, count the model and train the reward (module docstring).

        Uses ``ctx.demos`` only (no simulator steps). Logs one ``ctx.log`` row per IRL step
        (``iter``, ``svf_gap_l1``, ``reward_min``, ``reward_max``, ``vi_sweeps``) and a final
        ``summary`` row.

        Args:
            ctx: The run's fit context.

        Raises:
            ValueError: On an unknown ``action``, ``action_rule`` or feature name.
        """
        p = self.params
        if p.action not in ("delta", "speed"):
            raise ValueError(f"action must be 'delta' or 'speed', got {p.action!r}")
        if p.action_rule not in ("argmax", "mean"):
            raise ValueError(f"action_rule must be 'argmax' or 'mean', got {p.action_rule!r}")
        d = ctx.demos
        m = len(d.meta["lane_ids"])
        self._v_max = float(d.meta.get("v_max", 11.11))
        self._speed_col = feature_index("speed", m)
        names = PAPER_FEATURES if p.features == "all" else tuple(
            s.strip() for s in p.features.split(",") if s.strip())
        self._features = StateFeatures(tuple(names), m, p.log_distances)

        # 1. States: cluster the demonstrations' observations.
        X = self._features(d.obs)
        self.clusterer = StateClusterer(p.n_clusters, max(p.cluster_subsample, p.n_clusters),
                                        seed=ctx.seed)
        with warnings.catch_warnings():
            # The clusterer keeps its messages in warnings_ (saved with the summary); e.g. a
            # disconnected k-NN graph is expected from the binary features.
            warnings.simplefilter("ignore", UserWarning)
            self.clusterer.fit(X)
        n = self.clusterer.n_clusters_
        tr = d.transitions()
        s = self.clusterer.predict(X)
        s_next = self.clusterer.predict(self._features(tr["next_obs"]))
        ctx.progress(0.1)

        # 2. Actions.
        dt = float(ctx.task.step_length)
        if p.action == "delta":
            dyn = ctx.task.dynamics
            self.binner = ActionBinner(-dyn.decel * dt, dyn.accel * dt, p.n_action_bins)
            a_cont = d.action.astype(np.float64) - d.speed.astype(np.float64)
        else:
            self.binner = ActionBinner(0.0, self._v_max, p.n_action_bins)
            a_cont = d.action.astype(np.float64)
        a = self.binner.encode(a_cont)

        # 3. Model: truncated rows have no next state; terminal rows move to the exit.
        keep = ~tr["truncated"] | tr["terminal"]
        P = estimate_transitions(s[keep], a[keep], s_next[keep], tr["terminal"][keep], n,
                                 self.binner.n_bins, prior=p.transition_prior)
        self.action_counts = np.zeros((n, self.binner.n_bins), dtype=np.int64)
        np.add.at(self.action_counts, (s[keep], a[keep]), 1)

        # Expert visitation over the first H steps of the fully observed episodes.
        episodes, complete = self._episodes(d, s)
        lengths = np.array([len(e) for e in episodes])
        H = p.svf_horizon if p.svf_horizon > 0 else _best_horizon(lengths, complete)
        used = [e for e, c in zip(episodes, complete, strict=True) if c or len(e) >= H]
        mu_E = empirical_svf(used, n, gamma=p.gamma, horizon=H)
        p0 = initial_distribution(used, n)
        self.svf_horizon_ = int(H)

        # 4. Reward: MaxEnt deep IRL over the cluster centroids.
        self.irl = MaxEntDeepIRL(self.clusterer.centroids_.shape[1], hidden=tuple(p.hidden),
                                 lr=p.lr, gamma=p.gamma, seed=ctx.seed,
                                 weight_decay=p.weight_decay, horizon=H, vi_tol=p.vi_tol)
        feats = self.clusterer.centroids_
        for it in range(p.irl_iters):
            self.irl.fit(feats, P, mu_E, p0, n_iters=1)  # continues training, warm-started VI
            h = self.irl.history_[-1]
            ctx.log({"iter": it, "svf_gap_l1": h["svf_gap_l1"], "reward_min": h["reward_min"],
                     "reward_max": h["reward_max"], "vi_sweeps": h["vi_sweeps"]})
            ctx.progress(0.1 + 0.85 * (it + 1) / max(p.irl_iters, 1))

        # 5. Policy: one action per cluster.
        if p.irl_iters == 0:  # no training: still bind the model, to plan with the initial net
            self.irl.fit(feats, P, mu_E, p0, n_iters=0)
        _, _, pi = self.irl.soft_q()
        self.soft_policy_ = pi
        self.cluster_action_ = self._cluster_actions(pi)
        self.reward_ = self.irl.reward()
        self.diagnostics_ = {
            "n_clusters": int(n), "n_clusters_requested": int(p.n_clusters),
            "clusterer_warnings": list(self.clusterer.warnings_),
            "cluster_sizes": self.clusterer.cluster_sizes_.tolist(),
            "features": list(self._features.names),
            "log_features": [nm for nm, lg in zip(self._features.names, self._features.log_mask,
                                                  strict=True) if lg],
            "action": p.action, "action_centres": self.binner.centres.tolist(),
            "svf_horizon": int(H), "episodes": len(episodes), "episodes_used": len(used),
            "transitions": int(keep.sum()),
            "untried_pairs": int((self.action_counts == 0).sum()),
            "final_svf_gap_l1": self.irl.history_[-1]["svf_gap_l1"] if self.irl.history_ else None,
            "first_svf_gap_l1": self.irl.history_[0]["svf_gap_l1"] if self.irl.history_ else None,
            "expert_svf_total": float(mu_E.sum()),
        }
        ctx.log({"summary": json.dumps(self.diagnostics_)})
        ctx.progress(1.0)

    @staticmethod
    def _episodes(d: Any, s: np.ndarray) -> tuple[list[np.ndarray], list[bool]]:
        """Per-vehicle cluster sequences in time order, and whether each ended by leaving."""
        order = np.lexsort((d.t, d.vehicle))
        v = d.vehicle[order]
        bounds = np.flatnonzero(np.r_[True, v[1:] != v[:-1], True])
        eps, done = [], []
        for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
            rows = order[lo:hi]
            eps.append(s[rows])
            done.append(bool(d.terminal[rows].any()))
        return eps, done

    def _cluster_actions(self, pi: np.ndarray) -> np.ndarray:
        """Per-cluster continuous action from the soft policy, restricted to demonstrated
        actions (see the module docstring)."""
        k, share = self.params.min_action_count, self.params.min_action_share
        counts = self.action_counts
        allowed = counts >= k if k > 0 else np.ones_like(pi, dtype=bool)
        allowed &= counts >= share * counts.sum(axis=1, keepdims=True)
        allowed[~allowed.any(axis=1)] = True  # nothing demonstrated often enough: all actions
        w = np.where(allowed, pi, 0.0)
        w /= w.sum(axis=1, keepdims=True)
        centres = self.binner.centres
        if self.params.action_rule == "mean":
            return w @ centres
        return centres[np.argmax(w, axis=1)]

    # -- outputs -------------------------------------------------------------------------------

    def policy(self) -> ClusterPolicy:
        """The fitted per-cluster driver (a SpeedPolicy)."""
        return ClusterPolicy(self._features, self.clusterer, self.cluster_action_,
                             self.params.action, self._speed_col, self._v_max)

    def learned_reward(self, obs: np.ndarray) -> np.ndarray:
        """The learned reward of each observation: the reward of the cluster it is assigned to.

        Args:
            obs: Observations ``[N, D]`` in the environment's layout (or ``[D]`` for one).

        Returns:
            ``[N]`` float64 rewards.

        Raises:
            RuntimeError: Before :meth:`fit`.
        """
        if not hasattr(self, "reward_"):
            raise RuntimeError("DeepIRL is not fitted; call fit(ctx) first")
        obs = np.atleast_2d(np.asarray(obs))
        if len(obs) == 0:
            return np.zeros(0)
        return self.reward_[self.clusterer.predict(self._features(obs))]

    def save(self, folder: Path) -> None:
        """Save the reward network, the clusterer and the diagnostics into ``folder``.

        Files: ``reward_net.pt`` (:meth:`MaxEntDeepIRL.state_dict`: network, IRL history,
        centroids, transition model), ``clusterer.npz`` (scaler, subsample points and labels:
        enough to re-assign observations by the k-NN vote), ``summary.json`` (features,
        cluster sizes, per-cluster reward and action, diagnostics).
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        torch.save(self.irl.state_dict(), folder / "reward_net.pt")
        c = self.clusterer
        np.savez_compressed(folder / "clusterer.npz", scaler_mean=c.scaler_.mean_,
                            scaler_scale=c.scaler_.scale_, subsample=c.subsample_,
                            labels=c.labels_, centroids=c.centroids_,
                            cluster_sizes=c.cluster_sizes_, action_counts=self.action_counts,
                            soft_policy=self.soft_policy_)
        centroids_phys = c.scaler_.inverse_transform(c.centroids_)
        centroids_phys[:, self._features.log_mask] = np.expm1(
            centroids_phys[:, self._features.log_mask])
        summary = dict(self.diagnostics_)
        summary.update({
            "k_vote": c.k_vote, "cluster_reward": self.reward_.tolist(),
            "cluster_action": self.cluster_action_.tolist(),
            "centroids_physical": {nm: centroids_phys[:, i].round(4).tolist()
                                   for i, nm in enumerate(self._features.names)},
            "irl_history": self.irl.history_,
        })
        (folder / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")


def _best_horizon(lengths: np.ndarray, complete: list[bool] | np.ndarray) -> int:
    """The visitation horizon ``H`` that maximises the steps counted.

    An episode counts ``min(len, H)`` steps if it is fully observed for its first ``H`` steps
    (it ended by leaving the network, or is at least ``H`` long), else it is dropped.

    Args:
        lengths: Episode lengths.
        complete: Whether each episode ended by leaving the network.

    Returns:
        The best ``H`` (the smallest on ties), at least 1.
    """
    lengths = np.asarray(lengths, dtype=np.int64)
    complete = np.asarray(complete, dtype=bool)
    best_h, best = 1, -1
    for h in np.unique(lengths):
        kept = complete | (lengths >= h)
        counted = int(np.minimum(lengths[kept], h).sum())
        if counted > best:
            best_h, best = int(h), counted
    return max(best_h, 1)
