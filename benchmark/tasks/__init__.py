"""The task registry: ``tasks.yaml`` parsed into frozen, strictly validated models.

A *task* fixes everything about an experiment except the method (scenario, protocol, expert,
dynamics, metrics and per-profile budgets). Tasks are data, so they are validated as strictly
as code, and every error names the file, the 1-based line and the dotted field path::

    tasks.yaml:12: tasks.hz1/trajectory-v0.profiles.ci.horizn: unknown key 'horizn'; did you mean 'horizon'?

Modules: :mod:`~benchmark.tasks.models` (the pydantic models, the name lists they check
against, :class:`TaskRegistry`, and the errors :class:`TaskConfigError` and
:class:`TaskLookupError` with their "did you mean" messages) and
:mod:`~benchmark.tasks.loader` (reading the YAML file with line-numbered errors:
:func:`load_tasks`). Everything is re-exported here; import from ``benchmark.tasks``.

Importing this package reads no file and imports neither SUMO nor torch nor pandas, so task
validation works on any machine (the CLI's ``list`` and ``validate`` rely on that).
"""

from benchmark.tasks.loader import DEFAULT_TASKS_PATH, load_tasks
from benchmark.tasks.models import (
    EXTRA_DATASETS,
    NGSIM_DATASETS,
    NGSIM_STEP_LENGTH,
    PROFILES,
    SUPPORTED_SCHEMA_VERSIONS,
    TASK_ID_PATTERN,
    Dynamics,
    MetricsSpec,
    PaperRef,
    Profile,
    Task,
    TaskConfigError,
    TaskLookupError,
    TaskRegistry,
    known_datasets,
)

__all__ = [
    "DEFAULT_TASKS_PATH",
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
    "load_tasks",
]
