"""Who may import whom: the layer table of docs/architecture.md, checked on the source.

Every module of `sffaudit` and `simulator` is parsed with `ast` (module-level, function-local
and `TYPE_CHECKING` imports alike: a type-only import is still a dependency a reader must
follow), the imports are resolved to our modules, and the graph is checked:
(a) each top-level part imports only the parts the table allows (nothing imports upward);
(b) there is no import cycle, neither between parts nor between modules.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sffaudit", "simulator")

# Small helpers every part may import; each imports nothing but other leaves.
LEAVES = frozenset(
    {"sffaudit", "errors", "jit", "atomic", "outdir", "provenance", "progress", "interrupt",
     "parallel", "paths"}
)

# part -> the parts it may import (besides itself and the leaves). Keep in step with the layer
# picture in docs/architecture.md.
ALLOWED: dict[str, frozenset[str]] = {
    "log": frozenset(),
    "sff": frozenset({"log"}),
    "rss": frozenset({"log"}),
    "simulator": frozenset({"log"}),
    "metrics": frozenset({"log"}),
    "importers": frozenset({"log"}),
    "predictor": frozenset({"log", "sff"}),
    "policies": frozenset({"log", "sff", "rss", "predictor", "simulator"}),
    "audit": frozenset({"log", "sff", "rss", "metrics", "predictor"}),
    "viz": frozenset({"log", "sff", "audit"}),
    "report": frozenset({"log", "sff", "metrics", "audit", "viz"}),
    "record": frozenset({"log", "simulator", "policies", "viz"}),
    "bench": frozenset(
        {"log", "sff", "rss", "simulator", "metrics", "predictor", "policies", "audit", "viz",
         "report", "record", "fleet", "importers"}
    ),
    "api": frozenset({"log", "audit"}),
    "fleet": frozenset({"log", "audit", "report"}),
    "whatif": frozenset({"log", "sff", "audit", "policies", "report"}),
    "cli": frozenset(
        {"log", "metrics", "predictor", "importers", "audit", "viz", "report", "record", "bench",
         "fleet", "whatif"}
    ),
}


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of our packages (generated code excluded)."""
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if path.name.endswith("_pb2.py"):
                continue
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[tuple[str, int]]:
    """(our module it imports, line) for every import statement anywhere in the file. `from P
    import X` names the submodule P.X when X is one (P's __init__ runs for any import of a
    submodule, so it is no extra dependency), else P."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    found: set[tuple[str, int]] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update((alias.name, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, *([node.module] if node.module else [])])
            else:
                target = node.module or ""
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in MODULES]
            found.update((s, node.lineno) for s in subs)
            if len(subs) < len(node.names):
                found.add((target, node.lineno))
    out = set()
    for target, line in found:
        while target and target not in MODULES:  # `import a.b.c` of a name inside a module
            target = target.rpartition(".")[0]
        if target and target != name:
            out.add((target, line))
    return out


def part_of(module: str) -> str:
    """The top-level part a module belongs to: `simulator`, or the name after `sffaudit.`."""
    parts = module.split(".")
    if parts[0] == "simulator":
        return "simulator"
    return parts[1] if len(parts) > 1 else "sffaudit"


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of a graph (iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    out.append(sorted(comp))
    return out


def test_every_part_has_a_place_in_the_table() -> None:
    parts = {part_of(m) for m in MODULES}
    assert parts - LEAVES - set(ALLOWED) == set(), "add the new part to ALLOWED and the doc"


def test_no_part_imports_upward() -> None:
    bad = []
    for module, targets in GRAPH.items():
        src = part_of(module)
        for target, line in sorted(targets):
            dst = part_of(target)
            if dst == src or dst in LEAVES:
                continue
            if src in LEAVES or dst not in ALLOWED.get(src, frozenset()):
                bad.append(f"{MODULES[module].relative_to(ROOT)}:{line}: {src} -> {target}")
    assert bad == [], "imports the layer table forbids:\n" + "\n".join(bad)


def test_no_import_cycle_between_parts() -> None:
    parts: dict[str, set[str]] = defaultdict(set)
    for module, targets in GRAPH.items():
        parts[part_of(module)].update(part_of(t) for t, _ in targets)
        parts[part_of(module)].discard(part_of(module))
    cycles = [c for c in _strongly_connected(parts) if len(c) > 1]
    assert cycles == []


def test_no_import_cycle_between_modules() -> None:
    graph = {m: {t for t, _ in targets} for m, targets in GRAPH.items()}
    cycles = [c for c in _strongly_connected(graph) if len(c) > 1]
    assert cycles == []


def test_the_checker_sees_local_imports_and_cycles() -> None:
    """The checker itself: a function-local import is an edge, and a two-module loop is found."""
    record = {t for t, _ in GRAPH["sffaudit.cli"]}
    assert "sffaudit.record" in record  # imported inside a command function only
    loop = {"a": {"b"}, "b": {"a"}, "c": {"a"}}
    assert sorted(c for c in _strongly_connected(loop) if len(c) > 1) == [["a", "b"]]
