"""Tests of the simulator-free calibration core (CFM-RS / CFM-TS), on synthetic objectives."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from benchmark.learners.calibration import (
    KRAUSS_SPACE,
    CalibrationResult,
    ParamSpace,
    ParamSpec,
    ParamValidationError,
    Trial,
    random_search,
    tabu_search,
)

# A grid point of KRAUSS_SPACE away from the (snapped) defaults in every coordinate.
TARGET = {"accel": 1.5, "decel": 3.0, "sigma": 0.2, "tau": 1.5, "minGap": 1.5, "speedFactor": 1.1}


def bowl(batch: list[dict[str, float]]) -> list[float]:
    """Convex bowl, range-normalised squared distance to TARGET; minimum 0 at TARGET."""
    return [
        sum(((p[n] - t) / (KRAUSS_SPACE[n].high - KRAUSS_SPACE[n].low)) ** 2
            for n, t in TARGET.items())
        for p in batch
    ]


class Recorder:
    """Wraps an objective and records every batch it receives."""

    def __init__(self, fn, max_batch: int | None = None) -> None:
        self.fn = fn
        self.max_batch = max_batch
        self.batches: list[list[dict[str, float]]] = []

    def __call__(self, batch: list[dict[str, float]]) -> list[float]:
        assert isinstance(batch, list) and batch, "objective must get a non-empty list"
        if self.max_batch is not None:
            assert len(batch) <= self.max_batch, f"batch of {len(batch)} > {self.max_batch}"
        self.batches.append([dict(p) for p in batch])
        return self.fn(batch)

    @property
    def points(self) -> list[dict[str, float]]:
        return [p for b in self.batches for p in b]


def line_space(n: int = 11) -> ParamSpace:
    """One parameter x on the integer grid 0..n-1."""
    return ParamSpace([ParamSpec("x", 0.0, float(n - 1), 1.0, float(n // 2), "", "test")])


def grid_space(n: int = 5) -> ParamSpace:
    """Two parameters x, y on the integer grid 0..n-1."""
    return ParamSpace([
        ParamSpec("x", 0.0, float(n - 1), 1.0, 2.0),
        ParamSpec("y", 0.0, float(n - 1), 1.0, 2.0),
    ])


# ====================================================================== ParamSpec / space
def test_krauss_space_bounds_steps_and_docs() -> None:
    expected = {
        "accel": (0.5, 4.0, 0.25), "decel": (1.0, 6.0, 0.25), "sigma": (0.0, 1.0, 0.05),
        "tau": (0.5, 2.5, 0.1), "minGap": (0.5, 4.0, 0.25), "speedFactor": (0.7, 1.3, 0.05),
    }
    assert KRAUSS_SPACE.names == list(expected)
    for name, (lo, hi, step) in expected.items():
        spec = KRAUSS_SPACE[name]
        assert (spec.low, spec.high, spec.step) == (lo, hi, step)
        assert len(spec.doc) > 40, f"{name} needs a doc explaining its bounds"
        # Both bounds are grid points.
        assert spec.value_at(0) == lo and spec.value_at(spec.n_points - 1) == hi
    assert KRAUSS_SPACE.validate(KRAUSS_SPACE.defaults()) == KRAUSS_SPACE.defaults()
    assert KRAUSS_SPACE.grid_size == 15 * 21 * 21 * 21 * 15 * 13


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"low": 1.0, "high": 1.0}, "low < high"),
        ({"step": 0.0}, "step must be > 0"),
        ({"step": 0.3}, "not an integer"),
        ({"default": 5.0}, "outside"),
        ({"high": math.inf}, "not finite"),
    ],
)
def test_paramspec_rejects_bad_definitions(kwargs: dict, match: str) -> None:
    base = {"name": "p", "low": 0.0, "high": 1.0, "step": 0.25, "default": 0.5}
    with pytest.raises(ValueError, match=match):
        ParamSpec(**{**base, **kwargs})


def test_space_rejects_duplicates_and_empty() -> None:
    spec = ParamSpec("p", 0.0, 1.0, 0.5, 0.5)
    with pytest.raises(ValueError, match="duplicate"):
        ParamSpace([spec, spec])
    with pytest.raises(ValueError, match="at least one"):
        ParamSpace([])


def test_sample_is_uniform_within_bounds() -> None:
    rng = np.random.default_rng(0)
    pts = [KRAUSS_SPACE.sample(rng) for _ in range(2000)]
    for spec in KRAUSS_SPACE:
        xs = np.array([p[spec.name] for p in pts])
        assert xs.min() >= spec.low and xs.max() <= spec.high
        # Mean of U(low, high) within ~5 standard errors.
        sem = (spec.high - spec.low) / math.sqrt(12 * len(xs))
        assert abs(xs.mean() - (spec.low + spec.high) / 2) < 5 * sem
    for _ in range(50):
        g = KRAUSS_SPACE.sample_grid(rng)
        assert KRAUSS_SPACE.snap(g) == g


def test_snap_to_grid() -> None:
    p = {"accel": 2.6, "decel": 4.6, "sigma": 0.52, "tau": 1.04, "minGap": 3.9,
         "speedFactor": 1.299}
    s = KRAUSS_SPACE.snap(p)
    assert s == {"accel": 2.5, "decel": 4.5, "sigma": 0.5, "tau": 1.0, "minGap": 4.0,
                 "speedFactor": 1.3}
    # Grid values are float-noise free: 0.7 + 12 * 0.05 is exactly 1.3, 0.1 * 3 exactly 0.3.
    assert KRAUSS_SPACE.snap({**p, "sigma": 0.1 + 0.2})["sigma"] == 0.3
    assert KRAUSS_SPACE.snap(s) == s


def test_neighbours_interior_and_clipped_at_bounds() -> None:
    centre = KRAUSS_SPACE.snap(KRAUSS_SPACE.defaults())
    nb = KRAUSS_SPACE.neighbours(centre)
    assert len(nb) == 2 * len(KRAUSS_SPACE)
    for q in nb:
        diff = [n for n in KRAUSS_SPACE.names if q[n] != centre[n]]
        assert len(diff) == 1
        n = diff[0]
        assert math.isclose(abs(q[n] - centre[n]), KRAUSS_SPACE[n].step)
    corner = {s.name: s.low for s in KRAUSS_SPACE}
    nb = KRAUSS_SPACE.neighbours(corner)
    assert len(nb) == len(KRAUSS_SPACE)  # the -1 moves fall outside and are dropped
    for q in nb:
        KRAUSS_SPACE.validate(q)
        assert q != corner


def test_to_dict_round_trip_and_vectors() -> None:
    d = KRAUSS_SPACE.to_dict()
    json.dumps(d)  # JSON-serialisable
    again = ParamSpace.from_dict(d)
    assert again.specs == KRAUSS_SPACE.specs
    vec = KRAUSS_SPACE.to_vector(TARGET)
    assert vec.tolist() == [TARGET[n] for n in KRAUSS_SPACE.names]
    assert KRAUSS_SPACE.from_vector(vec) == TARGET


def test_validate_unknown_name_is_named_with_suggestion() -> None:
    with pytest.raises(ParamValidationError) as exc:
        KRAUSS_SPACE.validate({**TARGET, "acel": 1.0})
    msg = str(exc.value)
    assert "unknown parameter 'acel'" in msg and "did you mean 'accel'" in msg


def test_validate_out_of_bounds_names_value_and_bounds() -> None:
    with pytest.raises(ParamValidationError) as exc:
        KRAUSS_SPACE.validate({**TARGET, "accel": 5.0, "tau": 0.1})
    msg = str(exc.value)
    assert re.search(r"accel=5 is out of bounds \[0\.5, 4\] m/s\^2", msg), msg
    assert re.search(r"tau=0\.1 is out of bounds \[0\.5, 2\.5\] s", msg), msg
    assert len(exc.value.problems) == 2  # every problem reported, not only the first


def test_validate_missing_non_numeric_and_non_finite() -> None:
    bad = dict(TARGET)
    del bad["sigma"]
    bad["decel"] = "fast"
    bad["minGap"] = math.nan
    bad["speedFactor"] = True
    with pytest.raises(ParamValidationError) as exc:
        KRAUSS_SPACE.validate(bad)
    msg = str(exc.value)
    assert "missing parameter 'sigma' (bounds [0, 1])" in msg
    assert "decel='fast' is not a number" in msg
    assert "minGap=nan is not finite" in msg
    assert "speedFactor=True is not a number" in msg
    assert isinstance(exc.value, ValueError)
    # Partial dicts are fine when asked for; float noise at a bound is tolerated and clamped.
    assert KRAUSS_SPACE.validate({"accel": 4.0 + 1e-12}, partial=True) == {"accel": 4.0}


# ====================================================================== tabu search
def test_tabu_finds_bowl_minimum_exactly() -> None:
    res = tabu_search(KRAUSS_SPACE, bowl, budget=400, rng=0, batch_size=12)
    assert res.best_params == TARGET
    assert res.best_value == 0.0
    assert res.n_evaluations <= 400


def test_random_search_gets_close_on_bowl() -> None:
    """Stated tolerance: with 400 trials RS reaches a range-normalised squared distance
    <= 0.2 (RMS error per parameter <= sqrt(0.2/6) ~ 18 % of its range); over 200 seeds the
    observed worst case was 0.14, the median 0.07. Tabu (exact, 0.0) must do better."""
    for seed in range(5):
        res = random_search(KRAUSS_SPACE, bowl, budget=400, rng=seed, batch_size=8)
        assert res.best_value <= 0.2
        assert res.n_evaluations == 400
        assert res.best_value == min(bowl([t.params for t in res.history]))
    tabu = tabu_search(KRAUSS_SPACE, bowl, budget=400, rng=0, batch_size=8)
    assert tabu.best_value < res.best_value


# Rugged 1-D profile along accel (grid index 0..14), the other parameters form a steep bowl
# around TARGET. Local minimum at index 12 (value 0.3) behind a low ridge (0.6 at index 10);
# global minimum 0 at index 2 (accel = 1.0).
_PROFILE = [0.4, 0.2, 0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.5, 0.3, 0.7, 0.9]


def rugged(batch: list[dict[str, float]]) -> list[float]:
    out = []
    for p in batch:
        k = KRAUSS_SPACE["accel"].index_of(p["accel"])
        rest = sum(((p[n] - TARGET[n]) / KRAUSS_SPACE[n].step) ** 2 for n in TARGET if n != "accel")
        out.append(_PROFILE[k] + rest)
    return out


def test_tabu_escapes_local_minimum_where_greedy_walk_is_stuck() -> None:
    start = {**TARGET, "accel": KRAUSS_SPACE["accel"].value_at(12)}
    greedy = tabu_search(KRAUSS_SPACE, rugged, budget=200, rng=0, tenure=0, start=start)
    assert greedy.best_value == pytest.approx(0.3)  # oscillates around the local minimum
    tabu = tabu_search(KRAUSS_SPACE, rugged, budget=200, rng=0, tenure=7, start=start)
    assert tabu.best_value == 0.0
    assert tabu.best_params == {**TARGET, "accel": 1.0}
    assert tabu.extra["uphill_moves"] >= 1


def test_tabu_moves_to_worse_neighbour_and_tabu_blocks_return() -> None:
    """f = |x - 5| on 0..10 from x=5: the walk must leave the minimum and not come back."""
    space = line_space()
    obj = Recorder(lambda b: [abs(p["x"] - 5.0) for p in b])
    res = tabu_search(space, obj, budget=8, rng=0, tenure=7)
    xs = [t.params["x"] for t in res.history]
    # 5, then its neighbours 4 and 6, then downhill is impossible: walks on to 3, 2, 1, 0.
    assert xs[:7] == [5.0, 4.0, 6.0, 3.0, 2.0, 1.0, 0.0]
    # At 0 the only neighbour (1) is tabu and no better than the best: random restart.
    assert res.extra["restarts"] >= 1
    assert res.n_evaluations == 8
    # With tenure 0 the walk evaluates 3 from 4, goes back to 5, then oscillates 5 <-> 4
    # through cached points and never evaluates anything new.
    greedy = tabu_search(space, lambda b: [abs(p["x"] - 5.0) for p in b], budget=8, rng=0, tenure=0,
                         max_idle_iterations=20)
    assert [t.params["x"] for t in greedy.history] == [5.0, 4.0, 6.0, 3.0]
    assert greedy.extra["stop_reason"] == "idle"
    assert greedy.cache_hits > 0


def test_tabu_aspiration_accepts_tabu_move_that_improves_best() -> None:
    space = grid_space()
    table = {(2, 2): 10.0, (1, 2): 5.0, (1, 3): 4.0, (1, 4): 3.0, (2, 4): 0.0}
    obj = lambda b: [table.get((int(p["x"]), int(p["y"])), 9.0) for p in b]  # noqa: E731
    # Path (2,2) -x-> (1,2) -y+-> (1,3) -y+-> (1,4); there "+x" is tabu (reverse of the first
    # move, tenure 7) but leads to the unvisited (2,4) with a new best, so it is taken.
    res = tabu_search(space, obj, budget=11, rng=0, tenure=7)
    assert res.best_params == {"x": 2.0, "y": 4.0}
    assert res.extra["aspirations"] == 1


def test_tabu_random_neighbour_subset_and_start() -> None:
    obj = Recorder(bowl, max_batch=4)
    start = {"accel": 4.0}  # partial: the rest from defaults
    res = tabu_search(KRAUSS_SPACE, obj, budget=60, rng=1, batch_size=4, start=start,
                      n_neighbours_per_iter=4)
    first = res.history[0].params
    assert first == KRAUSS_SPACE.snap({**KRAUSS_SPACE.defaults(), "accel": 4.0})
    assert res.n_evaluations == 60
    with pytest.raises(ParamValidationError, match=r"accel=9 is out of bounds"):
        tabu_search(KRAUSS_SPACE, bowl, budget=5, rng=0, start={"accel": 9.0})
    with pytest.raises(ParamValidationError, match="unknown parameter 'tauu'"):
        tabu_search(KRAUSS_SPACE, bowl, budget=5, rng=0, start={"tauu": 1.0})


# ====================================================================== shared accounting
@pytest.mark.parametrize("method", ["rs", "ts"])
@pytest.mark.parametrize("budget, batch_size", [(1, 1), (7, 3), (50, 8), (101, 12), (30, 64)])
def test_budget_never_exceeded_and_batches_bounded(
    method: str, budget: int, batch_size: int
) -> None:
    obj = Recorder(bowl, max_batch=batch_size)
    if method == "rs":
        res = random_search(KRAUSS_SPACE, obj, budget, np.random.default_rng(3), batch_size)
    else:
        res = tabu_search(KRAUSS_SPACE, obj, budget, np.random.default_rng(3), batch_size)
    assert res.n_evaluations == len(res.history) == len(obj.points) == budget
    assert [t.index for t in res.history] == list(range(1, budget + 1))
    # The objective saw exactly the recorded trials, in order.
    assert [t.params for t in res.history] == obj.points


def test_random_search_batches_are_full_until_the_last() -> None:
    obj = Recorder(bowl, max_batch=4)
    random_search(KRAUSS_SPACE, obj, budget=10, rng=0, batch_size=4)
    assert [len(b) for b in obj.batches] == [4, 4, 2]


def test_tabu_full_neighbourhood_is_split_into_batches() -> None:
    obj = Recorder(bowl, max_batch=5)
    tabu_search(KRAUSS_SPACE, obj, budget=13, rng=0, batch_size=5)
    # Start point, then the 12 neighbours of the interior start in batches of 5, 5, 2.
    assert [len(b) for b in obj.batches] == [1, 5, 5, 2]


def test_cache_hits_do_not_spend_budget_tabu() -> None:
    space = line_space()
    obj = Recorder(lambda b: [(p["x"] - 2.0) ** 2 for p in b])
    res = tabu_search(space, obj, budget=100, rng=0)
    keys = [p["x"] for p in obj.points]
    assert len(keys) == len(set(keys)) == res.n_evaluations == 11  # each grid point once
    assert res.cache_hits > 0
    assert res.extra["stop_reason"] == "grid_exhausted"
    assert res.best_params == {"x": 2.0} and res.best_value == 0.0


def test_cache_hits_do_not_spend_budget_random_search_on_grid() -> None:
    space = line_space()
    obj = Recorder(lambda b: [p["x"] for p in b], max_batch=4)
    res = random_search(space, obj, budget=11, rng=0, batch_size=4, on_grid=True)
    xs = [p["x"] for p in obj.points]
    assert len(xs) == len(set(xs)) == 11  # all 11 grid points, none evaluated twice
    assert res.n_evaluations == 11
    assert res.cache_hits > 0  # repeated draws (within and across batches) were free
    assert res.best_value == 0.0


def test_duplicate_within_one_batch_is_a_cache_hit() -> None:
    from benchmark.learners.calibration import _Evaluator

    obj = Recorder(lambda b: [p["x"] for p in b])
    ev = _Evaluator(line_space(), obj, budget=5, batch_size=4)
    vals = ev.evaluate([{"x": 1.0}, {"x": 1.0}, {"x": 2.0}])
    assert vals == [1.0, 1.0, 2.0]
    assert ev.n_evaluations == 2 and ev.cache_hits == 1
    assert len(obj.points) == 2
    # Beyond the budget nothing is evaluated and the caller is told so (None).
    vals = ev.evaluate([{"x": 3.0}, {"x": 4.0}, {"x": 5.0}, {"x": 6.0}, {"x": 1.0}])
    assert vals == [3.0, 4.0, 5.0, None, 1.0]
    assert ev.n_evaluations == 5 and ev.remaining == 0


# ====================================================================== determinism & results
@pytest.mark.parametrize("method", [random_search, tabu_search])
def test_same_seed_identical_history(method) -> None:
    a = method(KRAUSS_SPACE, rugged, 80, np.random.default_rng(42), 6)
    b = method(KRAUSS_SPACE, rugged, 80, np.random.default_rng(42), 6)
    assert a.history == b.history
    assert a.to_json() == b.to_json()


def test_different_seed_different_random_search() -> None:
    a = random_search(KRAUSS_SPACE, bowl, 10, 1, 5)
    b = random_search(KRAUSS_SPACE, bowl, 10, 2, 5)
    assert a.history != b.history


def test_curve_and_json_round_trip() -> None:
    res = tabu_search(KRAUSS_SPACE, bowl, 50, 0, 6)
    trials, best = res.curve()
    assert trials.tolist() == list(range(1, 51))
    assert np.all(np.diff(best) <= 0)
    assert best[-1] == res.best_value == min(t.value for t in res.history)
    again = CalibrationResult.from_json(res.to_json(indent=2))
    assert again == res
    assert isinstance(again.history[0], Trial)


def test_numpy_integer_arguments_serialise() -> None:
    res = tabu_search(KRAUSS_SPACE, bowl, np.int64(5), 0, np.int64(2), tenure=np.int64(3),
                      n_neighbours_per_iter=np.int64(2))
    assert json.loads(res.to_json())["budget"] == 5


def test_failed_trials_inf_are_allowed_and_serialised() -> None:
    res = random_search(KRAUSS_SPACE, lambda b: [math.inf] * len(b), 4, 0, 2)
    assert res.best_value == math.inf and res.best_params == {}
    text = res.to_json()
    assert "Infinity" not in text  # strict JSON
    assert CalibrationResult.from_json(text) == res


def test_objective_reply_errors_are_clear() -> None:
    with pytest.raises(ValueError, match="returned 1 losses for a batch of 2"):
        random_search(KRAUSS_SPACE, lambda b: [0.0], 4, 0, 2)
    with pytest.raises(ValueError, match="NaN.*math.inf"):
        random_search(KRAUSS_SPACE, lambda b: [math.nan] * len(b), 4, 0, 2)
    with pytest.raises(ValueError, match="budget must be a positive int"):
        random_search(KRAUSS_SPACE, bowl, 0, 0)
    with pytest.raises(ValueError, match="batch_size must be a positive int"):
        tabu_search(KRAUSS_SPACE, bowl, 5, 0, batch_size=0)
    with pytest.raises(ValueError, match="tenure"):
        tabu_search(KRAUSS_SPACE, bowl, 5, 0, tenure=-1)
    with pytest.raises(ValueError, match="n_neighbours_per_iter"):
        tabu_search(KRAUSS_SPACE, bowl, 5, 0, n_neighbours_per_iter=0)
