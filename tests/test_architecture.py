"""The house's imports run downward only: every module of the package sits in one layer of
ARCHITECTURE.md, imports only from lower layers (or its own, without a circle), and importing
the package or a scenario loads neither sympy nor casadi."""

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pvs_verify"

#: The layers of ARCHITECTURE.md, lowest first. A new module must be placed here.
LAYERS = (
    ("leaves", {"version", "runtime", "runtime.atomic", "runtime.cache", "runtime.progress",
                "runtime.destinations", "runtime.journal", "runtime.processes", "runtime.inputs",
                "model", "model.choices", "model.geometry", "model.ranges",
                "model.target_motion", "model.symbolic_bridge", "outputs.verdict_guide",
                "outputs.typeset"}),
    ("functions", {"model.casadi_functions"}),
    ("model", {"model.closed_loop", "model.scenario", "model.numeric_claims",
               "model.domain_scan"}),
    ("integrators", {"compiled", "compiled.integrators", "model.experiments", "compiled.codegen",
                     "numeric.scipy_reference", "compiled.embedded", "compiled.sampled_loop"}),
    ("analysis", {"numeric", "numeric.linearised"}),
    ("simulation", {"numeric.simulation"}),
    ("checker", {"numeric.checker", "numeric.c_closed_loop"}),
    ("runs", {"outputs", "studies", "studies.sweep", "studies.commands", "outputs.plots",
              "outputs.formats", "studies.report", "studies.repair", "model.repair_spec"}),
    ("notebook display", {"display"}),
    ("command line", {"cli"}),
)


def module_name(path, root=PACKAGE):
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path, name, known):
    """The package modules that the module ``name`` (file ``path``) imports, anywhere in it
    (a function-level import counts as much as a top-level one)."""
    package = name.split(".")[:-1] if path.name != "__init__.py" else name.split(".")
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.startswith("pvs_verify"):
                target = node.module.removeprefix("pvs_verify").lstrip(".")
            else:
                continue
            for alias in node.names:
                child = f"{target}.{alias.name}" if target else alias.name
                out.add(child if child in known else target)
        elif isinstance(node, ast.Import):
            out.update(a.name.removeprefix("pvs_verify").lstrip(".") for a in node.names
                       if a.name.startswith("pvs_verify"))
    return {m for m in out if m in known and m != name}


def graph(root=PACKAGE):
    files = {module_name(p, root): p for p in root.rglob("*.py")}
    known = set(files)
    return {name: imports(path, name, known) for name, path in files.items()}


def violations(edges, layers):
    """What breaks the rule: modules without a layer, imports of a higher layer or of the
    package face, and circles (within a layer)."""
    level = {m: i for i, (_, members) in enumerate(layers) for m in members}
    problems = [f"{m}: not in any layer" for m in edges if m and m not in level]
    for m, targets in edges.items():
        for t in sorted(targets):
            if t == "":
                problems.append(f"{m} imports the package face")
            elif m and m in level and t in level and level[t] > level[m]:
                problems.append(f"{m} ({layers[level[m]][0]}) imports {t} "
                                f"({layers[level[t]][0]}): upward")
    state = {}

    def visit(m, path):
        state[m] = "open"
        for t in sorted(edges.get(m, ())):
            if state.get(t) == "open":
                problems.append("circle: " + " -> ".join(path[path.index(t):] + [t]))
            elif t not in state:
                visit(t, path + [t])
        state[m] = "done"

    for m in sorted(edges):
        if m not in state:
            visit(m, [m])
    return problems


def test_imports_run_downward_only():
    assert violations(graph(), LAYERS) == []


def test_the_rule_catches_an_upward_import_a_circle_and_an_unplaced_module():
    layers = (("low", {"a", "b"}), ("high", {"c"}))
    assert violations({"a": {"b"}, "b": set(), "c": {"a"}}, layers) == []
    assert any("upward" in p for p in violations({"a": {"c"}, "b": set(), "c": set()}, layers))
    assert any(p.startswith("circle: a -> b -> a")
               for p in violations({"a": {"b"}, "b": {"a"}, "c": set()}, layers))
    assert violations({"a": set(), "b": set(), "c": set(), "d": set()}, layers) == \
        ["d: not in any layer"]
    assert violations({"": set(), "a": {""}, "b": set(), "c": set()}, layers) == \
        ["a imports the package face"]


def test_the_reader_sees_function_level_and_relative_imports(tmp_path):
    pkg = tmp_path / "pvs_verify"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "low.py").write_text("X = 1\n")
    (pkg / "sub" / "mid.py").write_text("from .. import low\n")
    (pkg / "high.py").write_text("def f():\n    from .sub.mid import g\n    import pvs_verify.low\n")
    assert graph(pkg) == {"": set(), "sub": set(), "low": set(), "sub.mid": {"low"},
                          "high": {"sub.mid", "low"}}


@pytest.mark.parametrize("statement", ["import pvs_verify",
                                       "import pvs_verify.model.scenario",
                                       "import pvs_verify as pv; pv.Scenario; pv.experiment(2)"])
def test_importing_the_package_or_a_scenario_loads_no_sympy(statement):
    code = f"{statement}; import sys; print(sorted({{'sympy', 'casadi'}} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout
    assert out.strip() == "[]"


def test_the_face_names_resolve_and_are_listed():
    import pvs_verify as pv

    for name in pv.__all__:
        assert getattr(pv, name) is not None, name
    assert set(pv.__all__) <= set(dir(pv))
    with pytest.raises(AttributeError):
        pv.no_such_name


def test_version_is_the_projects():
    from pvs_verify import __version__

    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert __version__ == meta["project"]["version"]


def test_notebooks_import_only_from_the_face():
    for path in sorted((ROOT / "notebooks").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("pvs_verify"):
                assert node.module == "pvs_verify", f"{path.name}: from {node.module} import"
            if isinstance(node, ast.Import):
                assert all(a.name == "pvs_verify" or not a.name.startswith("pvs_verify")
                           for a in node.names), path.name


def test_every_public_function_documents_its_parameters():
    import inspect

    import pvs_verify as pv

    missing = [name for name in pv.__all__ if inspect.isfunction(getattr(pv, name))
               and inspect.signature(getattr(pv, name)).parameters
               and "Parameters\n" not in (inspect.getdoc(getattr(pv, name)) or "")]
    assert missing == []
