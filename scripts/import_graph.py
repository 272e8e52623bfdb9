"""The import graph of ``mjav/`` and ``train/``: edges between their modules, cycles, and layering faults.

    python scripts/import_graph.py              # package-level edges, then any cycle or mjav -> train import
    python scripts/import_graph.py --modules    # module-level edges instead

Reads the sources with ``ast`` (nothing is imported). Every ``import`` counts, at module level or
deferred inside a function: a deferred import still runs, so a cycle through one is still a cycle
(it only hides the order problem until the function is called). Exit status 1 when there is a cycle
between modules or a module of ``mjav`` imports ``train`` (``tests/test_import_graph.py`` runs this).
"""
from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mjav", "train")


def module_name(path: Path, root: Path = ROOT) -> str:
    """``mjav/rl/ppo.py`` -> ``mjav.rl.ppo``; a package's ``__init__.py`` -> the package."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules(root: Path = ROOT) -> dict[str, Path]:
    """Every module of PACKAGES under ``root`` (``assets`` data folders hold no code)."""
    out = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            out[module_name(path, root)] = path
    return out


def _resolve(target: str, known: dict[str, Path]) -> str | None:
    """The longest known module that ``target`` (``a.b.c`` or ``a.b:c``) names, or None outside PACKAGES."""
    parts = target.split(".")
    while parts:
        name = ".".join(parts)
        if name in known:
            return name
        parts.pop()
    return None


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The modules of PACKAGES that module ``name`` imports (module level and deferred)."""
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".")
                anchor = anchor if is_package else anchor[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{a.name}" for a in node.names] + [base]
        for target in targets:
            found = _resolve(target, known)
            if found is not None and found != name:
                out.add(found)
                break
    return out


def module_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """module -> the modules of PACKAGES it imports."""
    known = modules(root)
    return {name: imports(name, path, known) for name, path in known.items()}


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Edges between packages (``mjav.rl.ppo`` -> ``mjav.envs.vec`` is ``mjav.rl -> mjav.envs``)."""
    def package(module: str) -> str:
        parts = module.split(".")
        return ".".join(parts[:2]) if len(parts) > 2 or (len(parts) == 2 and parts[0] == "mjav"
                                                          and (ROOT / "mjav" / parts[1]).is_dir()) else parts[0]

    out: dict[str, set[str]] = defaultdict(set)
    for src, dsts in graph.items():
        for dst in dsts:
            if package(src) != package(dst):
                out[package(src)].add(package(dst))
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(max(10_000, sys.getrecursionlimit()))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def layering_faults(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Every (mjav module, train module) import: the library must not import the scripts."""
    return sorted((src, dst) for src, dsts in graph.items() if src.split(".")[0] == "mjav"
                  for dst in dsts if dst.split(".")[0] == "train")


def main(argv: list[str] | None = None) -> int:
    """Print the edges, then the cycles and layering faults; 1 if there are any."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--modules", action="store_true", help="module-level edges instead of package-level")
    args = p.parse_args(argv)
    graph = module_graph()
    shown = graph if args.modules else package_graph(graph)
    for src in sorted(shown):
        for dst in sorted(shown[src]):
            print(f"{src} -> {dst}")
    faults = layering_faults(graph)
    found = cycles(graph)
    for component in found:
        print(f"cycle: {' <-> '.join(component)}")
    for src, dst in faults:
        print(f"layering: {src} imports {dst} (mjav must not import train)")
    if not found and not faults:
        print("no cycles between modules; mjav imports no train module")
    return 1 if found or faults else 0


if __name__ == "__main__":
    raise SystemExit(main())
