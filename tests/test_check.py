"""The claim helper: a mismatch raises, a match renders both numbers (see the introduction)."""

import numpy as np
import pytest
import torch

import json

import acbook.book.check as ck
from acbook.book.check import ClaimMismatch, begin_chapter, check, checked, claims_checked, differs, summary


def test_exact_match_renders_both_numbers():
    c = check("baseline", 3.25, 3.25)
    assert c.kind == "exact"
    assert "3.25" in repr(c) and "as the lecture states" in c._repr_html_()


def test_mismatch_raises_with_both_numbers():
    with pytest.raises(ClaimMismatch, match=r"acbook computed 3 but the lecture states 3.25"):
        check("baseline", 3.0, 3.25)


def test_rounded_within_tolerance_is_marked_rounded():
    c = check("A0", 5.4535, 5.45, tol=0.005)
    assert c.kind == "rounded" and "5.4535" in repr(c)


def test_arrays_and_tensors():
    assert check("targets", torch.tensor([9.0, 8.0, 5.0]), [9, 8, 5]).kind == "exact"
    with pytest.raises(ClaimMismatch, match=r"shape \[3\] but the lecture states shape \[2\]"):
        check("targets", np.array([9.0, 8.0, 5.0]), [9, 8])


def test_differs_requires_a_real_discrepancy_and_a_note():
    assert differs("A0", 5.4535, 5.46, tol=0.005, note="rounded early").kind == "differs"
    with pytest.raises(ClaimMismatch, match="marked as differing"):
        differs("A0", 5.4535, 5.45, tol=0.005, note="x")
    with pytest.raises(ValueError, match="needs a note"):
        differs("A0", 5.4535, 5.46, tol=0.005, note="")


def test_bad_input_is_named():
    with pytest.raises(TypeError, match="computed value must be a number"):
        check("x", "abc", 1.0)
    with pytest.raises(ClaimMismatch, match="not finite"):
        check("x", float("nan"), 1.0)
    with pytest.raises(ValueError, match="tol must be"):
        check("x", 1.0, 1.0, tol=-1)


def test_non_lecture_reference_is_named_in_the_mark():
    c = check("V(s1)", 2.36, 2.4, tol=0.1, source="exact policy evaluation")
    assert "exact policy evaluation 2.4" in repr(c) and "lecture" not in repr(c)
    with pytest.raises(ClaimMismatch, match="the closed form states 2"):
        check("x", 1.0, 2.0, source="closed form")


def test_rounded_claim_shows_the_lecture_precision_and_the_exact_value():
    c = check("A1", 3.7361, 3.74, tol=0.005)
    assert c.computed == "3.74 (exact 3.7361)" and c.expected == "3.74"
    assert check("w", [1.0001, 2.0], [1, 2], tol=0.01).computed == "[1, 2] (exact [1.0001, 2])"


def test_identity_prints_zero_not_floating_point_noise():
    c = check("telescoping", 5.551115123e-16, 0.0, source="identity")
    assert c.category == "identity" and c.computed == "0" and "e-16" not in repr(c)


def test_categories_and_which_marks_inform():
    assert check("x", 2.0, 2.0).category == "lecture"
    assert check("x", 2.0, 2.0, source="closed form").category == "reference"
    assert check("lr ratio", 0.5, 0.5, category="configuration").category == "configuration"
    with pytest.raises(ValueError, match="category must be one of"):
        check("x", 2.0, 2.0, category="lectures")
    assert not check("x", 2.0, 2.0).informative
    assert not check("x", 2.36, 2.4, tol=0.1, source="exact policy evaluation").informative
    assert check("x", 2.36, 2.4, tol=0.1).informative
    assert differs("x", 2.36, 2.5, tol=0.1, note="n").informative


def _displayed(obj):
    """What IPython would put on the page for obj (the _ipython_display_ protocol)."""
    from IPython.core.interactiveshell import InteractiveShell

    shown = []
    shell = InteractiveShell.instance()
    pub = shell.display_pub.publish
    shell.display_pub.publish = lambda data, *a, **k: shown.append(data)
    try:
        obj._ipython_display_()
    finally:
        shell.display_pub.publish = pub
    return shown


def test_exact_claims_show_nothing_on_the_page_informative_ones_a_mark():
    assert _displayed(check("x", 2.0, 2.0)) == []
    out = _displayed(check("A1", 3.7361, 3.74, tol=0.005))
    assert len(out) == 1 and "3.7361" in out[0]["text/html"]


def test_claims_are_counted_per_chapter_and_per_section(tmp_path, monkeypatch):
    monkeypatch.setenv("ACBOOK_LEDGER", str(tmp_path))
    begin_chapter("01", "Recap")
    check("a", 1.0, 1.0)
    check("b", 1.0, 1.0, source="identity")
    p1 = checked()
    check("c", 3.7361, 3.74, tol=0.005)
    p2 = checked()
    assert len(p1.claims) == 2 and len(p2.claims) == 1
    assert p1.title.startswith("2 numbers checked ✓ (1 from the lecture")
    assert "1 rounded by it" in p2.title and "<details" in p2._repr_html_()
    assert len(claims_checked()) == 3
    out = summary().data
    assert "3 checks in this chapter: 2 of the lecture&#x27;s numbers" in out and "1 identities" in out
    # the chapter's ledger is on disk for the appendix, and the next chapter starts empty
    rows = json.loads((tmp_path / "01.json").read_text())
    assert rows["title"] == "Recap" and [r["label"] for r in rows["claims"]] == ["a", "b", "c"]
    assert rows["claims"][2]["computed"] == "3.74 (exact 3.7361)" and rows["claims"][2]["tol"] == "0.005"
    assert claims_checked() == []
    begin_chapter("02")
    check("d", 1.0, 1.0)
    assert [c.label for c in claims_checked()] == ["d"]
    begin_chapter("03")  # a chapter starting without a summary drops the previous one's claims
    assert claims_checked() == []
    assert "1 checks" not in summary().data and not (tmp_path / "02.json").exists()


def test_ledger_records_the_profile(tmp_path, monkeypatch):
    monkeypatch.setenv("ACBOOK_LEDGER", str(tmp_path))
    begin_chapter("06", "n-step", profile="short")
    check("a", 1.0, 1.0)
    summary()
    begin_chapter("07")  # outside a notebook there is no profile parameter to read
    summary()
    assert json.loads((tmp_path / "06.json").read_text())["profile"] == "short"
    assert json.loads((tmp_path / "07.json").read_text())["profile"] is None


def test_recorded_reads_a_chapter_of_the_same_profile_only(tmp_path, monkeypatch):
    from acbook.book.check import recorded
    monkeypatch.setenv("ACBOOK_LEDGER", str(tmp_path))
    assert recorded("06", "smoke") == (None, "chapter 6 has not run in this build")
    begin_chapter("06", "n-step", profile="smoke")
    check("bias", 3.7737978271234, 3.8, tol=0.1, source="closed form")
    check("reads", [0.0, 1.0], [0, 1], source="identity")
    summary()
    values, why = recorded("06", "smoke")
    assert values == {"bias": 3.773797827, "reads": [0, 1]} and "ran at 'smoke'" in why
    assert recorded("06", "short") == (None, "chapter 6's ledger comes from the 'smoke' profile, not from 'short'")


def test_no_ledger_file_without_a_chapter(tmp_path, monkeypatch):
    monkeypatch.setenv("ACBOOK_LEDGER", str(tmp_path))
    ck._LEDGER = ck._Ledger()
    check("a", 1.0, 1.0)
    summary()
    assert list(tmp_path.iterdir()) == []
