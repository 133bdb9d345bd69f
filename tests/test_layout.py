"""The package's shape: no import circle between its modules, no import up the layers that
docs/ARCHITECTURE.md draws, no module past ~400 lines."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "hmamp"
MAX_LINES = 420


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, modules: set[str]) -> set[str]:
    """The hmamp modules ``path`` imports anywhere in it (lazy imports inside functions too)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        out |= {n for n in names if n in modules}
    return out


def test_no_import_circle():
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    packages = {m for m, p in files.items() if p.name == "__init__.py"}
    graph = {m: imports(p, set(files)) - packages - {m} for m, p in files.items() if m not in packages}

    def cycle_from(start: str) -> list[str] | None:
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in graph.get(node, ()):
                if nxt == start:
                    return path + [start]
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, path + [nxt]))
        return None

    circles = [c for c in (cycle_from(m) for m in graph) if c]
    assert not circles, " -> ".join(circles[0])


def test_no_module_is_too_long():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py") if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


LAYERS = ("motion", "sim", "tasks", "baselines", "learn", "eval", "deploy")  # bottom up (docs/ARCHITECTURE.md)
SHARED = {"hmamp", "hmamp.errors", "hmamp.fileio", "hmamp.config", "hmamp.progress", "hmamp.cli_args"}


def layer(module: str) -> int | None:
    """The layer of ``module`` (index into LAYERS), len(LAYERS) for the commands on top (the CLI
    and every package's ``commands`` modules), None if shared."""
    if module in SHARED:
        return None
    if module.rsplit(".", 1)[-1].endswith("commands"):
        return len(LAYERS)
    part = module.split(".")[1]
    return LAYERS.index(part) if part in LAYERS else len(LAYERS)


def test_no_import_runs_up_the_layers():
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    up = [f"{m} imports {n}" for m, p in files.items() if layer(m) is not None
          for n in imports(p, set(files)) if layer(n) is not None and layer(n) > layer(m)]
    assert not up, up
