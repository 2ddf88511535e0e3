"""The package's import structure (docs/architecture.md, "Layers"): no circle, no package import
inside a function, no private name imported from another module, and the solver seam below the
formulations and systems."""

import ast
from pathlib import Path

import pytest

from tests.helpers import REPO_ROOT

PKG = REPO_ROOT / "aimpc_drake"


def _module_name(path: Path) -> str:
    rel = path.relative_to(REPO_ROOT).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports():
    """{module: [(imported module, names, inside a function)]} for the package's own imports."""
    out = {}
    modules = {_module_name(p) for p in PKG.rglob("*.py")}
    for path in PKG.rglob("*.py"):
        mod = _module_name(path)
        tree = ast.parse(path.read_text())
        in_func = set()
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                in_func.update(id(n) for n in ast.walk(fn) if n is not fn)
        deps = []
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                target = _resolve(mod, path.name == "__init__.py", node)
                if not target.startswith("aimpc_drake"):
                    continue
                names = [a.name for a in node.names]
                # "from . import x" imports the submodule x
                subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in modules]
                for t in subs or [target]:
                    deps.append((t, [] if subs else names, id(node) in in_func))
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("aimpc_drake"):
                        deps.append((a.name, [], id(node) in in_func))
        out[mod] = deps
    return out


@pytest.fixture(scope="module")
def imports():
    """The package's imports, parsed once per module run (not at collection: every xdist
    worker collects the suite)."""
    return _imports()


def test_no_import_circle(imports):
    graph = {m: {t for t, _, _ in deps if t in imports and t != m} for m, deps in imports.items()}
    # A package's __init__ re-exporting its submodules is not a circle of the layers.
    for m in graph:
        graph[m] = {t for t in graph[m] if not m.startswith(t + ".")}
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                pytest.fail("import circle: " + " -> ".join(path[path.index(t):] + [t]))
            if t not in state:
                visit(t)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_no_package_import_inside_a_function_and_no_private_cross_module_name(imports):
    inside = [(m, t) for m, deps in imports.items() for t, _, f in deps if f]
    assert inside == []
    private = [(m, t, n) for m, deps in imports.items() for t, names, _ in deps for n in names
               if n.startswith("_") and not n.startswith("__")]
    assert private == []


@pytest.mark.parametrize("lower, upper", [
    ("aimpc_drake.solvers", "aimpc_drake.formulations"),
    ("aimpc_drake.solvers", "aimpc_drake.systems"),
    ("aimpc_drake.formulations", "aimpc_drake.systems"),
    ("aimpc_drake.systems", "aimpc_drake.cli"),
    ("aimpc_drake.solvers", "aimpc_drake.diagram"),
    ("aimpc_drake.formulations", "aimpc_drake.policy"),   # policy uses programs, not back
    ("aimpc_drake.policy", "aimpc_drake.systems"),
    ("aimpc_drake.stopping", "aimpc_drake.formulations"),
])
def test_lower_layers_do_not_import_upper_ones(lower, upper, imports):
    bad = [(m, t) for m, deps in imports.items() if m.startswith(lower)
           for t, _, _ in deps if t.startswith(upper)]
    assert bad == []


def test_one_module_per_backend_behind_the_registry(imports):
    from aimpc_drake.solvers import BACKEND_OBJECTS
    modules = {type(b).__module__ for b in BACKEND_OBJECTS.values()}
    assert modules == {"aimpc_drake.solvers.backend_bnb", "aimpc_drake.solvers.backend_gurobipy",
                       "aimpc_drake.solvers.backend_scip", "aimpc_drake.solvers.backend_drake"}
    # The backend modules know the interface, not the registry or each other.
    for m in modules:
        assert {t for t, _, _ in imports[m]} <= {
            "aimpc_drake.solvers.backend_base", "aimpc_drake.solvers.bnb",
            "aimpc_drake.solvers.condense", "aimpc_drake.solvers.extract"}, m


def test_the_fallback_ladder_is_pure_policy():
    """The rules of the ladder live in policy/ and are called by the controller: the controller
    holds no safe-stop arithmetic of its own."""
    import inspect

    from aimpc_drake.policy import fallback
    from aimpc_drake.systems import ego_controller
    for name in ("safe_command", "shifted_plan", "soft_gap_spacings", "unusable_reason",
                 "nearest_nv", "commit_ahead", "ahead_in_band", "ramp_stop", "lateral_peak"):
        assert callable(getattr(fallback, name)), name
    src = inspect.getsource(ego_controller)
    for gone in ("def _commit_ahead", "def _ahead_in_band", "def _lateral_peak",
                 "def _shifted_if_feasible", "stopping_distance(", "ramp_stop_command("):
        assert gone not in src, gone
