"""Package dependencies point one way (docs/architecture.md), and no module imports in a cycle.

Every ``import`` and ``from … import`` of every module is read from its source (top level and
inside functions alike: a deferred import is still a dependency), mapped to the quadcosim
package it names, and checked against the rules below; the module graph must be acyclic.
Imports under ``if TYPE_CHECKING:`` (for annotations only, never executed) do not count.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

from ..conftest import REPO, project_modules

#: What each package may import from the project (besides itself); "core" is quadcosim's
#: own modules (src/quadcosim), the others its sub-packages.
ALLOWED = {
    "models": set(),  # bundled into the FMUs: the standard library and numpy only
    "fmus": {"models", "core"},
    "core": set(),
    "orchestrator": {"core"},
    "interop": {"orchestrator", "core"},
    "paper": {"models", "fmus", "orchestrator", "interop", "core"},
    "analysis": {"models", "orchestrator", "paper", "core"},
    "campaigns": {"models", "orchestrator", "paper", "core"},
    "scenarios": set(),  # data: the packaged scenario files
}
#: The command line and the Python API are the composition roots: they may import every
#: package (lazily).
COMPOSITION_ROOTS = {"quadcosim.cli", "quadcosim.api"}
#: What models/ may import besides the standard library: the FMUs bundle models/, and need
#: only numpy where they run (daqp only for the E-SSPC's optional constrained mode).
THIRD_PARTY_IN_MODELS = {"numpy", "daqp"}
#: The two flavours of the FMUs (issue 20) do not import each other: the native FMUs'
#: package, and the pythonfmu adapters with their build. The native flavour imports no
#: pythonfmu either; both take their tables from quadcosim.fmus.variables, and quadcosim.fmus.cli
#: (the build command) runs both.
NATIVE_FLAVOUR = "quadcosim.fmus.native"
PYTHONFMU_FLAVOUR = {f"quadcosim.fmus.{m}" for m in ("base", "plant_fmu", "hinf_fmu",
                                                     "esspc_fmu", "wind_fmu", "build")}


def _modules() -> dict[str, tuple[str, Path]]:
    """Dotted module name → (package, file)."""
    return {name: (_package_of(name), path) for name, path in project_modules().items()}


def _package_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "quadcosim":
        return None
    if len(parts) > 1 and parts[1] in ALLOWED and parts[1] != "core":
        return parts[1]
    return "core"


def test_every_package_has_its_rule():
    """A package pyproject.toml installs without a line in :data:`ALLOWED` fails here."""
    assert {package for package, _ in _modules().values()} == set(ALLOWED)


def _runtime_nodes(tree: ast.AST):
    """Every node but those under ``if TYPE_CHECKING:`` (imports for annotations only)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) \
                and node.test.id == "TYPE_CHECKING":
            continue
        yield node
        yield from _runtime_nodes(node)


def _imports(name: str, path: Path) -> set[str]:
    """Project modules that ``path`` imports (absolute names)."""
    package = name if path.stem == "__init__" else name.rpartition(".")[0]
    result = set()
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            result |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            result.add(target)
            result |= {f"{target}.{alias.name}" for alias in node.names}
    return {m for m in result if m.startswith("quadcosim")}


def test_package_dependencies_point_one_way():
    modules = _modules()
    violations = []
    for name, (package, path) in modules.items():
        if name in COMPOSITION_ROOTS:
            continue
        for target in _imports(name, path):
            other = _package_of(target)
            if other is not None and other != package and other not in ALLOWED[package]:
                violations.append(f"{path.relative_to(REPO)} ({package}) imports {target} "
                                  f"({other})")
    assert not violations, "\n".join(violations)


def _within(module: str, prefixes) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def test_the_native_and_the_pythonfmu_flavours_do_not_import_each_other():
    modules = _modules()
    assert _within("quadcosim.fmus.native.build", [NATIVE_FLAVOUR])
    assert any(_within(name, [NATIVE_FLAVOUR]) for name in modules), "fmus/native not listed"
    violations = []
    for name, (_, path) in modules.items():
        if _within(name, [NATIVE_FLAVOUR]):
            wrong = {t for t in _imports(name, path) if _within(t, PYTHONFMU_FLAVOUR)}
            tree = ast.parse(path.read_text(encoding="utf-8"))
            wrong |= {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                      for alias in node.names if alias.name.split(".")[0] == "pythonfmu"}
            wrong |= {node.module for node in ast.walk(tree)
                      if isinstance(node, ast.ImportFrom) and not node.level
                      and (node.module or "").split(".")[0] == "pythonfmu"}
        elif name in PYTHONFMU_FLAVOUR:
            wrong = {t for t in _imports(name, path) if _within(t, [NATIVE_FLAVOUR])}
        else:
            continue
        violations += [f"{path.relative_to(REPO)} imports {t}" for t in sorted(wrong)]
    assert not violations, "\n".join(violations)


def test_models_use_only_the_standard_library_and_numpy():
    """The FMUs carry models/; its imports must be available wherever the FMUs run."""
    for path in sorted((REPO / "models").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and not getattr(node, "level", 0):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) \
                    else [node.module]
                for module in names:
                    top = module.split(".")[0]
                    assert top in sys.stdlib_module_names or top in THIRD_PARTY_IN_MODELS, \
                        (path.name, module)


def test_no_module_imports_in_a_cycle():
    modules = _modules()
    graph = {name: {t for t in _imports(name, path) if t in modules and t != name}
             for name, (_, path) in modules.items() if name not in COMPOSITION_ROOTS}
    # a package's __init__ re-exporting its modules is not a cycle with them
    for name in graph:
        graph[name] = {t for t in graph[name] if not name.startswith(t + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            assert cycle is None, " -> ".join(cycle)
