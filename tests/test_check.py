"""The claim helper: a mismatch raises, a match renders both numbers (see the introduction)."""

import numpy as np
import pytest
import torch

from acbook.check import ClaimMismatch, check, differs


def test_exact_match_renders_both_numbers():
    c = check("baseline", 3.25, 3.25)
    assert c.kind == "exact"
    assert "3.25" in repr(c) and "verified" in c._repr_html_()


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
