import pytest


@pytest.fixture(scope="session")
def symbolic_verdicts():
    """Every symbolic verdict on the paper's printed forms, computed once per session."""
    from pvs_verify.derivations.checks import run_all

    return {v.id: v for v in run_all()}
