"""Discovery of method plugins by file path, their validation and their code hashes.

The contract a plugin implements is :mod:`benchmark.api` (``Method``, ``FitContext``, the
policy types). Discovery imports ``methods/[!_]*.py`` files and ``package.module:Class``
strings; a plugin that fails to import is listed as unavailable with its error and never
breaks listing. A plugin's hash covers its file and every project module it imports
(:mod:`benchmark.versioning`), so editing shared learner code invalidates the runs of the
plugins that use it.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmark.api import ROLES, Method, PluginError
from benchmark.protocols import protocol_names
from benchmark.run.spec import slug
from benchmark.tasks import PROFILES
from benchmark.versioning import module_closure

#: The repository's own methods folder.
METHODS_DIR = Path(__file__).resolve().parent.parent / "methods"
#: What a method name may be: it names a results folder, a table row and a CLI argument.
#: A letter or digit first (so never a hidden or ``..`` folder), then letters, digits,
#: spaces and ``-_.+()``; at most :data:`NAME_MAX` characters.
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9 _.+()-]*$"
NAME_MAX = 40
_NAME_RE = re.compile(NAME_PATTERN)


def check_name(name: Any, where: str) -> None:
    """Refuse a method name that is not safe as a folder, row and argument.

    Raises:
        PluginError: naming ``where`` (the plugin's file), the name and the rule it breaks.
    """
    if not isinstance(name, str) or not name.strip():
        raise PluginError(f"{where}: class attribute 'name' must be a non-empty string")
    if len(name) > NAME_MAX:
        raise PluginError(f"{where}: method name {name!r} is {len(name)} characters long; "
                          f"the limit is {NAME_MAX}")
    if not _NAME_RE.match(name) or name != name.strip():
        raise PluginError(
            f"{where}: method name {name!r} is not allowed: it must start with a letter or "
            "digit and hold only letters, digits, spaces and - _ . + ( ) (no leading or "
            "trailing space); rename the class attribute 'name'")


def name_key(name: str) -> str:
    """What two method names must not share: their results folder on a case-insensitive
    file system (the slug, lower-cased)."""
    return slug(name).lower()


# ---------------------------------------------------------------------------------------------
# Discovery
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PluginInfo:
    """A discovered plugin (available or not).

    Attributes:
        name: The method's ``name`` (or the file stem if it failed to import).
        source: File path or ``module:Class`` string.
        cls: The class, or None if unavailable.
        error: Why it is unavailable ("" if available).
        file_hash: sha256 of the plugin file and the ``methods`` modules it imports
            (part of every run's cache key; see :func:`_file_hash`).
    """

    name: str
    source: str
    cls: type[Method] | None
    error: str = ""
    file_hash: str = ""

    @property
    def available(self) -> bool:
        """True if the plugin imported and passed validation."""
        return self.cls is not None

    def require_cls(self) -> type[Method]:
        """The class of an available plugin.

        Raises:
            PluginError: if the plugin is unavailable (with the reason).
        """
        if self.cls is None:
            raise PluginError(f"method {self.name!r} is unavailable: {self.error}")
        return self.cls

    def meta(self) -> dict[str, Any]:
        """Description, citation, parameters and flags for reports."""
        if self.cls is None:
            return {"description": f"unavailable: {self.error}", "cite": "", "notes": "",
                    "params": {}, "reference": False, "tuned": False, "protocols": [],
                    "role": "method", "noise_floor": False,
                    "order": 100, "color": ""}
        return {"description": self.cls.description, "cite": self.cls.cite,
                "notes": self.cls.notes, "reference": self.cls.reference,
                "tuned": self.cls.tuned,
                "listed": self.cls.listed, "role": self.cls.role,
                "noise_floor": self.cls.noise_floor, "order": self.cls.order,
                "color": self.cls.color,
                "protocols": list(self.cls.protocols),
                "params": dataclasses.asdict(self.cls.Params())}


def plugin_dependencies(path: Path) -> list[Path]:
    """The plugin file and every project module it imports, transitively, in a fixed order
    (:func:`benchmark.versioning.module_closure`: read with ``ast``, never imported)."""
    return module_closure(Path(path))


def _file_hash(path: Path) -> str:
    """sha256 of a plugin's code: its file plus every project module it imports.

    Editing ``benchmark/learners/ps_trpo.py`` (or the harness code a run depends on) must
    invalidate the stored runs of every plugin that uses it, though their files did not
    change.
    """
    deps = plugin_dependencies(path)
    if len(deps) == 1:  # imports no project module: the plain sha256 of the file
        return hashlib.sha256(deps[0].read_bytes()).hexdigest()
    h = hashlib.sha256()
    for dep in deps:
        h.update(dep.name.encode() + b"\0" + hashlib.sha256(dep.read_bytes()).digest())
    return h.hexdigest()


def validate_class(cls: type) -> None:
    """Check a plugin class's attributes.

    Raises:
        PluginError: naming the class and the attribute at fault.
    """
    where = f"{cls.__module__}.{cls.__qualname__}"
    if not (inspect.isclass(cls) and issubclass(cls, Method)):
        raise PluginError(f"{where} is not a subclass of benchmark.api.Method")
    try:
        where = f"{inspect.getfile(cls)} ({cls.__qualname__})"
    except (TypeError, OSError):
        pass
    check_name(cls.name, where)
    if not dataclasses.is_dataclass(cls.Params):
        raise PluginError(f"{where}: 'Params' must be a @dataclass")
    known = protocol_names()
    bad = [p for p in cls.protocols if p not in known]
    if bad:
        raise PluginError(f"{where}: unknown protocols {bad}; known: {sorted(known)}")
    if cls.role not in ROLES:
        raise PluginError(f"{where}: 'role' must be one of {', '.join(ROLES)}, not {cls.role!r}")
    bad_profiles = sorted(set(cls.profile_params) - set(PROFILES))
    if bad_profiles:
        raise PluginError(f"{where}: 'profile_params' names unknown profiles {bad_profiles}; "
                          f"known: {', '.join(PROFILES)}")
    if not isinstance(cls.smoke, dict):
        raise PluginError(f"{where}: 'smoke' must be a dict of Params overrides")
    for prof in PROFILES:  # every profile's overrides must name real parameters
        cls.make_params(profile=prof)


def _classes_in(module: Any) -> list[type[Method]]:
    return [obj for obj in vars(module).values()
            if inspect.isclass(obj) and issubclass(obj, Method) and obj is not Method
            and obj.__module__ == module.__name__]


def load_file(path: Path) -> PluginInfo:
    """Import one plugin file; never raises (errors make an unavailable PluginInfo)."""
    path = Path(path).resolve()
    src = str(path)
    try:
        fh = _file_hash(path)
        # Files of the repo's methods/ import as the package ``methods`` so they can share
        # private modules (``from benchmark.learners.ps_trpo import ...``); others get a unique name.
        if path.parent == METHODS_DIR:
            modname = f"methods.{path.stem}"
        else:
            modname = f"learnsim_plugin_{hashlib.sha256(src.encode()).hexdigest()[:10]}_{path.stem}"
        spec = importlib.util.spec_from_file_location(modname, path)
        if spec is None or spec.loader is None:
            raise PluginError(f"cannot import {path}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[modname] = module
        spec.loader.exec_module(module)
        classes = _classes_in(module)
        if len(classes) != 1:
            raise PluginError(f"{path}: expected exactly one Method subclass, found "
                              f"{len(classes)} ({', '.join(c.__name__ for c in classes) or 'none'})")
        validate_class(classes[0])
        return PluginInfo(classes[0].name, src, classes[0], "", fh)
    except Exception as exc:  # any failure: listed as unavailable, with its error
        msg = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exc(limit=3)
        return PluginInfo(path.stem, src, None, f"{msg}\n{tb}" if "Error" in msg else msg,
                          _file_hash(path) if path.is_file() else "")


def load_spec(spec: str) -> PluginInfo:
    """Import an external plugin given as ``package.module:Class``; never raises."""
    try:
        modname, _, clsname = spec.partition(":")
        if not clsname:
            raise PluginError(f"plugin {spec!r}: expected 'package.module:Class'")
        module = importlib.import_module(modname)
        cls = getattr(module, clsname)
        validate_class(cls)
        file = Path(inspect.getfile(cls))
        return PluginInfo(cls.name, spec, cls, "", _file_hash(file))
    except Exception as exc:
        return PluginInfo(spec, spec, None, f"{type(exc).__name__}: {exc}")


def static_names(path: Path) -> set[str] | None:
    """The method names a plugin file declares, read with ``ast`` (never imported): the
    string literals assigned to ``name`` in its top-level classes. None when it cannot be
    told that way (unparsable, or a class whose ``name`` is not a literal): then only an
    import says."""
    import ast

    try:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, SyntaxError, ValueError):
        return None
    names: set[str] = set()
    for node in tree.body:
        if not isinstance(node, ast.ClassDef):
            continue
        for stmt in node.body:
            target = value = None
            if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1:
                target, value = stmt.targets[0], stmt.value
            elif isinstance(stmt, ast.AnnAssign):
                target, value = stmt.target, stmt.value
            if isinstance(target, ast.Name) and target.id == "name":
                if not (isinstance(value, ast.Constant) and isinstance(value.value, str)):
                    return None
                names.add(value.value)
    return names or None


def _files_for(files: list[Path], only: list[str]) -> list[Path]:
    """Of the plugin ``files``, those that may hold one of the methods ``only`` (by
    :func:`static_names`; a file that cannot be read so is kept), or every file if some
    wanted name is found in none (a typo: the full listing gives "did you mean")."""
    want = {name_key(n) for n in only}
    keep, seen = [], set()
    for path in files:
        names = static_names(path)
        keys = {name_key(n) for n in names} if names is not None else None
        if keys is None or keys & want:
            keep.append(path)
            seen |= keys or set()
    return keep if want <= seen else files


def discover(extra: list[str] | None = None, methods_dir: Path | None = None,
             only: list[str] | None = None) -> dict[str, PluginInfo]:
    """All plugins: ``methods_dir/[!_]*.py`` (sorted) plus ``extra`` files or specs.

    ``only`` (method names, as ``run --methods`` gives them) imports only the files that
    may hold those methods (:func:`static_names`) and the ``extra`` ones: a plugin file
    imports its learners, torch among them, about 4 s for the repository's, which a run of
    two reference methods need not pay. The names in ``only`` are still checked for clashes
    with every file that declares one of them.

    Two plugins whose names share a results folder (equal after :func:`name_key`: the same
    slug, ignoring case) cannot both be kept. Among the ``methods_dir`` files the second is
    listed unavailable with the reason; an ``extra`` plugin (``--plugin``) that clashes with
    any other is an error, since the user asked for it by name and must not silently get
    the built-in one instead.

    Raises:
        PluginError: for an ``extra`` path that does not exist or is a folder, or an
            ``extra`` plugin whose name clashes with another plugin's.

    Returns:
        name -> PluginInfo.
    """
    folder = methods_dir or METHODS_DIR
    extras: list[PluginInfo] = []
    for item in extra or []:
        if item.endswith(".py") or "/" in item or Path(item).exists():
            path = Path(item)
            if not path.exists():
                raise PluginError(f"--plugin {item!r}: no such file (give a plugin .py file "
                                  "or an importable 'package.module:Class')")
            if not path.is_file():
                raise PluginError(f"--plugin {item!r} is a folder, not a plugin file: name "
                                  "each plugin's .py file (e.g. --plugin my_methods/my_method.py)")
            extras.append(load_file(path))
        else:
            extras.append(load_spec(item))
    files = sorted(folder.glob("[!_]*.py"))
    if only:  # the extra plugins are imported anyway: only the other names are looked for
        given = {name_key(e.name) for e in extras}
        rest = [n for n in only if name_key(n) not in given]
        files = _files_for(files, rest) if rest else []
    # methods_dir's files first, so that a clash is the explicit plugin's error.
    infos = [(load_file(p), False) for p in files] + [(e, True) for e in extras]
    out: dict[str, PluginInfo] = {}
    keys: dict[str, str] = {}  # name_key -> name in ``out``
    for info, explicit in infos:
        key = name_key(info.name)
        if key in keys:
            first = out[keys[key]]
            same = "the same name" if first.name == info.name else (
                f"a name that shares its results folder ({first.name!r} vs {info.name!r}: "
                "equal ignoring case)")
            why = (f"{info.source}: method name {info.name!r} clashes with {first.source}: "
                   f"{same}; rename the class attribute 'name' of one of them")
            if explicit:
                raise PluginError(why)
            out[f"{info.name} ({info.source})"] = PluginInfo(info.name, info.source, None,
                                                             why, info.file_hash)
            continue
        keys[key] = info.name
        out[info.name] = info
    return out


def get_plugin(name: str, plugins: dict[str, PluginInfo]) -> PluginInfo:
    """Look up an available plugin by name, with "did you mean" and unavailability reasons."""
    info = plugins.get(name)
    if info is None:
        lower = {k.lower(): k for k in plugins}
        if name.lower() in lower:
            info = plugins[lower[name.lower()]]
    if info is None:
        close = difflib.get_close_matches(name, list(plugins), n=3)
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise PluginError(f"unknown method {name!r}.{hint} Known: {', '.join(plugins)}.")
    if not info.available:
        raise PluginError(f"method {name!r} is unavailable: {info.error}")
    return info
