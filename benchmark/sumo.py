"""Lazy access to SUMO (libsumo, sumolib and the command-line tools from PyPI).

Nothing else in the harness imports libsumo at module level: validation, listing and reporting
must work where SUMO is missing or broken, and only the code paths that simulate call
:func:`libsumo` and get a clear error there.
"""

from __future__ import annotations

import functools
import os
import shutil
import warnings
from pathlib import Path
from types import ModuleType


class SumoUnavailableError(RuntimeError):
    """SUMO (libsumo / sumolib / netconvert) cannot be imported or found."""


_INSTALL_HINT = (
    "Install the simulator from PyPI into this environment: "
    "`pip install eclipse-sumo==1.28.0 libsumo==1.28.0 sumolib==1.28.0` "
    "(or `pip install -e .` in the repository, which pins them)."
)


@functools.cache
def libsumo() -> ModuleType:
    """Import and return the libsumo module (one simulation per process).

    Raises:
        SumoUnavailableError: if libsumo cannot be imported, with the cause and the fix.
    """
    try:
        with warnings.catch_warnings():
            # libsumo 1.28 was built against Arrow 23 and warns beside a newer pyarrow; the
            # warning is about an optional parquet output we never use.
            warnings.simplefilter("ignore")
            import libsumo as _libsumo
    except Exception as exc:  # ImportError, or a broken shared library (OSError)
        raise SumoUnavailableError(f"cannot import libsumo ({exc!r}). {_INSTALL_HINT}") from exc
    return _libsumo


@functools.cache
def sumolib() -> ModuleType:
    """Import and return sumolib.

    Raises:
        SumoUnavailableError: if sumolib cannot be imported.
    """
    try:
        import sumolib as _sumolib
    except Exception as exc:
        raise SumoUnavailableError(f"cannot import sumolib ({exc!r}). {_INSTALL_HINT}") from exc
    return _sumolib


@functools.cache
def sumo_home() -> Path:
    """Return SUMO_HOME: the environment variable if set, else the eclipse-sumo package."""
    env = os.environ.get("SUMO_HOME")
    if env and Path(env).is_dir():
        return Path(env)
    try:
        import sumo as _sumo
    except Exception as exc:
        raise SumoUnavailableError(f"cannot find SUMO_HOME ({exc!r}). {_INSTALL_HINT}") from exc
    return Path(_sumo.SUMO_HOME)


def tool(name: str) -> str:
    """Return the path of a SUMO command-line tool such as ``netconvert``.

    Raises:
        SumoUnavailableError: if the tool is not found.
    """
    cand = sumo_home() / "bin" / name
    if cand.is_file():
        return str(cand)
    # Importing libsumo points SUMO_HOME at the `sumo-data` package when that is installed
    # (libsumo 1.28 does so if SUMO_HOME is unset): data files only, no bin/. The tools then
    # live in the eclipse-sumo package.
    try:
        import sumo as _sumo

        cand = Path(_sumo.SUMO_HOME) / "bin" / name
        if cand.is_file():
            return str(cand)
    except Exception:  # noqa: BLE001 - fall through to PATH and the clear error below
        pass
    found = shutil.which(name)
    if found:
        return found
    raise SumoUnavailableError(f"SUMO tool {name!r} not found under {sumo_home()}. {_INSTALL_HINT}")


@functools.cache
def sumo_version() -> str:
    """Return the SUMO version string, e.g. ``"1.28.0"`` (or ``"unavailable"``)."""
    try:
        from importlib.metadata import version

        return version("eclipse-sumo")
    except Exception:
        return "unavailable"
