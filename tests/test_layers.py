"""The package's layers import one way, and no modules import each other in a cycle.

Layers (docs/architecture.md), lowest first:

0. core: ``jamanalysis`` and its top-level modules, ``jamanalysis.io``;
1. backends: ``jamanalysis.backends`` (the repository's ``backends/`` folder);
2. application: ``jamanalysis.runs``, ``jamanalysis.report``, ``jamanalysis.paper``; above them ``jamanalysis.cli``,
   which nothing outside it imports.

Every import counts, at module level or inside a function (a lazy import is still a
dependency), and so do the names of ``jamanalysis/__init__``'s PEP 562 table and the string
arguments of ``importlib.import_module``. The graph is read from the sources with ``ast``,
not by importing them, so a test of the test (below) can feed it made-up modules.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package name -> folder, as pyproject.toml's package-dir maps them
PACKAGE_DIRS = {"jamanalysis": ROOT / "jamanalysis", "jamanalysis.backends": ROOT / "backends"}

LAYERS = (  # (prefix, rank); the longest matching prefix decides
    ("jamanalysis", 0),
    ("jamanalysis.io", 0),
    ("jamanalysis.backends", 1),
    ("jamanalysis.runs", 2),
    ("jamanalysis.report", 2),
    ("jamanalysis.paper", 2),
    ("jamanalysis.cli", 3),
)


def layer(module: str) -> int | None:
    best = None
    for prefix, rank in LAYERS:
        if module == prefix or module.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, rank)
    return None if best is None else best[1]


def source_modules() -> dict[str, Path]:
    """Module name -> source file of every module of the installed package."""
    out = {}
    for pkg, folder in PACKAGE_DIRS.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("")
            parts = list(rel.parts)
            if parts and parts[0] == "backends" and pkg == "jamanalysis":
                continue  # not a folder of the jamanalysis package (mapped separately)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([pkg, *parts])] = path
        # compiled extension modules, by their C source (they import no package module)
        for path in sorted(folder.rglob("*.c")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts and parts[0] == "backends" and pkg == "jamanalysis":
                continue
            out[".".join([pkg, *parts])] = path
    return out


def _resolve(module: str, is_package: bool, level: int, name: str | None) -> str:
    if level == 0:
        return name or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def imports_of(module: str, path: Path, known: set[str]) -> set[str]:
    """The package modules ``module`` (source ``path``) imports, every way it can."""
    if path.suffix == ".c":
        return set()
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    found: set[str] = set()

    def add(target: str):
        # "from pkg import name": the module pkg.name if it is one, else pkg
        while target and target not in known:
            target = target.rpartition(".")[0]
        if target:
            found.add(target)

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("jamanalysis"):
                    add(a.name)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, is_package, node.level, node.module)
            if not base.startswith("jamanalysis"):
                continue
            for a in node.names:
                full = f"{base}.{a.name}"
                add(full if full in known else base)
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None))
              == "import_module" and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)):
            name = node.args[0].value
            if name.startswith("."):
                level = len(name) - len(name.lstrip("."))
                name = _resolve(module, is_package, level, name.lstrip(".") or None)
            if name.startswith("jamanalysis"):
                add(name)
    if module == "jamanalysis":
        found |= {f"jamanalysis.{m}" for m in _lazy_table(tree)}
    found.discard(module)
    return found


def _lazy_table(tree: ast.Module) -> set[str]:
    """The module names of jamanalysis/__init__'s ``_WHERE`` (PEP 562) table."""
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "_WHERE" for t in node.targets):
            return {v.value for v in node.value.values if isinstance(v, ast.Constant)}
    return set()


def graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    known = set(modules)
    return {m: imports_of(m, p, known) for m, p in modules.items()}


def upward_imports(g: dict[str, set[str]]) -> list[str]:
    bad = []
    for m, deps in sorted(g.items()):
        for d in sorted(deps):
            if layer(d) is not None and layer(m) is not None and layer(d) > layer(m):
                bad.append(f"{m} (layer {layer(m)}) imports {d} (layer {layer(d)})")
    return bad


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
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

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


# ---------------------------------------------------------------------------- the checks
@pytest.fixture(scope="module")
def package_graph():
    return graph(source_modules())


def test_every_module_has_a_layer(package_graph):
    missing = [m for m in package_graph if layer(m) is None]
    assert not missing


def test_no_upward_import(package_graph):
    bad = upward_imports(package_graph)
    assert not bad, "\n".join(bad)


def test_no_import_cycle(package_graph):
    found = cycles(package_graph)
    assert not found, "\n".join(" <-> ".join(c) for c in found)


def test_backends_folder_is_the_backends_package():
    mods = source_modules()
    assert mods["jamanalysis.backends"] == ROOT / "backends" / "__init__.py"
    assert "jamanalysis.backends.base" in mods and not any(m.startswith("backends") for m in mods)


# ----------------------------------------------------------------- the checker itself
def _write(tmp_path, files: dict[str, str]) -> dict[str, Path]:
    mods = {}
    for name, text in files.items():
        p = tmp_path / (name.replace(".", "_") + ".py")
        p.write_text(text)
        mods[name] = p
    return mods


def test_checker_finds_an_upward_lazy_import_and_a_cycle(tmp_path):
    mods = _write(tmp_path, {
        "jamanalysis.contacts": "def f():\n    from jamanalysis.runs.runner import run\n",
        "jamanalysis.runs.runner": "import jamanalysis.runs.sweep\n",
        "jamanalysis.runs.sweep": "from jamanalysis.runs import runner\n",
        "jamanalysis.runs": "",
        "jamanalysis.backends.base": "import importlib\nimportlib.import_module('jamanalysis.cli.main')\n",
        "jamanalysis.cli.main": "from jamanalysis.contacts import f\n",
    })
    g = graph(mods)
    bad = upward_imports(g)
    assert any(b.startswith("jamanalysis.contacts (layer 0) imports jamanalysis.runs.runner") for b in bad)
    assert any(b.startswith("jamanalysis.backends.base (layer 1) imports jamanalysis.cli.main") for b in bad)
    assert ["jamanalysis.runs.runner", "jamanalysis.runs.sweep"] in cycles(g)
    assert layer("jamanalysis.cli.main") == 3 and layer("jamanalysis.io.dump") == 0


def test_checker_reads_the_lazy_table(tmp_path):
    p = tmp_path / "__init__.py"
    p.write_text('_WHERE = {"Packing": "analysis", "run": "runs.runner"}\n')
    found = imports_of("jamanalysis", p, {"jamanalysis", "jamanalysis.analysis", "jamanalysis.runs.runner"})
    assert found == {"jamanalysis.analysis", "jamanalysis.runs.runner"}
    assert upward_imports({"jamanalysis": found}) == [
        "jamanalysis (layer 0) imports jamanalysis.runs.runner (layer 2)"]
