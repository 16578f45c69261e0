"""The import graph of popbal against its layers: no import reaches up a layer, and no module imports
itself back through others (counting the package ``__init__`` that Python runs before a submodule).

Layers, bottom to top (a module may import its own layer and those below):

0. foundation: exceptions, argument checks, memory guards, thread limits, atomic writes, run metadata and folders;
1. measurements: the PIV readers and their ensemble (no kinematic field needed);
2. fields: grids, kinematic fields, file formats (a result's files too), statistics and figure helpers;
3. closures: the segregation model, and the exact steady states it has on verification fields;
4. operator: face-flux schemes and the transport operator;
5. numerics: stationary vectors, sparse LU and Krylov backends, the corrected fixed point,
   Anderson mixing, Richardson estimates, the refresh policy (nothing of intruders or mixtures);
6. solvers: the intruder entry points (steady on adapted grids, transient, py-pde);
7. mixture, lagrangian: the population balance of mixtures beside them, markers and FTLE;
8. fitting, sweep, dem: studies built on the solvers;
9. outputs: run files, stored states and renderers;
10. interface: the command line and the package's re-exports.
"""

from __future__ import annotations

import ast
from pathlib import Path

import popbal

ROOT = Path(popbal.__file__).parent

#: Layer of each module prefix; the longest matching prefix decides.
LAYERS: dict[str, int] = {
    "popbal.errors": 0,
    "popbal.checks": 0,
    "popbal.memory": 0,
    "popbal.threads": 0,
    "popbal.io.atomic": 0,
    "popbal.io.metadata": 0,
    "popbal.io.run_folder": 0,
    "popbal.piv": 1,
    "popbal.fields": 2,
    "popbal.statistics": 2,
    "popbal.plotting": 2,
    "popbal.io": 2,
    "popbal.io.vtk": 2,
    "popbal.io.xdmf": 2,
    "popbal.io.field_files": 2,
    "popbal.piv.synthetic": 2,
    "popbal.closures": 3,
    "popbal.verification": 3,
    "popbal.operator": 4,
    "popbal.numerics": 5,
    "popbal.solvers": 6,
    "popbal.mixture": 7,
    "popbal.lagrangian": 7,
    "popbal.fitting": 8,
    "popbal.sweep": 8,
    "popbal.dem": 8,
    "popbal.io.runfile": 9,
    "popbal.io.state_storage": 9,
    "popbal.figure2": 9,
    "popbal.render": 9,
    "popbal.commands": 10,
    "popbal.cli": 10,
    "popbal": 10,
}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(path): path for path in ROOT.rglob("*.py")}


def layer(module: str) -> int:
    prefix = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS[prefix]


def is_type_checking(node: ast.If) -> bool:
    return isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"


def imported_modules(path: Path) -> set[str]:
    """popbal modules imported anywhere in a file (functions included), except under ``if TYPE_CHECKING``."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and is_type_checking(node):
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.split(".")[0] == "popbal")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "popbal":
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                found.add(submodule if submodule in MODULES else node.module)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    return found


def with_packages(module: str, importer: str) -> set[str]:
    """The module and the package ``__init__`` files Python runs before it.

    Leaves out ``popbal`` itself and the importer's own packages, which are
    already being initialised when the importer runs.
    """
    parts = module.split(".")
    own = with_ancestors(importer)
    return {".".join(parts[:i]) for i in range(2, len(parts) + 1)} - (own - {module})


def with_ancestors(module: str) -> set[str]:
    parts = module.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts) + 1)}


GRAPH = {name: set().union(*(with_packages(m, name) for m in imported_modules(path))) - {name} for name, path in MODULES.items()}


def test_every_module_has_a_layer_and_no_import_reaches_up() -> None:
    upward = [
        f"{source} (layer {layer(source)}) imports {target} (layer {layer(target)})"
        for source, targets in GRAPH.items()
        for target in targets
        if source != "popbal" and layer(target) > layer(source)
    ]
    assert not upward, "\n".join(sorted(upward))


def test_no_import_cycles() -> None:
    """Tarjan's strongly connected components: every one is a single module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in GRAPH.get(node, ()):
            if target not in index:
                connect(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for name in sorted(GRAPH):
        if name not in index and name != "popbal":
            connect(name)
    assert not cycles, cycles


def test_the_checker_sees_a_planted_upward_import(tmp_path) -> None:
    """The graph reads imports inside functions and skips TYPE_CHECKING blocks."""
    planted = tmp_path / "planted.py"
    planted.write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from popbal.commands import run\n"
        "def f():\n    from popbal.solvers.steady import steady_intruder\n"
    )
    assert imported_modules(planted) == {"popbal.solvers.steady"}
    assert layer("popbal.solvers.steady") > layer("popbal.fields.grid")
