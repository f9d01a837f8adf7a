"""The house's imports run downward only: the folders are the layers of ARCHITECTURE.md. Every
module sits in the layer of its package (``derivations`` at the bottom, then the subpackages of
``pvs_verify``, lower first, and the few modules at its top), imports only from its own layer or
lower ones, without a circle, and never the package face; ``derivations`` imports nothing of
``pvs_verify``. Importing the package or a scenario loads neither sympy nor casadi."""

import ast
import importlib.metadata
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "pvs_verify"
DERIVATIONS = ROOT / "derivations"
#: The top-level packages of the project, each read by :func:`graph`.
TOPS = ("pvs_verify", "derivations")
#: The package face: ``pvs_verify/__init__.py``; nothing inside imports it.
FACE = "pvs_verify"

#: The layers of ARCHITECTURE.md, lowest first: a package (its modules and subpackages) or one
#: module at the top of ``pvs_verify``. A new folder or top module must be placed here.
LAYERS = (
    ("derivations", "derivations"),
    ("version", "pvs_verify.version"),
    ("runtime", "pvs_verify.runtime"),
    ("model", "pvs_verify.model"),
    ("compiled", "pvs_verify.compiled"),
    ("numeric", "pvs_verify.numeric"),
    ("outputs", "pvs_verify.outputs"),
    ("studies", "pvs_verify.studies"),
    ("notebook display", "pvs_verify.display"),
    ("command line", "pvs_verify.cli"),
)
#: At most this many modules at the top of the package (the face, version, display, cli...).
TOP_MODULES = 6


def module_name(path, root):
    """The module name of ``path`` under ``root`` (a package folder named as the package)."""
    parts = [root.name, *path.relative_to(root).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path, name, known):
    """The project modules that the module ``name`` (file ``path``) imports, anywhere in it
    (a function-level import counts as much as a top-level one), by full name."""
    package = name.split(".")[:-1] if path.name != "__init__.py" else name.split(".")
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.split(".")[0] in TOPS:
                target = node.module
            else:
                continue
            for alias in node.names:
                child = f"{target}.{alias.name}"
                out.add(child if child in known else target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] in TOPS)
    return {m for m in out if m in known and m != name}


def graph(*roots):
    """{module: the project modules it imports} of the packages ``roots`` (default: both)."""
    files = {module_name(p, root): p for root in roots or (PACKAGE, DERIVATIONS)
             for p in root.rglob("*.py")}
    known = set(files)
    return {name: imports(path, name, known) for name, path in files.items()}


def layer_of(module, layers):
    """The index of the layer holding ``module`` (the longest matching unit), or None."""
    best = None
    for i, (_, unit) in enumerate(layers):
        if module == unit or module.startswith(unit + "."):
            if best is None or len(unit) > len(layers[best][1]):
                best = i
    return best


def violations(edges, layers, face=FACE):
    """What breaks the rule: modules in no layer, imports of a higher layer, of the package
    face, or of pvs_verify from derivations, and circles of modules."""
    level = {m: layer_of(m, layers) for m in edges}
    problems = [f"{m}: not in any layer" for m in sorted(edges)
                if m != face and level[m] is None]
    for m in sorted(edges):
        for t in sorted(edges[m]):
            if t == face:
                problems.append(f"{m} imports the package face")
            elif m.split(".")[0] == "derivations" and t.split(".")[0] != "derivations":
                problems.append(f"{m} imports {t}: derivations imports nothing of pvs_verify")
            elif m != face and level[m] is not None and level.get(t) is not None \
                    and level[t] > level[m]:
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


def package_edges(edges, layers):
    """{layer: the layers its modules import} (the house drawn one folder a box)."""
    out = {}
    for m, targets in edges.items():
        a = layer_of(m, layers)
        if a is None:
            continue
        for t in targets:
            b = layer_of(t, layers)
            if b is not None and b != a:
                out.setdefault(layers[a][0], set()).add(layers[b][0])
    return out


def shared_public_names(*roots):
    """{name: [modules]} of the public module-level names (functions, classes, assigned names;
    no leading underscore) that more than one module of ``roots`` defines (an import is no
    definition; methods and nested helpers are not module-level). The house keeps it empty: a
    name says what it holds, once."""
    defined = {}
    for root in roots or (PACKAGE, DERIVATIONS):
        for path in sorted(root.rglob("*.py")):
            names = set()
            for node in ast.parse(path.read_text(encoding="utf-8")).body:
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    names.add(node.name)
                elif isinstance(node, ast.Assign):
                    names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
                elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                    names.add(node.target.id)
            for name in names:
                if not name.startswith("_"):
                    defined.setdefault(name, []).append(module_name(path, root))
    return {n: sorted(ms) for n, ms in sorted(defined.items()) if len(ms) > 1}


def test_imports_run_downward_only():
    assert violations(graph(), LAYERS) == []


def layout_problems(package, layers, limit=TOP_MODULES):
    """What breaks the tree's rules: a folder of the package that is no layer, a module at its
    top that is no layer (but the face), more than ``limit`` modules at its top."""
    units = {unit for _, unit in layers}
    folders = sorted(p.parent.name for p in package.glob("*/__init__.py"))
    top = sorted(p.stem for p in package.glob("*.py") if p.stem != "__init__")
    problems = [f"{package.name}/{f}/: a folder in no layer" for f in folders
                if f"{package.name}.{f}" not in units]
    problems += [f"{package.name}/{m}.py: a top module in no layer" for m in top
                 if f"{package.name}.{m}" not in units]
    if len(top) + 1 > limit:
        problems.append(f"{len(top) + 1} modules at the top of {package.name} (at most {limit})")
    return problems


def test_every_folder_of_the_package_is_a_layer_and_few_modules_stand_at_its_top():
    assert layout_problems(PACKAGE, LAYERS) == []


def test_the_tree_rules_catch_an_unplaced_folder_and_a_crowded_top(tmp_path):
    pkg = tmp_path / "pvs_verify"
    (pkg / "extra").mkdir(parents=True)
    for name in ("__init__", "cli", "version", "display", "a", "b", "c", "extra/__init__"):
        (pkg / f"{name}.py").write_text("")
    assert layout_problems(pkg, LAYERS) == [
        "pvs_verify/extra/: a folder in no layer", "pvs_verify/a.py: a top module in no layer",
        "pvs_verify/b.py: a top module in no layer", "pvs_verify/c.py: a top module in no layer",
        "7 modules at the top of pvs_verify (at most 6)"]


def test_the_rule_catches_an_upward_import_a_circle_and_an_unplaced_module():
    layers = (("low", "p.low"), ("high", "p.high"))
    fine = {"p.low.a": {"p.low.b"}, "p.low.b": set(), "p.high.c": {"p.low.a"}}
    assert violations(fine, layers, face="p") == []
    assert any("upward" in v for v in violations(
        {"p.low.a": {"p.high.c"}, "p.high.c": set()}, layers, face="p"))
    assert any(v.startswith("circle: p.low.a -> p.low.b -> p.low.a") for v in violations(
        {"p.low.a": {"p.low.b"}, "p.low.b": {"p.low.a"}}, layers, face="p"))
    assert violations({"p.low.a": set(), "p.mid.d": set()}, layers, face="p") == \
        ["p.mid.d: not in any layer"]
    assert violations({"p": set(), "p.low.a": {"p"}}, layers, face="p") == \
        ["p.low.a imports the package face"]


def test_the_rule_catches_a_package_that_imports_a_higher_package_and_derivations_upward():
    """Package layers: a module of a lower folder importing one of a higher folder is upward,
    whatever the modules; derivations importing anything of pvs_verify is refused, even a
    lower layer of it."""
    edges = {"pvs_verify.model.scenario": {"pvs_verify.numeric.simulation"},
             "pvs_verify.numeric.simulation": set()}
    assert violations(edges, LAYERS) == [
        "pvs_verify.model.scenario (model) imports pvs_verify.numeric.simulation (numeric): "
        "upward"]
    edges = {"derivations.claims": {"pvs_verify.runtime.processes"},
             "pvs_verify.runtime.processes": set()}
    assert violations(edges, LAYERS) == [
        "derivations.claims imports pvs_verify.runtime.processes: derivations imports "
        "nothing of pvs_verify"]
    edges = {"pvs_verify.studies.sweep": {"pvs_verify.studies.repair"},
             "pvs_verify.studies.repair": {"derivations.checks"}, "derivations.checks": set()}
    assert violations(edges, LAYERS) == []          # its own folder, and lower ones


def test_the_reader_sees_function_level_and_relative_imports_in_both_packages(tmp_path):
    pkg, der = tmp_path / "pvs_verify", tmp_path / "derivations"
    (pkg / "sub").mkdir(parents=True)
    der.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "low.py").write_text("X = 1\n")
    (pkg / "sub" / "mid.py").write_text("from .. import low\nfrom derivations.paper import K\n")
    (pkg / "high.py").write_text("def f():\n    from .sub.mid import g\n    import pvs_verify.low\n")
    (der / "__init__.py").write_text("")
    (der / "paper.py").write_text("def f():\n    from pvs_verify import low\n")
    assert graph(pkg, der) == {
        "pvs_verify": set(), "pvs_verify.sub": set(), "pvs_verify.low": set(),
        "pvs_verify.sub.mid": {"pvs_verify.low", "derivations.paper"},
        "pvs_verify.high": {"pvs_verify.sub.mid", "pvs_verify.low"},
        "derivations": set(), "derivations.paper": {"pvs_verify.low"}}
    assert "derivations.paper imports pvs_verify.low: derivations imports nothing of " \
        "pvs_verify" in violations(graph(pkg, der), LAYERS)


def test_the_folders_import_one_another_downward():
    """The house one folder a box: every arrow runs to a lower layer."""
    names = [name for name, _ in LAYERS]
    for a, targets in package_edges(graph(), LAYERS).items():
        assert all(names.index(b) < names.index(a) for b in targets), (a, targets)


def test_no_public_name_is_defined_in_two_modules():
    assert shared_public_names() == {}


def test_the_rule_reports_a_public_name_defined_in_two_modules(tmp_path):
    """A function in one module and a class of the same name in another are reported; an
    import, a private name, a method and a nested helper are not definitions that count."""
    (tmp_path / "p" / "sub").mkdir(parents=True)
    (tmp_path / "p" / "__init__.py").write_text("")
    (tmp_path / "p" / "sub" / "__init__.py").write_text("")
    (tmp_path / "p" / "a.py").write_text("def run(): pass\nX = 1\n_hidden = 2\n"
                                         "class K:\n    def step(self): pass\n")
    (tmp_path / "p" / "sub" / "b.py").write_text(
        "from ..a import X\nclass run: pass\n_hidden = 3\nY: int = 4\n"
        "def outer():\n    def step(): pass\n")
    (tmp_path / "p" / "c.py").write_text("Y = 5\ndef step(): pass\n")
    assert shared_public_names(tmp_path / "p") == {"Y": ["p.c", "p.sub.b"],
                                                   "run": ["p.a", "p.sub.b"]}


def test_the_name_derivations_is_this_distributions_alone():
    """``derivations`` is a top-level name: the wheel ships it beside pvs_verify, no other
    installed distribution provides it, and it is imported from beside this package."""
    import derivations
    import pvs_verify

    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert meta["tool"]["hatch"]["build"]["targets"]["wheel"]["packages"] == \
        ["pvs_verify", "derivations"]
    providers = importlib.metadata.packages_distributions().get("derivations", [])
    assert {re.sub(r"[-_.]+", "-", p).lower() for p in providers} <= {"pvs-verify"}, providers
    assert Path(derivations.__file__).resolve().parents[1] == \
        Path(pvs_verify.__file__).resolve().parents[1]


def test_every_name_of_the_face_table_resolves():
    import pvs_verify as pv

    for name, (module, attribute) in pv._API.items():
        value = getattr(pv, name)
        assert value is not None, name
        assert module.startswith(".") or module.split(".")[0] == "derivations", (name, module)
    assert pv.Verdict.__module__ == "derivations.verdict"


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
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in TOPS:
                assert node.module == "pvs_verify", f"{path.name}: from {node.module} import"
            if isinstance(node, ast.Import):
                assert all(a.name == "pvs_verify" or a.name.split(".")[0] not in TOPS
                           for a in node.names), path.name


def test_every_public_function_documents_its_parameters():
    import inspect

    import pvs_verify as pv

    missing = [name for name in pv.__all__ if inspect.isfunction(getattr(pv, name))
               and inspect.signature(getattr(pv, name)).parameters
               and "Parameters\n" not in (inspect.getdoc(getattr(pv, name)) or "")]
    assert missing == []
