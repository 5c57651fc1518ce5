"""The architecture's rules, checked from the source (docs/architecture.md):

- the layers import one way: cli -> {study, gym} -> master -> experiment -> {policy, fmi};
  agent and fmu_build stand alone;
- no import circle among the project's modules;
- no private name (leading underscore) imported from another module, nor a private field
  read from another object;
- every import from one package into another is declared in ``CROSS_PACKAGE``;
- no function over 60 lines.

Every import statement of the project's packages is read (also the ones inside functions,
which load lazily, and the ones under ``TYPE_CHECKING``), and so is every module named by a
string in a module that calls ``importlib.import_module``: a wrong-way import fails here
whether or not a test runs the code that holds it. Each rule has a test that it catches
an offender added to a copy of the tree.
"""

from __future__ import annotations

import ast
import functools
import itertools
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import repo_paths

REPO = repo_paths.REPO

# cosim's sub-packages by rank: a layer may import layers of lower rank, never its peers or above
# api: the Python facade for scripts (docs/python.md), at the application's edge as cli is
COSIM_LAYERS = {"fmi": 0, "policy": 0, "experiment": 1, "master": 2, "study": 3, "gym": 3, "cli": 4, "api": 4}
# which of the project's packages each package may import (which modules of them: CROSS_PACKAGE)
PACKAGES = {"cosim": {"cosim", "agent", "fmu_build"}, "agent": {"agent"}, "fmu_build": {"fmu_build"}}
# the project's modules: the packages and the benchmark scripts (they import, nothing imports them)
PROJECT = (*PACKAGES, "benchmarks")
# Every import from one of the project's packages into another: importer (a cosim layer, or a
# package) -> the modules it may import ("package.*": any of that package's). A new tie fails
# test_every_import_across_packages_is_declared until it is written here.
CROSS_PACKAGE = {
    "cosim.fmi": {"agent.compilation_cache"},  # the native stepping loop, compiled and cached as the agent's kernels
    "cosim.policy": {"agent", "agent.settings", "agent.variants"},  # the registry makes the agent's policies
    "cosim.experiment": {"agent.metrics", "agent.validation"},  # the metric's bounds; pydantic errors as lines
    "cosim.gym": {"agent.metrics", "agent.settings", "agent.signal_norm", "agent.validation"},  # the reward
    "cosim.study": {"agent.metrics"},  # the paper's metrics
    # the build and export-controller commands, at the application's edge: the stored description
    # of a fitted controller (agent) handed to the controller FMU's generator (fmu_build)
    "cosim.cli": {
        "agent.controller_description",
        "fmu_build.command",
        "fmu_build.controller_codegen",
        "fmu_build.controller_fmu",
        "fmu_build.closed_loop_ssp",  # export-controller --ssp: the closed loop's archive
    },
    "benchmarks": {"agent.*", "cosim.*", "fmu_build.*"},  # they measure every part
}
MAX_FUNCTION_LINES = 60
NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make", "_field_defaults"}  # public despite the underscore


@functools.cache
def _parse(source: str) -> ast.Module:
    return ast.parse(source)  # the copies of the tree in the offender tests parse once


def _tree(path: Path) -> ast.Module:
    return _parse(path.read_text())


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in the file, ``import_module``'s included."""
    return _imports_in(path.read_text())


@functools.cache
def _imports_in(source: str) -> list[tuple[int, str]]:
    found = []
    tree = _parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative imports would hide the layer they reach
                found.append((node.lineno, "." * node.level + (node.module or "")))
            else:
                module = node.module or ""
                # `from cosim import master` names a sub-package too
                found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names]
    return found + _named_modules(tree)


def _named_modules(tree: ast.Module) -> list[tuple[int, str]]:
    """The modules a file loads by name: ``import_module("fmu_build.controller_fmu")``, and, in a
    file that calls ``import_module``, every dotted string naming a project module (a table of
    command modules)."""
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call) and _is_import_module(node.func)]
    if not calls:
        return []
    direct = {id(call.args[0]) for call in calls if call.args}
    strings = [node for node in ast.walk(tree) if isinstance(node, ast.Constant) and isinstance(node.value, str)]
    named = [
        (node.lineno, node.value)
        for node in strings
        if node.value.split(".")[0] in PROJECT and ("." in node.value or id(node) in direct)
    ]
    return [(line, name) for line, name in named if all(part.isidentifier() for part in name.split("."))]


def _is_import_module(function: ast.expr) -> bool:
    return (isinstance(function, ast.Attribute) and function.attr == "import_module") or (
        isinstance(function, ast.Name) and function.id == "import_module"
    )


def _sources(package: str) -> list[Path]:
    return sorted(p for p in (REPO / package).rglob("*.py") if "__pycache__" not in p.parts)


def _layer(parts: list[str]) -> str | None:
    return parts[1] if len(parts) > 1 and parts[1] in COSIM_LAYERS else None


def _violations() -> list[str]:
    problems = []
    for package, allowed in PACKAGES.items():
        for path in _sources(package):
            relative = path.relative_to(REPO)
            own_layer = _layer(list(relative.with_suffix("").parts)) if package == "cosim" else None
            for line, module in _imports(path):
                where = f"{relative}:{line}: imports {module}"
                if module.startswith("."):
                    problems.append(f"{where} (relative; write the absolute module)")
                    continue
                top = module.split(".")[0]
                if top in PACKAGES and top not in allowed:
                    problems.append(f"{where} ({package} may import only {sorted(allowed)})")
                if package != "cosim" or top != "cosim":
                    continue
                target = _layer(module.split("."))
                if own_layer is None or target is None or target == own_layer:
                    continue
                if COSIM_LAYERS[target] >= COSIM_LAYERS[own_layer]:
                    problems.append(f"{where} (cosim.{own_layer} may not import cosim.{target})")
    return problems


# --- the import graph of the project's modules ---


@dataclass(frozen=True)
class Edge:
    source: str  # module names
    target: str
    where: str  # path:line of the import


def _modules() -> dict[str, Path]:
    """Every module of the project by name (``agent.policy``; a package by its own name)."""
    modules = {}
    for package in PROJECT:
        for path in _sources(package):
            parts = path.relative_to(REPO).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def _module_of(name: str, importer: str, modules: dict[str, Path]) -> str | None:
    """The project module that ``name`` (imported by ``importer``) loads: its longest prefix
    that is a module. A benchmark script's bare ``import agent_step`` is its sibling's."""
    if name.startswith("."):  # relative: from the importer's package
        level = len(name) - len(name.lstrip("."))
        package = importer.split(".") if modules[importer].name == "__init__.py" else importer.split(".")[:-1]
        name = ".".join(package[: len(package) - level + 1] + [p for p in name.lstrip(".").split(".") if p])
    parts = name.split(".")
    folder = modules[importer].parent
    if parts[0] not in PROJECT and not (folder / "__init__.py").exists() and (folder / f"{parts[0]}.py").exists():
        parts = [*folder.relative_to(REPO).parts, *parts]
    for end in range(len(parts), 0, -1):
        if ".".join(parts[:end]) in modules:
            return ".".join(parts[:end])
    return None


def _edges() -> list[Edge]:
    modules = _modules()
    edges = []
    for module, path in modules.items():
        for line, name in _imports(path):
            target = _module_of(name, module, modules)
            if target is not None and target != module:
                edges.append(Edge(module, target, f"{path.relative_to(REPO)}:{line}"))
    return edges


def _components(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for successor in sorted(graph.get(node, ())):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = []
            while not component or component[-1] != node:
                component.append(stack.pop())
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _shortest_cycle(start: str, graph: dict[str, set[str]]) -> list[str]:
    """The shortest path from ``start`` back to itself (breadth first), as modules."""
    previous: dict[str, str] = {}
    frontier = [start]
    while start not in previous:
        reached = []
        for node in frontier:
            for successor in sorted(graph.get(node, ())):
                if successor not in previous:
                    previous[successor] = node
                    reached.append(successor)
        frontier = reached
    path = [start]
    while len(path) == 1 or path[-1] != start:
        path.append(previous[path[-1]])
    return path[::-1]


def _cycles() -> list[str]:
    """Each circle of imports, as a path of modules with where each import is."""
    edges = _edges()
    graph: dict[str, set[str]] = {}
    for edge in edges:
        graph.setdefault(edge.source, set()).add(edge.target)
    where = {}
    for edge in edges:
        where.setdefault((edge.source, edge.target), edge.where)
    cycles = []
    for component in _components(graph):
        inside = {node: graph[node] & set(component) for node in component}
        path = _shortest_cycle(component[0], inside)
        steps = [f"{a} -> {b} ({where[a, b]})" for a, b in itertools.pairwise(path)]
        cycles.append(" ; ".join(steps) + (f" [circle among {component}]" if len(component) > len(path) - 1 else ""))
    return cycles


# --- private names, cross-package edges, long functions ---


def _private_imports() -> list[str]:
    problems = []
    modules = _modules()
    for module, path in modules.items():
        for line, name in _imports(path):
            target = _module_of(name, module, modules)
            if target is None:
                continue
            private = [p for p in name.split(".") if p.startswith("_") and not p.startswith("__")]
            if private:
                problems.append(f"{path.relative_to(REPO)}:{line}: imports {name} (private to {target})")
    return problems


def _declared_in_class(tree: ast.Module) -> dict[ast.AST, set[str]]:
    """Per node inside a class: the names that class declares (its own fields and methods)."""
    owned: dict[ast.AST, set[str]] = {}
    for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
        nodes = list(ast.walk(cls))
        names = {n.attr for n in nodes if isinstance(n, ast.Attribute) and _is_name(n.value, "self")}
        names |= {
            t.id
            for s in cls.body
            if isinstance(s, ast.AnnAssign | ast.Assign)
            for t in ast.walk(s)
            if isinstance(t, ast.Name)
        }
        names |= {s.name for s in cls.body if isinstance(s, ast.FunctionDef)}
        for node in nodes:
            owned.setdefault(node, set()).update(names)
    return owned


def _is_name(node: ast.expr, name: str) -> bool:
    return isinstance(node, ast.Name) and node.id == name


def _private_reads() -> list[str]:
    """``other._field``: a private name of an object or a module read outside the class that
    declares it (``self._x`` and ``cls._x`` are the object's own; other packages' modules are
    not the project's business)."""
    problems = []
    for path in (p for package in PROJECT for p in _sources(package)):
        for line, base, name in _private_reads_in(path.read_text()):
            problems.append(f"{path.relative_to(REPO)}:{line}: reads {base}.{name} (private to its object or module)")
    return problems


@functools.cache
def _private_reads_in(source: str) -> list[tuple[int, str, str]]:
    tree = _parse(source)
    imports = [n for n in ast.walk(tree) if isinstance(n, ast.Import)]
    foreign = {a.asname or a.name for n in imports for a in n.names if a.name.split(".")[0] not in PROJECT}
    owned = _declared_in_class(tree)
    found = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)):
            continue
        name, base = node.attr, node.value.id
        if not name.startswith("_") or name.startswith("__") or name in NAMEDTUPLE_API:
            continue
        if base not in ("self", "cls") and base not in foreign and name not in owned.get(node, ()):
            found.append((node.lineno, base, name))
    return found


def _importer_key(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "cosim" and len(parts) > 1 and parts[1] in COSIM_LAYERS else parts[0]


def _allows(allowed: set[str], target: str) -> bool:
    """Whether ``allowed`` names ``target``: itself, or ``package.*`` for a package and its modules."""
    wildcards = [a[:-2] for a in allowed if a.endswith(".*")]
    return target in allowed or any(target == w or target.startswith(w + ".") for w in wildcards)


def _undeclared_cross_package() -> list[str]:
    problems = []
    for edge in _edges():
        if edge.source.split(".")[0] == edge.target.split(".")[0]:
            continue
        key = _importer_key(edge.source)
        if not _allows(CROSS_PACKAGE.get(key, set()), edge.target):
            problems.append(
                f"{edge.where}: {edge.source} imports {edge.target} (not declared for {key} in CROSS_PACKAGE)"
            )
    return problems


def _unused_declarations() -> list[str]:
    used = {(_importer_key(e.source), e.target) for e in _edges() if e.source.split(".")[0] != e.target.split(".")[0]}
    return [
        f"{key} -> {target}"
        for key, allowed in CROSS_PACKAGE.items()
        for target in sorted(allowed)
        if not any(k == key and _allows({target}, t) for k, t in used)
    ]


def _functions(tree: ast.AST, prefix: str = "") -> Iterator[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            yield prefix + node.name, node
            yield from _functions(node, f"{prefix}{node.name}.")
        elif isinstance(node, ast.ClassDef):
            yield from _functions(node, f"{prefix}{node.name}.")
        else:
            yield from _functions(node, prefix)


def _long_functions() -> list[str]:
    problems = []
    for path in (p for package in ("cosim", "agent", "fmu_build", "benchmarks") for p in _sources(package)):
        for name, node in _functions(_tree(path)):
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                problems.append(f"{path.relative_to(REPO)}:{node.lineno}: {name} is {length} lines")
    return problems


# --- the tests ---


def test_imports_run_one_way_through_the_layers():
    problems = _violations()
    assert not problems, "imports against the layering:\n" + "\n".join(problems)


def test_every_cosim_module_belongs_to_a_layer():
    def loose(path: Path) -> bool:
        parts = path.relative_to(REPO / "cosim").parts
        return parts[0] not in COSIM_LAYERS and parts != ("__init__.py",)

    outside = [str(p.relative_to(REPO)) for p in _sources("cosim") if loose(p)]
    assert not outside, f"modules outside the layers {sorted(COSIM_LAYERS)}: {outside}"


def test_no_import_circle():
    cycles = _cycles()
    assert not cycles, "import circles (each a module doing two jobs?):\n" + "\n".join(cycles)


def test_no_private_name_is_imported_from_another_module():
    problems = _private_imports()
    assert not problems, "private names imported:\n" + "\n".join(problems)


def test_no_private_field_is_read_from_outside_its_class():
    problems = sorted(_private_reads())
    assert not problems, "private names read from outside:\n" + "\n".join(problems)


def test_every_import_across_packages_is_declared():
    problems = _undeclared_cross_package()
    assert not problems, "imports across packages not in CROSS_PACKAGE:\n" + "\n".join(problems)


def test_every_declared_import_across_packages_is_used():
    unused = _unused_declarations()
    assert not unused, f"CROSS_PACKAGE declares imports no module makes (remove them): {unused}"


def test_no_function_is_longer_than_60_lines():
    problems = _long_functions()
    assert not problems, f"functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(problems)


# --- each check catches an offender, in a copy of the tree with one offending module added ---


@pytest.fixture
def tree_copy(tmp_path, monkeypatch):
    """Add a module to a copy of the project's packages: ``add("agent/offender.py", source)``."""
    for name in PROJECT:
        shutil.copytree(REPO / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setitem(globals(), "REPO", tmp_path)

    def add(relative: str, source: str) -> None:
        (tmp_path / relative).write_text(source)

    return add


@pytest.mark.parametrize(
    ("package", "source", "expected"),
    [
        ("agent", "from cosim.policy.protocol import Policy\n", "agent may import only"),
        ("cosim/fmi", "from cosim.master.run import Run\n", "cosim.fmi may not import cosim.master"),
        ("cosim/master", "def f():\n    from cosim.study import report\n", "cosim.master may not import cosim.study"),
        ("cosim/policy", "import cosim.fmi.fmi2\n", "cosim.policy may not import cosim.fmi"),
        ("cosim/master", "import importlib\nimportlib.import_module('cosim.cli.run')\n", "may not import cosim.cli"),
    ],
)
def test_the_check_catches_a_wrong_way_import(tree_copy, package, source, expected):
    tree_copy(f"{package}/offender.py", source)
    assert any(expected in problem for problem in _violations())


def test_the_cycle_check_catches_a_circle_through_lazy_and_type_checking_imports(tree_copy):
    tree_copy("agent/offender_a.py", "def f():\n    from agent.offender_b import g\n")
    tree_copy(
        "agent/offender_b.py", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import agent.offender_c\n"
    )
    tree_copy("agent/offender_c.py", "from agent import offender_a\n")
    expected = (
        "agent.offender_a -> agent.offender_b (agent/offender_a.py:2) ; "
        "agent.offender_b -> agent.offender_c (agent/offender_b.py:3) ; "
        "agent.offender_c -> agent.offender_a (agent/offender_c.py:1)"
    )
    assert expected in _cycles()


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from fmu_build.codegen import MODEL_DATA_FILE, _guid\n", "imports fmu_build.codegen._guid"),
        ("def f():\n    from fmu_build import _hidden_module\n", "imports fmu_build._hidden_module"),
    ],
)
def test_the_private_import_check_catches_one(tree_copy, source, expected):
    tree_copy("fmu_build/offender.py", source)
    assert any(expected in problem for problem in _private_imports())


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("def f(policy):\n    return policy._carry\n", "fmu_build/offender.py:2: reads policy._carry"),
        ("from fmu_build import codegen\nx = codegen._guid\n", "fmu_build/offender.py:2: reads codegen._guid"),
    ],
)
def test_the_private_read_check_catches_one(tree_copy, source, expected):
    tree_copy("fmu_build/offender.py", source)
    assert any(expected in problem for problem in _private_reads())


def test_the_private_read_check_leaves_a_class_its_own_fields(tree_copy):
    source = (
        "class A:\n    _x = 1\n    def same(self, other):\n        return self._x + other._x\nnamed = p._replace(a=1)\n"
    )
    tree_copy("fmu_build/offender.py", source)
    assert not [problem for problem in _private_reads() if "offender" in problem]


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        ("cosim/master/offender.py", "from agent.policy import ActiveInferencePolicy\n", "cosim.master"),
        ("cosim/experiment/offender.py", "import agent.reservoir\n", "imports agent.reservoir"),
        ("cosim/study/offender.py", "import importlib\nimportlib.import_module('fmu_build.rom')\n", "cosim.study"),
        ("cosim/cli/offender.py", "from fmu_build.rom import ReducedModel\n", "imports fmu_build.rom"),
        ("fmu_build/offender.py", "def f():\n    from agent.metrics import efficiency\n", "not declared for fmu_build"),
    ],
)
def test_the_cross_package_check_catches_an_undeclared_import(tree_copy, module, source, expected):
    tree_copy(module, source)
    assert any(expected in problem and "offender.py" in problem for problem in _undeclared_cross_package())


def test_the_cross_package_check_catches_an_unused_declaration(monkeypatch):
    monkeypatch.setitem(CROSS_PACKAGE, "cosim.master", {"agent.reservoir"})
    assert "cosim.master -> agent.reservoir" in _unused_declarations()


def test_the_length_check_catches_a_long_function(tree_copy):
    body = "".join(f"        x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES - 1))
    tree_copy("benchmarks/offender.py", f"class A:\n    def long(self):\n{body}        return 0\n")
    tree_copy("cosim/fmi/offender.py", f"class B:\n    def fits(self):\n{body}")
    problems = [problem for problem in _long_functions() if "offender" in problem]
    assert problems == [f"benchmarks/offender.py:2: A.long is {MAX_FUNCTION_LINES + 1} lines"]
