"""The package's layers: no module imports from a layer above its own (README, Layout).

Every import of a ``torch_rwpo`` module, at the top of a module or inside a function, is
read from the source with ``ast``. The layers, in order: the algorithm (the top-level
modules and ``objectives/``), ``kinematics/``, ``collision/``, ``export/`` and ``sim/``
(which executes exported files), ``tasks/``, ``app/``. The package
root re-exports from several layers; it counts as the highest layer it imports.
"""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "torch_rwpo"
LAYERS = {"kinematics": 1, "collision": 2, "export": 3, "sim": 3, "tasks": 4, "app": 5}
NAMES = ["algorithm", "kinematics", "collision", "sim", "tasks", "app"]


def module_name(path: Path) -> str:
    parts = ("torch_rwpo", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> list[tuple[int, str, list[str]]]:
    """``(line, module, names)`` of every import of torch_rwpo in ``path``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(
                "torch_rwpo"):
            found.append((node.lineno, node.module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name, []) for a in node.names
                      if a.name.startswith("torch_rwpo")]
    return found


def import_graph() -> dict[str, list[tuple[int, str, list[str]]]]:
    graph = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        edges = []
        for line, module, names in imports(path):
            # "from torch_rwpo.tasks import iiwa" imports the module torch_rwpo.tasks.iiwa
            subs = [f"{module}.{n}" for n in names
                    if (PACKAGE / Path(*f"{module}.{n}".split(".")[1:])).with_suffix(".py")
                    .is_file()]
            edges += [(line, target, names) for target in (subs or [module])]
        graph[module_name(path)] = edges
    return graph


def layer(module: str, graph) -> int:
    if module == "torch_rwpo":  # the root: the highest layer it imports
        return max(layer(t, graph) for _, t, _ in graph[module])
    if module == "torch_rwpo.__main__":
        return LAYERS["app"]
    parts = module.split(".")
    return LAYERS.get(parts[1], 0) if len(parts) > 1 else 0


def upward_imports(graph) -> list[str]:
    return [f"{m} ({NAMES[layer(m, graph)]}) line {line} imports {t} "
            f"({NAMES[layer(t, graph)]})"
            for m, edges in graph.items() for line, t, _ in edges
            if layer(t, graph) > layer(m, graph)]


def private_imports(graph) -> list[tuple[str, str, str]]:
    """``(module, name, from module)`` of every private name imported from another module."""
    return [(m, n, t) for m, edges in graph.items() for _, t, names in edges for n in names
            if n.startswith("_") and not n.startswith("__")]


def test_no_module_imports_from_a_higher_layer():
    graph = import_graph()
    assert len(graph) > 40 and sum(map(len, graph.values())) > 120  # it read the package
    assert layer("torch_rwpo", graph) == LAYERS["kinematics"]
    assert upward_imports(graph) == []


def test_no_private_names_are_imported_across_modules():
    assert private_imports(import_graph()) == []


if __name__ == "__main__":
    graph = import_graph()
    print(f"{len(graph)} modules, {sum(map(len, graph.values()))} imports of torch_rwpo")
    for name, number in [("algorithm", 0), *LAYERS.items()]:
        print(f"  {name}: {sum(layer(m, graph) == number for m in graph)} modules")
    print("upward imports:", upward_imports(graph) or "none")
    print("private names imported across modules:", private_imports(graph) or "none")
