"""The layers import one way: cli -> {study, gym} -> master -> experiment -> {policy, fmi}; agent and
fmu_build stand alone (docs/architecture.md).

Every import statement of the project's packages is read from the source (also the ones
inside functions, which load lazily), so a wrong-way import fails here whether or not a
test runs the code that holds it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import repo_paths

REPO = repo_paths.REPO

# cosim's sub-packages by rank: a layer may import layers of lower rank, never its peers or above
COSIM_LAYERS = {"fmi": 0, "policy": 0, "experiment": 1, "master": 2, "study": 3, "gym": 3, "cli": 4}
# which of the project's packages each package may import
PACKAGES = {"cosim": {"cosim", "agent"}, "agent": {"agent"}, "fmu_build": {"fmu_build"}}


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in the file."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative imports would hide the layer they reach
                found.append((node.lineno, "." * node.level + (node.module or "")))
            else:
                module = node.module or ""
                # `from cosim import master` names a sub-package too
                found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names]
    return found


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


def test_imports_run_one_way_through_the_layers():
    problems = _violations()
    assert not problems, "imports against the layering:\n" + "\n".join(problems)


def test_every_cosim_module_belongs_to_a_layer():
    def loose(path: Path) -> bool:
        parts = path.relative_to(REPO / "cosim").parts
        return parts[0] not in COSIM_LAYERS and parts != ("__init__.py",)

    outside = [str(p.relative_to(REPO)) for p in _sources("cosim") if loose(p)]
    assert not outside, f"modules outside the layers {sorted(COSIM_LAYERS)}: {outside}"


@pytest.mark.parametrize(
    ("package", "source", "expected"),
    [
        ("agent", "from cosim.policy.protocol import Policy\n", "agent may import only"),
        ("cosim/fmi", "from cosim.master.run import Run\n", "cosim.fmi may not import cosim.master"),
        ("cosim/master", "def f():\n    from cosim.study import report\n", "cosim.master may not import cosim.study"),
        ("cosim/policy", "import cosim.fmi.instance\n", "cosim.policy may not import cosim.fmi"),
    ],
)
def test_the_check_catches_a_wrong_way_import(tmp_path, monkeypatch, package, source, expected):
    # the same check on a copy of the tree with one offending module added
    import shutil

    for name in PACKAGES:
        shutil.copytree(REPO / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / package / "offender.py").write_text(source)
    monkeypatch.setitem(globals(), "REPO", tmp_path)
    assert any(expected in problem for problem in _violations())
