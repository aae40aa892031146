"""The architecture as a test (docs/design.md §2): dependencies run one way, core ← lattice, bubble scale ←
pipeline and studies ← CLI; no private name imported across modules. An AST walk of the package's
sources."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {"mesofoam": ROOT / "mesofoam", "mesofoam.calibrate": ROOT / "calibrate", "mesofoam.runs": ROOT / "runs"}

#: layer of each module (by prefix, most specific first): a module imports only layers <= its own
LAYERS = [
    ("mesofoam.core", 0),
    ("mesofoam.lattice", 1), ("mesofoam.calibrate", 1), ("mesofoam.study.settings", 1), ("mesofoam.runs", 1),
    ("mesofoam.prediction_models", 1),
    ("mesofoam.estimators", 2), ("mesofoam.analysis", 2), ("mesofoam.scene", 2), ("mesofoam.pipeline", 2),
    ("mesofoam.sweep", 2), ("mesofoam.predict", 2), ("mesofoam.scaling", 2), ("mesofoam.study", 2),
    ("mesofoam.cli", 3), ("mesofoam.commands", 3), ("mesofoam.__main__", 3),
]
ROOT_MODULE = "mesofoam"  # the package root: version and thread settings only (layer 0)
#: packages that may not import each other although both are in layer 1
SIBLINGS_APART = [("mesofoam.lattice", "mesofoam.calibrate")]


def _modules():
    out = {}
    for pkg, folder in SOURCES.items():
        for f in folder.rglob("*.py"):
            rel = f.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([pkg, *parts])
            if pkg == "mesofoam" and parts[:1] == ["calibrate"]:
                continue
            out[name] = (f, f.name == "__init__.py")
    return out


MODULES = _modules()


def _layer(name: str) -> int:
    if name == ROOT_MODULE:
        return 0
    for prefix, layer in LAYERS:
        if name == prefix or name.startswith(prefix + "."):
            return layer
    raise AssertionError(f"module {name} has no layer in tests/test_architecture.py")


def _resolve(module: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(name):
    """(imported module, line, is_deferred, imported names) of every mesofoam import of a module."""
    path, is_pkg = MODULES[name]
    tree = ast.parse(path.read_text())
    top = set()  # module level: the body, and inside module-level try/if blocks
    todo = list(tree.body)
    while todo:
        n = todo.pop()
        top.add(id(n))
        if isinstance(n, (ast.Try, ast.If)):
            todo += n.body + n.orelse + getattr(n, "finalbody", []) + [x for h in getattr(n, "handlers", []) for x in h.body]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("mesofoam"):
                    out.append((a.name, node.lineno, id(node) not in top, []))
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(name, is_pkg, node)
            if target.startswith("mesofoam"):
                names = [a.name for a in node.names]
                for a in names:  # "from . import fft" imports the module mesofoam.lattice.fft
                    if f"{target}.{a}" in MODULES:
                        out.append((f"{target}.{a}", node.lineno, id(node) not in top, []))
                out.append((target, node.lineno, id(node) not in top, names))
    return out


def test_every_module_has_a_layer():
    for name in MODULES:
        _layer(name)


def test_dependencies_run_one_way():
    bad = []
    for name in MODULES:
        for target, line, _, _ in _imports(name):
            if target not in MODULES and target.rsplit(".", 1)[0] in MODULES:
                target = target.rsplit(".", 1)[0]
            if target == "mesofoam":
                continue
            if _layer(target) > _layer(name):
                bad.append(f"{name}:{line} imports {target} (layer {_layer(target)} > {_layer(name)})")
            for a, b in SIBLINGS_APART:
                for x, y in ((a, b), (b, a)):
                    if name.startswith(x) and target.startswith(y):
                        bad.append(f"{name}:{line} imports {target}: {x} and {y} must not depend on each other")
    assert not bad, "\n".join(bad)


def test_no_private_names_across_modules():
    bad = [f"{name}:{line} imports {a} from {target}" for name in MODULES
           for target, line, _, names in _imports(name) for a in names
           if a.startswith("_") and not a.startswith("__") and target != name]
    assert not bad, "\n".join(bad)


def _graph():
    return {n: {t for t, *_ in _imports(n) if t in MODULES and t not in (n, ROOT_MODULE)} for n in MODULES}


def test_no_import_cycles():
    """No module reaches itself through mesofoam imports, module-level or deferred (a deferred import
    that only hides a cycle is still a cycle)."""
    graph, state, found = _graph(), {}, []

    def visit(n, stack):
        state[n] = 1
        for t in sorted(graph[n]):
            if state.get(t) == 1:
                found.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif not state.get(t):
                visit(t, stack + [t])
        state[n] = 2

    for n in sorted(graph):
        if not state.get(n):
            visit(n, [n])
    assert not found, "import cycles:\n" + "\n".join(found)

#: (importing module prefix, imported module prefix): why that import waits for the function that needs it
DEFERRED = {
    ("mesofoam.cli", "mesofoam"): "a command's machinery loads when it runs (first line in < 0.5 s)",
    ("mesofoam.commands", "mesofoam"): "a command's machinery loads when it runs (first line in < 0.5 s)",
    ("mesofoam.pipeline", "mesofoam"): "a stage's machinery loads when the stage runs, after its first line",
    ("mesofoam.scene", "mesofoam.lattice.engine"): "numba loads when a run is built, not when a scene is read",
    ("mesofoam.lattice.effects", "mesofoam.lattice"): "numba kernels and FFT plans load when a run is built",
    ("mesofoam.calibrate.foam.equilibrium", "mesofoam.calibrate.foam"): "numba only on the compiled path",
    ("mesofoam.calibrate.foam.linsolve", "mesofoam.calibrate.foam"): "numba only on the compiled path (gmres_ldl)",
    ("mesofoam.calibrate.foam.coarsen", "mesofoam.calibrate.foam"): "numba only on the compiled path (kernels)",
    ("mesofoam.calibrate.foam.patch", "mesofoam.calibrate.foam"): "numba only on the compiled path (patch_index, "
                                                                  "kernels)",
    ("mesofoam.calibrate.foam.ldl", "mesofoam.calibrate.foam"): "numba only on the compiled path (supernodal, "
                                                                "pattern_maps, gmres_ldl)",
    ("mesofoam.calibrate.effects", "mesofoam.calibrate.foam.relax"): "scipy loads when a run starts, not when a "
                                                                     "scene naming effects is read",
    ("mesofoam.calibrate.effects", "mesofoam.calibrate.frames"): "xarray loads when a run records frames, not "
                                                                 "when a scene naming effects is read",
}


def test_deferred_imports_only_where_a_reason_is_given():
    """Imports at module level; a function-level import of mesofoam code only where DEFERRED says why."""
    bad = [f"{name}:{line} imports {target} inside a function" for name in MODULES
           for target, line, deferred, _ in _imports(name)
           if deferred and not any((name == a or name.startswith(a + ".")) and (target == b or target.startswith(b + "."))
                                   for a, b in DEFERRED)]
    assert not bad, "\n".join(bad)
