"""Simulator-free core of the DeepIRL baseline (maximum-entropy deep IRL, Wulfmeier et al. 2015).

The PS-AIRL paper (IJCAI 2021) runs DeepIRL on a tabular abstraction of the traffic
environment: "we use spectral clustering to discretize the state extracted from the
environment into 64 states as the input of DeepIRL". This module holds every piece of that
pipeline that does not need a simulator, so that it can be unit-tested on toy MDPs:

1. :class:`StateClusterer` -- continuous observation -> one of ``n_clusters`` discrete states
   (spectral clustering on a subsample, k-NN assignment of new points, per-cluster centroids
   that are the reward network's input).
2. :class:`ActionBinner` -- continuous scalar speed action <-> one of ``n_bins`` discrete actions.
3. :func:`estimate_transitions` -- count-based tabular model ``P[s, a, s']`` with an absorbing
   exit state for vehicles that leave the network.
4. :func:`soft_value_iteration`, :func:`expected_svf`, :func:`empirical_svf`,
   :func:`initial_distribution` -- maximum-entropy planning and state visitation frequencies.
5. :class:`MaxEntDeepIRL` -- reward MLP trained by the MaxEnt gradient
   ``dL/dr = mu_expert - E[mu]``.

Conventions shared by all functions (the plugin must follow them):

* States are ``0 .. n_states-1`` (clusters). A model built by :func:`estimate_transitions` has
  one extra state, index ``n_states``, the absorbing *exit*; its value is fixed to 0 (it is
  terminal, not a self-loop that would keep collecting the entropy bonus) and its reward is 0.
* Rewards are state rewards ``r(s)`` received in the state being left, so
  ``Q(s, a) = r(s) + gamma * sum_s' P[s, a, s'] V(s')``.
* Visitation frequencies are discounted expected *counts per episode*:
  ``mu(s) = E[sum_t gamma^t 1{s_t = s}]``, with ``t = 0`` the first state. Expert and model
  frequencies must use the same ``gamma`` and ``horizon``; :func:`empirical_svf` and
  :func:`expected_svf` do, given the same arguments.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

# scikit-learn is imported where it is used: it takes 2.5 s, which every process that only
# lists the plugins (each CLI call imports every methods/ file) would otherwise pay.

__all__ = [
    "ActionBinner",
    "MaxEntDeepIRL",
    "StateClusterer",
    "empirical_svf",
    "estimate_transitions",
    "expected_svf",
    "initial_distribution",
    "soft_value_iteration",
]


# --------------------------------------------------------------------------------------------
# 1. State discretisation
# --------------------------------------------------------------------------------------------


class StateClusterer:
    """Discretise continuous observations into ``n_clusters`` states by spectral clustering.

    Fitting:
        1. Features are standardised with a :class:`~sklearn.preprocessing.StandardScaler`
           fitted on *all* rows of ``X`` (cheap, and more stable than the subsample alone).
        2. The distinct standardised rows are found. Spectral clustering is run on distinct
           points only: with a k-nearest-neighbour affinity, a state repeated more than
           ``n_neighbors`` times (e.g. many vehicles stopped at a red light with identical
           features) would otherwise form its own disconnected component of the graph and
           distort the embedding; duplicates add no geometric information.
        3. At most ``subsample`` distinct points are drawn without replacement with
           probability proportional to how often they occur in ``X`` (so the subsample
           follows the data density), using ``numpy.random.default_rng(seed)``.
        4. :class:`~sklearn.cluster.SpectralClustering` (``affinity="nearest_neighbors"``,
           ``random_state=seed``) labels the subsample. Labels are made contiguous
           ``0 .. n_clusters_-1`` in increasing order of sklearn's label.
        5. ``centroids`` are the means of the standardised features of each cluster's members,
           each distinct member weighted by its number of occurrences in ``X``.

    Fewer distinct points than clusters: ``n_clusters_`` is reduced to the number of distinct
    points, each distinct point becomes its own cluster (the exact solution, no spectral
    step), and a message is appended to :attr:`warnings_` (and emitted as a ``UserWarning``).
    The same happens if spectral clustering returns empty clusters. Downstream code must use
    :attr:`n_clusters_`, never the requested ``n_clusters``.

    Assignment rule (``predict``): spectral clustering has no out-of-sample extension, so a
    new observation is standardised and given the majority label among its ``k_vote``
    (default 5) nearest subsample points in standardised Euclidean space (exact brute-force
    search, :class:`~sklearn.neighbors.NearestNeighbors`); a tie between labels goes to the
    tied label of the nearest of those neighbours. Because the vote smooths cluster borders, a
    fitted point can be assigned to a neighbouring cluster: on well-structured data almost
    never, on featureless high-dimensional noise for a few percent of points.

    Attributes:
        n_clusters_: Number of clusters actually produced (<= ``n_clusters``).
        labels_: Cluster of each subsample point, shape ``(n_sub,)``.
        subsample_: Standardised subsample points, shape ``(n_sub, n_features)``.
        centroids_: Per-cluster means of standardised features, ``(n_clusters_, n_features)``.
        cluster_sizes_: Number of rows of ``X`` (counting duplicates) behind each cluster's
            subsample members.
        warnings_: Human-readable messages about reductions or a disconnected graph.
    """

    def __init__(
        self,
        n_clusters: int = 64,
        subsample: int = 2000,
        seed: int = 0,
        *,
        n_neighbors: int = 10,
        k_vote: int = 5,
        assign_labels: Literal["cluster_qr", "kmeans"] = "cluster_qr",
    ) -> None:
        """Configure the clusterer.

        Args:
            n_clusters: Requested number of discrete states (64 in the paper).
            subsample: Maximum number of distinct points given to spectral clustering (its
                cost grows super-linearly in this number).
            seed: Seed of the subsample draw and of spectral clustering.
            n_neighbors: Neighbours of the spectral affinity graph (sklearn's default, 10).
            k_vote: Neighbours in the majority vote of :meth:`predict`.
            assign_labels: Label assignment of the spectral embedding. ``"cluster_qr"`` is
                deterministic and has no k-means restarts; ``"kmeans"`` is sklearn's default.

        Raises:
            ValueError: On non-positive sizes or ``subsample < n_clusters``.
        """
        if n_clusters < 1 or subsample < 1 or n_neighbors < 1 or k_vote < 1:
            raise ValueError("n_clusters, subsample, n_neighbors and k_vote must be >= 1")
        if subsample < n_clusters:
            raise ValueError(f"subsample={subsample} must be >= n_clusters={n_clusters}")
        if assign_labels not in ("cluster_qr", "kmeans"):
            raise ValueError(
                f"assign_labels must be 'cluster_qr' or 'kmeans', got {assign_labels!r}"
            )
        self.n_clusters = int(n_clusters)
        self.subsample = int(subsample)
        self.seed = int(seed)
        self.n_neighbors = int(n_neighbors)
        self.k_vote = int(k_vote)
        self.assign_labels = assign_labels
        self.warnings_: list[str] = []
        self._fitted = False

    # -- fitting ---------------------------------------------------------------------------

    def fit(self, X: np.ndarray) -> StateClusterer:
        """Fit scaler, spectral clustering, k-NN assigner and centroids.

        Args:
            X: Observations, shape ``(n_samples, n_features)``; finite values.

        Returns:
            ``self``.

        Raises:
            ValueError: If ``X`` is not a non-empty finite 2-D array.
        """
        X = self._check_X(X, fitting=True)
        self.warnings_ = []
        from sklearn.preprocessing import StandardScaler

        self.scaler_ = StandardScaler().fit(X)
        Z = self.scaler_.transform(X)
        uniq, counts = np.unique(Z, axis=0, return_counts=True)
        rng = np.random.default_rng(self.seed)
        if len(uniq) > self.subsample:
            idx = rng.choice(len(uniq), size=self.subsample, replace=False, p=counts / counts.sum())
            idx.sort()  # keep np.unique's row order: labels depend on the drawn set, not its order
            uniq, counts = uniq[idx], counts[idx]

        if len(uniq) <= self.n_clusters:
            if len(uniq) < self.n_clusters:
                self._warn(
                    f"only {len(uniq)} distinct points for n_clusters={self.n_clusters}; "
                    f"using n_clusters_={len(uniq)} (one cluster per distinct point)"
                )
            labels = np.arange(len(uniq))
        else:
            labels = self._spectral(uniq)

        # Contiguous labels: spectral clustering may leave a label unused.
        _, labels = np.unique(labels, return_inverse=True)
        n_found = int(labels.max()) + 1
        if n_found < min(self.n_clusters, len(uniq)):
            self._warn(
                f"spectral clustering produced {n_found} non-empty clusters of {self.n_clusters}"
            )
        self.n_clusters_ = n_found
        self.labels_ = labels.astype(np.int64)
        self.subsample_ = uniq
        self._counts = counts

        w = counts.astype(np.float64)
        self.cluster_sizes_ = np.bincount(labels, weights=w, minlength=n_found).astype(np.int64)
        sums = np.zeros((n_found, uniq.shape[1]))
        np.add.at(sums, labels, uniq * w[:, None])
        self.centroids_ = sums / np.bincount(labels, weights=w, minlength=n_found)[:, None]

        # A plain neighbour index rather than KNeighborsClassifier: its uniform vote breaks ties
        # towards the smallest label, and our rule sends them to the nearest neighbour.
        from sklearn.neighbors import NearestNeighbors

        self._knn = NearestNeighbors(n_neighbors=min(self.k_vote, len(uniq)), algorithm="brute")
        self._knn.fit(uniq)
        self._fitted = True
        return self

    def _spectral(self, pts: np.ndarray) -> np.ndarray:
        """Run sklearn spectral clustering on distinct standardised points."""
        n_clusters = self.n_clusters
        from sklearn.cluster import SpectralClustering

        sc = SpectralClustering(
            n_clusters=n_clusters,
            affinity="nearest_neighbors",
            n_neighbors=min(self.n_neighbors, len(pts) - 1),
            assign_labels=self.assign_labels,
            random_state=self.seed,
            # ARPACK is unreliable when the number of eigenvectors approaches the number of
            # points; for such small graphs sklearn's "lobpcg" path uses a dense eigh instead.
            eigen_solver="arpack" if len(pts) > 5 * n_clusters else "lobpcg",
        )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            labels = sc.fit_predict(pts)
        for w in caught:
            self._warn(f"SpectralClustering: {w.message}")
        return np.asarray(labels)

    def _warn(self, msg: str) -> None:
        self.warnings_.append(msg)
        warnings.warn(msg, UserWarning, stacklevel=3)

    # -- inference -------------------------------------------------------------------------

    def transform(self, X: np.ndarray) -> np.ndarray:
        """Standardise observations with the fitted scaler.

        Args:
            X: Shape ``(n, n_features)`` or ``(n_features,)`` for one observation.

        Returns:
            Standardised array of shape ``(n, n_features)``.
        """
        self._check_fitted()
        return self.scaler_.transform(self._check_X(X))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Assign observations to clusters by the k-NN majority vote (ties to the nearest).

        Args:
            X: Shape ``(n, n_features)`` or ``(n_features,)`` for one observation.

        Returns:
            ``int64`` cluster indices in ``[0, n_clusters_)``, shape ``(n,)``.
        """
        Z = self.transform(X)
        # Chunked so the (rows x clusters) vote table stays small for millions of rows.
        out = [self._vote(Z[i : i + 65536]) for i in range(0, len(Z), 65536)]
        return np.concatenate(out)

    def _vote(self, Z: np.ndarray) -> np.ndarray:
        """k-NN majority vote with ties to the nearest, for standardised rows ``Z``."""
        _, nbr = self._knn.kneighbors(Z)  # sorted by increasing distance
        nbr_labels = self.labels_[nbr]  # (n, k)
        k = nbr_labels.shape[1]
        votes = np.zeros((len(Z), self.n_clusters_), dtype=np.int64)
        np.add.at(votes, (np.repeat(np.arange(len(Z)), k), nbr_labels.ravel()), 1)
        best = votes.max(axis=1, keepdims=True)
        # Among the labels with the top vote count, take the one held by the nearest neighbour:
        # scan neighbours nearest-first and keep the first whose label is a top label.
        is_top = np.take_along_axis(votes, nbr_labels, axis=1) == best
        first = is_top.argmax(axis=1)
        return nbr_labels[np.arange(len(Z)), first].astype(np.int64)

    def fit_predict(self, X: np.ndarray) -> np.ndarray:
        """Fit on ``X`` and return :meth:`predict` of every row of ``X``."""
        return self.fit(X).predict(X)

    @property
    def centroids(self) -> np.ndarray:
        """Per-cluster mean of standardised features, shape ``(n_clusters_, n_features)``."""
        self._check_fitted()
        return self.centroids_.copy()

    def _check_fitted(self) -> None:
        if not self._fitted:
            raise RuntimeError("StateClusterer is not fitted; call fit(X) first")

    def _check_X(self, X: np.ndarray, fitting: bool = False) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        if X.ndim != 2 or X.shape[0] == 0:
            raise ValueError(f"X must be a non-empty 2-D array, got shape {X.shape}")
        if not np.all(np.isfinite(X)):
            raise ValueError("X contains NaN or infinite values")
        if not fitting and X.shape[1] != self.scaler_.n_features_in_:
            n_fit = self.scaler_.n_features_in_
            raise ValueError(f"X has {X.shape[1]} features, fitted on {n_fit}")
        return X


# --------------------------------------------------------------------------------------------
# 2. Action discretisation
# --------------------------------------------------------------------------------------------


class ActionBinner:
    """Map a scalar continuous action (target speed) to ``n_bins`` discrete actions and back.

    The bin *centres* are ``numpy.linspace(low, high, n_bins)``, i.e. they include both end
    points. For a speed action this keeps "stop" (``low = 0``) and "drive at the limit"
    (``high``) exactly representable, which equal-width bins with interior centres would not.
    :meth:`encode` maps an action to its nearest centre (halfway values go to the upper bin)
    after clipping to ``[low, high]``; :meth:`decode` returns the centre. With ``n_bins = 1``
    the single centre is ``(low + high) / 2``.
    """

    def __init__(self, low: float, high: float, n_bins: int = 11) -> None:
        """Configure the bins.

        Args:
            low: Smallest action (e.g. 0 m/s).
            high: Largest action (e.g. the speed limit).
            n_bins: Number of discrete actions, >= 1.

        Raises:
            ValueError: If ``n_bins < 1``, bounds are not finite, or ``high <= low`` with
                ``n_bins > 1``.
        """
        if n_bins < 1:
            raise ValueError("n_bins must be >= 1")
        if not (np.isfinite(low) and np.isfinite(high)):
            raise ValueError("low and high must be finite")
        if n_bins > 1 and not high > low:
            raise ValueError(f"need high > low, got low={low}, high={high}")
        self.low = float(low)
        self.high = float(high)
        self.n_bins = int(n_bins)
        if n_bins == 1:
            self._centres = np.array([(self.low + self.high) / 2.0])
            self._step = 0.0
        else:
            self._centres = np.linspace(self.low, self.high, self.n_bins)
            self._step = (self.high - self.low) / (self.n_bins - 1)

    @property
    def centres(self) -> np.ndarray:
        """Bin centres, shape ``(n_bins,)``, increasing."""
        return self._centres.copy()

    def encode(self, action: np.ndarray | float) -> np.ndarray:
        """Continuous action(s) -> bin index(es) (``int64``, same shape as the input)."""
        a = np.clip(np.asarray(action, dtype=np.float64), self.low, self.high)
        if self.n_bins == 1:
            return np.zeros(a.shape, dtype=np.int64)
        idx = np.floor((a - self.low) / self._step + 0.5).astype(np.int64)
        return np.clip(idx, 0, self.n_bins - 1)

    def decode(self, index: np.ndarray | int) -> np.ndarray:
        """Bin index(es) -> bin centre(s) (``float64``, same shape as the input).

        Raises:
            ValueError: If an index is outside ``[0, n_bins)``.
        """
        idx = np.asarray(index, dtype=np.int64)
        if np.any(idx < 0) or np.any(idx >= self.n_bins):
            raise ValueError(f"bin index out of range [0, {self.n_bins})")
        return self._centres[idx]


# --------------------------------------------------------------------------------------------
# 3. Transition model
# --------------------------------------------------------------------------------------------


def estimate_transitions(
    s: np.ndarray,
    a: np.ndarray,
    s_next: np.ndarray,
    terminal: np.ndarray,
    n_states: int,
    n_actions: int,
    prior: float = 0.01,
    unseen: Literal["self_loop", "uniform"] = "self_loop",
) -> np.ndarray:
    """Count-based tabular transition model with an absorbing exit state.

    ``P[x, b, y] = (N(x, b, y) + prior * B[x, b, y]) / (N(x, b) + prior)`` where ``N`` are
    transition counts and ``B`` is a fallback distribution. A terminal transition (the vehicle
    left the network) is counted as a move to the exit state ``n_states`` whatever its
    ``s_next``. The exit state self-loops under every action; planning code treats it as
    terminal (value 0), see :func:`soft_value_iteration`.

    Choice of fallback (``unseen``): an (s, a) pair never seen in the data gets exactly ``B``.
    The default ``"self_loop"`` (``B[x, b] = one-hot(x)``) says "an untried action changes
    nothing": it cannot open a shortcut, whereas ``"uniform"`` lets the planner teleport to any
    cluster (including the exit) through an action the expert never took, which makes soft
    value iteration optimistic about untried actions and spreads the predicted visitation
    over states the data never connects. Any exploitation of a self-loop instead shows up as
    excess visitation of that state, which the MaxEnt gradient ``mu_E - E[mu]`` penalises. The
    small default pseudo-count (0.01) barely moves well-observed pairs and keeps every row a
    proper distribution.

    Args:
        s: States, ints in ``[0, n_states)``, shape ``(n,)``.
        a: Actions, ints in ``[0, n_actions)``, shape ``(n,)``.
        s_next: Next states, shape ``(n,)``; ignored (may be any int, e.g. -1) where
            ``terminal`` is true, otherwise in ``[0, n_states)``.
        terminal: Booleans, shape ``(n,)``: the transition ends the episode.
        n_states: Number of non-exit states.
        n_actions: Number of actions.
        prior: Pseudo-count of the fallback distribution, > 0.
        unseen: Fallback distribution, ``"self_loop"`` or ``"uniform"`` (uniform over the
            ``n_states + 1`` states, exit included).

    Returns:
        ``P`` of shape ``(n_states + 1, n_actions, n_states + 1)``, every ``P[x, b]`` summing
        to 1.

    Raises:
        ValueError: On inconsistent shapes, out-of-range indices or ``prior <= 0``.
    """
    s = np.asarray(s, dtype=np.int64).ravel()
    a = np.asarray(a, dtype=np.int64).ravel()
    s_next = np.asarray(s_next, dtype=np.int64).ravel()
    terminal = np.asarray(terminal, dtype=bool).ravel()
    if not (len(s) == len(a) == len(s_next) == len(terminal)):
        raise ValueError("s, a, s_next and terminal must have the same length")
    if prior <= 0:
        raise ValueError("prior must be > 0 so that unseen pairs get a distribution")
    if unseen not in ("self_loop", "uniform"):
        raise ValueError(f"unseen must be 'self_loop' or 'uniform', got {unseen!r}")
    if len(s) and (s.min() < 0 or s.max() >= n_states):
        raise ValueError("s out of range")
    if len(a) and (a.min() < 0 or a.max() >= n_actions):
        raise ValueError("a out of range")
    nt = ~terminal
    if nt.any() and (s_next[nt].min() < 0 or s_next[nt].max() >= n_states):
        raise ValueError("s_next out of range for a non-terminal transition")

    S = n_states + 1
    exit_state = n_states
    target = np.where(terminal, exit_state, s_next)
    counts = np.zeros((S, n_actions, S))
    np.add.at(counts, (s, a, target), 1.0)

    if unseen == "self_loop":
        base = np.zeros((S, n_actions, S))
        base[np.arange(S), :, np.arange(S)] = 1.0
    else:
        base = np.full((S, n_actions, S), 1.0 / S)
    P = (counts + prior * base) / (counts.sum(axis=2, keepdims=True) + prior)
    P[exit_state] = 0.0
    P[exit_state, :, exit_state] = 1.0
    return P


# --------------------------------------------------------------------------------------------
# 4. Planning and visitation frequencies
# --------------------------------------------------------------------------------------------


def _logsumexp(x: np.ndarray, axis: int, keepdims: bool = False) -> np.ndarray:
    """Numerically stable ``log(sum(exp(x)))`` along ``axis`` (max-shifted).

    Same result as ``scipy.special.logsumexp``, whose array-API dispatch costs ~0.2 ms per
    call and dominated the run time of soft value iteration on small tables.
    """
    m = np.max(x, axis=axis, keepdims=True)
    if not np.all(np.isfinite(m)):
        m = np.where(np.isfinite(m), m, 0.0)  # rows of -inf stay -inf instead of becoming NaN
    out = np.log(np.sum(np.exp(x - m), axis=axis, keepdims=True)) + m
    return out if keepdims else np.squeeze(out, axis=axis)


def _terminal_mask(terminal: np.ndarray | Sequence[int] | None, S: int) -> np.ndarray:
    """Boolean mask of length ``S`` from a mask, an index list, or ``None``."""
    if terminal is None:
        return np.zeros(S, dtype=bool)
    t = np.asarray(terminal)
    if t.dtype == bool:
        if t.shape != (S,):
            raise ValueError(f"terminal mask must have shape ({S},), got {t.shape}")
        return t.copy()
    mask = np.zeros(S, dtype=bool)
    mask[t.astype(np.int64)] = True
    return mask


def _soft_vi(
    P: np.ndarray,
    r: np.ndarray,
    gamma: float,
    n_iter: int,
    tol: float,
    terminal: np.ndarray | Sequence[int] | None,
    V_init: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool]:
    """Soft value iteration returning also the number of sweeps and convergence flag."""
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 3 or P.shape[0] != P.shape[2]:
        raise ValueError(f"P must have shape (S, A, S), got {P.shape}")
    S, A, _ = P.shape
    r = np.asarray(r, dtype=np.float64)
    if r.shape == (S,):
        r = r[:, None]
    elif r.shape != (S, A):
        raise ValueError(f"r must have shape ({S},) or ({S}, {A}), got {r.shape}")
    if not 0.0 < gamma <= 1.0:
        raise ValueError("gamma must be in (0, 1]")
    if n_iter < 1:
        raise ValueError("n_iter must be >= 1")
    term = _terminal_mask(terminal, S)
    V = np.zeros(S) if V_init is None else np.asarray(V_init, dtype=np.float64).copy()
    V[term] = 0.0
    P2 = P.reshape(S * A, S)  # one 2-D matmul per sweep is faster than a batched one
    done, converged = 0, False
    for done in range(1, n_iter + 1):  # noqa: B007 (the sweep count is read after the loop)
        # Q is built from the previous V, so after k sweeps (Q, V) are the soft values of a
        # k-decision problem: the finite-horizon reading with gamma = 1 relies on this.
        Q = r + gamma * (P2 @ V).reshape(S, A)
        Q[term] = 0.0  # terminal states take no decision; uniform policy below
        V_new = _logsumexp(Q, axis=1)
        V_new[term] = 0.0
        delta = float(np.max(np.abs(V_new - V)))
        V = V_new
        if delta <= tol:
            converged = True
            break
    logpi = Q - _logsumexp(Q, axis=1, keepdims=True)
    policy = np.exp(logpi)
    policy /= policy.sum(axis=1, keepdims=True)  # remove rounding drift
    return V, Q, policy, done, converged


def soft_value_iteration(
    P: np.ndarray,
    r: np.ndarray,
    gamma: float,
    n_iter: int = 10_000,
    tol: float = 1e-8,
    terminal: np.ndarray | Sequence[int] | None = None,
    V_init: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximum-entropy (soft) value iteration.

    Iterates ``Q(s, a) = r(s, a) + gamma * sum_s' P[s, a, s'] V(s')`` and
    ``V(s) = log sum_a exp Q(s, a)`` (max-shifted log-sum-exp, numerically stable) from ``V_init``
    (zeros by default) until ``max |V_new - V| <= tol`` or ``n_iter`` sweeps. The policy is
    ``pi(a | s) = exp(Q(s, a) - V(s))``. Terminal states have ``V = 0`` throughout (no future
    reward and no entropy bonus) and a uniform, irrelevant policy.

    With ``gamma = 1``, ``tol = 0`` and ``V_init = 0``, ``n_iter`` sweeps compute the
    finite-horizon soft value of ``n_iter`` decisions (the returned ``Q``/``policy`` are those
    of the first decision).

    Args:
        P: Transitions, shape ``(S, A, S)``, rows summing to 1.
        r: State reward ``(S,)`` or state-action reward ``(S, A)``.
        gamma: Discount in ``(0, 1]``.
        n_iter: Maximum number of sweeps.
        tol: Convergence threshold on the sup-norm change of ``V``.
        terminal: Terminal states, as a boolean mask of length ``S`` or an index list
            (e.g. ``[n_states]`` for the exit of :func:`estimate_transitions`).
        V_init: Warm start, shape ``(S,)``.

    Returns:
        ``(V, Q, policy)`` with shapes ``(S,)``, ``(S, A)``, ``(S, A)``.

    Raises:
        ValueError: On inconsistent shapes or ``gamma`` outside ``(0, 1]``.
    """
    V, Q, policy, _, converged = _soft_vi(P, r, gamma, n_iter, tol, terminal, V_init)
    if tol > 0 and not converged:
        warnings.warn(
            f"soft value iteration did not reach tol={tol} in {n_iter} sweeps",
            RuntimeWarning,
            stacklevel=2,
        )
    return V, Q, policy


def expected_svf(
    P: np.ndarray,
    policy: np.ndarray,
    p0: np.ndarray,
    gamma: float = 1.0,
    horizon: int | None = None,
    terminal: np.ndarray | Sequence[int] | None = None,
) -> np.ndarray:
    """Expected discounted state visitation counts ``mu(s) = E[sum_t gamma^t 1{s_t = s}]``.

    ``s_0 ~ p0`` and ``t`` runs over ``0 .. horizon-1`` (or to infinity if ``horizon`` is
    None, solved exactly as ``(I - gamma P_pi^T) mu = p0``). Probability mass that reaches a
    terminal state is counted at its arrival and then leaves the chain, so the exit state's
    entry is the discounted probability of terminating, and it does not accumulate.

    Args:
        P: Transitions ``(S, A, S)``.
        policy: ``pi(a | s)``, shape ``(S, A)``.
        p0: Initial state distribution, shape ``(S,)``.
        gamma: Discount in ``(0, 1]``.
        horizon: Number of time steps, or None for infinite (requires ``gamma < 1`` or all
            mass to reach a terminal state).
        terminal: Terminal states (mask or index list), as in :func:`soft_value_iteration`.

    Returns:
        ``mu`` of shape ``(S,)``.

    Raises:
        ValueError: On inconsistent shapes or an infinite horizon with a singular system.
    """
    P = np.asarray(P, dtype=np.float64)
    policy = np.asarray(policy, dtype=np.float64)
    p0 = np.asarray(p0, dtype=np.float64)
    S, A, _ = P.shape
    if policy.shape != (S, A) or p0.shape != (S,):
        raise ValueError(f"policy must be ({S}, {A}) and p0 ({S},), got {policy.shape}, {p0.shape}")
    if not 0.0 < gamma <= 1.0:
        raise ValueError("gamma must be in (0, 1]")
    term = _terminal_mask(terminal, S)
    P_pi = np.einsum("sa,sat->st", policy, P)
    P_pi[term] = 0.0
    if horizon is None:
        M = np.eye(S) - gamma * P_pi.T
        try:
            mu = np.linalg.solve(M, p0)
        except np.linalg.LinAlgError as exc:
            raise ValueError(
                "infinite-horizon SVF is singular: use gamma < 1, terminal states or a horizon"
            ) from exc
        if not np.all(np.isfinite(mu)) or np.linalg.cond(M) > 1e12:
            raise ValueError(
                "infinite-horizon SVF is ill-conditioned: "
                "use gamma < 1, terminal states or a horizon"
            )
        return np.maximum(mu, 0.0)  # clip solver round-off below zero
    if horizon < 1:
        raise ValueError("horizon must be >= 1")
    mu = np.zeros(S)
    d = p0.copy()
    disc = 1.0
    for _ in range(horizon):
        mu += disc * d
        d = P_pi.T @ d
        disc *= gamma
    return mu


def empirical_svf(
    episodes: Sequence[Sequence[int] | np.ndarray],
    n_states: int,
    gamma: float = 1.0,
    horizon: int | None = None,
) -> np.ndarray:
    """Expert visitation counts, with the same convention as :func:`expected_svf`.

    ``mu_E(s) = (1 / N) sum_episodes sum_{t < horizon} gamma^t 1{s_t = s}``. An episode is the
    sequence of (cluster) states in which the expert acted; the exit state is not part of it.
    Episodes truncated by the end of the recording (vehicle still in the network) are
    undercounted relative to the model, so pass a ``horizon`` no longer than the recordings
    or drop truncated episodes.

    Args:
        episodes: Sequence of state-index sequences, each non-empty.
        n_states: Length of the returned vector (states ``>= n_states`` raise).
        gamma: Discount in ``(0, 1]``.
        horizon: Count only the first ``horizon`` steps of each episode; None counts all.

    Returns:
        ``mu_E`` of shape ``(n_states,)``.

    Raises:
        ValueError: On an empty episode list, an empty episode or an out-of-range state.
    """
    if len(episodes) == 0:
        raise ValueError("no episodes")
    mu = np.zeros(n_states)
    for ep in episodes:
        ep = np.asarray(ep, dtype=np.int64)
        if ep.size == 0:
            raise ValueError("empty episode")
        if horizon is not None:
            ep = ep[:horizon]
        if ep.min() < 0 or ep.max() >= n_states:
            raise ValueError("episode state out of range")
        np.add.at(mu, ep, gamma ** np.arange(len(ep), dtype=np.float64))
    return mu / len(episodes)


def initial_distribution(
    episodes: Sequence[Sequence[int] | np.ndarray], n_states: int
) -> np.ndarray:
    """Empirical distribution of the first state of each episode, shape ``(n_states,)``."""
    if len(episodes) == 0:
        raise ValueError("no episodes")
    first = np.array([int(np.asarray(ep).ravel()[0]) for ep in episodes], dtype=np.int64)
    return np.bincount(first, minlength=n_states).astype(np.float64)[:n_states] / len(first)


# --------------------------------------------------------------------------------------------
# 5. Maximum-entropy deep IRL
# --------------------------------------------------------------------------------------------


class MaxEntDeepIRL:
    """Maximum-entropy deep IRL (Wulfmeier et al. 2015) on a tabular model.

    A ReLU MLP maps each state's feature vector (for the benchmark: the cluster centroid
    from :class:`StateClusterer`) to a scalar reward ``r(s)``. Each iteration of :meth:`fit`:

    1. evaluates ``r`` on all states (the exit state, if any, has reward 0 and value 0);
    2. runs :func:`soft_value_iteration` (warm-started from the previous ``V``) for the
       MaxEnt policy of the current reward;
    3. computes ``E[mu]`` with :func:`expected_svf`;
    4. backpropagates ``dL/dr = mu_E - E[mu]`` (gradient of the demonstrations'
       log-likelihood) through the network, ascending ``L`` with Adam, whose
       ``weight_decay`` is the L2 penalty on the weights.

    ``history_`` records per iteration: ``svf_gap_l1 = ||mu_E - E[mu]||_1`` (the loss-like
    quantity, measured before the update), ``reward_min``, ``reward_max``, ``vi_sweeps``.
    """

    def __init__(
        self,
        feat_dim: int,
        hidden: Sequence[int] = (32, 32),
        lr: float = 1e-3,
        gamma: float = 0.99,
        seed: int = 0,
        *,
        weight_decay: float = 1e-4,
        horizon: int | None = None,
        vi_tol: float = 1e-6,
        vi_max_iter: int = 5000,
    ) -> None:
        """Build the reward network.

        Args:
            feat_dim: Size of a state's feature vector.
            hidden: Hidden layer widths of the MLP.
            lr: Adam learning rate.
            gamma: Discount of planning and of the visitation frequencies.
            seed: Seed of the network initialisation (the global torch RNG is not touched).
            weight_decay: L2 penalty coefficient on all network parameters.
            horizon: Horizon of :func:`expected_svf`; None for infinite. Must match the one
                used for the expert's :func:`empirical_svf`.
            vi_tol: Tolerance of soft value iteration.
            vi_max_iter: Maximum sweeps of soft value iteration per IRL iteration.
        """
        if feat_dim < 1:
            raise ValueError("feat_dim must be >= 1")
        self.config: dict[str, Any] = {
            "feat_dim": int(feat_dim),
            "hidden": [int(h) for h in hidden],
            "lr": float(lr),
            "gamma": float(gamma),
            "seed": int(seed),
            "weight_decay": float(weight_decay),
            "horizon": None if horizon is None else int(horizon),
            "vi_tol": float(vi_tol),
            "vi_max_iter": int(vi_max_iter),
        }
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            layers: list[nn.Module] = []
            d = int(feat_dim)
            for h in hidden:
                layers += [nn.Linear(d, int(h)), nn.ReLU()]
                d = int(h)
            layers.append(nn.Linear(d, 1))
            self.net = nn.Sequential(*layers)
        self.history_: list[dict[str, float]] = []
        self._features: np.ndarray | None = None
        self._P: np.ndarray | None = None
        self._has_exit = False
        self._V: np.ndarray | None = None
        self._opt: torch.optim.Adam | None = None

    # -- helpers ---------------------------------------------------------------------------

    def _net_reward(self, features: np.ndarray) -> torch.Tensor:
        x = torch.as_tensor(np.asarray(features, dtype=np.float32))
        return self.net(x).squeeze(-1)

    def _full_reward(self, r: np.ndarray) -> np.ndarray:
        return np.concatenate([r, [0.0]]) if self._has_exit else r

    def _terminal(self) -> list[int] | None:
        assert self._P is not None
        return [self._P.shape[0] - 1] if self._has_exit else None

    # -- training --------------------------------------------------------------------------

    def fit(
        self,
        cluster_features: np.ndarray,
        P: np.ndarray,
        expert_svf: np.ndarray,
        p0: np.ndarray,
        n_iters: int = 200,
    ) -> MaxEntDeepIRL:
        """Train the reward network by the maximum-entropy IRL gradient.

        Layout: with ``n_states = len(cluster_features)``, ``P`` is either
        ``(n_states, A, n_states)`` (no exit) or ``(n_states + 1, A, n_states + 1)`` as built
        by :func:`estimate_transitions`, in which case the last state is the terminal exit
        with reward 0. ``expert_svf`` and ``p0`` may have length ``n_states`` or ``P``'s state
        count (the exit entry is ignored for ``expert_svf`` and must be 0 for ``p0``).

        Args:
            cluster_features: Features of each state, ``(n_states, feat_dim)``.
            P: Transition model (see layout).
            expert_svf: Expert visitation counts from :func:`empirical_svf`.
            p0: Initial state distribution.
            n_iters: Number of gradient steps. Calling ``fit`` again continues training.

        Returns:
            ``self``.

        Raises:
            ValueError: On inconsistent shapes.
        """
        feats = np.asarray(cluster_features, dtype=np.float64)
        if feats.ndim != 2 or feats.shape[1] != self.config["feat_dim"]:
            raise ValueError(
                f"cluster_features must be (n_states, {self.config['feat_dim']}), "
                f"got {feats.shape}"
            )
        n = feats.shape[0]
        P = np.asarray(P, dtype=np.float64)
        if P.ndim != 3 or P.shape[0] != P.shape[2] or P.shape[0] not in (n, n + 1):
            raise ValueError(f"P must be ({n}, A, {n}) or ({n + 1}, A, {n + 1}), got {P.shape}")
        S = P.shape[0]
        mu_E = np.asarray(expert_svf, dtype=np.float64).ravel()
        if mu_E.shape[0] not in (n, S):
            raise ValueError(f"expert_svf must have length {n} or {S}")
        mu_E = mu_E[:n]
        p0 = np.asarray(p0, dtype=np.float64).ravel()
        if p0.shape[0] == n and S == n + 1:
            p0 = np.concatenate([p0, [0.0]])
        if p0.shape != (S,):
            raise ValueError(f"p0 must have length {n} or {S}")

        if self._P is None or self._P.shape != P.shape:
            self._V = None  # new problem: cold start
        self._features, self._P, self._has_exit = feats, P, S == n + 1
        if self._opt is None:
            self._opt = torch.optim.Adam(
                self.net.parameters(),
                lr=self.config["lr"],
                weight_decay=self.config["weight_decay"],
            )
        gamma, horizon = self.config["gamma"], self.config["horizon"]
        x = torch.as_tensor(feats, dtype=torch.float32)
        start = len(self.history_)
        for it in range(n_iters):
            r_t = self.net(x).squeeze(-1)
            r = r_t.detach().double().numpy()
            V, _, pi, sweeps, _ = _soft_vi(
                P, self._full_reward(r), gamma, self.config["vi_max_iter"], self.config["vi_tol"],
                self._terminal(), self._V,
            )
            self._V = V
            mu = expected_svf(P, pi, p0, gamma, horizon, self._terminal())[:n]
            grad_r = mu_E - mu  # dL/dr: ascend the log-likelihood of the demonstrations
            self._opt.zero_grad()
            r_t.backward(torch.as_tensor(-grad_r, dtype=torch.float32))  # minimise -L
            self._opt.step()
            self.history_.append(
                {
                    "iter": float(start + it),
                    "svf_gap_l1": float(np.abs(grad_r).sum()),
                    "reward_min": float(r.min()),
                    "reward_max": float(r.max()),
                    "vi_sweeps": float(sweeps),
                }
            )
        return self

    # -- outputs ---------------------------------------------------------------------------

    def reward(self, features: np.ndarray | None = None) -> np.ndarray:
        """Reward of each state (float64, ``(n_states,)``), or of arbitrary feature rows.

        Args:
            features: ``(m, feat_dim)`` rows to score; None scores the fitted states.
        """
        if features is None:
            if self._features is None:
                raise RuntimeError("no fitted states; call fit() or pass features")
            features = self._features
        with torch.no_grad():
            return self._net_reward(features).double().numpy()

    def policy(self) -> np.ndarray:
        """Soft-optimal ``pi(a | s)`` of the current reward under the fitted model.

        Returns:
            ``(n_states, A)`` action distributions of the non-exit states.
        """
        return self.soft_q()[2]

    def soft_q(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(V, Q, policy)`` of the current reward for the non-exit states (see :meth:`policy`)."""
        if self._P is None or self._features is None:
            raise RuntimeError("no fitted model; call fit() first")
        n = self._features.shape[0]
        V, Q, pi, _, _ = _soft_vi(
            self._P, self._full_reward(self.reward()), self.config["gamma"],
            self.config["vi_max_iter"], self.config["vi_tol"], self._terminal(), self._V,
        )
        return V[:n], Q[:n], pi[:n]

    # -- persistence -----------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to restore the model (``torch.load(weights_only=True)`` safe).

        Returns:
            Dict with ``config``, ``net`` (network state dict), ``history`` and, once fitted,
            ``cluster_features`` and ``transitions`` tensors.
        """
        sd: dict[str, Any] = {
            "config": dict(self.config),
            "net": self.net.state_dict(),
            "history": list(self.history_),
        }
        if self._features is not None and self._P is not None:
            sd["cluster_features"] = torch.as_tensor(self._features)
            sd["transitions"] = torch.as_tensor(self._P)
        return sd

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore from :meth:`state_dict` (network architecture must match).

        Raises:
            ValueError: If ``feat_dim`` or ``hidden`` differ from this instance's.
        """
        cfg = state["config"]
        same_arch = cfg["feat_dim"] == self.config["feat_dim"]
        same_arch = same_arch and list(cfg["hidden"]) == self.config["hidden"]
        if not same_arch:
            raise ValueError(f"architecture mismatch: saved {cfg}, this model {self.config}")
        self.config = dict(cfg)
        self.net.load_state_dict(state["net"])
        self.history_ = [dict(h) for h in state.get("history", [])]
        if "cluster_features" in state:
            self._features = state["cluster_features"].double().numpy()
            self._P = state["transitions"].double().numpy()
            self._has_exit = self._P.shape[0] == self._features.shape[0] + 1
        self._V = None
        self._opt = None  # optimiser moments belonged to the old weights
