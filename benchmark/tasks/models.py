"""The task models: what one task is, validated as strictly as code, and the registry of them.

A *task* fixes everything about an experiment except the method: the scenario (dataset), the
protocol (what is learned and how it is scored), the expert that produces the demonstrations,
the vehicle dynamics, the metrics, and per-profile budgets (``smoke``, ``ci``, ``paper``).
Unknown keys, wrong types and unknown names are errors (pydantic, ``strict``,
``extra="forbid"``); a model-level check raises with :func:`_fail`, which carries the field
below the model where the problem is, so the loader (:mod:`benchmark.tasks.loader`) can name
its line. The errors (:class:`TaskConfigError`, :class:`TaskLookupError`) and their "did you
mean" messages are defined here too, and shared with the loader.

Importing this module reads no file and imports neither SUMO nor torch nor pandas, so task
validation works on any machine (the CLI's ``list`` and ``validate`` rely on that).
"""

from __future__ import annotations

import difflib
import fnmatch
import hashlib
import json
import math
import re
import typing
from collections.abc import Callable, Iterator, Sequence
from contextvars import ContextVar
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    model_validator,
)
from pydantic_core import PydanticCustomError

from benchmark.control import CONTROLS, DEFAULT_CONTROL

# Only the registry dicts: importing them reads no file (checksums are verified on use).
from benchmark.datasets import DATASETS, USER_DATASETS, DatasetSpec
from benchmark.experts import expert_names, experts, get_expert
from benchmark.metric_registry import all_metrics
from benchmark.protocols import get_protocol, protocol_names, protocols

__all__ = [
    "EXTRA_DATASETS",
    "NGSIM_DATASETS",
    "NGSIM_STEP_LENGTH",
    "PROFILES",
    "SUPPORTED_SCHEMA_VERSIONS",
    "TASK_ID_PATTERN",
    "Dynamics",
    "MetricsSpec",
    "PaperRef",
    "Profile",
    "Task",
    "TaskConfigError",
    "TaskLookupError",
    "TaskRegistry",
    "known_datasets",
]

#: The registry file shipped at the repository root.
DEFAULT_TASKS_PATH: Path = Path(__file__).resolve().parents[2] / "tasks.yaml"

#: ``schema_version`` values this code reads. Bump together with a migration note when the
#: format changes incompatibly, so an old harness refuses a new file instead of misreading it.
SUPPORTED_SCHEMA_VERSIONS: tuple[int, ...] = (1,)

#: Dataset ids accepted in addition to ``benchmark.datasets.DATASETS``: built-in scenarios
#: that are generated rather than shipped as CityFlow files ("tiny" is the test scenario).
EXTRA_DATASETS: tuple[str, ...] = ("tiny",)

#: Datasets whose net the NGSIM mapping table describes: the only ones the ``ngsim`` expert
#: can be used with.
NGSIM_DATASETS: tuple[str, ...] = ("la-ngsim",)

#: Seconds per NGSIM frame: the step length of every task with the ``ngsim`` expert.
NGSIM_STEP_LENGTH: float = 0.1

#: Budget profiles every task defines, from a seconds-long smoke run to the full paper run.
PROFILES: tuple[str, ...] = ("smoke", "ci", "paper")

#: Versioned task ids in the style of Gymnasium: ``<dataset>/<name>-v<N>``.
TASK_ID_PATTERN: str = r"^[a-z0-9-]+/[a-z0-9-]+-v[0-9]+$"
_TASK_ID_RE = re.compile(TASK_ID_PATTERN)
#: The longest horizon a profile may ask for (s): a day. The shipped datasets hold one hour
#: of demand (NGSIM LA five), and every step's vehicle states are kept in memory.
MAX_HORIZON: float = 86_400.0

# The path shown for a Task that was built in Python rather than loaded from a file.
_NO_FILE = "<tasks>"


#: While a task file is validated: the ids of the datasets it (and the files it extends)
#: declares, so that its tasks may use exactly those besides the shipped ones.
FILE_DATASETS: ContextVar[tuple[str, ...] | None] = ContextVar("FILE_DATASETS", default=None)


def known_datasets() -> tuple[str, ...]:
    """Dataset ids a task may use: the shipped datasets plus :data:`EXTRA_DATASETS`, plus
    the user's: while a task file is loaded, the ones that file declares; otherwise every
    one declared by a task file loaded in this process (:data:`benchmark.datasets.USER_DATASETS`).

    Computed on each call (not frozen at import) so a dataset registered later, e.g. when
    "tiny" moves into ``DATASETS``, is picked up without duplicates.
    """
    declared = FILE_DATASETS.get()
    user = tuple(USER_DATASETS) if declared is None else declared
    return tuple(dict.fromkeys([*DATASETS, *EXTRA_DATASETS, *user]))


# --------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------


class TaskConfigError(ValueError):
    """An invalid task file or an invalid lookup in the registry.

    ``str(error)`` is ``"{file}:{line}: {field}: {message}"`` (with ``:{column}`` after the
    line for malformed YAML), leaving out the parts that are unknown, so editors and CI logs
    can jump to the spot.

    Attributes:
        message: What is wrong and, where possible, what to do.
        file: The task file as given (relative to the working directory when inside it).
        line: 1-based line of the offending key or value, or None if not tied to a line.
        field: Dotted field path, e.g. ``tasks.hz1/trajectory-v0.profiles.ci.horizon``
            (list items as ``metrics.primary[1]``), or None.
        column: 1-based column, only for malformed YAML.
    """

    def __init__(
        self,
        message: str,
        file: str,
        line: int | None = None,
        field: str | None = None,
        column: int | None = None,
    ) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.field = field
        self.column = column
        super().__init__(self._format())

    def _format(self) -> str:
        where = self.file
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        parts = [where]
        if self.field:
            parts.append(self.field)
        parts.append(self.message)
        return ": ".join(parts)

    def __str__(self) -> str:
        # Explicit, because KeyError (a base of TaskLookupError) would otherwise repr() it.
        return self._format()

    def __reduce__(self) -> tuple[Any, ...]:
        # Keeps the error picklable across worker processes despite the custom __init__.
        return (type(self), (self.message, self.file, self.line, self.field, self.column))


class TaskLookupError(TaskConfigError, KeyError):
    """An unknown task id, profile name or selection pattern.

    Also a :class:`KeyError`, so code that treats the registry like a mapping can catch it
    the usual way.
    """


# --------------------------------------------------------------------------------------
# Message helpers
# --------------------------------------------------------------------------------------


def _quote_alternatives(names: Sequence[str]) -> str:
    """``'a'``, ``'a' or 'b'``, ``'a', 'b' or 'c'``."""
    quoted = [repr(n) for n in names]
    if len(quoted) <= 1:
        return "".join(quoted)
    return f"{', '.join(quoted[:-1])} or {quoted[-1]}"


def _close(name: str, valid: Sequence[str]) -> list[str]:
    return difflib.get_close_matches(name, list(valid), n=3, cutoff=0.6)


def _unknown_name(kind: str, name: str, valid: Sequence[str]) -> str:
    """Message for an unknown name: a suggestion if one is close, always the valid names."""
    listing = ", ".join(valid)
    close = _close(name, valid)
    if close:
        return (
            f"unknown {kind} {name!r}; did you mean {_quote_alternatives(close)}? "
            f"Valid {kind}s: {listing}"
        )
    return f"unknown {kind} {name!r}; valid {kind}s: {listing}"


def _unknown_key(key: str, valid: Sequence[str]) -> str:
    """Message for an unknown mapping key: the suggestion if close, else the valid keys."""
    close = _close(key, valid)
    if close:
        return f"unknown key {key!r}; did you mean {_quote_alternatives(close)}?"
    return f"unknown key {key!r}; valid keys: {', '.join(valid)}"


def _describe(value: Any) -> str:
    """Short description of a YAML value for "expected X, got Y" messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, int):
        return f"integer {value}"
    if isinstance(value, float):
        return f"number {value!r}"
    return f"{type(value).__name__} {value!r}"


def _display_path(path: Path) -> str:
    """The path as shown in errors: relative to the working directory when inside it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except (ValueError, OSError):
        return str(path)


def _fail(message: str, *subloc: str | int) -> typing.NoReturn:
    """Raise a validation error located at ``subloc`` below the model being validated.

    Model-level validators cannot set the pydantic ``loc`` of their error, so the location is
    carried in the context and appended by the loader when mapping the error to a line.
    """
    raise PydanticCustomError("task_config", "{msg}", {"msg": message, "subloc": subloc})


def _name_check(kind: str, valid: Callable[[], Sequence[str]]) -> AfterValidator:
    """A validator refusing names not in ``valid()`` with a did-you-mean message."""

    def check(value: str) -> str:
        names = valid()
        if value not in names:
            _fail(_unknown_name(kind, value, names))
        return value

    return AfterValidator(check)


def _check_task_id(value: str) -> str:
    if not _TASK_ID_RE.match(value):
        _fail(
            f"invalid task id {value!r}: ids look like '<dataset>/<name>-v<N>' (e.g. "
            f"'hz1/trajectory-v0'), using only lowercase letters, digits and '-' "
            f"(pattern {TASK_ID_PATTERN})"
        )
    return value


DatasetName = Annotated[str, _name_check("dataset", known_datasets)]
ProtocolName = Annotated[str, _name_check("protocol", protocol_names)]
ExpertName = Annotated[str, _name_check("expert", expert_names)]
ControlName = Annotated[str, _name_check("control", lambda: CONTROLS)]
MetricName = Annotated[str, _name_check("metric", lambda: list(all_metrics()))]
ProfileName = Annotated[str, _name_check("profile", lambda: PROFILES)]
TaskId = Annotated[str, AfterValidator(_check_task_id)]

# strict: "60" is not a number and 1.0 is not an integer (ints are still fine for floats);
# allow_inf_nan=False: a NaN horizon or .inf budget is a typo, not a setting.
_MODEL_CONFIG = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


# --------------------------------------------------------------------------------------
# Models
# --------------------------------------------------------------------------------------


class Dynamics(BaseModel):
    """Vehicle dynamics the environment enforces on every policy.

    Attributes:
        accel: Maximum acceleration a policy may use, m/s^2 (> 0).
        decel: Maximum deceleration (as a positive number), m/s^2 (> 0).
    """

    model_config = _MODEL_CONFIG

    accel: float = Field(gt=0)
    decel: float = Field(gt=0)


class Profile(BaseModel):
    """Budget of one profile (``smoke``, ``ci`` or ``paper``) of a task.

    Attributes:
        horizon: Simulated seconds of the scenario used for demonstrations and evaluation
            (> 0, a whole number of steps of the task's ``step_length``).
        seeds: Number of repetitions (>= 1); repetition ``i`` uses the seeds derived by
            :mod:`benchmark.seeding` for ``i``.
        sim_steps: Simulator steps a method may spend training (>= 0). The one budget
            currency shared by calibration trials and learner rollouts, so that methods of
            different kinds get comparable budgets.
        wall_time: Seconds one run (one method, one repetition) may take before it is
            stopped (> 0).
    """

    model_config = _MODEL_CONFIG

    horizon: float = Field(gt=0)
    seeds: int = Field(ge=1)
    sim_steps: int = Field(ge=0)
    wall_time: float = Field(gt=0)


class MetricsSpec(BaseModel):
    """Which metrics a task reports.

    Attributes:
        primary: Metrics that rank methods (non-empty), names from
            :data:`benchmark.metric_registry.METRICS`.
        secondary: Metrics reported beside them (may be empty).
    """

    model_config = _MODEL_CONFIG

    primary: list[MetricName] = Field(min_length=1)
    secondary: list[MetricName] = Field(default_factory=list)

    @model_validator(mode="after")
    def _no_repeats(self) -> MetricsSpec:
        # A metric listed twice would be computed twice and appear twice in every table.
        seen: dict[str, str] = {}
        for group in ("primary", "secondary"):
            for i, name in enumerate(getattr(self, group)):
                if name in seen:
                    _fail(f"metric {name!r} is listed twice (also in {seen[name]})", group, i)
                seen[name] = group
        return self


class PaperRef(BaseModel):
    """Where a task appears in the PS-AIRL paper.

    Attributes:
        table: Table number (>= 1).
        column: Column header, the dataset's paper name (e.g. ``HZ-1``).
    """

    model_config = _MODEL_CONFIG

    table: int = Field(ge=1)
    column: str = Field(min_length=1)


class Task(BaseModel):
    """One benchmark task, after ``defaults`` were merged in and everything was validated.

    Attributes:
        id: Versioned id ``<dataset>/<name>-v<N>``; the part before ``/`` equals ``dataset``.
        dataset: Scenario id (see :func:`known_datasets`).
        protocol: A registered protocol (:mod:`benchmark.protocols`).
        control: What an action means (:mod:`benchmark.control`): ``ceiling``, the paper's
            (a speed capped by SUMO's safety layer), or ``direct`` (applied as is, SUMO's
            checks off). Defaults to ``direct``, so files that predate the key keep meaning.
        expert: A registered expert (:mod:`benchmark.experts`) of the kind the protocol
            needs (``reward-optimal`` for the reward protocols); the expert's own checks
            apply (``ngsim``: a dataset of :data:`NGSIM_DATASETS`, step_length
            :data:`NGSIM_STEP_LENGTH`).
        description: One line for listings.
        paper: Where the task appears in the paper, or None for tasks of our own.
        step_length: Simulated seconds per step (> 0).
        dynamics: Dynamics of demonstrations, training and (except for dynamics-transfer)
            evaluation.
        transfer_dynamics: Dynamics evaluated under for ``dynamics-transfer``; None otherwise.
        test_dataset: The dataset a ``generalization`` task is evaluated on (the method
            fits on ``dataset``'s demonstrations and is scored against the expert's on this
            one); None for every other protocol. Validated as ``dataset`` is, and must differ
            from it.
        metrics: Reported metrics.
        profiles: Exactly the profiles in :data:`PROFILES`. Treat as read-only.
    """

    model_config = _MODEL_CONFIG

    id: TaskId
    dataset: DatasetName
    protocol: ProtocolName
    control: ControlName = DEFAULT_CONTROL
    expert: ExpertName
    description: str = Field(min_length=1)
    paper: PaperRef | None = None
    step_length: float = Field(gt=0)
    dynamics: Dynamics
    transfer_dynamics: Dynamics | None = None
    test_dataset: DatasetName | None = None
    metrics: MetricsSpec
    profiles: dict[ProfileName, Profile]

    # Where the task was defined (file, line), for errors raised after loading. Private, so
    # it is excluded from model_dump() and therefore from config_hash().
    _source: tuple[str, int | None] = PrivateAttr(default=(_NO_FILE, None))

    @model_validator(mode="after")
    def _check_consistency(self) -> Task:
        prefix = self.id.split("/", 1)[0]
        if prefix != self.dataset:
            # Ids are selected by dataset ("hz1/*"), so the prefix must not lie.
            _fail(
                f"dataset {self.dataset!r} does not match the task id prefix {prefix!r}; "
                f"a task's id must start with its dataset",
                "dataset",
            )
        # What a protocol or an expert requires of a task is theirs to say (the registries);
        # the names were checked above, so both exist.
        protocol = get_protocol(self.protocol)
        expert = get_expert(self.expert)
        if expert.kind != protocol.expert_kind:
            fitting = [n for n, x in experts().items() if x.kind == protocol.expert_kind]
            if len(fitting) == 1:
                # e.g. the reward protocols score the true reward, which only the
                # reward-optimal expert optimises: "recovering" another one's is meaningless.
                _fail(f"protocol {self.protocol!r} needs expert {fitting[0]!r} "
                      f"({protocol.expert_note}), not {self.expert!r}", "expert")
            users = [n for n, x in protocols().items() if x.expert_kind == expert.kind]
            _fail(f"expert {self.expert!r} is only used with protocols "
                  f"{_quote_alternatives(tuple(users))}, not {self.protocol!r}", "expert")
        for message, where in [*protocol.check(self), *expert.check(self)]:
            _fail(message, where)
        if not protocol.uses_transfer_dynamics and self.transfer_dynamics is not None:
            _fail(
                f"only allowed for protocol "
                f"{_quote_alternatives(tuple(n for n, x in protocols().items() if x.uses_transfer_dynamics))}, "
                f"this task's protocol is {self.protocol!r}; remove it (or set it to null)",
                "transfer_dynamics",
            )
        if not protocol.uses_test_dataset and self.test_dataset is not None:
            _fail(
                f"only allowed for protocol "
                f"{_quote_alternatives(tuple(n for n, x in protocols().items() if x.uses_test_dataset))}, "
                f"this task's protocol is {self.protocol!r}; remove it (or set it to null)",
                "test_dataset",
            )
        if self.test_dataset is not None and self.test_dataset == self.dataset:
            _fail(f"test dataset {self.test_dataset!r} is the training dataset; a "
                  "generalization task is evaluated on another one (the trajectory protocol "
                  "evaluates on the training dataset)", "test_dataset")
        missing = [p for p in PROFILES if p not in self.profiles]
        if missing:
            _fail(
                f"missing profile{'s' if len(missing) > 1 else ''} "
                f"{', '.join(repr(m) for m in missing)}; every task needs "
                f"{', '.join(PROFILES)} (in the task or under defaults.profiles)",
                "profiles",
            )
        for name, prof in self.profiles.items():
            if prof.horizon > MAX_HORIZON:
                _fail(
                    f"horizon {prof.horizon:g} s is longer than {MAX_HORIZON:g} s (a day): the "
                    "datasets hold an hour or a few of demand, and demonstrations and the "
                    "evaluation trajectory keep every vehicle's state at every step, so a "
                    "longer horizon only fills memory; give the simulated seconds you mean",
                    "profiles", name, "horizon",
                )
            steps = prof.horizon / self.step_length
            if not math.isclose(steps, round(steps), rel_tol=0.0, abs_tol=1e-9):
                # A fractional step count would be silently rounded by horizon_steps().
                _fail(
                    f"horizon {prof.horizon:g} s is not a whole number of steps of "
                    f"step_length {self.step_length:g} s",
                    "profiles", name, "horizon",
                )
        if self.paper is not None and self.dataset in DATASETS:
            paper_name = DATASETS[self.dataset].paper_name
            if paper_name and self.paper.column != paper_name:
                _fail(
                    f"column {self.paper.column!r} does not match dataset {self.dataset!r}, "
                    f"whose paper name is {paper_name!r}",
                    "paper", "column",
                )
        return self

    # Equality and hashing follow the configuration only: two tasks with identical
    # settings are equal wherever they were defined (pydantic would compare _source too).
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Task):
            return NotImplemented
        return self.model_dump() == other.model_dump()

    def __hash__(self) -> int:
        return hash(self.config_hash())

    @property
    def source(self) -> str:
        """``"file:line"`` where the task is defined (``"<tasks>"`` if built in Python)."""
        file, line = self._source
        return file if line is None else f"{file}:{line}"

    def profile(self, name: str) -> Profile:
        """Return the budget profile ``name``.

        Raises:
            TaskLookupError: for an unknown profile, with a did-you-mean suggestion.
        """
        try:
            return self.profiles[name]
        except KeyError:
            file, line = self._source
            raise TaskLookupError(
                _unknown_name("profile", name, PROFILES),
                file, line, f"tasks.{self.id}.profiles",
            ) from None

    def horizon_steps(self, profile: str) -> int:
        """Number of simulation steps in the horizon of ``profile``.

        Exact: validation guarantees the horizon is a whole number of steps.
        """
        return round(self.profile(profile).horizon / self.step_length)

    def config_hash(self) -> str:
        """sha256 (hex) of the task's canonical JSON.

        Canonical: ``model_dump(mode="json")`` with sorted keys and no whitespace, so the
        hash depends on the values only (``2`` and ``2.0`` in the YAML give the same hash,
        as do different key orders). Every field counts, the description included; a
        ``test_dataset`` that is not set is left out, so the tasks that predate the field
        keep their hashes (and their stored runs).
        """
        data = self.model_dump(mode="json")
        if data.get("test_dataset") is None:
            data.pop("test_dataset", None)
        blob = json.dumps(
            data, sort_keys=True, separators=(",", ":"),
            ensure_ascii=True, allow_nan=False,
        )
        return hashlib.sha256(blob.encode("ascii")).hexdigest()


class _FileHeader(BaseModel):
    """Top level of the file; tasks, defaults and datasets are validated separately.

    ``base_seed`` is required unless the file ``extends`` another (whose base_seed it
    takes); ``tasks`` may be left out by a file that only declares ``datasets``.
    """

    model_config = _MODEL_CONFIG

    schema_version: int
    extends: str | None = Field(default=None, min_length=1)
    base_seed: int | None = Field(default=None, ge=0)
    datasets: dict[str, Any] = Field(default_factory=dict)
    defaults: dict[str, Any] = Field(default_factory=dict)
    tasks: dict[str, Any] = Field(default_factory=dict)


class _DatasetDecl(BaseModel):
    """One entry under ``datasets:`` (:mod:`benchmark.userdata` documents the contract).

    ``cityflow`` and ``sumo`` are a folder (string) or a mapping of files; the loader checks
    the mapping forms with :class:`_CityflowFiles` / :class:`_SumoFiles`.
    """

    model_config = _MODEL_CONFIG

    cityflow: str | dict[str, Any] | None = None
    sumo: str | dict[str, Any] | None = None
    description: str = ""
    sha256: dict[str, str] | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> _DatasetDecl:
        if (self.cityflow is None) == (self.sumo is None):
            _fail("give exactly one of 'cityflow' (a CityFlow folder, or {roadnet, flow}) "
                  "and 'sumo' (a SUMO folder, or {net, routes, additional, signals})")
        return self


class _CityflowFiles(BaseModel):
    """``cityflow: {roadnet: FILE, flow: FILE}`` (paths relative to the task file)."""

    model_config = _MODEL_CONFIG

    roadnet: str = Field(min_length=1)
    flow: str = Field(min_length=1)


class _SumoFiles(BaseModel):
    """``sumo: {net, routes, additional, signals}`` (paths relative to the task file)."""

    model_config = _MODEL_CONFIG

    net: str = Field(min_length=1)
    routes: str | list[str]
    additional: list[str] = Field(default_factory=list)
    signals: str | None = None


# --------------------------------------------------------------------------------------
# Registry
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TaskRegistry:
    """All tasks of one task file, in file order.

    Attributes:
        path: The file the tasks were read from.
        base_seed: Base of every derived seed (:mod:`benchmark.seeding`).
        schema_version: The file's schema version.
        tasks: Task id -> task, in file order (a file that ``extends`` another: that one's
            tasks first). Treat as read-only.
        datasets: The datasets the file (and the files it extends) declares, id -> spec.
        base: The registry this file extends, or None.
    """

    path: Path
    base_seed: int
    schema_version: int
    tasks: dict[str, Task]
    datasets: dict[str, DatasetSpec] = field(default_factory=dict)
    base: TaskRegistry | None = None

    def shipped(self) -> list[Task]:
        """The tasks of the benchmark's own ``tasks.yaml`` in this registry (all of them for
        that file itself, those of the extended chain for a user's file, none otherwise):
        what the checks of the shipped registry (the ci budget, the pinned task lists) read,
        so that a user's tasks never turn them red."""
        if self.path.resolve() == DEFAULT_TASKS_PATH.resolve():
            return list(self.tasks.values())
        return self.base.shipped() if self.base is not None else []

    def __iter__(self) -> Iterator[Task]:
        return iter(self.tasks.values())

    def __len__(self) -> int:
        return len(self.tasks)

    def __contains__(self, task_id: object) -> bool:
        return task_id in self.tasks

    def ids(self) -> list[str]:
        """Task ids in file order."""
        return list(self.tasks)

    def get(self, task_id: str) -> Task:
        """Return the task ``task_id``.

        Raises:
            TaskLookupError: for an unknown id, with did-you-mean suggestions.
        """
        try:
            return self.tasks[task_id]
        except KeyError:
            raise TaskLookupError(
                _unknown_name("task", task_id, list(self.tasks)), _display_path(self.path)
            ) from None

    def select(self, patterns: Sequence[str] | str | None) -> list[Task]:
        """Tasks whose ids match any of the ``fnmatch`` glob ``patterns``, in file order.

        Matching is case-sensitive; ``*`` also matches ``/``, so ``"hz*"`` selects every HZ
        task and ``"*/trajectory-v0"`` every trajectory task. A pattern without ``/`` also
        selects by dataset: ``"hz1"`` is the same as ``"hz1/*"``. None or an empty list
        selects all tasks (what the CLI does when no task is named); a single string is one
        pattern (not a sequence of one-character patterns).

        Raises:
            TaskLookupError: if some pattern matches no task (naming the pattern, with
                suggestions), because a typo must not silently shrink a benchmark run.
        """
        if isinstance(patterns, str):
            patterns = [patterns]
        if not patterns:
            return list(self.tasks.values())
        chosen: set[str] = set()
        for pattern in patterns:
            globs = [pattern] if "/" in pattern else [pattern, f"{pattern}/*"]
            matched = [t for t in self.tasks if any(fnmatch.fnmatchcase(t, g) for g in globs)]
            if not matched:
                raise TaskLookupError(self._no_match(pattern), _display_path(self.path))
            chosen.update(matched)
        return [task for tid, task in self.tasks.items() if tid in chosen]

    def _no_match(self, pattern: str) -> str:
        # Suggest ids, and the dataset and task-name globs people typically mean.
        datasets = list(dict.fromkeys(t.split("/", 1)[0] for t in self.tasks))
        names = list(dict.fromkeys(t.split("/", 1)[1] for t in self.tasks))
        candidates = [*self.tasks, *(f"{d}/*" for d in datasets), *(f"*/{n}" for n in names)]
        close = _close(pattern, candidates)
        hint = f"; did you mean {_quote_alternatives(close)}?" if close else ";"
        return f"no task matches {pattern!r}{hint} Valid tasks: {', '.join(self.tasks)}"
