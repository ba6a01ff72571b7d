"""The house rules of the package layout (docs/architecture.md, "Packages"), checked on the source.

Data flows one way: a subpackage imports only the ones below it in `MAY_IMPORT`; no module
imports another that imports it back, at module level or inside a function (imports under
`if TYPE_CHECKING:` do not count); at most six plain modules sit directly in armctl/; every
subpackage says in its docstring what it owns.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "armctl"
ALL = "*"
MAY_IMPORT = {  # top-level part of armctl -> the parts it may import (itself always)
    "errors": set(),
    "resources": set(),
    "rotation": {"errors"},
    "dynamixel": {"errors"},
    "trajectory": {"errors", "rotation"},
    "config": {"errors", "resources", "rotation", "trajectory", "dynamixel"},
    "kinematics": {"errors", "rotation", "config"},
    "scene": {"errors", "resources", "rotation", "config", "dynamixel", "kinematics"},
    "planning": {"errors", "rotation", "trajectory", "config", "kinematics", "scene"},
    "control": {"errors", "config", "kinematics", "planning"},
    "hardware": {"errors", "config", "dynamixel", "scene"},
    "emulator": {"errors", "config", "dynamixel", "hardware"},
    "views": {"errors", "config", "scene", "control"},
    "remote": {"errors", "config", "control", "views", "hardware"},
    "cli": ALL,
    "__init__": ALL,  # the public API, every name loaded on first use
    "__main__": {"cli"},
}


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


MODULES = modules()


def imports(name: str, path: Path) -> set[str]:
    """The armctl modules `name` imports, wherever in the file, except under TYPE_CHECKING."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = {id(node) for branch in ast.walk(tree)
               if isinstance(branch, ast.If) and "TYPE_CHECKING" in ast.unparse(branch.test)
               for node in ast.walk(branch)}
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base for alias in node.names]
        else:
            continue
        for target in targets:
            while target not in MODULES and "." in target:
                target = target.rpartition(".")[0]
            if target in MODULES and target != name and not name.startswith(target + "."):
                found.add(target)
    return found


GRAPH = {name: imports(name, path) for name, path in MODULES.items()}


def part(module: str) -> str:
    """The top-level part of armctl a module belongs to: "kinematics", "errors", "__init__"."""
    pieces = module.split(".")
    return pieces[1] if len(pieces) > 1 else "__init__"


def test_every_part_of_the_package_is_in_the_layering():
    assert {part(m) for m in MODULES} == set(MAY_IMPORT)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_point_down_the_data_flow(name):
    allowed = MAY_IMPORT[part(name)]
    if allowed == ALL:
        return
    wrong = sorted(t for t in GRAPH[name] if part(t) != part(name) and part(t) not in allowed)
    assert not wrong, f"{name} imports {wrong}; {part(name)} may import only {sorted(allowed)}"


def test_no_import_cycles():
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for module in GRAPH:
        if module not in index:
            visit(module)
    assert cycles == []


def test_few_plain_modules_at_the_top_and_every_subpackage_says_what_it_owns():
    plain = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(plain) <= 6, plain
    for init in PACKAGE.rglob("__init__.py"):
        if "__pycache__" not in init.parts and init.parent != PACKAGE:
            doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8")))
            assert doc and len(doc) > 40, f"{init.relative_to(PACKAGE.parent)} needs a docstring: what it owns"


INTERPRETER_WIDE = {"setswitchinterval", "setrecursionlimit", "settrace", "setprofile", "set_threshold"}


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_module_changes_interpreter_wide_settings(name):
    """armctl runs inside other people's programs: what it needs of the interpreter it gets
    another way (the virtual bus serves from a process of its own)."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    calls = {node.func.attr for node in ast.walk(tree)
             if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)}
    assert not calls & INTERPRETER_WIDE


def test_pip_install_ships_every_subpackage():
    """pyproject.toml lists the packages by hand (configs/ and sim/ are mapped into the package):
    a subpackage missing there is missing from every non-editable install."""
    import tomllib

    listed = set(tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    on_disk = {name for name, path in MODULES.items() if path.name == "__init__.py"}
    assert on_disk <= listed, sorted(on_disk - listed)


def test_config_does_not_import_hardware():
    config = {m for m in MODULES if part(m) == "config"}
    assert not any(part(t) == "hardware" for m in config for t in GRAPH[m])
