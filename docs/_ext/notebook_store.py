"""The executed notebooks, kept between the notebook test and the docs build.

Each notebook of ``notebooks/`` is executed once per CI run: ``tests/test_notebooks.py``
executes it (with its checks) and :func:`store` keeps the executed cells in
``build/notebooks/NAME.ipynb``, stamped with :func:`key`, a hash of the notebook's sources
and of every file of the two packages. ``make docs`` reads them through :func:`load`, which
returns None where the file is missing, its stamp is not the current key, or its cells'
sources are not the notebook's; the docs build then executes the notebook itself
(:func:`execute`) and stores it the same way.
"""

import hashlib
import json
import os
import tempfile
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = ROOT / "notebooks"
STORE = ROOT / "build" / "notebooks"
_PACKAGES = ("pvs_verify", "derivations")
_STAMP = "pvs_verify_executed"


def names() -> list[str]:
    """The notebooks, by name (their jupytext twins' stems)."""
    return sorted(p.stem for p in NOTEBOOKS.glob("*.py"))


def key(name: str) -> str:
    """A hash of the notebook (both files) and of every file of the packages it runs."""
    h = hashlib.sha256()
    files = [NOTEBOOKS / f"{name}.ipynb", NOTEBOOKS / f"{name}.py"]
    for package in _PACKAGES:
        files += sorted(p for p in (ROOT / package).rglob("*")
                        if p.is_file() and "__pycache__" not in p.parts)
    for path in files:
        h.update(str(path.relative_to(ROOT)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _sources(cells) -> list:
    return [(c["cell_type"], c["source"]) for c in cells]


def store(name: str, cells: list) -> Path:
    """Keep the executed ``cells`` of notebook ``name`` with the current key (atomically)."""
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    if _sources(cells) != _sources(nb.cells):
        raise ValueError(f"{name}: the executed cells are not the notebook's")
    nb.cells = cells
    nb.metadata[_STAMP] = key(name)
    STORE.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=STORE, suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        nbformat.write(nb, f)
    path = STORE / f"{name}.ipynb"
    os.replace(tmp, path)
    return path


def load(name: str):
    """The stored execution of notebook ``name``, or None where it is missing or stale."""
    path = STORE / f"{name}.ipynb"
    if not path.is_file():
        return None
    try:
        nb = nbformat.read(path, as_version=4)
    except (OSError, ValueError, json.JSONDecodeError):
        return None
    source = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    if nb.metadata.get(_STAMP) != key(name) or _sources(nb.cells) != _sources(source.cells):
        return None
    return nb


def execute(name: str):
    """Execute notebook ``name`` (this tree's package, the inline backend) and store it."""
    from nbclient import NotebookClient

    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, env.get(
        "PYTHONPATH", "").split(os.pathsep))])
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    with tempfile.TemporaryDirectory() as cwd:
        NotebookClient(nb, timeout=600, kernel_name="python3",
                       resources={"metadata": {"path": cwd}}).execute(env=env)
    store(name, nb.cells)
    return load(name)
