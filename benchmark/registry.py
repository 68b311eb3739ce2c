"""Registries that are folders: every module of a package folder that declares an entry is an
entry, plus files named in an environment variable, so adding a protocol or an expert is
one new file (no list to edit), and a user's own file can join without touching the repo.

Entries are loaded by file, not by ``import`` statements, so the import closure of one entry
(:mod:`benchmark.versioning`) never runs through the registry into its siblings.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import TypeVar

T = TypeVar("T")


class RegistryError(RuntimeError):
    """A registry file is missing, broken or declares a duplicate entry."""


def extra_files(env_var: str) -> list[Path]:
    """Files (or folders of ``*.py`` files) listed in ``env_var``, ``os.pathsep``-separated.

    Raises:
        RegistryError: naming the variable and the entry that does not exist.
    """
    out: list[Path] = []
    for item in filter(None, os.environ.get(env_var, "").split(os.pathsep)):
        p = Path(item).expanduser()
        if p.is_dir():
            out.extend(sorted(p.glob("[!_]*.py")))
        elif p.is_file() and p.suffix == ".py":
            out.append(p)
        else:
            raise RegistryError(f"{env_var}: {item!r} is not a .py file or a folder of them; "
                                f"fix or unset {env_var}")
    return out


def _load_file(path: Path) -> ModuleType:
    name = f"learnsim_entry_{hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:10]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise RegistryError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise RegistryError(f"{path}: {type(exc).__name__}: {exc}") from exc
    return module


def entry_modules(package: str, folder: Path, env_var: str, attr: str) -> list[ModuleType]:
    """The modules of ``package`` (files in ``folder``) and of ``env_var`` that define ``attr``.

    Args:
        package: Dotted package name (``benchmark.protocols``).
        folder: Its folder.
        env_var: Variable listing extra files or folders.
        attr: The attribute that makes a module an entry (``PROTOCOL``, ``EXPERTS``).
    """
    modules = [importlib.import_module(f"{package}.{p.stem}")
               for p in sorted(folder.glob("[!_]*.py"))]
    modules += [_load_file(p) for p in extra_files(env_var)]
    return [m for m in modules if hasattr(m, attr)]


def lookup(kind: str, name: str, entries: Mapping[str, T],
           listed: Sequence[str] | None = None) -> T:
    """``entries[name]``, or a KeyError with a "did you mean" hint and the known names
    (``listed`` gives their order in the message; default: the mapping's).

    Raises:
        KeyError: ``unknown <kind> 'name'. Did you mean ...? Known: ...``.
    """
    if name in entries:
        return entries[name]
    close = difflib.get_close_matches(name, list(entries), n=3)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    known = ", ".join(listed if listed is not None else entries)
    raise KeyError(f"unknown {kind} {name!r}.{hint} Known: {known}.")
