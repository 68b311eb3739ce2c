"""Tests of benchmark.seeding: derived seeds are stable, distinct and in range."""

from __future__ import annotations

import hashlib
import itertools

import pytest

from benchmark.seeding import (
    PURPOSE_DEMO,
    PURPOSE_EVAL,
    PURPOSE_TRAIN,
    PURPOSES,
    SEED_MODULUS,
    child_seeds,
    demo_seed,
    derive_seed,
    eval_seed,
    train_seed,
)

BASE = 20210819
TASKS = ["hz1/trajectory-v0", "hz2/trajectory-v0", "gd/reward-recovery-v0", "tiny/trajectory-v0"]


def test_derive_seed_is_pinned() -> None:
    # Pinned once: if this changes, every stored result's seeds change. Never "fix" the
    # expected value; restore the derivation instead.
    assert derive_seed(BASE, PURPOSE_EVAL, "hz1/trajectory-v0", 0) == 1260625376
    assert child_seeds(12345, 3) == [742531168, 1542655356, 208398633]


def test_derive_seed_matches_documented_formula() -> None:
    canonical = f"learnsim|{BASE}|train|hz3/trajectory-v0|2".encode()
    expected = int.from_bytes(hashlib.sha256(canonical).digest()[:8], "big") % (2**31 - 1)
    assert derive_seed(BASE, PURPOSE_TRAIN, "hz3/trajectory-v0", 2) == expected


def test_purpose_constants() -> None:
    assert (PURPOSE_DEMO, PURPOSE_TRAIN, PURPOSE_EVAL) == ("demo", "train", "eval")
    assert set(PURPOSES) == {"demo", "train", "eval"}


def test_seeds_distinct_across_purposes_tasks_and_repetitions() -> None:
    combos = list(itertools.product(PURPOSES, TASKS, range(5)))
    seeds = {derive_seed(BASE, p, t, r) for p, t, r in combos}
    assert len(seeds) == len(combos)


def test_base_seed_changes_every_seed() -> None:
    for p, t in itertools.product(PURPOSES, TASKS):
        assert derive_seed(BASE, p, t, 0) != derive_seed(BASE + 1, p, t, 0)


def test_seed_range() -> None:
    seeds = [derive_seed(b, p, t, r) for b, p, t, r in
             itertools.product([0, 1, BASE, 2**40], PURPOSES, TASKS, range(3))]
    seeds += child_seeds(BASE, 200)
    assert all(isinstance(s, int) and 0 <= s < SEED_MODULUS for s in seeds)
    assert SEED_MODULUS == 2**31 - 1


def test_helpers_agree_with_derive_seed() -> None:
    assert demo_seed(BASE, TASKS[0]) == derive_seed(BASE, PURPOSE_DEMO, TASKS[0], 0)
    assert train_seed(BASE, TASKS[0], 1) == derive_seed(BASE, PURPOSE_TRAIN, TASKS[0], 1)
    assert eval_seed(BASE, TASKS[0], 1) == derive_seed(BASE, PURPOSE_EVAL, TASKS[0], 1)


def test_child_seeds_prefix_stable_and_distinct() -> None:
    parent = train_seed(BASE, TASKS[0], 0)
    ten = child_seeds(parent, 10)
    assert child_seeds(parent, 4) == ten[:4]  # more workers never reshuffle the first ones
    assert len(set(ten)) == 10
    assert parent not in ten
    assert set(child_seeds(parent + 1, 10)).isdisjoint(ten)
    assert child_seeds(parent, 0) == []


@pytest.mark.parametrize(
    ("args", "error", "text"),
    [
        ((BASE, "evl", TASKS[0], 0), ValueError, "unknown seed purpose 'evl'"),
        ((BASE, PURPOSE_EVAL, "", 0), ValueError, "task_id must not be empty"),
        ((BASE, PURPOSE_EVAL, TASKS[0], -1), ValueError, "repetition must be >= 0"),
        ((BASE, PURPOSE_EVAL, TASKS[0], True), TypeError, "repetition must be an int"),
        ((str(BASE), PURPOSE_EVAL, TASKS[0], 0), TypeError, "base_seed must be an int"),
    ],
)
def test_derive_seed_rejects_bad_arguments(
    args: tuple[object, ...], error: type[Exception], text: str
) -> None:
    with pytest.raises(error, match=text):
        derive_seed(*args)  # type: ignore[arg-type]


def test_child_seeds_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="n must be >= 0"):
        child_seeds(1, -1)
    with pytest.raises(TypeError, match="seed must be an int"):
        child_seeds(1.0, 2)  # type: ignore[arg-type]
