"""The casadi Functions are derived once per machine and loaded from the cache folder after: the
loaded ones compute what freshly derived ones compute, and a missing, unreadable or outdated
entry is derived again."""

import casadi as ca
import numpy as np
import pytest

from pvs_verify.model import casadi_functions as fmod


def _flat(ns):
    for name, v in sorted(ns._asdict().items()):
        if isinstance(v, ca.Function):
            yield name, v
        else:
            for k, f in sorted(v.items()):
                yield f"{name}[{k}]", f


@pytest.fixture
def entry(tmp_path):
    return tmp_path / "functions" / "functions_test.json"


def test_loaded_functions_compute_what_derived_ones_compute(entry):
    derived = fmod.load_or_build(entry)                          # derives and stores
    assert entry.exists()
    loaded = fmod.load_functions(entry)
    rng = np.random.default_rng(11)
    pairs = list(zip(_flat(derived), _flat(loaded)))
    assert len(pairs) == sum(1 for _ in _flat(derived)) >= 20
    for (name, a), (name_b, b) in pairs:
        assert name == name_b and a.name_in() == b.name_in() and a.name_out() == b.name_out()
        assert a.n_instructions() == b.n_instructions(), name
        args = [rng.uniform(0.5, 2.0, a.size_in(i)) for i in range(a.n_in())]
        for x, y in zip(a.call(args), b.call(args)):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)


def test_a_stored_entry_is_loaded_not_derived(entry, monkeypatch):
    from pvs_verify.runtime import cache

    fmod.store(fmod.functions(), entry, fmod.entry_key())
    cache.seal(entry, fmod.entry_key())

    def fail():
        raise AssertionError("derived again")

    monkeypatch.setattr(fmod, "build_functions", fail)
    assert isinstance(fmod.load_or_build(entry).features, ca.Function)


def test_an_unreadable_entry_is_derived_again(entry):
    entry.parent.mkdir(parents=True)
    entry.write_text("{not json")
    assert isinstance(fmod.load_or_build(entry).features, ca.Function)
    assert entry.read_text().startswith('{"')                    # rewritten
    entry.write_text('{"features": 3}')                          # valid JSON, not Functions
    with pytest.raises(ValueError):
        fmod.load_functions(entry)
    assert isinstance(fmod.load_or_build(entry).features, ca.Function)


def test_an_entry_sealed_for_another_key_is_derived_again(entry, monkeypatch):
    from pvs_verify.runtime import cache

    fmod.store(fmod.functions(), entry, "another key")
    cache.seal(entry, "another key")
    assert isinstance(fmod.load_or_build(entry).features, ca.Function)
    assert cache.sealed(entry, fmod.entry_key()) is None
