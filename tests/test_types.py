"""Both packages are typed: each ships ``py.typed`` (PEP 561), every public function and method
is annotated (every parameter and the return), and the face's table of names is what a type
checker sees too. mypy itself runs in CI (``make typecheck``), not here: it takes a minute."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The top-level packages of the distribution.
PACKAGES = ("pvs_verify", "derivations")


def _parameters(fn):
    a = fn.args
    return [*a.posonlyargs, *a.args, *([a.vararg] if a.vararg else []), *a.kwonlyargs,
            *([a.kwarg] if a.kwarg else [])]


def _missing(fn, method):
    """The parameters of ``fn`` without an annotation (and ``return`` without one); a method's
    first parameter (self, cls) needs none, a staticmethod's does."""
    params = _parameters(fn)
    static = any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list)
    if method and not static and (fn.args.posonlyargs or fn.args.args):
        params = params[1:]
    return [p.arg for p in params if p.annotation is None] + (
        ["return"] if fn.returns is None else [])


def _public(body, prefix=""):
    """(qualified name, function, is a method) of the public functions of a module body: its
    functions, and the methods of its classes (nested ones too), none of whose names starts
    with ``_``."""
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if not node.name.startswith("_"):
                yield prefix + node.name, node, bool(prefix)
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            yield from _public(node.body, f"{prefix}{node.name}.")


def unannotated(source):
    """``"name: what is missing"`` for every public function or method of a module's source
    that lacks an annotation of a parameter or of its return."""
    out = []
    for name, fn, method in _public(ast.parse(source).body):
        missing = _missing(fn, method)
        if missing:
            out.append(f"{name} (line {fn.lineno}): {', '.join(missing)}")
    return out


def test_both_packages_ship_py_typed():
    for package in PACKAGES:
        assert (ROOT / package / "py.typed").is_file(), package


def test_every_public_function_of_both_packages_is_annotated():
    problems = [f"{path.relative_to(ROOT)}: {problem}"
                for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py"))
                for problem in unannotated(path.read_text(encoding="utf-8"))]
    assert problems == []


def test_the_rule_reports_what_is_not_annotated():
    source = '''
def plain(x, y: int = 0):
    pass
def typed(x: int, *args: str, **kwargs: float) -> None:
    pass
def no_return(x: int):
    pass
def stars(*args, **kwargs) -> None:
    pass
def _private(x):
    pass
class Record:
    def method(self, x) -> int:
        return x
    @classmethod
    def make(cls) -> "Record":
        return cls()
    @staticmethod
    def tool(x) -> int:
        return x
    def _helper(self, x):
        pass
    def __init__(self, x):
        pass
    class Inner:
        def deep(self):
            pass
class _Hidden:
    def method(self, x):
        pass
'''
    assert unannotated(source) == [
        "plain (line 2): x, return", "no_return (line 6): return",
        "stars (line 8): args, kwargs", "Record.method (line 13): x",
        "Record.tool (line 19): x", "Record.Inner.deep (line 26): return"]
    assert unannotated("def f(a: int, /, b: int, *, c: int) -> int:\n    return a\n") == []


def test_the_face_table_is_what_a_type_checker_imports():
    """``pvs_verify/__init__.py`` imports each name of its table ``_API`` under
    ``if TYPE_CHECKING:``, as the table says (a module as ``from <package> import <module>``)."""
    import pvs_verify as pv

    tree = ast.parse((ROOT / "pvs_verify" / "__init__.py").read_text(encoding="utf-8"))
    blocks = [node for node in tree.body if isinstance(node, ast.If)
              and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"]
    assert len(blocks) == 1
    imported = {}
    for node in blocks[0].body:
        assert isinstance(node, ast.ImportFrom), ast.unparse(node)
        module = "." * node.level + (node.module or "")
        for alias in node.names:
            imported[alias.asname or alias.name] = (module, alias.name)
    expected = {}
    for name, (module, attribute) in pv._API.items():
        if attribute is None:                   # the module itself
            package, _, last = module.rpartition(".")
            expected[name] = (package or ".", last)
        else:
            expected[name] = (module, attribute)
    assert imported == expected
