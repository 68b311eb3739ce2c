"""Atomic file writes: a reader sees the old file or the new one, never a part of either.

Every report, table, figure and collect output goes through here (run folders have their own
atomic rename, :mod:`benchmark.run.store`). The bytes go to a temporary file in the target's
own folder (same filesystem, so the rename is atomic), are fsynced, and the temporary file is
renamed over the target. A crash, a SIGKILL or a full disk part-way leaves the previous file
whole and at most a hidden ``.<name>.tmp-*`` file beside it, which the next write of the same
target removes.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path to write ``path``'s new content to; renamed over ``path`` when the
    block ends without an exception (and removed if it raises).

    The writer (``DataFrame.to_parquet``, ``Figure.savefig``...) must be given the file
    format explicitly: the temporary name ends in ``.tmp-<id>``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f".{path.name}.tmp-*"):  # left by a killed writer
        with contextlib.suppress(OSError):
            stale.unlink()
    tmp = path.parent / f".{path.name}.tmp-{uuid.uuid4().hex[:8]}"
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write(path: Path, data: bytes | str) -> Path:
    """Write ``data`` (text as UTF-8 with ``\\n`` line ends) to ``path`` atomically."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_path(path) as tmp:
        tmp.write_bytes(raw)
    return Path(path)
