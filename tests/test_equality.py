import pytest
import sympy as sp

from derivations.equality import PHYSICAL, compare, sign_definite
from derivations.symbols import D, d, d_m, f, phi, x_m


def test_exact_equality_is_decided_by_canonical_form():
    cmp = compare(sp.Matrix([sp.sin(phi) ** 2 + sp.cos(phi) ** 2]), sp.Matrix([1]))
    assert cmp.equal is True and cmp.method == "exact"


def test_equality_by_evaluation_when_simplify_cannot_reduce():
    a = sp.Abs(x_m) * sp.Abs(x_m)
    cmp = compare(a, x_m ** 2, exact=False)
    assert cmp.equal is True and cmp.method == "evaluation" and cmp.points > 0


def test_difference_reports_entry_and_point():
    cmp = compare(sp.Matrix([[f, D], [d, 1]]), sp.Matrix([[f, D], [-d, 1]]))
    assert cmp.equal is False
    assert cmp.entry == (1, 0)
    assert set(cmp.point) == {"d"}
    assert float(cmp.derived_value) == pytest.approx(-float(cmp.printed_value))
    assert "entry (1, 0)" in cmp.describe()


def test_difference_is_found_even_if_tiny_relative_to_scale():
    cmp = compare(f ** 2 + 1e-20 * f, f ** 2)
    assert cmp.equal is False


def test_shape_mismatch_is_unequal():
    assert compare(sp.Matrix([1, 2]), sp.Matrix([[1, 2]])).equal is False


def test_symbol_without_domain_is_an_error():
    with pytest.raises(ValueError, match="no domain range"):
        compare(sp.Symbol("q") + 1, sp.Symbol("q"), exact=False)


def test_evaluation_is_seeded():
    a, b = compare(f + D, f - D, seed=3), compare(f + D, f - D, seed=3)
    assert a.point == b.point


@pytest.mark.parametrize("expr, expected", [
    (d_m ** 2 / D, "positive"),
    (-f / d, "negative"),
    (x_m, "sign change"),
    (sp.Integer(0), "zero"),
])
def test_sign_definite(expr, expected):
    assert sign_definite(expr, PHYSICAL, samples=200)[0] == expected
