"""Simulator-free core of the CFM-RS and CFM-TS calibration baselines.

The paper (App. B) compares PS-AIRL with SUMO's Krauss car-following model calibrated in
two ways: random search (CFM-RS) and tabu search in the style of Osorio & Punzo (2019)
(CFM-TS). This module holds everything those two plugins need except SUMO itself:

* :class:`ParamSpec` / :class:`ParamSpace` describe the calibrated parameters, their
  physically sensible bounds and the grid tabu search moves on; :data:`KRAUSS_SPACE` is
  the Krauss space used by both baselines.
* :func:`random_search` and :func:`tabu_search` minimise an *objective*, a callable that
  takes a **batch** of parameter dicts and returns one loss per dict (lower is better,
  e.g. position RMSE against the demonstrations). Taking batches lets the plugin run the
  SUMO trials of one batch in parallel worker processes.
* :class:`CalibrationResult` records the best parameter set, the full trial history and
  the calibration curve (best-so-far versus trials).

Budget accounting is identical for both methods so their curves are comparable:

* ``budget`` is the number of objective evaluations (trials, i.e. SUMO runs) allowed.
  It is never exceeded.
* Every evaluated parameter set is cached. Asking again for an identical point (same
  values after rounding to :data:`KEY_DECIMALS` decimals, which for tabu search means
  the same grid point) returns the cached loss, is counted in ``cache_hits`` and does
  **not** spend budget. Tabu search revisits grid points often, so this matters for it;
  random-search points are continuous and practically never hit the cache.

The objective is assumed deterministic for a given parameter set (SUMO run with a fixed
``--seed``); that is what makes the cache sound and what makes a run reproducible: with
the same ``rng`` seed both searches produce an identical history, however many worker
processes the objective uses internally, as long as it returns losses in batch order.
"""

from __future__ import annotations

import difflib
import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "KEY_DECIMALS",
    "KRAUSS_SPACE",
    "CalibrationResult",
    "Objective",
    "ParamSpace",
    "ParamSpec",
    "ParamValidationError",
    "Trial",
    "random_search",
    "tabu_search",
]

Objective = Callable[[list[dict[str, float]]], Sequence[float]]
"""Batch objective: ``objective(batch) -> losses``, one finite-or-``inf`` loss per dict,
in batch order; lower is better. Return ``math.inf`` for a failed trial (e.g. a SUMO run
that crashed); NaN is rejected because it would silently break best-so-far tracking."""

KEY_DECIMALS = 9
"""Decimals kept when building cache keys and grid values; removes float noise such as
``0.1 + 0.2`` so that the same grid point reached by different paths is one cache entry."""

_BOUND_RTOL = 1e-9
"""Relative tolerance on bounds (times ``high - low``) so that float noise on a value at
a bound (e.g. ``0.7 + 12 * 0.05``) is not reported as out of bounds."""


class ParamValidationError(ValueError):
    """Raised when a parameter dict does not fit a :class:`ParamSpace`.

    The message lists every problem found (unknown names, missing names, non-numeric or
    out-of-bounds values), naming the parameter and, for bounds, the allowed interval.

    Attributes:
        problems: One human-readable line per problem.
    """

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("invalid calibration parameters: " + "; ".join(self.problems))


@dataclass(frozen=True)
class ParamSpec:
    """One calibrated parameter.

    Attributes:
        name: Parameter name, exactly as the simulator spells it (SUMO vType attribute).
        low: Lower bound (inclusive).
        high: Upper bound (inclusive).
        step: Grid step for tabu search; ``(high - low) / step`` must be an integer so
            both bounds are grid points.
        default: Value used when nothing else is given (SUMO's default where one exists);
            need not lie on the grid, tabu search starts from its snapped value.
        unit: Unit string, empty when dimensionless.
        doc: Why these bounds are physically sensible.
    """

    name: str
    low: float
    high: float
    step: float
    default: float
    unit: str = ""
    doc: str = ""

    def __post_init__(self) -> None:
        vals = {"low": self.low, "high": self.high, "step": self.step, "default": self.default}
        for key, val in vals.items():
            if not math.isfinite(float(val)):
                raise ValueError(f"ParamSpec {self.name!r}: {key}={val} is not finite")
        if not self.low < self.high:
            raise ValueError(
                f"ParamSpec {self.name!r}: need low < high, got [{self.low}, {self.high}]"
            )
        if not self.step > 0:
            raise ValueError(f"ParamSpec {self.name!r}: step must be > 0, got {self.step}")
        n = (self.high - self.low) / self.step
        if abs(n - round(n)) > 1e-6:
            raise ValueError(
                f"ParamSpec {self.name!r}: (high - low) / step = {n:.6g} is not an integer, "
                f"so the upper bound {self.high} would not be a grid point"
            )
        if not self.low <= self.default <= self.high:
            raise ValueError(
                f"ParamSpec {self.name!r}: default {self.default} outside [{self.low}, {self.high}]"
            )

    @property
    def n_points(self) -> int:
        """Number of grid points, both bounds included."""
        return int(round((self.high - self.low) / self.step)) + 1

    def value_at(self, index: int) -> float:
        """Return the grid value with the given index (0 is ``low``)."""
        if not 0 <= index < self.n_points:
            raise IndexError(f"{self.name}: grid index {index} outside [0, {self.n_points - 1}]")
        # Computed from low (not by accumulating steps) and rounded so that every path to
        # a grid point yields the bit-identical float.
        return round(min(self.low + index * self.step, self.high), KEY_DECIMALS)

    def index_of(self, value: float) -> int:
        """Return the index of the grid point nearest to ``value`` (clipped to the grid)."""
        k = int(round((float(value) - self.low) / self.step))
        return min(max(k, 0), self.n_points - 1)

    def bounds_str(self) -> str:
        """Return the bounds as ``[low, high] unit`` for error messages."""
        return f"[{self.low:g}, {self.high:g}]" + (f" {self.unit}" if self.unit else "")

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-serialisable description of this parameter."""
        return {
            "name": self.name, "low": self.low, "high": self.high, "step": self.step,
            "default": self.default, "unit": self.unit, "doc": self.doc,
        }


class ParamSpace:
    """An ordered set of :class:`ParamSpec` with sampling, grid and validation helpers.

    Parameter dicts exchanged with the objective always hold every parameter, in the
    space's order, as plain floats.

    Args:
        specs: The parameters; names must be unique.

    Raises:
        ValueError: If ``specs`` is empty or names repeat.
    """

    def __init__(self, specs: Sequence[ParamSpec]) -> None:
        self._specs: tuple[ParamSpec, ...] = tuple(specs)
        if not self._specs:
            raise ValueError("ParamSpace needs at least one ParamSpec")
        names = [s.name for s in self._specs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"ParamSpace: duplicate parameter names {dup}")
        self._by_name: dict[str, ParamSpec] = {s.name: s for s in self._specs}

    # ------------------------------------------------------------------ container protocol
    @property
    def names(self) -> list[str]:
        """Parameter names in order."""
        return [s.name for s in self._specs]

    @property
    def specs(self) -> tuple[ParamSpec, ...]:
        """The parameter specs in order."""
        return self._specs

    def __len__(self) -> int:
        return len(self._specs)

    def __iter__(self) -> Iterator[ParamSpec]:
        return iter(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> ParamSpec:
        return self._by_name[name]

    def __repr__(self) -> str:
        return f"ParamSpace({', '.join(self.names)})"

    @property
    def grid_size(self) -> int:
        """Total number of grid points (product of the per-parameter point counts)."""
        return math.prod(s.n_points for s in self._specs)

    def defaults(self) -> dict[str, float]:
        """Return the default parameter set (not snapped to the grid)."""
        return {s.name: float(s.default) for s in self._specs}

    # ------------------------------------------------------------------ validation
    def validate(self, values: Mapping[str, Any], *, partial: bool = False) -> dict[str, float]:
        """Check a parameter dict against the space and return a clean copy.

        Args:
            values: Mapping from parameter name to value.
            partial: If True, missing parameters are allowed (and left out of the result).

        Returns:
            A new dict with float values in the space's order; values within float noise
            of a bound are set exactly to the bound.

        Raises:
            ParamValidationError: Listing every unknown name (with a close match if any),
                missing name, non-numeric/non-finite value, and out-of-bounds value
                (with the parameter's bounds).
        """
        if not isinstance(values, Mapping):
            raise ParamValidationError(
                [f"expected a mapping name -> value, got {type(values).__name__}"]
            )
        problems: list[str] = []
        for key in values:
            if key not in self._by_name:
                close = difflib.get_close_matches(str(key), self.names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                problems.append(f"unknown parameter {key!r} (known: {', '.join(self.names)}){hint}")
        out: dict[str, float] = {}
        for spec in self._specs:
            if spec.name not in values:
                if not partial:
                    problems.append(f"missing parameter {spec.name!r} (bounds {spec.bounds_str()})")
                continue
            raw = values[spec.name]
            # bool is an int subclass; True as "accel" is surely a bug, not 1 m/s^2.
            if isinstance(raw, bool) or not isinstance(raw, (int, float, np.integer, np.floating)):
                problems.append(f"{spec.name}={raw!r} is not a number")
                continue
            val = float(raw)
            if not math.isfinite(val):
                problems.append(f"{spec.name}={val} is not finite (bounds {spec.bounds_str()})")
                continue
            tol = _BOUND_RTOL * (spec.high - spec.low)
            if val < spec.low - tol or val > spec.high + tol:
                problems.append(f"{spec.name}={val:g} is out of bounds {spec.bounds_str()}")
                continue
            out[spec.name] = min(max(val, spec.low), spec.high)
        if problems:
            raise ParamValidationError(problems)
        return out

    # ------------------------------------------------------------------ vectors and dicts
    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-serialisable description of the space (see :meth:`from_dict`)."""
        return {"params": [s.to_dict() for s in self._specs]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ParamSpace:
        """Rebuild a space from :meth:`to_dict` output."""
        return cls([ParamSpec(**p) for p in data["params"]])

    def to_vector(self, values: Mapping[str, Any]) -> np.ndarray:
        """Validate a full parameter dict and return its values in order as an array."""
        clean = self.validate(values)
        return np.array([clean[n] for n in self.names], dtype=float)

    def from_vector(self, vector: Sequence[float] | np.ndarray) -> dict[str, float]:
        """Return the validated parameter dict for a vector in the space's order."""
        vec = list(np.asarray(vector, dtype=float).ravel())
        if len(vec) != len(self):
            raise ParamValidationError([
                f"expected a vector of {len(self)} values ({', '.join(self.names)}), "
                f"got {len(vec)}"
            ])
        return self.validate(dict(zip(self.names, vec, strict=True)))

    def key(self, values: Mapping[str, float]) -> tuple[float, ...]:
        """Return the cache key of a full, validated parameter dict."""
        return tuple(round(float(values[n]), KEY_DECIMALS) for n in self.names)

    # ------------------------------------------------------------------ sampling and grid
    def sample(self, rng: np.random.Generator) -> dict[str, float]:
        """Draw a point uniformly from the continuous box (random search).

        Args:
            rng: Source of randomness; one ``uniform`` draw per parameter, in order.
        """
        return {s.name: float(rng.uniform(s.low, s.high)) for s in self._specs}

    def sample_grid(self, rng: np.random.Generator) -> dict[str, float]:
        """Draw a grid point uniformly (tabu-search restarts, grid random search)."""
        return self._from_index(tuple(int(rng.integers(s.n_points)) for s in self._specs))

    def snap(self, values: Mapping[str, Any]) -> dict[str, float]:
        """Validate a full parameter dict and move every value to its nearest grid point.

        Raises:
            ParamValidationError: If ``values`` is invalid (see :meth:`validate`).
        """
        return self._from_index(self._to_index(self.validate(values)))

    def neighbours(self, point: Mapping[str, Any]) -> list[dict[str, float]]:
        """Return the grid neighbours of a point: one coordinate moved by -1 or +1 step.

        The point is snapped first. Moves that would leave the box are dropped (clipping
        them would return the point itself, which is not a move), so an interior point
        has ``2 * len(space)`` neighbours and a corner ``len(space)``. Order: parameters
        in space order, the -1 move before the +1 move.
        """
        index = self._to_index(self.validate(point))
        return [self._from_index(idx) for _, _, idx in self._moves(index)]

    # ------------------------------------------------------------------ internal grid helpers
    def _to_index(self, values: Mapping[str, float]) -> tuple[int, ...]:
        return tuple(s.index_of(values[s.name]) for s in self._specs)

    def _from_index(self, index: Sequence[int]) -> dict[str, float]:
        return {s.name: s.value_at(k) for s, k in zip(self._specs, index, strict=True)}

    def _moves(self, index: tuple[int, ...]) -> list[tuple[int, int, tuple[int, ...]]]:
        """Return ``(coordinate, direction, neighbour_index)`` for every in-box move."""
        moves: list[tuple[int, int, tuple[int, ...]]] = []
        for i, spec in enumerate(self._specs):
            for d in (-1, 1):
                k = index[i] + d
                if 0 <= k < spec.n_points:
                    moves.append((i, d, index[:i] + (k,) + index[i + 1:]))
        return moves


KRAUSS_SPACE = ParamSpace([
    ParamSpec(
        "accel", 0.5, 4.0, 0.25, 2.6, "m/s^2",
        "Maximum acceleration (SUMO default 2.6 for passenger cars). 0.5 m/s^2 covers "
        "sluggish heavy vehicles (loaded trucks reach about 0.5-1 m/s^2); 4.0 m/s^2 is "
        "roughly a sporty car doing 0-100 km/h in 7 s. Beyond that is not ordinary traffic.",
    ),
    ParamSpec(
        "decel", 1.0, 6.0, 0.25, 4.5, "m/s^2",
        "Comfortable (planned) deceleration the Krauss safe speed is computed with (SUMO "
        "default 4.5). Below 1 m/s^2 a driver could hardly slow down for a leader; 6 m/s^2 "
        "is already hard braking and stays well below SUMO's default emergencyDecel of "
        "9 m/s^2 (dry-asphalt friction limit), which decel must not exceed.",
    ),
    ParamSpec(
        "sigma", 0.0, 1.0, 0.05, 0.5, "",
        "Driver imperfection: random speed reduction as a fraction of accel (SUMO default "
        "0.5). The Krauss model defines it on [0, 1]; 0 is a perfect deterministic driver.",
    ),
    ParamSpec(
        "tau", 0.5, 2.5, 0.1, 1.0, "s",
        "Desired minimum time headway / reaction time (SUMO default 1.0). Observed car-"
        "following headways lie mostly in 0.5-2.5 s. SUMO warns (and collisions become "
        "possible) when tau is below the action step length, so trials need a step "
        "length <= 0.5 s.",
    ),
    ParamSpec(
        "minGap", 0.5, 4.0, 0.25, 2.5, "m",
        "Standstill gap to the leader (SUMO default 2.5). Queued cars observed in the field "
        "keep roughly 1-3 m; 0.5 and 4.0 m bracket bumper-to-bumper and cautious drivers.",
    ),
    ParamSpec(
        "speedFactor", 0.7, 1.3, 0.05, 1.0, "",
        "Multiplier on the lane speed limit giving the desired speed (SUMO default 1.0). "
        "0.7-1.3 spans drivers 30 % below to 30 % above the limit. SUMO additionally "
        "applies speedDev (default 0.1 for passenger cars); set speedDev=0 in the trial's "
        "vType if the calibrated factor is to be used exactly.",
    ),
])
"""Krauss car-following parameters calibrated by CFM-RS and CFM-TS (App. B of the paper).
Grid: 15 x 21 x 21 x 21 x 15 x 13 points (about 2.7e7)."""


# ====================================================================== results
class Trial(NamedTuple):
    """One objective evaluation.

    Attributes:
        index: 1-based trial number, i.e. the number of trials spent including this one.
        params: The parameter set evaluated.
        value: Its loss.
        best_so_far: Lowest loss among trials ``1..index``.
    """

    # The field shadows tuple.index (deliberately: a trial's number reads as trial.index).
    index: int  # type: ignore[assignment]
    params: dict[str, float]
    value: float
    best_so_far: float


def _enc(x: float) -> float | None:
    # JSON has no Infinity; a failed trial (inf) is stored as null and decoded back.
    return x if math.isfinite(x) else None


def _dec(x: float | None) -> float:
    return math.inf if x is None else float(x)


@dataclass
class CalibrationResult:
    """Outcome of one calibration run.

    Attributes:
        method: ``"random_search"`` or ``"tabu_search"``.
        best_params: Best parameter set found (empty if nothing was evaluated).
        best_value: Its loss (``inf`` if no trial succeeded).
        history: Every evaluation in order; cache hits are not trials and are not listed.
        n_evaluations: Trials spent (``len(history)``); never exceeds ``budget``.
        cache_hits: Requests answered from the cache without spending budget.
        budget: The trial budget the run was given.
        extra: Method-specific counters (e.g. tabu iterations, restarts, stop reason).
    """

    method: str
    best_params: dict[str, float]
    best_value: float
    history: list[Trial]
    n_evaluations: int
    cache_hits: int
    budget: int
    extra: dict[str, Any] = field(default_factory=dict)

    def curve(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the calibration curve ``(trials, best_so_far)`` for plotting.

        ``trials`` is ``1..n_evaluations`` (int); ``best_so_far[i]`` is the lowest loss
        after ``trials[i]`` trials, so curves of both methods share the x axis.
        """
        trials = np.array([t.index for t in self.history], dtype=int)
        best = np.array([t.best_so_far for t in self.history], dtype=float)
        return trials, best

    def to_json(self, indent: int | None = None) -> str:
        """Serialise to JSON (non-finite losses become ``null``); see :meth:`from_json`."""
        data = {
            "method": self.method,
            "best_params": self.best_params,
            "best_value": _enc(self.best_value),
            "n_evaluations": self.n_evaluations,
            "cache_hits": self.cache_hits,
            "budget": self.budget,
            "extra": self.extra,
            "history": [
                {"trial": t.index, "params": t.params, "value": _enc(t.value),
                 "best_so_far": _enc(t.best_so_far)}
                for t in self.history
            ],
        }
        return json.dumps(data, indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> CalibrationResult:
        """Rebuild a result from :meth:`to_json` output."""
        d = json.loads(text)
        return cls(
            method=d["method"],
            best_params={k: float(v) for k, v in d["best_params"].items()},
            best_value=_dec(d["best_value"]),
            history=[
                Trial(int(h["trial"]), {k: float(v) for k, v in h["params"].items()},
                      _dec(h["value"]), _dec(h["best_so_far"]))
                for h in d["history"]
            ],
            n_evaluations=int(d["n_evaluations"]),
            cache_hits=int(d["cache_hits"]),
            budget=int(d["budget"]),
            extra=dict(d.get("extra", {})),
        )


# ====================================================================== shared evaluator
class _Evaluator:
    """Budgeted, cached, batched access to the objective, shared by both searches.

    Keeping the accounting in one place is what guarantees RS and TS count trials the
    same way.
    """

    def __init__(
        self, space: ParamSpace, objective: Objective, budget: int, batch_size: int
    ) -> None:
        self.space = space
        self.objective = objective
        # Plain ints so that numpy integers passed by a caller do not break to_json().
        self.budget = int(budget)
        self.batch_size = int(batch_size)
        self.cache: dict[tuple[float, ...], float] = {}
        self.history: list[Trial] = []
        self.cache_hits = 0
        self.best_value = math.inf
        self.best_params: dict[str, float] = {}

    @property
    def n_evaluations(self) -> int:
        return len(self.history)

    @property
    def remaining(self) -> int:
        return self.budget - self.n_evaluations

    def is_cached(self, point: Mapping[str, float]) -> bool:
        return self.space.key(point) in self.cache

    def evaluate(self, points: Sequence[Mapping[str, float]]) -> list[float | None]:
        """Return the loss of each point, evaluating uncached ones in batches.

        Cached points, and repeats of a point earlier in ``points``, cost no budget and
        count as cache hits. Uncached points beyond the remaining budget are not
        evaluated and get ``None``; the caller decides what to do with them.
        """
        keys = [self.space.key(p) for p in points]
        todo: list[tuple[tuple[float, ...], dict[str, float]]] = []
        planned: set[tuple[float, ...]] = set()
        for key, p in zip(keys, points, strict=True):
            if key in self.cache or key in planned:
                self.cache_hits += 1
            elif len(todo) < self.remaining:
                planned.add(key)
                todo.append((key, dict(p)))
        for start in range(0, len(todo), self.batch_size):
            chunk = todo[start:start + self.batch_size]
            # Copies, so an objective that mutates its input cannot corrupt our records.
            losses = list(self.objective([dict(p) for _, p in chunk]))
            if len(losses) != len(chunk):
                raise ValueError(
                    f"objective returned {len(losses)} losses for a batch of {len(chunk)}"
                )
            for (key, p), loss in zip(chunk, losses, strict=True):
                self._record(key, p, loss)
        return [self.cache.get(k) for k in keys]

    def _record(self, key: tuple[float, ...], params: dict[str, float], loss: Any) -> None:
        try:
            value = float(loss)
        except (TypeError, ValueError):
            raise ValueError(
                f"objective returned a non-numeric loss {loss!r} for {params}"
            ) from None
        if math.isnan(value):
            raise ValueError(
                f"objective returned NaN for {params}; return math.inf for a failed trial"
            )
        if value < self.best_value:
            self.best_value, self.best_params = value, dict(params)
        self.cache[key] = value
        self.history.append(Trial(self.n_evaluations + 1, dict(params), value, self.best_value))

    def result(self, method: str, extra: dict[str, Any]) -> CalibrationResult:
        return CalibrationResult(
            method=method, best_params=dict(self.best_params), best_value=self.best_value,
            history=list(self.history), n_evaluations=self.n_evaluations,
            cache_hits=self.cache_hits, budget=self.budget, extra=extra,
        )


def _is_int(x: object) -> bool:
    # bool is an int subclass, but budget=True is a bug, not one trial.
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def _check_common(budget: int, batch_size: int) -> None:
    if not _is_int(budget) or budget < 1:
        raise ValueError(f"budget must be a positive int (number of trials), got {budget!r}")
    if not _is_int(batch_size) or batch_size < 1:
        raise ValueError(f"batch_size must be a positive int, got {batch_size!r}")


def _as_rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    # Accepting a seed is a convenience; passing a Generator lets the caller share one stream.
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


# ====================================================================== random search
def random_search(
    space: ParamSpace,
    objective: Objective,
    budget: int,
    rng: np.random.Generator | int | None,
    batch_size: int = 1,
    *,
    on_grid: bool = False,
    max_idle_batches: int = 1000,
) -> CalibrationResult:
    """CFM-RS: evaluate independent uniform random parameter sets, keep the best.

    Points are drawn ``min(batch_size, remaining budget)`` at a time and the batch is
    passed to ``objective`` in one call. Budget accounting is shared with
    :func:`tabu_search`: each evaluation costs one trial; an identical point already
    evaluated is served from the cache without spending budget (with continuous sampling
    this practically never happens; with ``on_grid=True`` it does).

    Args:
        space: Parameter space to sample.
        objective: Batch objective, lower is better (see :data:`Objective`).
        budget: Number of trials (objective evaluations) to spend.
        rng: ``numpy.random.Generator`` (or a seed); the only source of randomness, so
            the same seed gives an identical history.
        batch_size: Maximum number of parameter sets per objective call.
        on_grid: Sample grid points instead of the continuous box, for a like-for-like
            comparison with tabu search.
        max_idle_batches: Stop after this many consecutive batches in which every point
            was a cache hit (only reachable on a tiny grid that is exhausted).

    Returns:
        The :class:`CalibrationResult` (``method="random_search"``).

    Raises:
        ValueError: On a non-positive budget or batch size, or a malformed objective reply.
    """
    _check_common(budget, batch_size)
    gen = _as_rng(rng)
    ev = _Evaluator(space, objective, budget, batch_size)
    draw = space.sample_grid if on_grid else space.sample
    idle = 0
    stop = "budget"
    while ev.remaining > 0:
        before = ev.n_evaluations
        ev.evaluate([draw(gen) for _ in range(min(batch_size, ev.remaining))])
        idle = idle + 1 if ev.n_evaluations == before else 0
        if idle >= max_idle_batches:
            stop = "idle"
            break
    return ev.result("random_search", {"on_grid": on_grid, "stop_reason": stop})


# ====================================================================== tabu search
def tabu_search(
    space: ParamSpace,
    objective: Objective,
    budget: int,
    rng: np.random.Generator | int | None,
    batch_size: int = 1,
    tenure: int = 7,
    start: Mapping[str, float] | None = None,
    n_neighbours_per_iter: int | None = None,
    *,
    max_idle_iterations: int = 1000,
    restart_tries: int = 64,
) -> CalibrationResult:
    """CFM-TS: tabu search over the parameter grid (after Osorio & Punzo, 2019).

    Each iteration evaluates the grid neighbours of the current point (one coordinate
    moved by one step, see :meth:`ParamSpace.neighbours`) and moves to the best
    *admissible* one **even if it is worse than the current point**; that uphill move,
    with the tabu list forbidding the way back, is what lets the search leave local
    minima. Details:

    * Tabu list: after a move on parameter ``i`` in direction ``d``, the reverse move
      ``(i, -d)`` and the point just left are tabu for the next ``tenure`` iterations
      (``tenure=0`` disables the list, giving a plain best-neighbour walk).
    * Aspiration: a tabu neighbour is admissible if its loss is strictly below the best
      loss known before the iteration. (A tabu *point* was evaluated already, so only
      tabu *moves* to unvisited points can qualify.)
    * Restart: if no neighbour considered this iteration is admissible (all tabu without
      aspiration), jump to a random grid point (preferring one not yet evaluated) and
      clear the tabu list.
    * The best point ever evaluated is kept and returned, wherever the walk ends.

    Budget accounting is shared with :func:`random_search`: each evaluation costs one
    trial and never more than ``budget`` are spent; revisiting a grid point is served
    from the cache without spending budget. Neighbours of one iteration are passed to
    ``objective`` in batches of at most ``batch_size``; if the remaining budget is
    smaller than the number of uncached neighbours, a random subset of them is
    evaluated and the move is chosen among the neighbours whose loss is known.

    Args:
        space: Parameter space; the search lives on its grid.
        objective: Batch objective, lower is better (see :data:`Objective`).
        budget: Number of trials (objective evaluations) to spend.
        rng: ``numpy.random.Generator`` (or a seed); the only source of randomness, so
            the same seed gives an identical history.
        batch_size: Maximum number of parameter sets per objective call.
        tenure: Number of iterations a move/point stays tabu.
        start: Starting point, possibly partial (missing parameters take their
            defaults); snapped to the grid. ``None`` starts from the snapped defaults.
        n_neighbours_per_iter: ``None`` evaluates the full neighbourhood every iteration
            (in ``ceil(n / batch_size)`` objective calls); an int ``k`` evaluates a random
            subset of ``k`` neighbours instead (``k = batch_size`` makes one iteration
            one parallel round).
        max_idle_iterations: Stop after this many consecutive iterations that evaluate
            nothing new (walks through already-cached regions are free, so without this
            a fully explored small grid would loop forever).
        restart_tries: Random grid draws tried when restarting to find an unevaluated point.

    Returns:
        The :class:`CalibrationResult` (``method="tabu_search"``); ``extra`` holds
        ``iterations``, ``restarts``, ``uphill_moves``, ``aspirations`` and ``stop_reason``.

    Raises:
        ValueError: On bad ``budget``/``batch_size``/``tenure``/``n_neighbours_per_iter``
            or a malformed objective reply.
        ParamValidationError: If ``start`` does not fit ``space``.
    """
    _check_common(budget, batch_size)
    if not _is_int(tenure) or tenure < 0:
        raise ValueError(f"tenure must be an int >= 0, got {tenure!r}")
    k = n_neighbours_per_iter
    if k is not None and (not _is_int(k) or k < 1):
        raise ValueError(f"n_neighbours_per_iter must be None or a positive int, got {k!r}")
    gen = _as_rng(rng)
    ev = _Evaluator(space, objective, budget, batch_size)

    init = space.defaults()
    if start is not None:
        init.update(space.validate(start, partial=True))
    current = space._to_index(space.validate(init))
    ev.evaluate([space._from_index(current)])

    # Tabu entries map to the last iteration (inclusive) in which they are still tabu.
    tabu_moves: dict[tuple[int, int], int] = {}
    tabu_points: dict[tuple[int, ...], int] = {}
    stats = {"iterations": 0, "restarts": 0, "uphill_moves": 0, "aspirations": 0}
    idle = 0
    stop = "budget"
    it = 0
    while ev.remaining > 0:
        if ev.n_evaluations >= space.grid_size:
            stop = "grid_exhausted"
            break
        if idle >= max_idle_iterations:
            stop = "idle"
            break
        it += 1
        before = ev.n_evaluations
        best_before = ev.best_value
        current_value = ev.cache[space.key(space._from_index(current))]

        moves = space._moves(current)
        if k is not None and k < len(moves):
            pick = gen.choice(len(moves), size=k, replace=False)
            moves = [moves[j] for j in sorted(pick)]
        points = [space._from_index(idx) for _, _, idx in moves]
        uncached = [j for j, p in enumerate(points) if not ev.is_cached(p)]
        if len(uncached) > ev.remaining:
            # Last, partial iteration: spend what is left on a random, not a positional,
            # subset so no parameter is systematically favoured.
            kept = gen.choice(uncached, size=ev.remaining, replace=False).tolist()
            drop = set(uncached) - set(kept)
            order = [j for j in range(len(points)) if j not in drop]
            moves = [moves[j] for j in order]
            points = [points[j] for j in order]
        values = ev.evaluate(points)

        best_move: tuple[int, int, tuple[int, ...]] | None = None
        best_val = math.inf
        aspired = False
        for (i, d, idx), val in zip(moves, values, strict=True):
            if val is None:
                continue
            is_tabu = tabu_moves.get((i, d), 0) >= it or tabu_points.get(idx, 0) >= it
            if is_tabu and not val < best_before:
                continue
            # Strict '<' keeps the first of equal neighbours: deterministic tie-break.
            if best_move is None or val < best_val:
                best_move, best_val, aspired = (i, d, idx), val, is_tabu

        if best_move is None:
            current = _restart(space, ev, gen, restart_tries)
            tabu_moves.clear()
            tabu_points.clear()
            stats["restarts"] += 1
        else:
            i, d, idx = best_move
            if tenure > 0:
                tabu_moves[(i, -d)] = it + tenure
                tabu_points[current] = it + tenure
            stats["uphill_moves"] += int(best_val > current_value)
            stats["aspirations"] += int(aspired)
            current = idx
        idle = idle + 1 if ev.n_evaluations == before else 0
    stats["iterations"] = it
    return ev.result("tabu_search", {**stats, "tenure": int(tenure), "stop_reason": stop,
                                     "n_neighbours_per_iter": None if k is None else int(k)})


def _restart(
    space: ParamSpace, ev: _Evaluator, gen: np.random.Generator, tries: int
) -> tuple[int, ...]:
    """Pick a random grid point, preferring an unevaluated one, and evaluate it."""
    point = space.sample_grid(gen)
    for _ in range(tries - 1):
        if not ev.is_cached(point):
            break
        point = space.sample_grid(gen)
    ev.evaluate([point])
    return space._to_index(point)
