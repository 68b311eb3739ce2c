"""Shared pytest fixtures and the SUMO availability gate.

Tests that need the simulator carry ``@pytest.mark.sumo``; where libsumo cannot be imported
they are skipped with the import error as the reason, so the rest of the suite still runs on
machines without SUMO.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator
from pathlib import Path

import pytest

from benchmark import sumo as _sumo
from benchmark.env.make import build
from benchmark.scenario import Scenario


@functools.cache
def libsumo_unavailable_reason() -> str | None:
    """Why libsumo cannot be imported here, or None if it can (checked once per session)."""
    try:
        _sumo.libsumo()
    except _sumo.SumoUnavailableError as exc:
        return str(exc)
    return None


#: The tiers `nox -s quick` runs without SUMO (its QUICK_TESTS), relative to tests/.
QUICK_TIERS = ("unit", "contract")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--after-quick", action="store_true",
        help="deselect what `nox -s quick` has run: the tests of tests/unit and "
             "tests/contract without the sumo marker (CI runs quick first; their SUMO twins "
             "and every other tier still run)")


def _rel(item: pytest.Item) -> Path:
    """A test's file, relative to tests/."""
    return Path(str(item.path)).relative_to(Path(__file__).parent)


def _ran_in_quick(item: pytest.Item) -> bool:
    return _rel(item).parts[0] in QUICK_TIERS and item.get_closest_marker("sumo") is None


#: The test files that take longest (measured with --durations, session 16: together about
#: half of the integration tier's time), run first. pytest-xdist's ``--dist loadfile`` hands
#: out whole files in collection order, so a long file collected last keeps one worker busy
#: while the other idles; longest first is the classic fix. Only the order changes: a file
#: renamed away from this list just runs in its alphabetical place.
HEAVY_FIRST = ("integration/test_store_integrity.py", "integration/test_cli.py",
               "integration/test_site.py", "integration/test_crash.py",
               "integration/test_runner.py", "integration/test_plugin_boundary.py",
               "integration/test_backends.py")


def _heavy_rank(item: pytest.Item) -> int:
    rel = _rel(item).as_posix()
    return HEAVY_FIRST.index(rel) if rel in HEAVY_FIRST else len(HEAVY_FIRST)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Deselect what quick ran (``--after-quick``); put the longest files first
    (:data:`HEAVY_FIRST`); skip ``sumo``-marked tests, with the reason, when libsumo cannot
    be imported."""
    if config.getoption("--after-quick"):
        done = [item for item in items if _ran_in_quick(item)]
        if done:
            config.hook.pytest_deselected(items=done)
            items[:] = [item for item in items if not _ran_in_quick(item)]
    items.sort(key=_heavy_rank)  # stable: each file's own order, and the rest's, is kept
    sumo_items = [item for item in items if item.get_closest_marker("sumo") is not None]
    # Only import libsumo when a selected test needs it (it is slow to load and noisy).
    reason = libsumo_unavailable_reason() if sumo_items else None
    if reason is None:
        return
    marker = pytest.mark.skip(reason=f"SUMO unavailable: {reason}")
    for item in sumo_items:
        item.add_marker(marker)


@pytest.fixture(scope="session")
def tiny_scenario() -> Scenario:
    """The built ``tiny`` scenario (synthetic 1x1 intersection, 80 vehicles, 4 min)."""
    reason = libsumo_unavailable_reason()
    if reason is not None:
        pytest.skip(f"SUMO unavailable: {reason}")
    # Building converts with SUMO's netconvert (cached after the first time).
    return build("tiny")


@contextlib.contextmanager
def _process_state_restored() -> Iterator[None]:
    """Undo the process-wide settings that ``benchmark.run.worker.execute`` makes when a test runs
    it in this process (SIGALRM handler and timer, global numpy seed, torch threads)."""
    import signal

    import numpy as np

    handler = signal.getsignal(signal.SIGALRM)
    np_state = np.random.get_state()
    try:
        import torch

        threads = torch.get_num_threads()
    except ImportError:  # pragma: no cover
        torch, threads = None, 0
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, handler)
        np.random.set_state(np_state)
        if torch is not None:
            torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def restore_process_state() -> Iterator[None]:
    """Module-wide :func:`_process_state_restored` (for modules that call ``execute``)."""
    with _process_state_restored():
        yield


@pytest.fixture
def restore_process_state_each() -> Iterator[None]:
    """Per-test :func:`_process_state_restored`."""
    with _process_state_restored():
        yield
