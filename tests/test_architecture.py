"""The import structure of src/soarobot: no cycles and no import from a layer above (docs/architecture.md).

Every import counts, those inside functions included: the graph is read from the source with `ast`, not from
what Python happened to load.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

# the layer of every package, lowest first: a module imports only from its own layer and the ones below
from soarobot.foundation.layers import RANK

SRC = Path(__file__).resolve().parents[1] / "src"


def modules(src: Path = SRC) -> dict[str, tuple[Path, bool]]:
    """Every module of the soarobot package: dotted name -> (file, is a package's __init__)."""
    found = {}
    for f in sorted((src / "soarobot").rglob("*.py")):
        parts = list(f.relative_to(src).with_suffix("").parts)
        package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if package else parts)] = (f, package)
    return found


def imports(src: Path = SRC) -> dict[str, set[str]]:
    """The import graph: module -> the soarobot modules it imports anywhere in its file. ``from P import m``
    with m a module of package P counts as importing m (and P only for names that are not modules)."""
    mods = modules(src)
    graph = {}
    for name, (path, package) in mods.items():
        here = name if package else name.rpartition(".")[0]
        out = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                out.update(a.name for a in node.names if a.name in mods)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")[: len(here.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target not in mods:
                    continue
                subs = {f"{target}.{a.name}" for a in node.names} & set(mods)
                out.update(subs)
                if len(subs) < len(node.names):
                    out.add(target)
        out.discard(name)
        graph[name] = out
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def layer(module: str) -> int | None:
    """The rank of ``module``'s layer (its top-level name under soarobot), None for the package itself."""
    parts = module.split(".")
    return None if len(parts) == 1 else RANK.get(parts[1])


def upward(graph: dict[str, set[str]]) -> list[str]:
    """Every import of a module from a layer above its own, as "a -> b"."""
    return [
        f"{a} -> {b}"
        for a in sorted(graph)
        for b in sorted(graph[a])
        if layer(a) is not None and layer(b) is not None and layer(b) > layer(a)
    ]


def test_every_module_has_a_layer():
    missing = sorted({m.split(".")[1] for m in modules() if "." in m} - set(RANK))
    assert missing == [], f"modules without a layer in soarobot.foundation.layers.LAYERS: {missing}"


def test_no_import_cycles():
    assert cycles(imports()) == []


def test_no_import_from_a_layer_above():
    assert upward(imports()) == []


def test_the_package_imports_nothing_eagerly():
    """soarobot/__init__ loads its public names on first use (PEP 562), so it sits above every layer."""
    assert imports()["soarobot"] == set()


@pytest.mark.parametrize(
    "where, line, kind",
    [
        ("soarobot/foundation/errors.py", "\ndef _cycle():\n    from . import checks\n", "cycle"),
        ("soarobot/foundation/mujoco_compat.py", "\ndef _up():\n    from ..render import backend\n", "upward"),
    ],
)
def test_a_cycle_or_an_upward_import_is_caught(tmp_path, where, line, kind):
    """The checks above fail when an import inside a function brings a cycle or an upward import back."""
    import shutil

    shutil.copytree(SRC / "soarobot", tmp_path / "soarobot", ignore=shutil.ignore_patterns("__pycache__"))
    with open(tmp_path / where, "a", encoding="utf-8") as f:
        f.write(line)
    graph = imports(tmp_path)
    if kind == "cycle":
        assert cycles(graph) != []
    else:
        assert cycles(graph) == [] and upward(graph) == ["soarobot.foundation.mujoco_compat -> soarobot.render.backend"]


def test_the_compiled_loop_knows_laws_only_through_the_registry():
    """loop.py names no law (no law module, class or controller name); every module in control/registry.py's
    LAWS is a whole law (State, work, step, CONTROLLER) whose step takes the named state and at most 8
    parameters, and the registry is what make_controller and the command line list."""
    from soarobot import control
    from soarobot.control import registry
    from soarobot.simulation.scenario import CONTROLLERS as SCENARIO_CONTROLLERS

    tree = ast.parse((SRC / "soarobot" / "simulation" / "loop.py").read_text(encoding="utf-8"))
    identifiers = (
        {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        | {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
        | {a.name.rsplit(".", 1)[-1] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
        | {(n.module or "").rsplit(".", 1)[-1] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    )
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    for m in registry.MODULES:  # its module and class by identifier; its name ("act" is also MuJoCo's) as a string
        assert not {m.__name__.rsplit(".", 1)[1], m.CONTROLLER.__name__} & identifiers, f"loop.py names {m.__name__}"
        assert m.CONTROLLER.name not in strings, f"loop.py names the law {m.CONTROLLER.name!r}"
    for m in registry.MODULES:
        assert all(hasattr(m, a) for a in ("State", "work", "step", "CONTROLLER")), m.__name__
        params = list(__import__("inspect").signature(m.step.py_func).parameters)
        assert params[0] == "s" and len(params) <= 8, (m.__name__, params)
        assert "limits" in m.State._fields and m.CONTROLLER.name in control.CONTROLLERS
    assert SCENARIO_CONTROLLERS == tuple(control.CONTROLLERS)[: len(registry.LAWS)]


MAX_FUNCTION_LINES = 80  # issue 25: a longer function has two jobs; split it


def test_no_function_is_longer_than_80_lines():
    """Every function of src/soarobot, its docstring included, fits in MAX_FUNCTION_LINES lines."""
    long = []
    for name, (path, _) in modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{name}.{node.name}: {lines} lines")
    assert long == []
