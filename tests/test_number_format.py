"""acbook.book.display.num: a format spec applied as Python applies it, with a true minus sign."""

import numpy as np
import pytest
import torch

from acbook.book.display import MINUS, minus, num


@pytest.mark.parametrize("x, spec", [(-0.5, ".2f"), (-17.0, ".1f"), (-1234.5, ",.1f"), (-3, "d"),
                                     (-2.5e-5, ".1e"), (-0.123456, ".3g"), (2.0, "+.1f")])
def test_the_digits_are_pythons_and_every_hyphen_is_a_minus(x, spec):
    text = num(x, spec)
    assert "-" not in text
    assert text == format(x, spec).replace("-", MINUS)
    assert float(text.replace(MINUS, "-").replace(",", "")) == pytest.approx(x, rel=0.05)


def test_a_value_that_rounds_to_zero_has_no_sign():
    assert num(-0.001, ".2f") == "0.00"
    assert num(-0.0, ".1f") == "0.0"
    assert num(-0.4, ".0f") == "0"
    assert num(-0.006, ".2f") == MINUS + "0.01"     # rounds away from zero: keeps its sign


def test_numpy_and_torch_scalars_format_like_floats():
    assert num(np.float32(-2.5), ".1f") == MINUS + "2.5"
    assert num(np.int64(-7)) == MINUS + "7"
    assert num(torch.tensor(-0.25), ".2f") == MINUS + "0.25"


@pytest.mark.parametrize("bad", ["-0.5", None, True, np.array([1.0, 2.0])])
def test_a_non_number_is_refused_in_one_line(bad):
    with pytest.raises(TypeError, match="num: expected a real number"):
        num(bad, ".2f")


@pytest.mark.parametrize("text, want", [
    ("-0.5", MINUS + "0.5"),
    ("[-2, 3, -4.5]", f"[{MINUS}2, 3, {MINUS}4.5]"),
    ("lecture -3.2 ± 0.02, computed -3.207", f"lecture {MINUS}3.2 ± 0.02, computed {MINUS}3.207"),
    ("-0.00 ± 0.01", "0.00 ± 0.01"),                       # a zero has no sign
    ("set-algo_lr-1e-4, 1-2, --set", "set-algo_lr-1e-4, 1-2, --set"),   # hyphens, not signs
    ("`x = -1` and $-1$ stay, -1 does not", f"`x = -1` and $-1$ stay, {MINUS}1 does not"),
])
def test_minus_rewrites_the_signs_of_numbers_only(text, want):
    assert minus(text) == want


def test_a_table_shows_a_true_minus_and_the_appendix_too():
    from acbook.book.display import every_number, table

    md = table(["x", "y"], [["-1.5", "`-1`"]]).data
    assert md.splitlines()[2] == f"| {MINUS}1.5 | `-1` |"
    claim = {"label": "A(center, left)", "source": "lecture", "expected": "-2", "tol": "1e-09",
             "computed": "-2", "status": "✓"}
    page = every_number([{"chapter": "01", "title": "Recap", "claims": [claim]}]).data
    assert f"lecture {MINUS}2 ± 1e-09 | {MINUS}2 |" in page and "-2" not in page


def test_an_infinite_number_keeps_its_sign():
    assert num(float("-inf")) == "\u2212inf" and num(float("inf")) == "inf"
