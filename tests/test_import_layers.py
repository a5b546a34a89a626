"""The package's imports run one way: from the command line down to the maths, no circle, no arrow back up.

Every `import lerobot_tcfmp...` in src/lerobot_tcfmp counts, also those inside functions (a lazy import is
still a dependency). The layers, top to bottom; a module may import its own layer's modules or lower ones:

0. `scripts/` (the console entry points)
1. the policies (`tcfmp/`, `sfp/`), `data/` (converters and recorders), `benchmarking/` (the runners' library)
2. `envs/`, `rollout/` (a checkpoint in a LeRobot env), `receding_horizon/` (the policies' shared shell)
3. `nn/`, `flow/` and the top-level modules (`files`, `compat`, `checkpoint`, `step_inputs`, ...)
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "lerobot_tcfmp"
LAYERS = {
    "scripts": 0,
    "tcfmp": 1,
    "sfp": 1,
    "data": 1,
    "benchmarking": 1,
    "envs": 2,
    "rollout": 2,
    "receding_horizon": 2,
    "nn": 3,
    "flow": 3,
    "instructions": 3,
}
BOTTOM = 3  # top-level modules


def _module_name(path: Path) -> str:
    parts = ["lerobot_tcfmp", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """The lerobot_tcfmp modules `path` imports (a `from package import name` counts as the package, or as
    the submodule `package.name` where that is a module)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("lerobot_tcfmp")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("lerobot_tcfmp"):
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                found.add(sub if sub in MODULES else node.module)
    return found


MODULES = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
GRAPH = {name: _imports(path) - {name} for name, path in MODULES.items()}


def _layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS.get(parts[1], BOTTOM) if len(parts) > 2 or parts[1] in LAYERS else BOTTOM


def test_every_subpackage_has_a_layer():
    subpackages = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert subpackages == set(LAYERS), "give a new subpackage its layer here and in the module docstring"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "lerobot_tcfmp"))
def test_no_arrow_runs_back_up(module):
    # `lerobot_tcfmp/__init__.py`, the package's face, registers the policies and envs: it is above everything.
    up = sorted(dep for dep in GRAPH[module] if dep != "lerobot_tcfmp" and _layer(dep) < _layer(module))
    assert not up, f"{module} (layer {_layer(module)}) imports from a higher layer: {up}"
    assert "lerobot_tcfmp" not in GRAPH[module], f"{module} imports the package's face; import the module itself"


def test_no_import_circle():
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for dep in sorted(GRAPH.get(module, ())):
            if state.get(dep) == 1:
                circle = path[path.index(dep) :] + [dep] if dep in path else [module, dep]
                pytest.fail(f"import circle: {' -> '.join(circle)}")
            if dep in GRAPH and state.get(dep) is None:
                visit(dep, [*path, dep])
        state[module] = 2

    for module in sorted(GRAPH):
        if state.get(module) is None:
            visit(module, [module])


def test_the_check_sees_imports():
    # The graph is not empty by accident: the policy imports its configuration, the trainer the file writers.
    assert "lerobot_tcfmp.tcfmp.configuration_tcfmp" in GRAPH["lerobot_tcfmp.tcfmp.modeling_tcfmp"]
    assert "lerobot_tcfmp.files" in GRAPH["lerobot_tcfmp.scripts.train"]
