"""The numpy minibatch loops (benchmark/learners/npmlp.py) against torch autograd and torch.optim.Adam."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import torch
from torch import nn

from benchmark.learners import npmlp
from benchmark.learners.adversarial import (
    AdversarialConfig,
    AdversarialTrainer,
    AIRLDiscriminator,
    GAILDiscriminator,
)
from benchmark.learners.learned import ExpertTransitions
from benchmark.learners.nets import adam, mlp
from benchmark.learners.npmlp import (
    FlatParams,
    NpAdam,
    NpAIRL,
    NpGAIL,
    NpMLP,
    bce_pair_and_grad,
    mse_and_grad,
    train_discriminator_airl,
    train_discriminator_gail,
    train_regression,
)
from benchmark.learners.ps_trpo import PSTRPO, PSTRPOConfig

torch.set_num_threads(1)

OBS_DIM = 27
HIDDEN = (32, 32)


def _net(seed: int, in_dim: int = OBS_DIM) -> nn.Sequential:
    torch.manual_seed(seed)
    net = mlp(in_dim, HIDDEN, 1, out_gain=1.0)
    # Non-zero biases, so their gradients and updates are exercised from the start.
    with torch.no_grad():
        for p in net.parameters():
            if p.ndim == 1:
                p.normal_(0.0, 0.1)
    return net


def _disc_batch(rng: np.random.Generator, n: int, terminal_rate: float = 0.3) -> tuple[np.ndarray, ...]:
    z = rng.normal(size=(n, OBS_DIM)).astype(np.float32)
    a = rng.uniform(size=n).astype(np.float32)
    zn = rng.normal(size=(n, OBS_DIM)).astype(np.float32)
    t = (rng.uniform(size=n) < terminal_rate).astype(np.float32)
    logp = rng.normal(-1.0, 1.0, size=n).astype(np.float32)
    return z, a, zn, t, logp


def _grads(params: list[torch.Tensor], flat: FlatParams) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(flat.views(p)[1], p.grad.numpy()) for p in params]


def _assert_grads_close(params: list[torch.Tensor], flat: FlatParams) -> None:
    for ours, theirs in _grads(params, flat):
        np.testing.assert_allclose(ours, theirs, rtol=1e-4, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# Forward and gradients
# ---------------------------------------------------------------------------------------------
def test_forward_and_mse_gradient_match_autograd() -> None:
    net = _net(0)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(64, OBS_DIM)).astype(np.float32)
    y = rng.normal(size=64).astype(np.float32)
    flat = FlatParams(list(net.parameters()))
    model = NpMLP(net, flat)
    pred = model.forward(x)[:, 0]
    loss, dpred = mse_and_grad(pred, y)
    model.backward(dpred[:, None])

    out = net(torch.from_numpy(x)).squeeze(-1)
    np.testing.assert_allclose(pred, out.detach().numpy(), atol=1e-5)
    tl = nn.functional.mse_loss(out, torch.from_numpy(y))
    tl.backward()
    assert loss == pytest.approx(float(tl.detach()), rel=1e-5)
    _assert_grads_close(list(net.parameters()), flat)


def test_gail_bce_gradient_matches_autograd() -> None:
    torch.manual_seed(1)
    disc = GAILDiscriminator(OBS_DIM, HIDDEN)
    rng = np.random.default_rng(1)
    pol, ex = _disc_batch(rng, 50), _disc_batch(rng, 50)
    flat = FlatParams(list(disc.parameters()))
    rows = np.concatenate([np.arange(50), np.arange(50) + 50])
    _assert_disc_step_matches_torch(disc, NpGAIL(disc.net, flat), flat, pol, ex, rows)


def _assert_disc_step_matches_torch(disc: nn.Module, model: Any, flat: FlatParams, pol: Any,
                                    ex: Any, rows: np.ndarray) -> list[torch.Tensor]:
    """One discriminator minibatch (``rows`` of the policy-then-expert rows, half each) in
    numpy and in torch autograd: same logits, same BCE-pair loss, same gradients. Returns the
    joint torch tensors."""
    b = len(rows) // 2
    model.prepare(pol, ex)
    logit = model.logit(rows)
    loss, dlogit = bce_pair_and_grad(logit, b)
    model.backward(dlogit)

    joint = [torch.from_numpy(np.concatenate([p, e])) for p, e in zip(pol, ex, strict=True)]
    out = disc.logit(*(x[torch.from_numpy(rows)] for x in joint))
    np.testing.assert_allclose(logit, out.detach().numpy(), atol=1e-5)
    bce = nn.functional.binary_cross_entropy_with_logits
    tl = bce(out[b:], torch.ones(b)) + bce(out[:b], torch.zeros(b))
    tl.backward()
    assert loss == pytest.approx(float(tl.detach()), rel=1e-5)
    _assert_grads_close(list(disc.parameters()), flat)
    return joint


def test_airl_logit_gradient_matches_autograd() -> None:
    """Terminal masking of the shaping term, the logp term, and h used on both z and z'."""
    torch.manual_seed(2)
    disc = AIRLDiscriminator(OBS_DIM, HIDDEN, gamma=0.99)
    rng = np.random.default_rng(2)
    pol, ex = _disc_batch(rng, 64), _disc_batch(rng, 64)
    assert 0 < pol[3].sum() < 64  # both terminal and non-terminal rows
    flat = FlatParams(list(disc.parameters()))
    model = NpAIRL(disc.reward_net, disc.shaping_net, disc.gamma, flat)
    # A shuffled subset, as a minibatch is.
    idx = rng.permutation(64)[:40]
    rows = np.concatenate([idx, idx + 64])
    joint = _assert_disc_step_matches_torch(disc, model, flat, pol, ex, rows)
    # The terminal mask matters: a terminal row's logit ignores h(z').
    t_rows = rows[joint[3].numpy()[rows] == 1.0]
    assert len(t_rows) > 0
    z = joint[0][torch.from_numpy(t_rows)]
    with torch.no_grad():
        expect = (disc.reward(z) - disc.shaping_net(z).squeeze(-1) - joint[4][torch.from_numpy(t_rows)])
    np.testing.assert_allclose(model.logit(t_rows), expect.numpy(), atol=1e-5)


def test_bce_is_stable_for_extreme_logits() -> None:
    logit = np.array([-200.0, 0.0, 90.0, 200.0, -90.0, 0.0], dtype=np.float32)
    loss, grad = bce_pair_and_grad(logit, 3)
    t = torch.tensor(logit, requires_grad=True)
    bce = nn.functional.binary_cross_entropy_with_logits
    tl = bce(t[3:], torch.ones(3)) + bce(t[:3], torch.zeros(3))
    tl.backward()
    assert np.isfinite(loss) and np.all(np.isfinite(grad))
    assert loss == pytest.approx(float(tl.detach()), rel=1e-6)
    np.testing.assert_allclose(grad, t.grad.numpy(), atol=1e-7)


def test_unsupported_structure_is_rejected() -> None:
    net = nn.Sequential(nn.Linear(3, 4), nn.Tanh(), nn.Linear(4, 1))
    with pytest.raises(TypeError):
        NpMLP(net, FlatParams(list(net.parameters())))
    net = nn.Sequential(nn.Linear(3, 4), nn.LayerNorm(4), nn.ReLU(), nn.Linear(4, 1))
    with pytest.raises(TypeError):
        NpMLP(net, FlatParams(list(net.parameters())))


# ---------------------------------------------------------------------------------------------
# Adam: 50 steps against torch
# ---------------------------------------------------------------------------------------------
def _torch_regression(net: nn.Sequential, opt: torch.optim.Optimizer, x: np.ndarray, y: np.ndarray,
                      epochs: int, bs: int, rng: np.random.Generator) -> list[float]:
    """The critic loop of PSTRPO._update (torch path)."""
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    losses = []
    for _ in range(epochs):
        perm = torch.from_numpy(rng.permutation(len(x)))
        for s in range(0, len(x), bs):
            idx = perm[s:s + bs]
            loss = nn.functional.mse_loss(net(xt[idx]).squeeze(-1), yt[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
    return losses


@pytest.mark.parametrize("fused", [True, False])
def test_adam_regression_50_steps_matches_torch(fused: bool) -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(size=(620, OBS_DIM)).astype(np.float32)  # 10 minibatches/epoch, last one 44
    y = (x[:, :3].sum(1) + 0.1 * rng.normal(size=620)).astype(np.float32)
    ref, ours = _net(3), _net(3)
    opt_t = torch.optim.Adam(ref.parameters(), lr=1e-3, fused=fused)
    opt_n = adam(ours.parameters(), lr=1e-3)
    lt = _torch_regression(ref, opt_t, x, y, 5, 64, np.random.default_rng(7))
    # The numpy path in two calls: the Adam state must carry over through the torch optimiser.
    rng_n = np.random.default_rng(7)
    ln = np.concatenate([train_regression(ours, opt_n, x, y, epochs=2, batch_size=64, rng=rng_n).ravel(),
                         train_regression(ours, opt_n, x, y, epochs=3, batch_size=64, rng=rng_n).ravel()])
    assert len(lt) == len(ln) == 50
    np.testing.assert_allclose(ln, lt, rtol=1e-4, atol=1e-5)
    for pt, pn in zip(ref.parameters(), ours.parameters(), strict=True):
        np.testing.assert_allclose(pn.detach().numpy(), pt.detach().numpy(), atol=1e-4)
        st, sn = opt_t.state[pt], opt_n.state[pn]
        assert float(st["step"]) == float(sn["step"]) == 50.0
        np.testing.assert_allclose(sn["exp_avg"].numpy(), st["exp_avg"].numpy(), atol=1e-5)
        np.testing.assert_allclose(sn["exp_avg_sq"].numpy(), st["exp_avg_sq"].numpy(), rtol=1e-3, atol=1e-8)
    assert ln[-1] < 0.5 * ln[0]  # it does learn
    # The torch optimiser can take over from the numpy state (the paths are interchangeable).
    _torch_regression(ours, opt_n, x, y, 1, 64, np.random.default_rng(8))
    _torch_regression(ref, opt_t, x, y, 1, 64, np.random.default_rng(8))
    for pt, pn in zip(ref.parameters(), ours.parameters(), strict=True):
        np.testing.assert_allclose(pn.detach().numpy(), pt.detach().numpy(), atol=1e-4)


def test_adam_step_formula_with_weight_decay() -> None:
    """One NpAdam step from non-trivial state equals torch's (L2 weight decay included)."""
    net_t, net_n = _net(4), _net(4)
    opt_t = torch.optim.Adam(net_t.parameters(), lr=3e-3, betas=(0.8, 0.99), eps=1e-6, weight_decay=0.1)
    opt_n = torch.optim.Adam(net_n.parameters(), lr=3e-3, betas=(0.8, 0.99), eps=1e-6, weight_decay=0.1)
    x = torch.randn(32, OBS_DIM)
    for net, opt in ((net_t, opt_t), (net_n, opt_n)):  # 3 identical torch steps: non-zero state
        for _ in range(3):
            opt.zero_grad()
            net(x).square().mean().backward()
            opt.step()
    opt_t.zero_grad()
    net_t(x).square().mean().backward()
    opt_t.step()
    flat = FlatParams(list(net_n.parameters()))
    model = NpMLP(net_n, flat)
    out = model.forward(x.numpy())
    model.backward(2.0 * out / out.size)
    ad = NpAdam.from_torch(opt_n, flat)
    assert (ad.step_count, ad.weight_decay, ad.beta1, ad.beta2, ad.eps) == (3, 0.1, 0.8, 0.99, 1e-6)
    ad.step()
    flat.push()
    ad.store_torch_state(opt_n)
    for pt, pn in zip(net_t.parameters(), net_n.parameters(), strict=True):
        np.testing.assert_allclose(pn.detach().numpy(), pt.detach().numpy(), atol=1e-6)
        assert float(opt_n.state[pn]["step"]) == 4.0


def _torch_disc_loop(disc: nn.Module, opt: torch.optim.Optimizer, pol: tuple[np.ndarray, ...],
                     draw: object, epochs: int, bs: int, rng: np.random.Generator) -> list[float]:
    """AdversarialTrainer.train_discriminator's torch loop on fixed data."""
    n = len(pol[0])
    bce = nn.functional.binary_cross_entropy_with_logits
    losses = []
    for _ in range(epochs):
        ex = draw()  # type: ignore[operator]
        joint = [torch.from_numpy(np.concatenate([p, e])) for p, e in zip(pol, ex, strict=True)]
        perm = torch.from_numpy(rng.permutation(n))
        for s in range(0, n, bs):
            idx = perm[s:s + bs]
            b = len(idx)
            out = disc.logit(*(x[torch.cat([idx, idx + n])] for x in joint))  # type: ignore[operator]
            loss = bce(out[b:], torch.ones(b)) + bce(out[:b], torch.zeros(b))
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
    return losses


@pytest.mark.parametrize("kind", ["gail", "airl"])
@pytest.mark.parametrize("fused", [True, False])
def test_discriminator_50_steps_matches_torch(kind: str, fused: bool) -> None:
    def make() -> nn.Module:
        torch.manual_seed(5)
        return GAILDiscriminator(OBS_DIM, HIDDEN) if kind == "gail" else AIRLDiscriminator(OBS_DIM, HIDDEN, 0.99)

    pol = _disc_batch(np.random.default_rng(5), 600)
    pool = _disc_batch(np.random.default_rng(6), 5000)
    # Shifted expert data, so the discriminator has something to learn.
    pool = (pool[0] + 0.5, pool[1] * 0.5, pool[2] + 0.5, pool[3], pool[4])

    def drawer(rng: np.random.Generator):
        def draw() -> tuple[np.ndarray, ...]:
            i = rng.integers(0, 5000, size=600)  # draws from the loop's rng, as expert.sample does
            return tuple(x[i] for x in pool)
        return draw

    ref, ours = make(), make()
    opt_t = torch.optim.Adam(ref.parameters(), lr=1e-3, fused=fused)
    opt_n = adam(ours.parameters(), lr=1e-3)
    rng_t, rng_n = np.random.default_rng(9), np.random.default_rng(9)
    lt = _torch_disc_loop(ref, opt_t, pol, drawer(rng_t), 5, 64, rng_t)
    if kind == "gail":
        ln = train_discriminator_gail(ours.net, opt_n, pol, drawer(rng_n), epochs=5, batch_size=64, rng=rng_n)
    else:
        ln = train_discriminator_airl(ours.reward_net, ours.shaping_net, ours.gamma, opt_n, pol,
                                      drawer(rng_n), epochs=5, batch_size=64, rng=rng_n)
    assert ln.shape == (5, 10)
    np.testing.assert_allclose(ln.ravel(), lt, rtol=1e-4, atol=1e-5)
    assert rng_t.bit_generator.state == rng_n.bit_generator.state  # same draws, same order
    for pt, pn in zip(ref.parameters(), ours.parameters(), strict=True):
        np.testing.assert_allclose(pn.detach().numpy(), pt.detach().numpy(), atol=1e-4)
    assert float(opt_n.state[next(ours.parameters())]["step"]) == 50.0
    assert ln[-1].mean() < ln[0].mean()


# ---------------------------------------------------------------------------------------------
# The wired-in loops: numpy and torch paths agree
# ---------------------------------------------------------------------------------------------
class _Rollout(SimpleNamespace):
    def __len__(self) -> int:
        return len(self.actions)


def _rollout(rng: np.random.Generator, n: int) -> _Rollout:
    obs = rng.normal(size=(n, OBS_DIM)).astype(np.float32)
    nxt = -1 * np.ones(n, dtype=np.int64)
    nxt[:-1] = np.arange(1, n)  # one agent's sequence
    return _Rollout(obs=obs, actions=rng.uniform(0, 10, n).astype(np.float32),
                    next_obs=rng.normal(size=(n, OBS_DIM)).astype(np.float32),
                    rewards=rng.normal(size=n), terminated=rng.uniform(size=n) < 0.1,
                    next_index=nxt, step_index=np.arange(n), logp=np.zeros(n, np.float32),
                    exit_value=0.0)  # Rollout's field (terminal_value="absorbing" reads it)


def test_ps_trpo_update_numpy_and_torch_paths_agree(monkeypatch: pytest.MonkeyPatch) -> None:
    ro = _rollout(np.random.default_rng(10), 300)
    out = {}
    for enabled in (False, True):
        monkeypatch.setattr(npmlp, "ENABLED", enabled)
        algo = PSTRPO(OBS_DIM, 0.0, 10.0, PSTRPOConfig(seed=1))
        algo.policy.norm.update(ro.obs)
        d1 = algo.update(ro)
        d2 = algo.update(ro)  # a second update: optimiser state carried over
        out[enabled] = (algo, d1, d2)
    (a_t, t1, t2), (a_n, n1, n2) = out[False], out[True]
    assert n1["value_loss"] == pytest.approx(t1["value_loss"], rel=1e-4)
    assert n2["value_loss"] == pytest.approx(t2["value_loss"], rel=1e-4)
    for pt, pn in zip(a_t.critic.parameters(), a_n.critic.parameters(), strict=True):
        np.testing.assert_allclose(pn.detach().numpy(), pt.detach().numpy(), atol=1e-4)
    assert a_t.rng.bit_generator.state == a_n.rng.bit_generator.state
    st_t, st_n = a_t.state_dict()["critic_opt"]["state"], a_n.state_dict()["critic_opt"]["state"]
    assert st_t.keys() == st_n.keys()
    assert all(float(st_t[k]["step"]) == float(st_n[k]["step"]) for k in st_t)


@pytest.mark.parametrize("kind", ["gail", "airl"])
def test_train_discriminator_numpy_and_torch_paths_agree(kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(11)
    n_exp = 2000
    eobs = rng.normal(0.3, 1.0, size=(n_exp, OBS_DIM)).astype(np.float32)
    demos = SimpleNamespace(transitions=lambda: {
        "obs": eobs, "action": rng.uniform(0, 10, n_exp).astype(np.float32),
        "next_obs": eobs + 0.1, "terminal": np.arange(n_exp) % 17 == 0,
        "truncated": np.arange(n_exp) % 50 == 0})
    expert = ExpertTransitions(demos)
    ro = _rollout(np.random.default_rng(12), 333)
    res = {}
    for enabled in (False, True):
        monkeypatch.setattr(npmlp, "ENABLED", enabled)
        algo = PSTRPO(OBS_DIM, 0.0, 10.0, PSTRPOConfig(seed=2))
        algo.policy.norm.update(ro.obs)
        torch.manual_seed(3)
        disc = AIRLDiscriminator(OBS_DIM, HIDDEN, 0.99) if kind == "airl" else GAILDiscriminator(OBS_DIM, HIDDEN)
        tr = AdversarialTrainer(algo, disc, expert, AdversarialConfig(), seed=4)
        d1 = tr.train_discriminator(ro)
        d2 = tr.train_discriminator(ro)
        res[enabled] = (tr, d1, d2)
    (tt, t1, t2), (tn, n1, n2) = res[False], res[True]
    for a, b in ((t1, n1), (t2, n2)):
        assert b["disc_loss"] == pytest.approx(a["disc_loss"], rel=1e-4)
        assert b["disc_accuracy_expert"] == pytest.approx(a["disc_accuracy_expert"], abs=0.01)
        assert b["disc_accuracy_policy"] == pytest.approx(a["disc_accuracy_policy"], abs=0.01)
    for pt, pn in zip(tt.disc.parameters(), tn.disc.parameters(), strict=True):
        np.testing.assert_allclose(pn.detach().numpy(), pt.detach().numpy(), atol=1e-4)
    assert tt.rng.bit_generator.state == tn.rng.bit_generator.state
    assert float(tn.opt.state[next(tn.disc.parameters())]["step"]) == 2 * 5 * 6  # 2 calls x 5 epochs x 6 batches


@pytest.mark.parametrize("kind", ["gail", "airl"])
def test_gradient_penalty_smooths_the_discriminator_on_expert_inputs(kind: str) -> None:
    """disc_grad_penalty: trains in torch (whatever npmlp.ENABLED says) and leaves a
    discriminator whose logit changes less with the expert rows' inputs."""
    rng = np.random.default_rng(21)
    n_exp = 2000
    eobs = rng.normal(0.5, 1.0, size=(n_exp, OBS_DIM)).astype(np.float32)
    demos = SimpleNamespace(transitions=lambda: {
        "obs": eobs, "action": rng.uniform(0, 10, n_exp).astype(np.float32),
        "next_obs": eobs + 0.1, "terminal": np.zeros(n_exp, bool),
        "truncated": np.zeros(n_exp, bool)})
    expert = ExpertTransitions(demos)
    ro = _rollout(np.random.default_rng(22), 400)

    def trained(penalty: float) -> tuple[AdversarialTrainer, dict[str, float]]:
        algo = PSTRPO(OBS_DIM, 0.0, 10.0, PSTRPOConfig(seed=2))
        algo.policy.norm.update(ro.obs)
        torch.manual_seed(3)
        disc = AIRLDiscriminator(OBS_DIM, HIDDEN, 0.99) if kind == "airl" else GAILDiscriminator(OBS_DIM, HIDDEN)
        tr = AdversarialTrainer(algo, disc, expert, AdversarialConfig(grad_penalty=penalty), seed=4)
        d = {}
        for _ in range(4):
            d = tr.train_discriminator(ro)
        return tr, d

    def input_grad_norm(tr: AdversarialTrainer) -> float:
        e = expert.sample(500, np.random.default_rng(5))
        xs = list(tr._batch(e["obs"], e["act"], e["next_obs"], e["terminal"]))
        xs[:3] = [x.requires_grad_(True) for x in xs[:3]]
        g = torch.autograd.grad(tr.disc.logit(*xs).sum(), xs[:3], allow_unused=True)
        return float(sum((x ** 2).sum() for x in g if x is not None) / 500)

    plain, _ = trained(0.0)
    smooth, d = trained(10.0)
    assert np.isfinite(d["disc_loss"])
    assert input_grad_norm(smooth) < 0.5 * input_grad_norm(plain)
    again, d2 = trained(10.0)
    assert d2 == d  # same seed, same discriminator
    for pa, pb in zip(smooth.disc.parameters(), again.disc.parameters(), strict=True):
        assert torch.equal(pa, pb)
