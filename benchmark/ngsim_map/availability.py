"""Whether a task's NGSIM data is here: a task with the ``ngsim`` expert needs the CSV.

A task with the ``ngsim`` expert is runnable only where the NGSIM CSV is
(``LEARNSIM_NGSIM_CSV``); otherwise :func:`ngsim_task_unavailable_reason` says so, followed
by the download help. Nothing here reads the file or imports SUMO, so listing tasks stays
instant.
"""

from __future__ import annotations

import os
from typing import Any

from benchmark.ngsim import NgsimDataMissing, resolve_ngsim_path
from benchmark.ngsim_map.mapping import NGSIM_EXPERT

# ---------------------------------------------------------------------------------------------
# Tasks
# ---------------------------------------------------------------------------------------------


def is_ngsim_task(task: Any) -> bool:
    """Whether a task's demonstrations are the NGSIM records."""
    return getattr(task, "expert", None) == NGSIM_EXPERT


def ngsim_task_unavailable_reason(task: Any, path: str | os.PathLike[str] | None = None) -> str:
    """Why a task cannot run here ("" when it can).

    Only tasks with the ``ngsim`` expert depend on data outside the repository: they are
    available when the NGSIM CSV is found (``path``, else :data:`NGSIM_ENV_VAR`), and
    otherwise the reason says what is missing followed by :data:`DOWNLOAD_HELP`. The file is
    not read here (listing stays instant); a malformed file fails the run that reads it.
    """
    if not is_ngsim_task(task):
        return ""
    try:
        resolve_ngsim_path(path)
    except NgsimDataMissing as exc:
        return str(exc)
    return ""
