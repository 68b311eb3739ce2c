"""Test plugin: one way of crossing the plugin boundary per ``mode`` (tests/integration/
test_plugin_boundary.py), each of which the harness must contain and record.

Modes: ``overspend`` (drives the training env ten times its budget, swallowing whatever the
harness raises), ``peek`` (drives it three steps), ``chdir`` (changes the working directory, then fails), ``child`` (starts a
long-lived child process, pid in ``artifacts/child.pid``), ``thread`` (leaves a non-daemon
thread sleeping), ``memory`` (holds 200 MB, then raises MemoryError), ``none_action`` and
``string_action`` (the policy returns None, or text). Any other mode: a well-behaved run.
The policy otherwise drives every vehicle at 1 m/s.
"""

from __future__ import annotations

import os
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmark.api import FitContext, Method


class _Policy:
    def __init__(self, mode: str) -> None:
        self.mode = mode

    def act(self, obs: np.ndarray, ids: list[str]) -> Any:
        if self.mode == "none_action":
            return None
        if self.mode == "string_action" and ids:
            return ["fast"] * len(ids)
        return np.full(len(ids), 1.0)


class Misbehaving(Method):
    name = "Test-Misbehaving"
    description = "Test plugin: crosses the plugin boundary in the way its mode names."
    listed = False

    @dataclass
    class Params:
        mode: str = "fine"
        """What to do wrong (see the module docstring)."""
        tags: frozenset[str] = field(default_factory=lambda: frozenset({"a", "b", "c", "d"}))
        """An unordered parameter: its configuration hash must not depend on the process."""

    def fit(self, ctx: FitContext) -> None:
        mode = self.params.mode
        work = Path(ctx.workdir)
        if mode == "overspend":
            env = ctx.make_env()
            try:
                ids, _ = env.reset()
                for _ in range(10 * ctx.budget):
                    try:
                        ids = env.step(np.full(len(ids), 1.0)).ids
                    except Exception:  # noqa: BLE001 - swallowing the harness's error is the point
                        break
                    if env.done:
                        ids, _ = env.reset()
            finally:
                env.close()
        elif mode == "peek":
            env = ctx.make_env()
            try:
                ids, _ = env.reset()
                for _ in range(3):
                    ids = env.step(np.full(len(ids), 1.0)).ids
            finally:
                env.close()
        elif mode == "chdir":
            os.chdir("/")
            raise RuntimeError("failed after chdir (test plugin)")
        elif mode == "child":
            proc = subprocess.Popen(["sleep", "600"])
            (work / "child.pid").write_text(str(proc.pid))
        elif mode == "thread":
            threading.Thread(target=time.sleep, args=(3600,), name="leftover",
                             daemon=False).start()
        elif mode == "memory":
            hold = np.ones(25_000_000)  # 200 MB the traceback keeps alive
            raise MemoryError(f"test plugin holding {hold.nbytes // 2**20} MiB")

    def policy(self) -> _Policy:
        return _Policy(self.params.mode)
