import pytest

from derivations.verdict import Verdict, exit_code, summarize


def v(status, kind="symbolic"):
    return Verdict(id="x", paper_ref="(1)", kind=kind, status=status, summary="s")


@pytest.mark.parametrize("statuses, code", [
    (["pass", "conditional"], 0),
    (["pass", "fail"], 1),
    (["pass", "inconclusive"], 3),
    (["fail", "error"], 3),
    ([], 0),
])
def test_exit_code(statuses, code):
    assert exit_code([v(s) for s in statuses]) == code


def test_bad_status_rejected():
    with pytest.raises(ValueError, match="status"):
        v("maybe")


def test_bad_kind_rejected():
    with pytest.raises(ValueError, match="kind"):
        v("pass", kind="guess")


def test_summary_counts_every_status():
    counts = summarize([v("pass"), v("pass"), v("fail")])
    assert counts == {"pass": 2, "conditional": 0, "fail": 1, "inconclusive": 0, "error": 0}


def test_symbolic_dict_has_no_numeric_fields():
    d = v("pass").to_dict()
    assert set(d) == {"id", "paper_ref", "kind", "status", "summary", "detail"}


def test_text_groups_identical_numeric_explanations():
    from pvs_verify.outputs.formats import to_text

    def numeric(scenario, assumption):
        return Verdict(id="ineq.22", paper_ref="(22)", kind="numeric", status="fail",
                       summary="violated", detail={"assumption": assumption}, scenario=scenario,
                       variant="printed", margin=-1.0, error_bound=1e-9)

    text = to_text([numeric("exp1", "A"), numeric("exp2", "A"), numeric("exp3", "B")])
    assert "ineq.22 [fail] (22) exp1/printed, exp2/printed\n    assumption: A" in text
    assert "ineq.22 [fail] (22) exp3/printed\n    assumption: B" in text


def test_json_is_strict_even_with_an_infinite_bound():
    import json

    from pvs_verify.outputs.formats import to_json

    v = Verdict(id="l2.gain", paper_ref="(45)", kind="numeric", status="inconclusive",
                summary="||w|| = 0", scenario="s", variant="proof", margin=float("nan"),
                error_bound=float("inf"))
    text = to_json([v])
    assert "Infinity" not in text and "NaN" not in text
    check = json.loads(text)["checks"][0]
    assert check["margin"] is None and check["error_bound"] is None


@pytest.mark.parametrize("statuses, code", [
    ({"pass"}, 0), ({"pass", "conditional"}, 0), ({"pass", "fail"}, 1),
    ({"inconclusive"}, 3), ({"fail", "inconclusive"}, 3), ({"fail", "error"}, 3), (set(), 0)])
def test_exit_code_rule_shared_by_every_command(statuses, code):
    from derivations.verdict import exit_code_of

    assert exit_code_of(statuses) == code


def test_the_reading_guide_is_the_contract_in_words():
    """Every status with its meaning and mark, every field, in both renderings; a status added
    to the contract without a meaning cannot render."""
    import pytest

    from derivations import verdict
    from pvs_verify.outputs import verdict_guide

    md, page = verdict_guide.guide_markdown(), verdict_guide.guide_html()
    for status in verdict.STATUSES:
        assert f"**{status}**: {verdict.MEANINGS[status]}." in md
        assert f"<b>{status}</b>" in page and verdict_guide.ICONS[status] in page
    for name in verdict.FIELDS:
        assert f"**{name}**" in md and f"<b>{name}</b>" in page
    assert "<=" not in md and "+-" not in md
    broken = dict(verdict.MEANINGS)
    del broken["inconclusive"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(verdict_guide, "MEANINGS", broken)
        with pytest.raises(KeyError):
            verdict_guide.guide_markdown()


def test_outputs_count_verdicts_and_claims_apart():
    """A claim is an id, a verdict one claim checked once: the text form's last line counts
    both ("79 verdicts on 34 claims" in the default run), in the singular where one."""
    from derivations.verdict import Verdict
    from pvs_verify.outputs.formats import counted, to_text

    def numeric(cid, scenario):
        return Verdict(cid, "(22)", "numeric", "pass", "holds", {}, scenario, "proof", 1.0, 0.1)

    verdicts = [numeric("ineq.22", "exp1"), numeric("ineq.22", "exp2"), numeric("ineq.26", "exp1")]
    assert counted(verdicts) == "3 verdicts on 2 claims"
    assert counted(verdicts[:1]) == "1 verdict on 1 claim"
    assert "3 verdicts on 2 claims: 3 pass" in to_text(verdicts).splitlines()
    assert counted(verdicts) != counted(verdicts[:2] + [numeric("ineq.22", "exp3")])
