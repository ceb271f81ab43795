"""Claims: compare a number acbook computed with the number the lecture states.

``check`` raises :class:`ClaimMismatch` when the two disagree beyond the tolerance, so a chapter that
prints a wrong number cannot execute, and CI (which re-executes every chapter) fails. On success it
returns a :class:`Claim` that renders as a visible "verified" mark showing both numbers. See the
introduction, "What the marks mean".

Three outcomes, three marks:

- ``exact``: acbook's value equals the lecture's number (to 1e-9 relative).
- ``rounded``: they differ, but by no more than ``tol``: the lecture rounded. The mark prints the
  exact value next to the lecture's, and the chapter says how the lecture differs.
- ``differs`` (from :func:`differs`): the lecture's number is wrong beyond rounding. The call
  asserts that the discrepancy is real (it raises if the two agree after all) and the mark shows both.
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Claim", "ClaimMismatch", "check", "differs", "claims_checked", "summary"]

_EXACT_RTOL = 1e-9
_EXACT_ATOL = 1e-12

_CHECKED: list["Claim"] = []  # every claim verified in this process, in order (see summary())


class ClaimMismatch(AssertionError):
    """acbook's value and the lecture's number disagree beyond the stated tolerance."""


def _as_array(x, what: str, label: str) -> np.ndarray:
    try:
        if hasattr(x, "detach"):  # torch tensor, without importing torch here
            x = x.detach().cpu().numpy()
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise TypeError(f"claim {label!r}: {what} must be a number or an array of numbers, got {x!r}") from e
    if not np.all(np.isfinite(a)):
        raise ClaimMismatch(f"claim {label!r}: {what} is not finite: {_fmt(a)}")
    return a


def _fmt(a: np.ndarray | float, digits: int = 10) -> str:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0:
        x = float(a)
        return str(int(x)) if x.is_integer() and abs(x) < 1e15 else f"{x:.{digits}g}"
    return "[" + ", ".join(_fmt(v, digits) for v in a.reshape(-1)) + "]"


@dataclass(frozen=True)
class Claim:
    """One verified comparison: ``value`` (acbook) against ``lecture`` (the lecture's number)."""

    label: str
    value: np.ndarray
    lecture: np.ndarray
    tol: float
    kind: str  # "exact" | "rounded" | "differs"
    note: str = ""
    max_abs_diff: float = field(default=0.0)
    source: str = "lecture"  # where the expected number comes from

    @property
    def headline(self) -> str:
        if self.source != "lecture":
            return {"exact": "✓ verified", "rounded": "✓ verified (within tolerance)"}[self.kind]
        return {"exact": "✓ verified", "rounded": "✓ verified (lecture rounds)",
                "differs": "≠ lecture corrected"}[self.kind]

    def _detail(self) -> str:
        v, c, src = _fmt(self.value), _fmt(self.lecture), self.source
        if self.kind == "exact":
            return f"computed {v} = {src} {c}"
        d = _fmt(self.max_abs_diff, 3)
        if self.kind == "rounded":
            return f"computed {v} · {src} {c} · |Δ| = {d} ≤ {_fmt(self.tol, 3)}"
        return f"computed {v} (exact) · lecture {c} · |Δ| = {d} > {_fmt(self.tol, 3)}"

    def __repr__(self) -> str:
        text = f"{self.headline} · {self.label}: {self._detail()}"
        return text + (f" — {self.note}" if self.note else "")

    def _repr_html_(self) -> str:
        colour = {"exact": "#2e7d32", "rounded": "#1565c0", "differs": "#b26a00"}[self.kind]
        note = f"<br><span style='opacity:.85'>{html.escape(self.note)}</span>" if self.note else ""
        return (
            f"<div class='acbook-claim acbook-claim-{self.kind}' style='border-left:4px solid {colour};"
            f"padding:.3em .7em;margin:.3em 0;background:rgba(127,127,127,.08);font-size:.92em'>"
            f"<b style='color:{colour}'>{html.escape(self.headline)}</b> · "
            f"<b>{html.escape(self.label)}</b>: {html.escape(self._detail())}{note}</div>"
        )


def _compare(label, value, lecture, tol):
    if not (isinstance(tol, (int, float)) and tol >= 0):
        raise ValueError(f"claim {label!r}: tol must be a number >= 0, got {tol!r}")
    v = _as_array(value, "the computed value", label)
    c = _as_array(lecture, "the lecture's number", label)
    if v.shape != c.shape:
        raise ClaimMismatch(
            f"claim {label!r}: acbook computed shape {list(v.shape)} but the lecture states shape {list(c.shape)}"
        )
    diff = float(np.max(np.abs(v - c))) if v.size else 0.0
    exact = bool(np.allclose(v, c, rtol=_EXACT_RTOL, atol=_EXACT_ATOL))
    return v, c, diff, exact


def _glue(name: str | None, value: np.ndarray) -> None:
    """Make the computed value available to the prose as ``{glue:text}`name```."""
    if name is None:
        return
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython is a dependency
        return
    if get_ipython() is None:
        return
    from myst_nb import glue

    glue(name, value.item() if value.ndim == 0 else value.tolist(), display=False)


def check(label: str, value, lecture, *, tol: float = 1e-9, note: str = "", glue: str | None = None,
          source: str = "lecture") -> Claim:
    """Assert that acbook's ``value`` matches the ``lecture``'s number within ``tol``; return the mark.

    ``value`` and ``lecture`` may be numbers, sequences, NumPy arrays or tensors of the same shape.
    ``glue`` names a myst-nb glue key under which ``value`` is published for the prose.
    ``source`` names where the expected number comes from when it is not the lecture (say
    ``"closed form"`` or ``"exact policy evaluation"``): the mark then says so instead of "lecture".
    """
    v, c, diff, exact = _compare(label, value, lecture, tol)
    if not source:
        raise ValueError(f"claim {label!r}: source must name where the expected number comes from")
    if diff > tol:
        raise ClaimMismatch(
            f"claim {label!r}: acbook computed {_fmt(v)} but the {source} states {_fmt(c)} "
            f"(|Δ| = {_fmt(diff, 4)} > tol {_fmt(tol, 4)})"
        )
    claim = Claim(label, v, c, float(tol), "exact" if exact else "rounded", note, diff, source)
    _CHECKED.append(claim)
    _glue(glue, v)
    return claim


def differs(label: str, value, lecture, *, tol: float, note: str, glue: str | None = None) -> Claim:
    """Record that the lecture's number is off by more than ``tol``; ``note`` says how and why.

    Raises :class:`ClaimMismatch` if the two agree within ``tol`` after all, so a correction
    printed in the book can never outlive the error it corrects.
    """
    if not note:
        raise ValueError(f"claim {label!r}: differs() needs a note saying how the lecture differs")
    v, c, diff, _ = _compare(label, value, lecture, tol)
    if diff <= tol:
        raise ClaimMismatch(
            f"claim {label!r}: marked as differing from the lecture, but acbook computed {_fmt(v)} "
            f"and the lecture states {_fmt(c)} (|Δ| = {_fmt(diff, 4)} <= tol {_fmt(tol, 4)})"
        )
    claim = Claim(label, v, c, float(tol), "differs", note, diff)
    _CHECKED.append(claim)
    _glue(glue, v)
    return claim


def claims_checked() -> list[Claim]:
    """Every claim verified so far in this process."""
    return list(_CHECKED)


def summary():
    """A one-line count of this chapter's verified claims, for the end of a chapter."""
    from IPython.display import Markdown

    lecture = [c.kind for c in _CHECKED if c.source == "lecture"]
    others = [c for c in _CHECKED if c.source != "lecture"]
    names = {"exact": "exact", "rounded": "rounded by the lecture", "differs": "corrected"}
    parts = [f"{lecture.count(k)} {names[k]}" for k in names if lecture.count(k)]
    text = f"**{len(_CHECKED)} checks in this chapter**: {len(lecture)} of the lecture's numbers"
    text += f" ({', '.join(parts)})" if parts else ""
    text += f", and {len(others)} against independent references (closed forms, identities, exact solves)."
    return Markdown(text)
