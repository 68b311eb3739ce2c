"""Code hashes that key caches and run configurations.

A cached artifact is only valid for the code that made it. Instead of version numbers that
someone must remember to bump, the harness hashes the source files that determine a result
(as benchopt keys results on the solver file): editing the environment invalidates the
cached demonstrations and every stored run; editing the report code invalidates nothing.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

_PKG = Path(__file__).resolve().parent
_METHODS = _PKG.parent / "methods"

#: Files whose code determines recorded demonstrations.
DEMO_CODE = ("env/core.py", "demos.py", "experts.py", "scenario.py", "convert.py")
#: Files whose code determines a trajectory run's metrics (on top of the plugin's own code).
TRAJECTORY_CODE = DEMO_CODE + ("evaluate.py", "metrics.py", "plugins.py")
#: Files whose code determines a reward-protocol run: the hand-crafted reward, the
#: reward-optimal expert and the protocols' training/scoring on top of the above.
EVAL_CODE = TRAJECTORY_CODE + ("reward.py", "protocols.py")


def eval_code(protocol: str) -> tuple[str, ...]:
    """The harness files a run of ``protocol`` depends on.

    Trajectory runs never call the reward code, so fixing the hand-crafted reward (or the
    reward-optimal expert) must not throw away hours of stored CFM calibrations.
    """
    return TRAJECTORY_CODE if protocol == "trajectory" else EVAL_CODE


def _hash_files(root: Path, files: tuple[str, ...]) -> str:
    """sha256 prefix over ``files`` below ``root``, names included (missing files count)."""
    h = hashlib.sha256()
    for rel in files:
        p = root / rel
        h.update(rel.encode())
        h.update(p.read_bytes() if p.is_file() else b"<missing>")
    return h.hexdigest()[:12]


@functools.cache
def code_hash(files: tuple[str, ...]) -> str:
    """sha256 prefix over the given files of the ``benchmark`` package (missing files count)."""
    return _hash_files(_PKG, files)


#: The shared learner modules the harness itself trains with (the reward-optimal expert:
#: behavioural cloning warm start, then PS-TRPO on the hand-crafted reward), with every
#: ``methods`` module they import (tests/test_versioning.py checks the list is closed).
EXPERT_TRAINER_CODE = ("_action.py", "_learned.py", "_nets.py", "_npmlp.py", "_ps_trpo.py")


@functools.cache
def methods_code_hash(files: tuple[str, ...] = EXPERT_TRAINER_CODE) -> str:
    """sha256 prefix over files of the ``methods`` folder, as :func:`code_hash`."""
    return _hash_files(_METHODS, files)
