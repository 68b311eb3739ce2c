"""Paired tests of "method A is better than method B" over shared evaluation seeds.

Every method of a task is evaluated under the same evaluation seeds (``benchmark.seeding``:
the seed depends on the repetition, never on the method), so two methods' results pair up
seed by seed, and a comparison should use the pairs: the seed's own luck (a scenario that is
hard for everyone) cancels in the difference. For one claim this gives

* the **paired difference** ``d_i`` per shared seed, signed so that ``d_i > 0`` means A did
  better on seed ``i`` (``B - A`` for a lower-is-better metric, ``A - B`` for a
  higher-is-better one), its mean, and a 95 % percentile-bootstrap interval of that mean;
* an **exact one-sided sign-flip permutation p-value** of "A is better": under the null the
  sign of each ``d_i`` is a fair coin, so ``p = #{sign patterns with mean >= observed} /
  2^n`` over all ``2^n`` patterns (Monte Carlo with a fixed seed beyond
  :data:`EXACT_MAX` pairs). Its smallest possible value is ``2^-n``: **with 3 seeds no claim
  can reach p < 0.05 (1/8 = 0.125)**, with 5 one claim can (1/32), and a family of ``m``
  claims under Holm needs ``2^-n < 0.05 / m``;
* the **probability of improvement** (rliable, Agarwal et al. 2021, paired form): the share
  of seeds on which A did better (ties count half);
* **Holm's step-down correction** within a family of claims (one paper table);
* the **seeds needed** for an inconclusive claim: the larger of what the exact test can
  resolve for the family (``ceil(log2(m / alpha))``) and what a one-sided paired t-test of
  the observed effect needs at 80 % power (normal approximation).

Everything is deterministic: the bootstrap draws from a generator seeded by the claim's key.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: Significance level of a claim after correction.
ALPHA = 0.05
#: Largest number of pairs for which every sign pattern is enumerated.
EXACT_MAX = 16
#: Sign patterns drawn beyond :data:`EXACT_MAX` pairs, and bootstrap resamples.
N_DRAWS = 20_000
#: Power the "seeds needed" note is computed for.
POWER = 0.8


@dataclass(frozen=True)
class PairedTest:
    """The paired comparison of A against B on the seeds both have.

    Attributes:
        n: Shared seeds (pairs).
        mean_diff: Mean paired difference (> 0: A better), in the metric's units.
        ci_low: Lower end of the 95 % bootstrap interval of ``mean_diff``.
        ci_high: Upper end.
        p_better: One-sided exact p-value of "A is better" (before correction).
        p_worse: One-sided exact p-value of "A is worse".
        prob_improvement: Share of pairs in which A did better (ties half).
        sd_diff: Sample standard deviation of the differences (0 for one pair).
    """

    n: int
    mean_diff: float
    ci_low: float
    ci_high: float
    p_better: float
    p_worse: float
    prob_improvement: float
    sd_diff: float


def _rng(key: str) -> np.random.Generator:
    digest = hashlib.sha256(key.encode("utf-8")).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def sign_flip_p(diffs: np.ndarray, rng: np.random.Generator | None = None) -> tuple[float, float]:
    """Exact (or, beyond :data:`EXACT_MAX` pairs, Monte Carlo) one-sided sign-flip p-values
    ``(P(mean >= observed), P(mean <= observed))`` under the null of symmetric differences."""
    d = np.asarray(diffs, dtype=float)
    n = len(d)
    if n == 0:
        return 1.0, 1.0
    obs = d.mean()
    if n <= EXACT_MAX:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
    else:
        rng = rng or np.random.default_rng(0)
        signs = rng.choice((1.0, -1.0), size=(N_DRAWS, n))
        signs[0] = 1.0  # the observed pattern is one of the draws
    means = (signs * d).mean(axis=1)
    tol = 1e-12 * max(1.0, float(np.abs(d).max()))
    return float(np.mean(means >= obs - tol)), float(np.mean(means <= obs + tol))


def paired_test(a: Mapping[int, float], b: Mapping[int, float], direction: str,
                key: str = "") -> PairedTest | None:
    """Compare A with B on their shared seeds (None if they share none).

    Args:
        a: Seed -> value of method A.
        b: Seed -> value of method B.
        direction: ``"min"`` (lower is better) or ``"max"``.
        key: Seeds the bootstrap's generator (the claim's name), for determinism.
    """
    seeds = sorted(set(a) & set(b))
    vals = [(float(a[s]), float(b[s])) for s in seeds]
    vals = [(x, y) for x, y in vals if math.isfinite(x) and math.isfinite(y)]
    if not vals:
        return None
    xa, xb = np.array([v[0] for v in vals]), np.array([v[1] for v in vals])
    d = xb - xa if direction == "min" else xa - xb
    rng = _rng(key)
    p_better, p_worse = sign_flip_p(d, rng)
    if len(d) > 1:
        boot = rng.choice(d, size=(N_DRAWS, len(d)), replace=True).mean(axis=1)
        lo, hi = (float(x) for x in np.quantile(boot, [0.025, 0.975]))
    else:
        lo = hi = float(d[0])
    poi = float(np.mean((d > 0) + 0.5 * (d == 0)))
    sd = float(d.std(ddof=1)) if len(d) > 1 else 0.0
    return PairedTest(len(d), float(d.mean()), lo, hi, p_better, p_worse, poi, sd)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (same order as the input; monotone, capped at 1)."""
    m = len(p_values)
    order = sorted(range(m), key=lambda i: p_values[i])
    adjusted = [1.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


def seeds_needed(test: PairedTest, family: int, alpha: float = ALPHA,
                 power: float = POWER) -> int:
    """Seeds a claim of this effect would need to reach ``alpha`` after a Holm correction in a
    family of ``family`` claims (its worst case, ``alpha / family``): at least what the exact
    test can resolve, ``2^-n < alpha / family``, and what a one-sided paired t-test of the
    observed mean difference needs at ``power`` (normal approximation). 0 if the observed
    effect is not in the claimed direction (no number of seeds would make it hold)."""
    from statistics import NormalDist

    level = alpha / max(family, 1)
    exact = math.ceil(math.log2(1.0 / level) + 1e-9)
    if test.mean_diff <= 0:
        return 0
    if test.sd_diff <= 0:
        return exact
    z = NormalDist().inv_cdf(1.0 - level) + NormalDist().inv_cdf(power)
    return max(exact, math.ceil((z * test.sd_diff / test.mean_diff) ** 2))
