"""Tests of the simulator-free DeepIRL core (:mod:`benchmark.learners.maxent_irl`)."""

from __future__ import annotations

import io
import itertools
import warnings

import numpy as np
import pytest
import torch
from scipy.optimize import fsolve
from scipy.special import logsumexp

from benchmark.learners.maxent_irl import (
    ActionBinner,
    MaxEntDeepIRL,
    StateClusterer,
    empirical_svf,
    estimate_transitions,
    expected_svf,
    initial_distribution,
    soft_value_iteration,
)

torch.set_num_threads(1)


# --------------------------------------------------------------------------------------------
# Toy MDPs
# --------------------------------------------------------------------------------------------

GRID = 5
GRID_MOVES = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]  # stay, down, up, right, left


def grid_world() -> np.ndarray:
    """Deterministic 5x5 grid, 5 actions, walls clip moves. State = row * 5 + col."""
    S, A = GRID * GRID, len(GRID_MOVES)
    P = np.zeros((S, A, S))
    for x, y in itertools.product(range(GRID), range(GRID)):
        for a, (dx, dy) in enumerate(GRID_MOVES):
            nx, ny = min(max(x + dx, 0), GRID - 1), min(max(y + dy, 0), GRID - 1)
            P[x * GRID + y, a, nx * GRID + ny] = 1.0
    return P


def chain_with_exit(n: int = 8, slip: float = 0.1) -> np.ndarray:
    """1-D chain, actions left/stay/right; right from the last state exits (index n).

    With probability ``slip`` an action leaves the state unchanged.
    """
    P = np.zeros((n + 1, 3, n + 1))
    for s in range(n):
        for a, d in enumerate((-1, 0, 1)):
            for step, pr in ((d, 1.0 - slip), (0, slip)):
                t = s + step
                P[s, a, n if t >= n else max(t, 0)] += pr
    P[n, :, n] = 1.0
    return P


def sample_episodes(
    P: np.ndarray,
    policy: np.ndarray,
    starts: np.ndarray,
    max_len: int,
    rng: np.random.Generator,
    exit_state: int | None = None,
) -> tuple[list[list[int]], dict[str, np.ndarray]]:
    """Roll out ``policy``; return state sequences and flat (s, a, s', terminal) arrays."""
    episodes: list[list[int]] = []
    flat: dict[str, list] = {"s": [], "a": [], "s_next": [], "terminal": []}
    for s in starts:
        s = int(s)
        ep = [s]
        for _ in range(max_len - 1):
            a = int(rng.choice(P.shape[1], p=policy[s]))
            s2 = int(rng.choice(P.shape[2], p=P[s, a]))
            done = s2 == exit_state
            flat["s"].append(s)
            flat["a"].append(a)
            flat["s_next"].append(-1 if done else s2)
            flat["terminal"].append(done)
            if done:
                break
            s = s2
            ep.append(s)
        episodes.append(ep)
    return episodes, {k: np.asarray(v) for k, v in flat.items()}


# --------------------------------------------------------------------------------------------
# (a) IRL recovers the expert's behaviour
# --------------------------------------------------------------------------------------------


def grid_coordinates() -> np.ndarray:
    """(row, col) of each grid state scaled to [-1, 1]: smooth, centroid-like features."""
    rc = np.array(list(itertools.product(range(GRID), range(GRID))), dtype=np.float64)
    return (rc - (GRID - 1) / 2) / ((GRID - 1) / 2)


def expert_optimal(Q_true: np.ndarray, s: int) -> np.ndarray:
    """Actions tied for the best true soft Q in ``s`` (symmetric moves tie exactly)."""
    return np.flatnonzero(Q_true[s] >= Q_true[s].max() - 1e-6)


@pytest.mark.parametrize(
    ("features", "r_goal", "n_episodes", "min_match"),
    [
        # Sampled demonstrations: in far states the soft expert is nearly uniform, so the
        # sampling noise of 1000 episodes can flip a near-tie; 90% is the bound asked for
        # (this seed gives 100%; data seeds 1-4 gave 96-100%).
        ("coords", 5.0, 1000, 0.9),
        # Exact expert SVF (infinite data): recovery must be exact in every state.
        ("onehot", 2.0, 0, 1.0),
    ],
)
def test_irl_grid_world_recovers_expert_greedy_actions(
    features: str, r_goal: float, n_episodes: int, min_match: float
) -> None:
    """Known deterministic P, one goal: the greedy action of the recovered reward is an
    expert-optimal action in >= ``min_match`` of the states the expert visits."""
    P = grid_world()
    S = P.shape[0]
    goal = S - 1
    gamma, horizon = 0.9, 20
    r_true = np.zeros(S)
    r_true[goal] = r_goal
    _, Q_true, pi_true = soft_value_iteration(P, r_true, gamma)

    if n_episodes:
        rng = np.random.default_rng(0)
        starts = rng.integers(S - 1, size=n_episodes)
        episodes, _ = sample_episodes(P, pi_true, starts, horizon, rng)
        mu_E = empirical_svf(episodes, S, gamma, horizon)
        p0 = initial_distribution(episodes, S)
        visited = np.unique(np.concatenate(episodes))
    else:
        p0 = np.full(S, 1.0 / (S - 1))
        p0[goal] = 0.0
        mu_E = expected_svf(P, pi_true, p0, gamma, horizon)
        visited = np.arange(S)
    feats = grid_coordinates() if features == "coords" else np.eye(S)

    model = MaxEntDeepIRL(feats.shape[1], lr=1e-2, gamma=gamma, seed=0, horizon=horizon)
    model.fit(feats, P, mu_E, p0, n_iters=150)

    gaps = [h["svf_gap_l1"] for h in model.history_]
    assert len(gaps) == 150
    assert gaps[-1] < 0.05 * gaps[0]

    _, Q_rec, pi_rec = model.soft_q()
    assert pi_rec.shape == (S, 5) and np.allclose(pi_rec.sum(1), 1.0)
    assert np.allclose(model.policy(), pi_rec)
    assert len(visited) == S
    match = np.mean([np.argmax(Q_rec[s]) in expert_optimal(Q_true, s) for s in visited])
    assert match >= min_match
    assert int(np.argmax(model.reward())) == goal


def test_irl_pipeline_with_estimated_transitions_and_exit() -> None:
    """End to end: transitions estimated from the demonstrations (with an exit state), expert
    SVF from the same demonstrations; the recovered greedy action is 'right' (towards the exit,
    the expert's greedy action everywhere) in >= 90% of visited states (100% on this seed)."""
    n = 8
    P_true = chain_with_exit(n)
    gamma = 0.95
    r_true = np.full(n + 1, -2.0)
    r_true[n] = 0.0
    _, Q_true, pi_true = soft_value_iteration(P_true, r_true, gamma, terminal=[n])
    assert np.all(np.argmax(Q_true[:n], axis=1) == 2)

    rng = np.random.default_rng(1)
    starts = rng.integers(n // 2, size=200)
    episodes, flat = sample_episodes(P_true, pi_true, starts, 200, rng, exit_state=n)
    assert flat["terminal"].sum() == len(episodes)  # every episode ended by leaving
    P_hat = estimate_transitions(flat["s"], flat["a"], flat["s_next"], flat["terminal"], n, 3)
    mu_E = empirical_svf(episodes, n, gamma)
    p0 = initial_distribution(episodes, n)

    model = MaxEntDeepIRL(n, lr=1e-2, gamma=gamma, seed=0)
    model.fit(np.eye(n), P_hat, mu_E, p0, n_iters=200)

    assert model.history_[-1]["svf_gap_l1"] < 0.05 * model.history_[0]["svf_gap_l1"]
    _, Q_rec, pi_rec = model.soft_q()
    assert Q_rec.shape == (n, 3) and model.reward().shape == (n,)
    visited = np.unique(np.concatenate(episodes))
    assert np.mean(np.argmax(Q_rec[visited], axis=1) == 2) >= 0.9


def test_irl_deterministic_and_state_dict_roundtrip() -> None:
    P = grid_world()
    S = P.shape[0]
    rng = np.random.default_rng(3)
    mu_E = rng.random(S)
    p0 = np.full(S, 1.0 / S)
    feats = rng.normal(size=(S, 2))

    def make() -> MaxEntDeepIRL:
        return MaxEntDeepIRL(2, hidden=(8,), lr=1e-2, gamma=0.8, seed=7)

    runs = [make().fit(feats, P, mu_E, p0, n_iters=10) for _ in range(2)]
    assert runs[0].history_ == runs[1].history_
    assert np.array_equal(runs[0].reward(), runs[1].reward())
    assert not np.array_equal(runs[0].reward(), MaxEntDeepIRL(2, hidden=(8,), seed=8).reward(feats))
    h = runs[0].history_[-1]
    assert h["reward_min"] <= h["reward_max"] and h["vi_sweeps"] >= 1

    buf = io.BytesIO()
    torch.save(runs[0].state_dict(), buf)
    buf.seek(0)
    state = torch.load(buf, weights_only=True)
    clone = MaxEntDeepIRL(2, hidden=(8,), seed=123)
    clone.load_state_dict(state)
    assert np.allclose(clone.reward(), runs[0].reward())
    assert np.allclose(clone.policy(), runs[0].policy())
    assert clone.history_ == runs[0].history_
    with pytest.raises(ValueError, match="architecture"):
        MaxEntDeepIRL(2, hidden=(4,)).load_state_dict(state)
    with pytest.raises(ValueError):
        runs[0].fit(feats, P[:-1, :, :-1], mu_E, p0, n_iters=1)


# --------------------------------------------------------------------------------------------
# (b) Soft value iteration and visitation frequencies
# --------------------------------------------------------------------------------------------


def two_state_mdp() -> tuple[np.ndarray, np.ndarray]:
    P = np.array(
        [
            [[0.9, 0.1], [0.2, 0.8]],
            [[0.5, 0.5], [0.0, 1.0]],
        ]
    )
    r = np.array([1.0, -0.5])
    return P, r


def test_soft_vi_matches_independent_fixed_point_solve() -> None:
    P, r = two_state_mdp()
    gamma = 0.9

    def residual(V: np.ndarray) -> np.ndarray:
        return V - logsumexp(r[:, None] + gamma * P @ V, axis=1)

    V_ref = fsolve(residual, np.zeros(2), xtol=1e-13)
    V, Q, pi = soft_value_iteration(P, r, gamma, tol=1e-12)
    assert np.allclose(V, V_ref, atol=1e-9)
    assert np.allclose(Q, r[:, None] + gamma * P @ V_ref, atol=1e-9)
    assert np.allclose(pi, np.exp(Q - V[:, None]))
    assert np.allclose(pi.sum(1), 1.0)


def test_soft_vi_matches_brute_force_path_enumeration() -> None:
    """Deterministic 2-state MDP, gamma = 1, T sweeps from V = 0: the soft value is the
    log-sum over all 2^T action sequences of exp(total reward)."""
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = P[0, 1, 1] = P[1, 0, 0] = P[1, 1, 1] = 1.0  # action a goes to state a
    r = np.array([0.3, -0.7])
    T = 7
    V, Q, pi = soft_value_iteration(P, r, gamma=1.0, n_iter=T, tol=0.0)

    def brute(s0: int, steps: int) -> float:
        returns = []
        for seq in itertools.product(range(2), repeat=steps):
            s, total = s0, 0.0
            for a in seq:
                total += r[s]
                s = a
            returns.append(total)
        return float(logsumexp(returns))

    for s0 in range(2):
        assert V[s0] == pytest.approx(brute(s0, T), abs=1e-10)
        # First decision: pi(a|s0) proportional to exp(r(s0) + V_{T-1}(a)).
        q = np.array([r[s0] + brute(a, T - 1) for a in range(2)])
        assert np.allclose(pi[s0], np.exp(q - logsumexp(q)), atol=1e-10)


def test_soft_vi_terminal_closed_form_and_stability() -> None:
    # One live state with 3 self-looping actions: V = (r + log 3) / (1 - gamma).
    P = np.zeros((1, 3, 1))
    P[0, :, 0] = 1.0
    V, _, pi = soft_value_iteration(P, np.array([0.5]), 0.9, tol=1e-12)
    assert V[0] == pytest.approx((0.5 + np.log(3)) / 0.1, rel=1e-9)
    assert np.allclose(pi, 1 / 3)

    # Terminal states have value 0 and contribute no entropy bonus.
    P = chain_with_exit(3, slip=0.0)
    r = np.array([-1.0, -1.0, -1.0, 123.0])  # the exit's reward must be ignored
    V, Q, pi = soft_value_iteration(P, r, 0.99, terminal=[3])
    assert V[3] == 0.0
    assert Q[2, 2] == pytest.approx(-1.0)  # right from the last state exits: r + gamma * 0
    assert np.allclose(pi[3], 1 / 3)

    # Huge rewards do not overflow.
    V, Q, pi = soft_value_iteration(*two_state_mdp()[:1], np.array([800.0, -800.0]), 0.5, tol=1e-9)
    assert np.all(np.isfinite(V)) and np.all(np.isfinite(pi)) and np.allclose(pi.sum(1), 1)

    with pytest.warns(RuntimeWarning, match="did not reach"):
        soft_value_iteration(*two_state_mdp(), 0.99, n_iter=3)
    with pytest.raises(ValueError):
        soft_value_iteration(*two_state_mdp(), 1.5)


def test_expected_svf_conventions() -> None:
    P, r = two_state_mdp()
    gamma = 0.9
    _, _, pi = soft_value_iteration(P, r, gamma)
    p0 = np.array([0.3, 0.7])
    mu_inf = expected_svf(P, pi, p0, gamma)
    mu_long = expected_svf(P, pi, p0, gamma, horizon=400)
    assert np.allclose(mu_inf, mu_long, atol=1e-9)
    assert mu_inf.sum() == pytest.approx(1.0 / (1.0 - gamma))
    assert np.allclose(expected_svf(P, pi, p0, 1.0, horizon=5).sum(), 5.0)
    with pytest.raises(ValueError):
        expected_svf(P, pi, p0, 1.0)  # undiscounted, never terminates

    # Deterministic chain that always moves right: visits are gamma^t, exit counted once.
    P = chain_with_exit(3, slip=0.0)
    right = np.tile([0.0, 0.0, 1.0], (4, 1))
    mu = expected_svf(P, right, np.array([1.0, 0, 0, 0]), 0.5, terminal=[3])
    assert np.allclose(mu, [1.0, 0.5, 0.25, 0.125])
    mu1 = expected_svf(P, right, np.array([1.0, 0, 0, 0]), 1.0, terminal=[3])
    assert np.allclose(mu1, [1.0, 1.0, 1.0, 1.0])

    # Empirical counterpart uses the same convention.
    eps = [[0, 1, 2], [1, 2]]
    assert np.allclose(empirical_svf(eps, 3, 0.5), [0.5, (0.5 + 1.0) / 2, (0.25 + 0.5) / 2])
    assert np.allclose(empirical_svf(eps, 3, 1.0, horizon=1), [0.5, 0.5, 0.0])
    assert np.allclose(initial_distribution(eps, 3), [0.5, 0.5, 0.0])


# --------------------------------------------------------------------------------------------
# (c) Clusterer
# --------------------------------------------------------------------------------------------


def blobs(n: int = 600, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-10, 10, size=(8, 3))
    X = centres[rng.integers(8, size=n)] + rng.normal(scale=1.0, size=(n, 3))
    X[:, 2] *= 50.0  # different units: standardisation must matter
    return X


def fitted_points(c: StateClusterer) -> np.ndarray:
    return c.scaler_.inverse_transform(c.subsample_)


def test_clusterer_deterministic_and_consistent() -> None:
    X = blobs()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # blobs may give a disconnected graph
        a = StateClusterer(n_clusters=8, subsample=400, seed=0).fit(X)
        b = StateClusterer(n_clusters=8, subsample=400, seed=0).fit(X)
        km = StateClusterer(n_clusters=8, subsample=400, seed=0, assign_labels="kmeans").fit(X)
    assert a.n_clusters_ == 8
    assert np.array_equal(a.labels_, b.labels_)
    assert np.array_equal(a.centroids, b.centroids)
    assert np.array_equal(a.predict(X), b.predict(X))
    assert len(a.subsample_) == 400

    for c in (a, km):
        pts = fitted_points(c)
        assert np.mean(c.predict(pts) == c.labels_) >= 0.95
        pred = c.predict(X)
        assert pred.dtype == np.int64 and pred.min() >= 0 and pred.max() < c.n_clusters_
    assert a.predict(X[0]).shape == (1,)

    # Centroids: count-weighted mean of standardised members; sizes count rows of X.
    assert a.centroids.shape == (8, 3)
    for k in range(8):
        members = a.labels_ == k
        w = a._counts[members]
        assert np.allclose(a.centroids[k], (a.subsample_[members] * w[:, None]).sum(0) / w.sum())
    assert a.cluster_sizes_.sum() == a._counts.sum()
    with pytest.raises(ValueError):
        a.predict(X[:, :2])


def test_clusterer_vote_rule_ties_to_nearest() -> None:
    """predict == brute-force majority vote over k nearest fitted points, ties -> nearest."""
    X = blobs(300, seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        c = StateClusterer(n_clusters=6, subsample=300, seed=2, k_vote=4).fit(X)
    Q = np.random.default_rng(5).normal(size=(200, 3)) * X.std(0) + X.mean(0)
    Z = c.transform(Q)
    expected = []
    for z in Z:
        order = np.argsort(np.linalg.norm(c.subsample_ - z, axis=1), kind="stable")[:4]
        labs = c.labels_[order]
        counts = np.bincount(labs)
        top = set(np.flatnonzero(counts == counts.max()))
        expected.append(next(lab for lab in labs if lab in top))
    assert np.array_equal(c.predict(Q), expected)


def test_clusterer_reduces_clusters_for_few_distinct_points() -> None:
    base = np.array([[0.0, 1.0], [1.0, 0.0], [2.0, 2.0], [3.0, 1.0], [5.0, 5.0]])
    X = np.repeat(base, 10, axis=0)
    c = StateClusterer(n_clusters=8, subsample=100, seed=0)
    with pytest.warns(UserWarning, match="distinct points"):
        c.fit(X)
    assert c.n_clusters_ == 5
    assert len(c.warnings_) == 1 and "n_clusters_=5" in c.warnings_[0]
    pred = c.predict(base)
    assert sorted(pred.tolist()) == list(range(5))  # one cluster per distinct point
    assert np.allclose(c.centroids[pred], c.transform(base))
    assert np.array_equal(c.cluster_sizes_, np.full(5, 10))

    with pytest.raises(ValueError):
        StateClusterer(n_clusters=8, subsample=4)
    with pytest.raises(ValueError):
        c.fit(np.array([[np.nan, 1.0]]))
    with pytest.raises(RuntimeError):
        StateClusterer(4, 10).predict(base)


# --------------------------------------------------------------------------------------------
# (d) Transition model and action bins
# --------------------------------------------------------------------------------------------


def test_estimate_transitions_row_stochastic_with_exit() -> None:
    n, A = 3, 2
    s = np.array([0, 0, 0, 1, 2, 2])
    a = np.array([0, 0, 1, 0, 1, 1])
    s_next = np.array([1, 1, 2, 2, -1, 0])
    term = np.array([False, False, False, False, True, False])
    P = estimate_transitions(s, a, s_next, term, n, A, prior=0.01)
    assert P.shape == (n + 1, A, n + 1)
    assert np.all(P >= 0) and np.allclose(P.sum(axis=2), 1.0)
    assert np.allclose(P[n, :, n], 1.0)  # absorbing exit
    # Seen pair: empirical frequencies, pulled slightly towards a self-loop.
    assert P[0, 0, 1] == pytest.approx(2 / 2.01)
    assert P[0, 0, 0] == pytest.approx(0.01 / 2.01)
    assert P[2, 1, n] == pytest.approx(1 / 2.01)  # terminal -> exit whatever s_next said
    assert P[2, 1, 0] == pytest.approx(1 / 2.01)
    # Unseen pairs self-loop exactly.
    assert P[1, 1, 1] == 1.0 and P[2, 0, 2] == 1.0

    U = estimate_transitions(s, a, s_next, term, n, A, unseen="uniform")
    assert np.allclose(U.sum(axis=2), 1.0)
    assert np.allclose(U[1, 1], 1.0 / (n + 1))
    assert np.allclose(U[n, :, n], 1.0)

    with pytest.raises(ValueError):
        estimate_transitions(s, a, np.array([1, 1, 2, 2, -1, -1]), term, n, A)  # -1 not terminal
    with pytest.raises(ValueError):
        estimate_transitions(s, a, s_next, term, n, A, prior=0.0)


def test_action_binner() -> None:
    b = ActionBinner(0.0, 10.0, n_bins=11)
    assert np.allclose(b.centres, np.arange(11.0))
    assert np.array_equal(b.encode(b.centres), np.arange(11))
    raw = np.array([0.0, 3.4, 3.5, 9.9, -5.0, 42.0])
    assert np.allclose(b.decode(b.encode(raw)), [0, 3, 4, 10, 0, 10])
    assert b.encode(2.2).shape == () and int(b.encode(2.2)) == 2
    x = np.random.default_rng(0).uniform(0, 10, size=1000)
    assert np.max(np.abs(b.decode(b.encode(x)) - x)) <= 0.5 + 1e-12
    with pytest.raises(ValueError):
        b.decode(11)
    one = ActionBinner(2.0, 4.0, n_bins=1)
    assert np.allclose(one.centres, [3.0]) and int(one.encode(100.0)) == 0
    with pytest.raises(ValueError):
        ActionBinner(1.0, 1.0, n_bins=3)
