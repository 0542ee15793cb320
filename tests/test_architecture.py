"""Imports run one way: the layer order of docs/architecture.md, checked on the syntax trees.

Every ``import`` in the package counts, lazy ones inside functions included. A module may import
modules of its own layer or lower ones, never a higher one, and no set of modules may import
each other in a circle; an app never imports another app.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "usv_rl"
ARCHITECTURE = REPO / "docs" / "architecture.md"


def layer_table() -> dict[str, int]:
    """Module or package name -> layer number, from the block between the layer markers."""
    text = ARCHITECTURE.read_text()
    block = re.search(r"<!-- layers -->\n(.*?)<!-- /layers -->", text, re.S)
    assert block, "docs/architecture.md has no <!-- layers --> block"
    table = {}
    for line in block.group(1).strip("`\n").splitlines():
        number, _, names = line.strip().partition(" ")
        for name in names.split():
            table["usv_rl" if name == "usv_rl" else f"usv_rl.{name}"] = int(number)
    return table


LAYERS = layer_table()


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int:
    """The layer of the longest listed name that is ``module`` or a package holding it."""
    candidates = [
        n for n in LAYERS if module == n or (module.startswith(n + ".") and n != "usv_rl")
    ]
    assert candidates, f"{module} is in no layer of docs/architecture.md"
    return LAYERS[max(candidates, key=len)]


def imported(path: Path) -> set[str]:
    """The usv_rl modules a file imports anywhere in it (function bodies included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("usv_rl")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if not node.module.startswith("usv_rl"):
                continue
            found.add(node.module)  # `from usv_rl.algos import common` runs usv_rl.algos too
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                if sub in MODULES:
                    found.add(sub)
    return found


GRAPH = {name: imported(path) for name, path in MODULES.items()}


def test_every_module_has_a_layer():
    for name in MODULES:
        layer_of(name)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_to_the_same_or_a_lower_layer(module):
    upward = [
        f"{module} (layer {layer_of(module)}) imports {target} (layer {layer_of(target)})"
        for target in sorted(GRAPH[module])
        if layer_of(target) > layer_of(module)
    ]
    assert not upward, upward


def test_no_import_circles():
    """Depth-first search over the package's import graph; a back edge is a circle."""
    state: dict[str, str] = {}
    circles = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = "open"
        for target in sorted(GRAPH.get(node, ())):
            if state.get(target) == "open":
                circles.append(" -> ".join([*path[path.index(target) :], target]))
            elif target not in state:
                visit(target, [*path, target])
        state[node] = "done"

    for node in sorted(GRAPH):
        if node not in state:
            visit(node, [node])
    assert not circles, circles


def test_an_app_imports_no_other_app():
    apps = [name for name in MODULES if name.startswith("usv_rl.apps.")]
    assert len(apps) == 4
    for app in apps:
        others = {t for t in GRAPH[app] if t.startswith("usv_rl.apps") and t != app}
        assert not others, (app, others)


def test_the_layer_order_knows_only_modules_that_exist():
    assert set(LAYERS) <= {*MODULES, *(n.rsplit(".", 1)[0] for n in MODULES)}


def python(code: str) -> str:
    """Run ``code`` in a fresh interpreter in the checkout; its standard output."""
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_the_plain_world_imports_no_framework_and_the_public_names_load_on_first_use():
    """geometry, dynamics and maps load without torchrl, Hydra, gymnasium or matplotlib; then
    usv_rl.compose and usv_rl.make_env bring in what they need."""
    code = (
        "import sys, usv_rl, usv_rl.geometry, usv_rl.dynamics, usv_rl.maps\n"
        "print([m for m in ('torchrl', 'hydra', 'gymnasium', 'matplotlib') if m in sys.modules])\n"
        "cfg = usv_rl.compose(['map=harbor'])\n"
        "env = usv_rl.make_env(cfg, batch_size=2)\n"
        "print(cfg.map.name, tuple(env.batch_size))"
    )
    assert python(code).splitlines() == ["[]", "harbor (2,)"]
