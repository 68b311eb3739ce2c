"""Numpy training loops for the tiny MLPs of the learners (critic regression, discriminators).

Why: PS-TRPO's critic and the GAIL/AIRL discriminators take thousands of minibatch SGD steps
per run (batch 64, two hidden layers of 32 ReLU units). At that size a torch step (autograd
graph, backward, Adam) costs ~0.4-1 ms of Python/dispatcher overhead, several times its
arithmetic. This module runs the *same math* -- forward pass, hand-written backprop, torch's
Adam update -- as a few dozen vectorised numpy calls per step, in float32 like torch, with
numpy's BLAS pinned to one thread (see :func:`single_thread_blas`). What remains per step is
mostly the first layer's matrix products (the observation is 251 wide on gd).

The torch modules and the torch optimiser stay the source of truth: each training call copies
the weights and the Adam state (``exp_avg``, ``exp_avg_sq``, ``step``) from torch into one flat
numpy buffer, runs the loop, and writes both back. Everything else (GAE, the TRPO step,
``state_dict`` / saving, the learned-reward queries) keeps using torch unchanged, and the
torch and numpy paths are interchangeable mid-run. Gradients and Adam trajectories are checked
against torch autograd and ``torch.optim.Adam`` in ``tests/unit/test_npmlp.py``; results differ from
torch's in floating-point rounding only (summation order of the matrix products).

Set :data:`ENABLED` to ``False`` to run the original torch loops instead.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

try:  # a dependency of scikit-learn, hence always installed with this project
    from threadpoolctl import ThreadpoolController
except ImportError:  # pragma: no cover
    ThreadpoolController = None

#: Use the numpy loops in ``PSTRPO._update`` (critic) and
#: ``AdversarialTrainer.train_discriminator``; ``False`` restores the torch autograd loops
#: (kept for the equivalence tests and as a fallback).
ENABLED: bool = True

#: Arrays of one discriminator batch, as ``AdversarialTrainer._batch`` returns them (numpy):
#: ``(z [N, d], a_unit [N], z_next [N, d], terminal [N] float, logp [N])``.
DiscBatch = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


_blas_controller: Any = None


def _numpy_blas_controller() -> Any:
    """A threadpoolctl controller of numpy's own BLAS library only (None if unavailable).

    Only numpy's: other BLAS copies live in the process (libsumo's wheel vendors two OpenBLAS
    builds, one OpenMP-threaded). Limiting and restoring all of them each epoch was measured
    to slow every later torch and SUMO call of the run 5-10x in about half the runs
    (presumably restoring their thread counts wakes worker threads that then spin on the
    cores this process needs); limiting numpy's alone has no such effect.
    """
    if ThreadpoolController is None:
        return None
    blas = ThreadpoolController().select(user_api="blas")
    np_dir = Path(np.__file__).resolve().parent
    bundled = (np_dir, np_dir.parent / "numpy.libs")  # where numpy's wheels put their OpenBLAS

    def inside(path: str, dirs: Sequence[Path]) -> bool:
        p = Path(path).resolve()
        return any(p.is_relative_to(d) for d in dirs)

    files = [lib.filepath for lib in blas.lib_controllers if inside(lib.filepath, bundled)]
    if not files:  # numpy linked to a system BLAS: anything not vendored in another wheel
        files = [lib.filepath for lib in blas.lib_controllers
                 if not any(part.endswith(".libs") for part in Path(lib.filepath).parts[:-1])]
    return blas.select(filepath=files) if files else None


@contextlib.contextmanager
def single_thread_blas() -> Iterator[None]:
    """Run numpy's BLAS on one thread inside the block (restored on exit).

    The matrices here are small (hundreds of rows by at most a few hundred columns): BLAS
    threads cannot pay for their synchronisation, and when the cores are busy (the runner
    trains ``--jobs`` runs side by side, each with ``torch.set_num_threads(1)``) a
    multi-threaded OpenBLAS call waits for descheduled threads. Measured on this project's
    2-core machine under load: a ``[256, 251] @ [251, 32]`` product took 8.8 ms with
    OpenBLAS's default 2 threads vs 0.05 ms with one. Entering costs ~10 us; the library scan
    (~2 ms) happens once per process.
    """
    global _blas_controller
    if _blas_controller is None:
        _blas_controller = _numpy_blas_controller() or False
    if not _blas_controller:
        yield
        return
    with _blas_controller.limit(limits=1):
        yield


# =============================================================================================
# Parameters: one flat float32 buffer
# =============================================================================================
class FlatParams:
    """The parameters of some torch modules as views into one flat float32 buffer.

    One buffer (and a gradient buffer of the same layout) makes Adam a few whole-array numpy
    operations instead of a Python loop over tensors. The layout follows the order of
    ``params`` (the optimiser's order), each tensor row-major like ``parameters_to_vector``.

    Args:
        params: The parameters (float32, CPU), each appearing once.

    Attributes:
        params: The torch parameters, in buffer order.
        theta: Flat parameter values ``[P]``.
        grad: Flat gradient ``[P]``; every backward pass overwrites all of it.
    """

    def __init__(self, params: Sequence[torch.Tensor]) -> None:
        self.params = list(params)
        self._slices: dict[int, tuple[int, int, tuple[int, ...]]] = {}
        off = 0
        for p in self.params:
            if p.dtype != torch.float32 or p.device.type != "cpu":
                raise TypeError(f"numpy training needs float32 CPU parameters, got {p.dtype} on {p.device}")
            if id(p) in self._slices:
                raise ValueError("a parameter appears twice")
            self._slices[id(p)] = (off, off + p.numel(), tuple(p.shape))
            off += p.numel()
        self.theta = np.zeros(off, dtype=np.float32)
        self.grad = np.zeros(off, dtype=np.float32)
        self.pull()

    def __len__(self) -> int:
        return self.theta.size

    def views(self, p: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """``(value, grad)`` views of parameter ``p``, shaped like ``p`` (C-contiguous)."""
        try:
            lo, hi, shape = self._slices[id(p)]
        except KeyError:
            raise KeyError("parameter not in this buffer (not handled by the optimiser?)") from None
        return self.theta[lo:hi].reshape(shape), self.grad[lo:hi].reshape(shape)

    def segment(self, p: torch.Tensor) -> slice:
        """Slice of ``p`` in the flat buffers."""
        lo, hi, _ = self._slices[id(p)]
        return slice(lo, hi)

    def pull(self) -> None:
        """Copy the torch parameter values into :attr:`theta`."""
        for p in self.params:
            self.theta[self.segment(p)] = p.detach().reshape(-1).numpy()

    def push(self) -> None:
        """Copy :attr:`theta` back into the torch parameters (in place, outside autograd)."""
        with torch.no_grad():
            for p in self.params:
                p.copy_(torch.from_numpy(self.views(p)[0]))


# =============================================================================================
# The MLP
# =============================================================================================
class NpMLP:
    """Numpy view of an ``nn.Sequential`` built by :func:`benchmark.learners.nets.mlp`.

    The structure must be ``Linear, ReLU, Linear, ReLU, ..., Linear`` exactly (anything else,
    e.g. a LayerNorm or a Tanh, raises rather than being silently mis-modelled). Weights are
    views into a :class:`FlatParams`, so an optimiser step on the buffer updates this network.

    Args:
        seq: The torch network.
        flat: Buffer holding ``seq``'s parameters.
    """

    def __init__(self, seq: nn.Sequential, flat: FlatParams) -> None:
        mods = list(seq)
        ok = len(mods) % 2 == 1 and all(
            isinstance(m, nn.Linear) if i % 2 == 0 else type(m) is nn.ReLU for i, m in enumerate(mods))
        if not ok:
            raise TypeError(f"expected Linear(, ReLU, Linear)*: {seq}")
        self.W: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        self.gW: list[np.ndarray] = []
        self.gb: list[np.ndarray] = []
        for lin in mods[::2]:
            assert isinstance(lin, nn.Linear)
            if lin.bias is None:
                raise TypeError("Linear layers without bias are not supported")
            w, gw = flat.views(lin.weight)
            b, gb = flat.views(lin.bias)
            self.W.append(w)
            self.gW.append(gw)
            self.b.append(b)
            self.gb.append(gb)
        self._acts: list[np.ndarray] = []

    def forward(self, x: np.ndarray) -> np.ndarray:
        """Outputs ``[B, out]`` for inputs ``[B, in]`` (float32); caches what backward needs.

        The cache holds each Linear's input: ``x`` and the post-ReLU hidden activations (a
        post-ReLU value is > 0 exactly where the ReLU passed the gradient, as in torch's
        ``threshold_backward``).
        """
        acts = [x]
        h = x
        last = len(self.W) - 1
        for i, (w, b) in enumerate(zip(self.W, self.b, strict=True)):
            h = h @ w.T
            h += b
            if i < last:
                np.maximum(h, 0.0, out=h)
                acts.append(h)
        self._acts = acts
        return h

    def backward(self, dout: np.ndarray) -> None:
        """Write ``dL/dtheta`` into the flat gradient buffer, given ``dL/doutput [B, out]``.

        Uses the activations of the last :meth:`forward`. Overwrites (does not accumulate) this
        network's gradients: a network used on several inputs must see them in one forward pass.
        """
        d = dout
        for i in range(len(self.W) - 1, -1, -1):
            h = self._acts[i]
            np.matmul(d.T, h, out=self.gW[i])
            np.sum(d, axis=0, out=self.gb[i])
            if i > 0:
                d = d @ self.W[i]
                d *= h > 0.0


# =============================================================================================
# Adam
# =============================================================================================
class NpAdam:
    """Adam on a :class:`FlatParams`, the update of ``torch.optim.Adam`` (``_single_tensor_adam``).

    Per step, with ``g`` the gradient (plus ``weight_decay * theta``, torch's L2 form)::

        step += 1
        m = m + (1 - beta1) (g - m)                  # torch: exp_avg.lerp_(g, 1 - beta1)
        v = beta2 v + (1 - beta2) g^2
        denom = sqrt(v) / sqrt(1 - beta2^step) + eps
        theta -= lr / (1 - beta1^step) * m / denom

    The bias corrections are computed in Python floats (double) from the step count, as torch
    does, then applied to float32 arrays. The fused CPU kernel (``fused=True``) computes the
    same formula. One step count for the whole buffer: every parameter gets a gradient at
    every step of these loops, so torch's per-parameter counts are always equal.

    Args:
        flat: The parameters.
        lr: Learning rate.
        betas: ``(beta1, beta2)``.
        eps: Added to the denominator.
        weight_decay: L2 penalty coefficient (added to the gradient, as ``torch.optim.Adam``).
    """

    def __init__(self, flat: FlatParams, lr: float, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8, weight_decay: float = 0.0) -> None:
        self.flat = flat
        self.lr, self.beta1, self.beta2 = float(lr), float(betas[0]), float(betas[1])
        self.eps, self.weight_decay = float(eps), float(weight_decay)
        self.exp_avg = np.zeros_like(flat.theta)
        self.exp_avg_sq = np.zeros_like(flat.theta)
        self.step_count = 0
        self._tmp = np.empty_like(flat.theta)
        self._tmp2 = np.empty_like(flat.theta)

    # -- state exchange with torch ------------------------------------------------------------

    @classmethod
    def from_torch(cls, opt: torch.optim.Optimizer, flat: FlatParams) -> NpAdam:
        """Mirror a ``torch.optim.Adam`` (hyper-parameters and state) over ``flat``.

        Raises:
            NotImplementedError: For Adam variants this class does not implement (amsgrad,
                maximize, decoupled weight decay, several parameter groups).
            ValueError: If the optimiser's parameters are not exactly ``flat``'s.
        """
        if not isinstance(opt, torch.optim.Adam) or isinstance(opt, torch.optim.AdamW):
            raise NotImplementedError(f"only torch.optim.Adam is mirrored, got {type(opt).__name__}")
        if len(opt.param_groups) != 1:
            raise NotImplementedError("one parameter group only")
        g = opt.param_groups[0]
        for key in ("amsgrad", "maximize", "decoupled_weight_decay"):
            if g.get(key, False):
                raise NotImplementedError(f"Adam option {key}=True is not mirrored")
        if {id(p) for p in g["params"]} != {id(p) for p in flat.params} or len(g["params"]) != len(flat.params):
            raise ValueError("the optimiser's parameters differ from the buffer's")
        lr = g["lr"]
        beta1, beta2 = g["betas"]
        ad = cls(flat, float(lr), (float(beta1), float(beta2)), float(g["eps"]), float(g["weight_decay"]))
        ad.load_torch_state(opt)
        return ad

    def load_torch_state(self, opt: torch.optim.Optimizer) -> None:
        """Copy ``exp_avg``, ``exp_avg_sq`` and ``step`` from ``opt`` (zeros if it never stepped)."""
        steps = set()
        for p in self.flat.params:
            st = opt.state.get(p, {})
            seg = self.flat.segment(p)
            if not st:
                self.exp_avg[seg] = 0.0
                self.exp_avg_sq[seg] = 0.0
                steps.add(0)
                continue
            self.exp_avg[seg] = st["exp_avg"].reshape(-1).numpy()
            self.exp_avg_sq[seg] = st["exp_avg_sq"].reshape(-1).numpy()
            steps.add(int(float(st["step"])))
        if len(steps) > 1:
            raise ValueError(f"parameters have different Adam step counts {sorted(steps)}")
        self.step_count = steps.pop() if steps else 0

    def store_torch_state(self, opt: torch.optim.Optimizer) -> None:
        """Write the moments and step count into ``opt.state``, creating entries as torch would."""
        if self.step_count == 0:
            return  # never stepped: torch's state would still be empty
        group = opt.param_groups[0]
        for p in self.flat.params:
            st = opt.state[p]
            if not st:
                # The dtype/placement torch's Adam._init_group gives a fresh ``step``.
                if group.get("fused") or group.get("capturable"):
                    st["step"] = torch.zeros((), dtype=torch.float32, device=p.device)
                else:
                    dtype = torch.float64 if torch.get_default_dtype() == torch.float64 else torch.float32
                    st["step"] = torch.tensor(0.0, dtype=dtype)
                st["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                st["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            seg = self.flat.segment(p)
            st["step"].fill_(float(self.step_count))
            st["exp_avg"].copy_(torch.from_numpy(self.exp_avg[seg]).view_as(p))
            st["exp_avg_sq"].copy_(torch.from_numpy(self.exp_avg_sq[seg]).view_as(p))

    # -- the update -----------------------------------------------------------------------------

    def step(self) -> None:
        """One Adam update of ``flat.theta`` from ``flat.grad`` (in place)."""
        theta, m, v, tmp, tmp2 = self.flat.theta, self.exp_avg, self.exp_avg_sq, self._tmp, self._tmp2
        g = self.flat.grad
        if self.weight_decay != 0.0:
            g = np.add(g, self.weight_decay * theta, out=tmp2)
        self.step_count += 1
        # Python floats stay "weak" scalars in numpy >= 2: the arithmetic remains float32.
        np.subtract(g, m, out=tmp)
        tmp *= 1.0 - self.beta1
        m += tmp
        v *= self.beta2
        np.multiply(g, g, out=tmp)
        tmp *= 1.0 - self.beta2
        v += tmp
        bias_correction1 = 1.0 - self.beta1**self.step_count
        bias_correction2 = 1.0 - self.beta2**self.step_count
        step_size = self.lr / bias_correction1
        np.sqrt(v, out=tmp)
        tmp /= bias_correction2**0.5
        tmp += self.eps
        np.multiply(m, step_size, out=tmp2)
        tmp2 /= tmp
        theta -= tmp2


# =============================================================================================
# Losses
# =============================================================================================
def mse_and_grad(pred: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray]:
    """``mean((pred - target)^2)`` and its gradient w.r.t. ``pred`` (``nn.functional.mse_loss``)."""
    diff = pred - target
    loss = float(np.dot(diff, diff)) / diff.size
    diff *= 2.0 / diff.size
    return loss, diff


def bce_pair_and_grad(logit: np.ndarray, b: int) -> tuple[float, np.ndarray]:
    """Discriminator loss on ``b`` policy logits then ``b`` expert logits, and its gradient.

    ``BCE(expert, 1) + BCE(policy, 0)``, each a mean over its ``b`` rows, as torch's
    ``binary_cross_entropy_with_logits``. Both terms are ``softplus(u)`` with ``u = logit``
    (policy, label 0) or ``u = -logit`` (expert, label 1), computed in the stable form
    ``max(u, 0) + log1p(exp(-|u|))`` (torch's ``-log_sigmoid``), which never overflows. The
    gradient ``d softplus(u)/du = sigmoid(u)`` uses the same ``exp(-|u|)``.

    Args:
        logit: ``[2b]`` float32, policy rows first.
        b: Rows per half.

    Returns:
        ``(loss, dloss/dlogit [2b])``.
    """
    u = logit.copy()
    u[b:] *= -1.0
    e = np.exp(-np.abs(u))
    loss = float(np.sum(np.maximum(u, 0.0) + np.log1p(e))) / b
    # sigmoid(u) = 1 / (1 + e) for u >= 0, e / (1 + e) for u < 0.
    sig = np.where(u >= 0.0, 1.0, e)
    sig /= 1.0 + e
    sig[b:] *= -1.0  # chain rule through u = -logit on the expert half
    sig *= 1.0 / b
    return loss, sig


# =============================================================================================
# Discriminators
# =============================================================================================
class NpGAIL:
    """GAIL discriminator ``logit = net(cat[z, a])`` (``benchmark.learners.adversarial.GAILDiscriminator``).

    Args:
        net: The torch ``nn.Sequential`` (input ``obs_dim + 1``).
        flat: Buffer holding its parameters.
    """

    def __init__(self, net: nn.Sequential, flat: FlatParams) -> None:
        self.net = NpMLP(net, flat)
        self._x = np.zeros((0, 0), dtype=np.float32)

    def prepare(self, pol: DiscBatch, ex: DiscBatch) -> None:
        """Stack policy then expert rows once per epoch (the network input ``[z, a]``)."""
        self._x = np.concatenate([np.concatenate([pol[0], pol[1][:, None]], axis=1),
                                  np.concatenate([ex[0], ex[1][:, None]], axis=1)]).astype(np.float32, copy=False)

    def logit(self, rows: np.ndarray) -> np.ndarray:
        """Logits ``[len(rows)]`` of the prepared rows ``rows``; caches for :meth:`backward`."""
        return self.net.forward(self._x[rows])[:, 0]

    def backward(self, dlogit: np.ndarray) -> None:
        """Gradients of the loss given ``dloss/dlogit`` of the last :meth:`logit` call."""
        self.net.backward(dlogit[:, None])


class NpAIRL:
    """AIRL discriminator (``benchmark.learners.adversarial.AIRLDiscriminator``)::

        logit = r(z) + gamma * (1 - terminal) * h(z_next) - h(z) - logp

    ``h`` sees ``z`` and ``z_next`` stacked in one forward pass, so its gradient is the sum of
    both uses (what autograd accumulates for the two torch calls).

    Args:
        reward_net: Torch network ``r``.
        shaping_net: Torch network ``h``.
        gamma: Discount of the shaping term.
        flat: Buffer holding both networks' parameters.
    """

    def __init__(self, reward_net: nn.Sequential, shaping_net: nn.Sequential, gamma: float,
                 flat: FlatParams) -> None:
        self.r = NpMLP(reward_net, flat)
        self.h = NpMLP(shaping_net, flat)
        self.gamma = float(gamma)
        self._n = 0
        self._zz = np.zeros((0, 0), dtype=np.float32)
        self._coef = np.zeros(0, dtype=np.float32)
        self._logp = np.zeros(0, dtype=np.float32)
        self._coef_rows = np.zeros(0, dtype=np.float32)

    def prepare(self, pol: DiscBatch, ex: DiscBatch) -> None:
        """Stack once per epoch: ``[z_pol; z_exp; z_next_pol; z_next_exp]``, ``gamma (1 - t)``, logp."""
        z = np.concatenate([pol[0], ex[0]])
        zn = np.concatenate([pol[2], ex[2]])
        self._n = len(z)
        self._zz = np.concatenate([z, zn]).astype(np.float32, copy=False)
        # Same grouping as torch: (gamma * (1 - terminal)) * h_next.
        self._coef = (self.gamma * (1.0 - np.concatenate([pol[3], ex[3]]))).astype(np.float32, copy=False)
        self._logp = np.concatenate([pol[4], ex[4]]).astype(np.float32, copy=False)

    def logit(self, rows: np.ndarray) -> np.ndarray:
        """Logits ``[len(rows)]`` of the prepared rows ``rows``; caches for :meth:`backward`."""
        m = len(rows)
        x = self._zz[np.concatenate([rows, rows + self._n])]  # [z rows; z_next rows]
        r = self.r.forward(x[:m])[:, 0]
        h = self.h.forward(x)[:, 0]
        self._coef_rows = self._coef[rows]
        return r + self._coef_rows * h[m:] - h[:m] - self._logp[rows]

    def backward(self, dlogit: np.ndarray) -> None:
        """Gradients of the loss given ``dloss/dlogit`` of the last :meth:`logit` call."""
        self.r.backward(dlogit[:, None])
        self.h.backward(np.concatenate([-dlogit, dlogit * self._coef_rows])[:, None])


# =============================================================================================
# Trainers (torch modules in, torch modules out)
# =============================================================================================
def _n_batches(n: int, batch_size: int) -> int:
    return math.ceil(n / batch_size) if n > 0 else 0


def train_regression(net: nn.Sequential, opt: torch.optim.Optimizer, x: np.ndarray, y: np.ndarray,
                     *, epochs: int, batch_size: int, rng: np.random.Generator) -> np.ndarray:
    """MSE regression of ``net(x)[:, 0]`` on ``y`` with Adam ``opt``: PS-TRPO's critic loop.

    Same order as the torch loop: per epoch one ``rng.permutation(len(x))``, then minibatches
    of ``batch_size`` consecutive permuted rows (the last may be smaller), one Adam step each.
    The weights and Adam state are read from ``net`` / ``opt`` and written back at the end.

    Args:
        net: The network (a :func:`benchmark.learners.nets.mlp` with one output), updated in place.
        opt: Its ``torch.optim.Adam`` (state updated in place).
        x: Inputs ``[N, in]``.
        y: Targets ``[N]``.
        epochs: Passes over the data.
        batch_size: Minibatch size.
        rng: Source of the permutations.

    Returns:
        float32 losses ``[epochs, ceil(N / batch_size)]``.
    """
    x = np.ascontiguousarray(x, dtype=np.float32)
    y = np.ascontiguousarray(y, dtype=np.float32).reshape(-1)
    n = len(x)
    flat = FlatParams(opt.param_groups[0]["params"])
    model = NpMLP(net, flat)
    adam = NpAdam.from_torch(opt, flat)
    losses = np.zeros((epochs, _n_batches(n, batch_size)), dtype=np.float32)
    with single_thread_blas():
        for ep in range(epochs):
            perm = rng.permutation(n)
            for j, s in enumerate(range(0, n, batch_size)):
                idx = perm[s:s + batch_size]
                loss, dpred = mse_and_grad(model.forward(x[idx])[:, 0], y[idx])
                model.backward(dpred[:, None])
                adam.step()
                losses[ep, j] = loss
    flat.push()
    adam.store_torch_state(opt)
    return losses


def _train_discriminator(model: NpGAIL | NpAIRL, flat: FlatParams, opt: torch.optim.Optimizer,
                         pol: DiscBatch, draw_expert: Callable[[], DiscBatch], *, epochs: int,
                         batch_size: int, rng: np.random.Generator) -> np.ndarray:
    """The discriminator loop shared by GAIL and AIRL (see :func:`train_discriminator_gail`)."""
    n = len(pol[0])
    adam = NpAdam.from_torch(opt, flat)
    losses = np.zeros((epochs, _n_batches(n, batch_size)), dtype=np.float32)
    for ep in range(epochs):
        ex = draw_expert()  # draws from rng before the permutation, as the torch loop does
        model.prepare(pol, ex)
        perm = rng.permutation(n)
        # Not around draw_expert: it runs torch (log pi), whose threads are torch's business.
        with single_thread_blas():
            for j, s in enumerate(range(0, n, batch_size)):
                idx = perm[s:s + batch_size]
                loss, dlogit = bce_pair_and_grad(model.logit(np.concatenate([idx, idx + n])), len(idx))
                model.backward(dlogit)
                adam.step()
                losses[ep, j] = loss
    flat.push()
    adam.store_torch_state(opt)
    return losses


def train_discriminator_gail(net: nn.Sequential, opt: torch.optim.Optimizer, pol: DiscBatch,
                             draw_expert: Callable[[], DiscBatch], *, epochs: int, batch_size: int,
                             rng: np.random.Generator) -> np.ndarray:
    """Train a GAIL discriminator: the loop of ``AdversarialTrainer.train_discriminator``.

    Per epoch: ``draw_expert()`` (an expert batch as large as the policy one; it may draw from
    ``rng``), then ``rng.permutation(N)``; each minibatch pairs ``b`` permuted policy rows with
    the same-index expert rows, loss ``BCE(expert, 1) + BCE(policy, 0)``, one Adam step.

    Args:
        net: ``GAILDiscriminator.net`` (updated in place).
        opt: Its ``torch.optim.Adam``.
        pol: Policy transitions (:data:`DiscBatch`, ``N`` rows).
        draw_expert: Returns a fresh expert :data:`DiscBatch` of ``N`` rows.
        epochs: Passes over the policy rows.
        batch_size: Policy rows per minibatch.
        rng: Source of the permutations.

    Returns:
        float32 losses ``[epochs, ceil(N / batch_size)]``.
    """
    flat = FlatParams(opt.param_groups[0]["params"])
    return _train_discriminator(NpGAIL(net, flat), flat, opt, pol, draw_expert, epochs=epochs,
                                batch_size=batch_size, rng=rng)


def train_discriminator_airl(reward_net: nn.Sequential, shaping_net: nn.Sequential, gamma: float,
                             opt: torch.optim.Optimizer, pol: DiscBatch,
                             draw_expert: Callable[[], DiscBatch], *, epochs: int, batch_size: int,
                             rng: np.random.Generator) -> np.ndarray:
    """Train an AIRL discriminator; same loop and arguments as :func:`train_discriminator_gail`.

    Args:
        reward_net: ``AIRLDiscriminator.reward_net``.
        shaping_net: ``AIRLDiscriminator.shaping_net``.
        gamma: ``AIRLDiscriminator.gamma``.
        opt: The Adam over both networks.
        pol: Policy transitions.
        draw_expert: Returns a fresh expert batch.
        epochs: Passes over the policy rows.
        batch_size: Policy rows per minibatch.
        rng: Source of the permutations.

    Returns:
        float32 losses ``[epochs, ceil(N / batch_size)]``.
    """
    flat = FlatParams(opt.param_groups[0]["params"])
    return _train_discriminator(NpAIRL(reward_net, shaping_net, gamma, flat), flat, opt, pol,
                                draw_expert, epochs=epochs, batch_size=batch_size, rng=rng)
