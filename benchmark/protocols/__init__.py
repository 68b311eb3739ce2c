"""Protocols: how a fitted method is scored, one module per protocol, found by the registry.

Every module of this folder that defines ``PROTOCOL`` (a
:class:`~benchmark.protocols.base.Protocol`) is a protocol; so is every file or folder listed
in ``LEARNSIM_PROTOCOL_PATH`` (``os.pathsep``-separated). Adding a protocol is one new file
plus the tasks that use it in ``tasks.yaml``:

* :mod:`~benchmark.protocols.trajectory` -- imitate the expert's trajectories (paper Table 1);
* :mod:`~benchmark.protocols.reward_recovery` -- score by the true reward (Table 2);
* :mod:`~benchmark.protocols.dynamics_transfer` -- the same after the dynamics change (Table 3).

The entry modules are imported on first use, not when this package is, so that importing
the task models stays free of SUMO and torch.
"""

from __future__ import annotations

from pathlib import Path

from benchmark.protocols.base import Evaluation, PaperTable, Protocol, ProtocolRun
from benchmark.registry import RegistryError, entry_modules, lookup

#: Extra protocol files or folders, ``os.pathsep``-separated.
PROTOCOL_PATH_ENV = "LEARNSIM_PROTOCOL_PATH"

_FOLDER = Path(__file__).resolve().parent
_cache: dict[str, dict[str, Protocol]] = {}


def protocols() -> dict[str, Protocol]:
    """Every registered protocol, by name, in report order (loaded once per process).

    Raises:
        RegistryError: a duplicate name or a broken extra file.
    """
    if "all" not in _cache:
        found: dict[str, Protocol] = {}
        for module in entry_modules(__name__, _FOLDER, PROTOCOL_PATH_ENV, "PROTOCOL"):
            p: Protocol = module.PROTOCOL
            if p.name in found:
                raise RegistryError(f"{getattr(module, '__file__', module.__name__)}: "
                                    f"protocol {p.name!r} is defined twice")
            found[p.name] = p
        _cache["all"] = dict(sorted(found.items(), key=lambda kv: (kv[1].order, kv[0])))
    return _cache["all"]


def protocol_names() -> list[str]:
    """Names of every registered protocol, in report order."""
    return list(protocols())


def get_protocol(name: str) -> Protocol:
    """Look up a protocol by name, with a "did you mean" hint."""
    return lookup("protocol", name, protocols())


def reset_registry() -> None:
    """Forget the loaded protocols (tests that change ``LEARNSIM_PROTOCOL_PATH``)."""
    _cache.clear()


__all__ = ["PROTOCOL_PATH_ENV", "Evaluation", "PaperTable", "Protocol", "ProtocolRun",
           "get_protocol", "protocol_names", "protocols", "reset_registry"]
