"""The shape of the house: one-way imports, and an engine that knows nothing of the J-box.

The import graph of ``dem/`` and ``plaiting/`` is read with :mod:`ast` (every ``import`` and
``from ... import``, also those inside functions, as module -> module edges; importing a
package, or a name from it, counts as importing its ``__init__``; the package ``__init__`` a
submodule import runs on the way is not counted). Checked: no circle (no strongly connected
component of more than one module, no module importing itself); no module imports one of a
higher floor (:mod:`plaiting.floors`, the one table), so nothing in ``dem`` imports
``plaiting``; only
``dem/world.py`` imports pymunk; no module of ``dem`` names the J-box process (its arm, puller
or box keys).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from plaiting.floors import floor_of, markdown_table

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dem", "plaiting")

# the floors: one table (plaiting.floors), shown in docs/layout.md
layer_of = floor_of


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest known module that ``name`` is or lies in (a name inside a module)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports (dotted names)."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in modules.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".")
                    base = base if is_pkg else base[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    prefix = ".".join(base + ([node.module] if node.module else []))
                else:
                    prefix = node.module or ""
                # "from pkg import sub" imports the submodule when there is one, else a name
                # of pkg itself
                targets = [f"{prefix}.{a.name}" if f"{prefix}.{a.name}" in modules else prefix
                           for a in node.names]
            for t in targets:
                if t.split(".")[0] not in PACKAGES:
                    continue
                r = _resolve(t, modules)
                if r is not None and r != mod:
                    graph[mod].add(r)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_known_edges():
    g = import_graph()
    assert "dem.chain" in g["dem.world"]
    assert "plaiting.analysis.common" in g["plaiting.analysis.bed_tilt"]  # relative import
    assert "plaiting.metrics" in g["plaiting.sweep.task"]
    assert "plaiting.validation.janssen" in g["plaiting.validation.deep_column"]


def test_cycles_are_found():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circles():
    assert _cycles(import_graph()) == []


def test_no_import_from_a_lower_floor_to_a_higher_one():
    g = import_graph()
    up = sorted(f"{m} ({layer_of(m)}) -> {t} ({layer_of(t)})" for m, ts in g.items()
                for t in ts if layer_of(t) > layer_of(m))
    assert up == []


def test_every_reader_of_metrics_uses_the_one_entry_point():
    g = import_graph()
    users = {"plaiting.api", "plaiting.cli_commands", "plaiting.report.run_pages",
             "plaiting.report.sweep_sources", "plaiting.sweep.task", "plaiting.bench.forks"}
    assert {m for m in users if "plaiting.metrics" in g[m]} == users
    assert "plaiting.cli" not in g["plaiting.api"]  # the API needs no command to analyse


def test_engine_imports_nothing_of_the_process():
    g = import_graph()
    up = {m: sorted(t for t in ts if t.startswith("plaiting")) for m, ts in g.items()
          if m.startswith("dem")}
    assert {m: t for m, t in up.items() if t} == {}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_pymunk_only_in_the_world(pkg):
    users = []
    for p in sorted((ROOT / pkg).rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n.split(".")[0] == "pymunk" for n in names):
                users.append(str(p.relative_to(ROOT)))
    assert sorted(set(users)) == (["dem/world.py"] if pkg == "dem" else [])


def test_engine_does_not_name_the_jbox():
    # the process and its keys; the program's name ("jbox run") may appear in messages
    words = re.compile(r"j-box|puller|plaiting|\barm\b|arm_x|pull_force|wall_thickness_m",
                       re.IGNORECASE)
    hits = []
    for p in sorted((ROOT / "dem").rglob("*.py")):
        for i, line in enumerate(p.read_text().splitlines(), 1):
            if words.search(line):
                hits.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()}")
    assert hits == []


def test_tests_share_helpers_only_through_conftest():
    bad = []
    for p in sorted((ROOT / "tests").glob("test_*.py")):
        for node in ast.walk(ast.parse(p.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            bad += [f"{p.name}: {n}" for n in names
                    if n.split(".")[-1].startswith("test_") or n.startswith("tests.test_")]
        # a script run in a subprocess imports by name too
        bad += [f"{p.name}: {m}" for m in re.findall(r"import (test_\w+)", p.read_text())]
    assert sorted(set(bad)) == []


def test_layout_doc_shows_the_floor_table():
    """docs/layout.md shows the table the import check uses (regenerate the block between
    the markers with `python -m plaiting.floors`)."""
    text = (ROOT / "docs" / "layout.md").read_text()
    start, end = "<!-- floors: python -m plaiting.floors -->", "<!-- /floors -->"
    assert start in text and end in text
    shown = text.split(start, 1)[1].split(end, 1)[0].strip()
    assert shown == markdown_table()
