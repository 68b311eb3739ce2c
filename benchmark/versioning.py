"""Code hashes that key caches and run configurations, derived from the code's own imports.

A cached artifact is only valid for the code that made it. Instead of version numbers that
someone must remember to bump, or hand-kept file lists that drift, the harness hashes the
*import closure* of the module that produces a result (as benchopt keys results on the
solver file): every project module (``benchmark.*``, ``methods.*``) it imports, directly or
through others, read from the source with ``ast`` (imports inside functions included), never
by importing it. Editing the environment therefore invalidates the cached demonstrations and
every stored run; editing the report code invalidates nothing, because no producer imports it.

Registries (protocols, experts, plugins) load their entries by file, not by import
statement, so a closure never runs through a registry into its siblings: a trajectory run
does not depend on the reward protocols' code.
"""

from __future__ import annotations

import ast
import functools
import hashlib
from collections.abc import Iterable
from pathlib import Path

#: The repository root: the folder that holds the ``benchmark`` and ``methods`` packages.
ROOT = Path(__file__).resolve().parent.parent
#: Top-level packages whose modules count as project code.
PROJECT_PACKAGES: tuple[str, ...] = ("benchmark", "methods")


def module_file(name: str) -> Path | None:
    """The source file of project module ``name`` (``benchmark.env.core``), or None."""
    parts = name.split(".")
    if parts[0] not in PROJECT_PACKAGES:
        return None
    base = ROOT.joinpath(*parts)
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _module_name(path: Path) -> str | None:
    """Dotted name of a file below :data:`ROOT` (None outside it)."""
    try:
        rel = path.resolve().relative_to(ROOT)
    except ValueError:
        return None
    parts = list(rel.with_suffix("").parts)
    if parts and parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts) if parts else None


def _with_packages(name: str) -> list[Path]:
    """The module's file and the ``__init__.py`` of every package above it (importing
    ``a.b.c`` runs ``a/__init__.py`` and ``a/b/__init__.py`` first)."""
    parts = name.split(".")
    out = [module_file(".".join(parts[:i])) for i in range(1, len(parts) + 1)]
    return [p for p in out if p is not None]


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node of ``tree`` except the bodies of ``if TYPE_CHECKING:`` blocks (imports
    there only serve type checkers; they never run)."""
    out: list[ast.AST] = []
    todo = [tree]
    while todo:
        node = todo.pop()
        out.append(node)
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            todo.extend(node.orelse)
            continue
        todo.extend(ast.iter_child_nodes(node))
    return out


@functools.cache
def direct_imports(path: Path) -> tuple[Path, ...]:
    """Project modules that the file at ``path`` imports anywhere in its source.

    A file that does not parse imports nothing (its own bytes are still hashed), so a broken
    plugin still gets a hash.
    """
    try:
        tree = ast.parse(path.read_bytes())
    except (OSError, SyntaxError, ValueError):
        return ()
    me = _module_name(path) or ""
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found: list[Path] = []
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.extend(_with_packages(alias.name))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = package.split(".") if package else []
                anchor = anchor[: len(anchor) - (node.level - 1)] if node.level > 1 else anchor
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            else:
                base = node.module or ""
            if not base or base.split(".")[0] not in PROJECT_PACKAGES:
                continue
            found.extend(_with_packages(base))
            for alias in node.names:  # `from benchmark.learners import npmlp`: a submodule
                sub = module_file(f"{base}.{alias.name}")
                if sub is not None:
                    found.append(sub)
    me_path = path.resolve()
    return tuple(dict.fromkeys(p.resolve() for p in found if p.resolve() != me_path))


def module_closure(*paths: Path) -> list[Path]:
    """The files at ``paths`` and every project module they import, transitively (sorted,
    the given files first in their order)."""
    start = [Path(p).resolve() for p in paths]
    seen: dict[Path, None] = dict.fromkeys(start)
    todo = list(start)
    while todo:
        for dep in direct_imports(todo.pop()):
            if dep not in seen:
                seen[dep] = None
                todo.append(dep)
    return start + sorted(p for p in seen if p not in start)


def _label(path: Path) -> str:
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return path.name


def hash_files(paths: Iterable[Path]) -> str:
    """sha256 prefix over files, their repository-relative names included."""
    h = hashlib.sha256()
    for p in paths:
        h.update(_label(p).encode() + b"\0")
        h.update(p.read_bytes() if p.is_file() else b"<missing>")
    return h.hexdigest()[:12]


def closure_hash(*paths: Path) -> str:
    """:func:`hash_files` over the import closure of ``paths``: the key of what they make."""
    return hash_files(module_closure(*paths))


def module_hash(*names: str) -> str:
    """:func:`closure_hash` of project modules given by dotted name."""
    files = [module_file(n) for n in names]
    missing = [n for n, f in zip(names, files, strict=True) if f is None]
    if missing:
        raise ValueError(f"not a project module: {', '.join(missing)}")
    return closure_hash(*[f for f in files if f is not None])
