"""Measure the shape of the code from its own imports (issue #21): import cycles, imports of
project modules inside functions, the harness importing plugins, plugins importing each
other, and the largest files. Reads the source with ``ast``; runs nothing of the project.

    python scripts/house_metrics.py            # the summary
    python scripts/house_metrics.py --list     # and every function-local import, with its line

Cycles are strongly connected components of the module graph (an edge per import that runs:
``if TYPE_CHECKING:`` blocks are left out), once over top-level imports only and once with
function-local imports included.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("benchmark", "methods")


def module_file(name: str) -> Path | None:
    """The file of project module ``name`` (self-contained, so the script also measures old
    checkouts: ``python scripts/house_metrics.py --root OLD_CHECKOUT``)."""
    parts = name.split(".")
    if parts[0] not in PACKAGES:
        return None
    base = ROOT.joinpath(*parts)
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node except the bodies of ``if TYPE_CHECKING:`` blocks."""
    out: list[ast.AST] = []
    todo = [tree]
    while todo:
        node = todo.pop()
        out.append(node)
        test = getattr(node, "test", None)
        if isinstance(node, ast.If) and (
                (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
                or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")):
            todo.extend(node.orelse)
            continue
        todo.extend(ast.iter_child_nodes(node))
    return out


def _imports(path: Path) -> list[tuple[Path, bool, int]]:
    """(imported project file, inside a function?, line) for every import that runs."""
    tree = ast.parse(path.read_bytes())
    rel = path.relative_to(ROOT).with_suffix("").parts
    package = list(rel if path.name == "__init__.py" else rel[:-1])
    if package and package[-1] == "__init__":
        package.pop()
    local_nodes: set[int] = set()
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            for n in ast.walk(fn):
                if n is not fn:
                    local_nodes.add(id(n))
    out: list[tuple[Path, bool, int]] = []
    for node in _runtime_nodes(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package[: len(package) - (node.level - 1)] if node.level > 1 else package
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        for name in names:
            f = module_file(name) if name else None
            if f is not None and f.resolve() != path.resolve():
                out.append((f.resolve(), id(node) in local_nodes, node.lineno))
    return out


def _sccs(graph: dict[Path, set[Path]]) -> list[list[Path]]:
    """Strongly connected components with more than one file (Tarjan)."""
    index: dict[Path, int] = {}
    low: dict[Path, int] = {}
    stack: list[Path] = []
    on: set[Path] = set()
    out: list[list[Path]] = []
    counter = [0]

    def visit(v: Path) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--list", action="store_true", help="print every function-local import")
    ap.add_argument("--root", type=Path, default=None,
                    help="checkout to measure (default: this one)")
    args = ap.parse_args()
    global ROOT
    ROOT = (args.root or ROOT).resolve()
    files = sorted([*(ROOT / "benchmark").rglob("*.py"), *(ROOT / "methods").glob("*.py")])
    top: dict[Path, set[Path]] = defaultdict(set)
    full: dict[Path, set[Path]] = defaultdict(set)
    local: list[tuple[Path, int, Path]] = []
    for f in files:
        for dep, inside, line in _imports(f):
            full[f.resolve()].add(dep)
            if inside:
                local.append((f, line, dep))
            else:
                top[f.resolve()].add(dep)
    rel = lambda p: p.relative_to(ROOT).as_posix()  # noqa: E731
    methods = (ROOT / "methods").resolve()
    harness_to_plugins = [(rel(a), rel(b)) for a, deps in full.items() for b in deps
                          if not a.is_relative_to(methods) and b.is_relative_to(methods)]
    plugin_to_plugin = [(rel(a), rel(b)) for a, deps in full.items() for b in deps
                        if a.is_relative_to(methods) and b.is_relative_to(methods)
                        and b.name != "__init__.py"]
    print(f"files: {len(files)} ({sum(len(f.read_text().splitlines()) for f in files)} lines)")
    for label, graph in (("top-level imports", top), ("all imports", full)):
        cyc = _sccs(graph)
        print(f"cycles over {label}: {len(cyc)}")
        for c in cyc:
            print("   ", " <-> ".join(rel(p) for p in c))
    by_file: dict[str, int] = defaultdict(int)
    for f, _, _ in local:
        by_file[rel(f)] += 1
    print(f"function-local imports of project modules: {len(local)} in {len(by_file)} files "
          f"({', '.join(f'{k} {v}' for k, v in sorted(by_file.items(), key=lambda kv: -kv[1])[:6])})")
    if args.list:
        for f, line, dep in local:
            print(f"    {rel(f)}:{line} -> {rel(dep)}")
    print(f"harness modules importing methods/: {len(harness_to_plugins)} {harness_to_plugins}")
    print(f"plugins importing other plugin files: {len(plugin_to_plugin)} {plugin_to_plugin}")
    big = sorted(((len(f.read_text().splitlines()), rel(f)) for f in files), reverse=True)[:8]
    print("largest files:", ", ".join(f"{n} {name}" for name, n in ((b, a) for a, b in big)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
