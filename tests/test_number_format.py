"""acbook.display.num: a format spec applied as Python applies it, with a true minus sign."""

import numpy as np
import pytest
import torch

from acbook.display import MINUS, num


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
