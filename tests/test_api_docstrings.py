"""The API reference's docstring check: numpydoc's validation with the checks and exclusions
that ``docs/conf.py`` gives the docs build (Parameters and Returns), run here on every callable
of the face, and shown to report a docstring that leaves out a parameter, names one that does
not exist, or leaves out what is returned. The docs build (``make docs``, warnings as errors)
runs the same validation on the pages; this test makes it fail without a build."""

import ast
import inspect
import re
from pathlib import Path

import pytest
from numpydoc.validate import validate

import pvs_verify

CONF = Path(__file__).resolve().parents[1] / "docs" / "conf.py"


def conf_value(name: str):
    """The literal value ``docs/conf.py`` assigns to ``name``."""
    for node in ast.parse(CONF.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == name
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise LookupError(f"docs/conf.py assigns no {name}")


CHECKS = conf_value("numpydoc_validation_checks")
EXCLUDE = conf_value("numpydoc_validation_exclude")


def validation_errors(obj_name: str) -> list:
    """The (code, message) pairs the docs build would report for ``obj_name``."""
    if any(re.search(pattern, obj_name) for pattern in EXCLUDE):
        return []
    return [(code, message) for code, message in validate(obj_name)["errors"] if code in CHECKS]


def face_callables() -> list:
    """The full import path of every function and class of the face."""
    names = []
    for name, (module, attribute) in pvs_verify._API.items():
        obj = getattr(pvs_verify, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            package = "pvs_verify" + module if module.startswith(".") else module
            names.append(f"{package}.{attribute}")
    return names


def test_the_checks_are_those_of_parameters_and_returns():
    assert {"PR01", "PR02", "RT01"} <= CHECKS


def test_every_callable_of_the_face_passes_the_validation():
    names = face_callables()
    assert len(names) > 30
    failed = {name: errors for name in names if (errors := validation_errors(name))}
    assert not failed, failed


def missing_parameter(a: int, b: int) -> int:
    """Add two numbers.

    Parameters
    ----------
    a : int
        The first.

    Returns
    -------
    int
        The sum.
    """
    return a + b


def unknown_parameter(a: int) -> int:
    """Double a number.

    Parameters
    ----------
    a : int
        The number.
    c : int
        No such parameter.

    Returns
    -------
    int
        Twice ``a``.
    """
    return 2 * a


def missing_returns(a: int) -> int:
    """Double a number.

    Parameters
    ----------
    a : int
        The number.
    """
    return 2 * a


@pytest.mark.parametrize("function, code", [(missing_parameter, "PR01"),
                                            (unknown_parameter, "PR02"),
                                            (missing_returns, "RT01")])
def test_the_validation_reports_a_bad_docstring(function, code):
    codes = [c for c, _ in validation_errors(f"{__name__}.{function.__name__}")]
    assert code in codes
