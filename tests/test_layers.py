"""The import layers hold (issue 26): the contract in pyproject.toml, checked by import-linter in
``make lint``, and the import cycles among ``src/`` modules.

Both count every import, those inside functions too (grimp reads the whole syntax tree). The
contract lists today's climbing imports as ignored and this file today's cycles as known: a
ratchet, so that no new climb or cycle lands while issue 26's moves remove the old ones.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

grimp = pytest.importorskip("grimp")

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"

#: The import cycles that exist today (issue 26 names them); each is one strongly connected
#: component of the module import graph. A new cycle, or a known one growing, fails.
KNOWN_CYCLES: list[set[str]] = []


def _cycles(package: str) -> list[set[str]]:
    """The strongly connected components (more than one module) of ``package``'s import graph."""
    g = grimp.build_graph(package)
    edges = {m: g.find_modules_directly_imported_by(m) for m in g.modules}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[set[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm; the graph has about a hundred modules
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for m in sorted(edges):
        if m not in index:
            visit(m)
    return out


def test_no_new_import_cycle():
    new = [c for c in _cycles("cyclopt") if not any(c <= k for k in KNOWN_CYCLES)]
    assert not new, f"new import cycles among src/ modules: {[sorted(c) for c in new]}"


def test_the_project_contract_is_kept():
    r = subprocess.run([str(LINT_IMPORTS)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "1 kept, 0 broken" in r.stdout


def test_a_climbing_import_inside_a_function_breaks_the_contract(tmp_path):
    pkg = tmp_path / "fixturepkg"
    (pkg / "low").mkdir(parents=True)
    (pkg / "high").mkdir()
    for d in (pkg, pkg / "low", pkg / "high"):
        (d / "__init__.py").write_text("")
    (pkg / "high" / "top.py").write_text("from ..low import base\n")
    (pkg / "low" / "base.py").write_text(textwrap.dedent("""
        def f():
            from ..high import top  # a climb hidden in a function
            return top
    """))
    cfg = tmp_path / "contract.toml"
    cfg.write_text(textwrap.dedent("""
        [tool.importlinter]
        root_package = "fixturepkg"

        [[tool.importlinter.contracts]]
        name = "layers"
        type = "layers"
        containers = ["fixturepkg"]
        layers = ["high", "low"]
    """))
    env = {"PYTHONPATH": str(tmp_path), "PATH": str(LINT_IMPORTS.parent)}
    r = subprocess.run([str(LINT_IMPORTS), "--config", str(cfg), "--no-cache"], cwd=tmp_path, capture_output=True,
                       text=True, env=env)
    assert r.returncode != 0, r.stdout
    assert "fixturepkg.low.base -> fixturepkg.high.top" in r.stdout
    assert "0 kept, 1 broken" in r.stdout
