"""The paired claim statistics (benchmark.report.paired) on constructed data with known
answers: exact sign-flip p-values, pairing by seed, Holm's correction, seeds needed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmark.report.paired import EXACT_MAX, holm, paired_test, seeds_needed, sign_flip_p


def test_sign_flip_p_is_exact() -> None:
    # All of three differences positive: only the observed pattern reaches its mean.
    assert sign_flip_p(np.array([1.0, 2.0, 3.0])) == (1 / 8, 1.0)
    assert sign_flip_p(np.ones(5))[0] == 1 / 32
    # d = (3, -1): pattern means 1, 2, -2, -1 -> P(>= 1) = 2/4, P(<= 1) = 3/4.
    assert sign_flip_p(np.array([3.0, -1.0])) == (0.5, 0.75)
    # Beyond EXACT_MAX pairs a seeded Monte Carlo estimate, close to the exact 2^-n.
    p, _ = sign_flip_p(np.ones(EXACT_MAX + 4), np.random.default_rng(0))
    assert p < 1e-3


def test_pairs_are_matched_by_seed() -> None:
    a = {1: 1.0, 2: 2.0, 3: 3.0}
    b = {2: 5.0, 3: 6.0, 4: 100.0}  # seed 4 has no partner, seed 1 neither
    t = paired_test(a, b, "min", key="k")
    assert t is not None and t.n == 2 and t.mean_diff == 3.0 and t.sd_diff == 0.0
    assert (t.p_better, t.p_worse, t.prob_improvement) == (0.25, 1.0, 1.0)
    assert t.ci_low == t.ci_high == 3.0
    # Higher is better: the sign flips.
    t = paired_test(a, b, "max", key="k")
    assert t is not None and t.mean_diff == -3.0 and (t.p_better, t.p_worse) == (1.0, 0.25)
    assert paired_test({1: 1.0}, {2: 1.0}, "min") is None
    assert paired_test({1: float("nan")}, {1: 1.0}, "min") is None


def test_paired_beats_unpaired_when_seeds_share_their_luck() -> None:
    """Each seed shifts both methods alike; A is better by 1 on every seed. Unpaired, the
    seeds' spread (+-10) hides it; paired, the difference is exactly 1 on every seed."""
    luck = [-10.0, 0.0, 10.0, 5.0, -5.0]
    a = {s: 20.0 + x for s, x in enumerate(luck)}
    b = {s: 21.0 + x for s, x in enumerate(luck)}
    t = paired_test(a, b, "min", key="luck")
    assert t is not None and t.mean_diff == pytest.approx(1.0) and t.p_better == 1 / 32
    assert t.ci_low == pytest.approx(1.0) and t.ci_high == pytest.approx(1.0)


def test_holm() -> None:
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.5]) == [1.0, 1.0]
    assert holm([]) == []


def test_seeds_needed() -> None:
    t = paired_test({i: 0.0 for i in range(3)}, {i: 1.0 for i in range(3)}, "min")
    assert t is not None and t.sd_diff == 0.0
    assert seeds_needed(t, 1) == math.ceil(math.log2(20)) == 5  # 2^-5 < 0.05
    assert seeds_needed(t, 10) == 8  # 2^-8 < 0.005
    noisy = paired_test({0: 0.0, 1: 0.0, 2: 0.0}, {0: 0.5, 1: 1.0, 2: 1.5}, "min")
    assert noisy is not None and seeds_needed(noisy, 1) >= 5
    other_way = paired_test({0: 2.0, 1: 3.0}, {0: 1.0, 1: 1.0}, "min")
    assert other_way is not None and seeds_needed(other_way, 1) == 0


def test_nine_seeds_decide_a_paper_tables_family_and_eight_do_not() -> None:
    """The paper profile's 9 seeds (tasks.yaml): a table's ~20 claims can all hold after
    Holm when every seed agrees; with 8 none can."""
    assert seeds_needed(paired_test({i: 0.0 for i in range(3)}, {i: 1.0 for i in range(3)},
                                    "min"), 20) == 9
    for n, holds in ((9, True), (8, False)):
        tests = [paired_test({i: 0.0 for i in range(n)}, {i: 1.0 + i + k for i in range(n)},
                             "min") for k in range(20)]
        assert all(t is not None and t.p_better == 2.0 ** -n for t in tests)
        corrected = holm([t.p_better for t in tests if t is not None])
        assert all(c < 0.05 for c in corrected) is holds
        assert any(c < 0.05 for c in corrected) is holds
