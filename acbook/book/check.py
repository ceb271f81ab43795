"""Claims: compare a number acbook computed with the number the lecture states.

``check`` raises :class:`ClaimMismatch` when the two disagree beyond the tolerance, so a chapter that
prints a wrong number cannot execute, and CI (which re-executes every chapter) fails. On success it
returns a :class:`Claim`. See the introduction, "What the marks mean".

Three outcomes:

- ``exact``: acbook's value equals the expected number (to 1e-9 relative).
- ``rounded``: they differ, but by no more than ``tol``: the lecture rounded.
- ``differs`` (from :func:`differs`): the lecture's number is wrong beyond rounding. The call
  asserts that the discrepancy is real (it raises if the two agree after all).

Four categories, of which only the first counts as "the lecture's numbers":

- ``lecture``: a number the lecture states, computed by acbook;
- ``reference``: checked against an independent computation (closed form, hand arithmetic, exact solve);
- ``identity``: an algebraic identity (the difference should be zero up to floating point);
- ``configuration``: arithmetic on a run's settings (a ratio of learning rates in a spec).

On the page a claim shows a mark only where the mark informs: the lecture rounds, or the lecture
is wrong. Every other check is counted in the section's panel (:func:`checked`) and in the appendix
"Every number in this book", which reads the ledger :func:`summary` writes.
"""

from __future__ import annotations

import html
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from acbook.book.display import minus

__all__ = ["Claim", "ClaimMismatch", "check", "differs", "claims_checked", "begin_chapter", "checked",
           "summary", "ledger_dir", "ledgers", "recorded", "CATEGORIES"]

_EXACT_RTOL = 1e-9
_EXACT_ATOL = 1e-12
CATEGORIES = ("lecture", "reference", "identity", "configuration")


class ClaimMismatch(AssertionError):
    """acbook's value and the lecture's number disagree beyond the stated tolerance."""


@dataclass
class _Ledger:
    """The claims of one chapter, in order; ``shown`` is how many a section panel has reported."""

    chapter: str | None = None
    title: str = ""
    profile: str | None = None
    claims: list = field(default_factory=list)
    shown: int = 0


_LEDGER = _Ledger()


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


def _decimals(x: float) -> int:
    """Decimals the number is printed with (its shortest round-trip form, at most 6)."""
    text = repr(float(x))
    if "e" in text:
        mant, exp = text.split("e")
        frac = mant.split(".")[1] if "." in mant else ""
        return min(6, max(0, len(frac.rstrip("0")) - int(exp)))
    frac = text.split(".")[1].rstrip("0")
    return min(6, len(frac))


def _at(x: float, decimals: int) -> str:
    text = f"{x:.{decimals}f}"
    return "0" if float(text) == 0 else text  # no "-0.00"


def _shown(values: np.ndarray, like: np.ndarray) -> str:
    """``values`` at the precision of ``like`` (the lecture's numbers), element by element."""
    if values.ndim == 0:
        return _at(float(values), _decimals(float(like)))
    flat_l = np.broadcast_to(like, values.shape).reshape(-1)
    return "[" + ", ".join(_shown(v, lk) for v, lk in zip(values.reshape(-1), flat_l)) + "]"


@dataclass(frozen=True)
class Claim:
    """One verified comparison: ``value`` (acbook) against ``lecture`` (the expected number)."""

    label: str
    value: np.ndarray
    lecture: np.ndarray
    tol: float
    kind: str  # outcome: "exact" | "rounded" | "differs"
    note: str = ""
    max_abs_diff: float = field(default=0.0)
    source: str = "lecture"  # where the expected number comes from
    category: str = "lecture"  # one of CATEGORIES

    @property
    def informative(self) -> bool:
        """Whether the mark tells the reader something: the lecture rounds, or it is wrong."""
        return self.kind == "differs" or (self.kind == "rounded" and self.category == "lecture")

    @property
    def status(self) -> str:
        if self.category != "lecture":
            return "✓"
        return {"exact": "✓", "rounded": "≈ lecture rounds", "differs": "≠ lecture corrected"}[self.kind]

    @property
    def computed(self) -> str:
        """The computed value at the lecture's precision, with the exact value where they differ."""
        shown = _shown(self.value, self.lecture)
        expected = _fmt(self.lecture, 6)
        if self.kind == "exact":
            return expected
        if shown == _fmt(self.value, 6):
            return shown
        return f"{shown} (exact {_fmt(self.value, 6)})"

    @property
    def expected(self) -> str:
        return _fmt(self.lecture, 6)

    @property
    def headline(self) -> str:
        if self.category != "lecture":
            return "✓ checked"
        return {"exact": "✓ as the lecture states", "rounded": "≈ the lecture rounds",
                "differs": "≠ the lecture is corrected"}[self.kind]

    def _detail(self) -> str:
        who = "lecture" if self.source == "lecture" else self.source
        if self.kind == "exact":
            return minus(f"{who} {self.expected} = computed {self.computed}")
        return minus(f"{who} {self.expected} · computed {self.computed}")

    def __repr__(self) -> str:
        text = f"{self.headline} · {self.label}: {self._detail()}"
        return text + (f" — {self.note}" if self.note else "")

    def _mark_html(self) -> str:
        note = f"<br><span class='acbook-note'>{html.escape(self.note)}</span>" if self.note else ""
        return (f"<div class='acbook-claim acbook-claim-{self.kind}'><b>{html.escape(self.headline)}</b>"
                f" · {html.escape(self.label)}: {html.escape(self._detail())}{note}</div>")

    def _repr_html_(self) -> str:
        return self._mark_html()

    def _ipython_display_(self) -> None:
        """Show the mark only where it informs; every check is listed in the section's panel."""
        if self.informative:
            from IPython.display import HTML, display

            display(HTML(self._mark_html()))

    def as_record(self) -> dict:
        """A JSON-ready row for the appendix."""
        return {"label": self.label, "category": self.category, "source": self.source,
                "expected": self.expected, "computed": self.computed, "exact": _fmt(self.value, 10),
                "tol": _fmt(self.tol, 3), "outcome": self.kind, "status": self.status, "note": self.note}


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


def _category(label: str, source: str, category: str | None) -> str:
    if category is None:
        category = "lecture" if source == "lecture" else ("identity" if "identity" in source else "reference")
    if category not in CATEGORIES:
        raise ValueError(f"claim {label!r}: category must be one of {', '.join(CATEGORIES)}, got {category!r}")
    return category


def check(label: str, value, lecture, *, tol: float = 1e-9, note: str = "", glue: str | None = None,
          source: str = "lecture", category: str | None = None) -> Claim:
    """Assert that acbook's ``value`` matches the ``lecture``'s number within ``tol``; return the claim.

    ``value`` and ``lecture`` may be numbers, sequences, NumPy arrays or tensors of the same shape.
    ``glue`` names a myst-nb glue key under which ``value`` is published for the prose.
    ``source`` names where the expected number comes from when it is not the lecture (say
    ``"closed form"`` or ``"exact policy evaluation"``). ``category`` defaults from ``source``
    (``"identity"`` when the source says so, else ``"reference"``); pass ``"configuration"`` for
    arithmetic on a run's settings, which is not a lecture claim either.
    """
    v, c, diff, exact = _compare(label, value, lecture, tol)
    if not source:
        raise ValueError(f"claim {label!r}: source must name where the expected number comes from")
    cat = _category(label, source, category)
    if diff > tol:
        raise ClaimMismatch(
            f"claim {label!r}: acbook computed {_fmt(v)} but the {source} states {_fmt(c)} "
            f"(|Δ| = {_fmt(diff, 4)} > tol {_fmt(tol, 4)})"
        )
    claim = Claim(label, v, c, float(tol), "exact" if exact else "rounded", note, diff, source, cat)
    _LEDGER.claims.append(claim)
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
    _LEDGER.claims.append(claim)
    _glue(glue, v)
    return claim


def _notebook_profile() -> str | None:
    """The ``profile`` parameter of the running notebook (its parameters cell), None outside one."""
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython is a dependency
        return None
    shell = get_ipython()
    profile = shell.user_ns.get("profile") if shell is not None else None
    return profile if isinstance(profile, str) else None


def begin_chapter(chapter: str, title: str = "", profile: str | None = None) -> None:
    """Start a chapter's ledger: the claims checked before belong to another chapter and are dropped.

    The ledger records the run's ``profile`` (by default the notebook's ``profile`` parameter), so a
    chapter that reads another's ledger (chapter 12) can tell whether it ran at the same budget.
    """
    global _LEDGER
    if not chapter:
        raise ValueError("begin_chapter needs the chapter's name (say '05')")
    _LEDGER = _Ledger(chapter=str(chapter), title=title,
                      profile=profile if profile is not None else _notebook_profile())


def claims_checked() -> list[Claim]:
    """Every claim verified so far in this chapter (since :func:`begin_chapter` or the last summary)."""
    return list(_LEDGER.claims)


def _counts(claims) -> str:
    lecture = [c for c in claims if c.category == "lecture"]
    text = f"{len(claims)} number{'s' if len(claims) != 1 else ''} checked ✓"
    if claims:
        text += f" ({len(lecture)} from the lecture"
        rounded = sum(c.kind == "rounded" for c in lecture)
        corrected = sum(c.kind == "differs" for c in lecture)
        text += f", {rounded} rounded by it" if rounded else ""
        text += f", {corrected} corrected" if corrected else ""
        text += ")"
    return text


def _panel_html(claims, title: str) -> str:
    rows = "".join(
        f"<li><span class='acbook-status'>{html.escape(c.status)}</span> {html.escape(c.label)}: "
        f"{html.escape('lecture' if c.source == 'lecture' else c.source)} {html.escape(minus(c.expected))}, "
        f"computed {html.escape(minus(c.computed))}"
        + (f" <span class='acbook-tol'>(tolerance {html.escape(_fmt(c.tol, 3))})</span>" if c.tol >= 1e-6 else "")
        + "</li>"
        for c in claims)
    return (f"<details class='acbook-checks'><summary>{html.escape(title)}</summary>"
            f"<ul>{rows}</ul></details>")


class _Panel:
    """A collapsed list of checks (rendered as HTML in the book, as text elsewhere)."""

    def __init__(self, claims, title):
        self.claims, self.title = claims, title

    def __repr__(self):
        return self.title + "".join(f"\n  {c!r}" for c in self.claims)

    def _repr_html_(self):
        return _panel_html(self.claims, self.title)


def checked() -> _Panel:
    """The section's panel: the checks since the previous panel, collapsed under their count."""
    new = _LEDGER.claims[_LEDGER.shown:]
    _LEDGER.shown = len(_LEDGER.claims)
    return _Panel(new, _counts(new))


def ledger_dir() -> Path:
    """Where chapters leave their claims for the appendix: ``$ACBOOK_LEDGER``, else ``_build/claims``."""
    env = os.environ.get("ACBOOK_LEDGER")
    if env:
        return Path(env)
    from acbook.paths import repo_root

    return repo_root() / "_build" / "claims"


def _write_ledger(ledger: _Ledger) -> None:
    if ledger.chapter is None:
        return
    d = ledger_dir()
    d.mkdir(parents=True, exist_ok=True)
    data = {"chapter": ledger.chapter, "title": ledger.title, "profile": ledger.profile,
            "claims": [c.as_record() for c in ledger.claims]}
    tmp = d / f".{ledger.chapter}.json.tmp"
    tmp.write_text(json.dumps(data, ensure_ascii=False, indent=1))
    tmp.replace(d / f"{ledger.chapter}.json")


def summary():
    """The chapter's count of checks (last cell); writes the chapter's ledger and closes it."""
    global _LEDGER
    from IPython.display import HTML

    claims = _LEDGER.claims
    lecture = [c for c in claims if c.category == "lecture"]
    names = {"exact": "exact", "rounded": "rounded by the lecture", "differs": "corrected"}
    parts = [f"{n} {names[k]}" for k in names if (n := sum(c.kind == k for c in lecture))]
    others = {cat: sum(c.category == cat for c in claims) for cat in CATEGORIES[1:]}
    text = f"{len(claims)} checks in this chapter: {len(lecture)} of the lecture's numbers"
    text += f" ({', '.join(parts)})" if parts else ""
    phrases = {"reference": "against independent references", "identity": "identities",
               "configuration": "on the runs' settings"}
    rest = [f"{n} {phrases[k]}" for k, n in others.items() if n]
    text += (", and " + ", ".join(rest)) if rest else ""
    text += ". The appendix lists every one."
    _write_ledger(_LEDGER)
    out = HTML(_panel_html(claims, text))
    _LEDGER = _Ledger()
    return out


def ledgers() -> list[dict]:
    """The chapters' ledgers :func:`summary` wrote in this build, in chapter order (for the appendix)."""
    d = ledger_dir()
    return [json.loads(p.read_text()) for p in sorted(d.glob("*.json"))] if d.is_dir() else []


def recorded(chapter: str, profile: str) -> tuple[dict | None, str]:
    """The values ``chapter`` recorded in this build at ``profile``, by label, or None and why not.

    Returns ``(values, reason)``: ``values`` maps each claim's label to its computed value (a float,
    or a list for an array claim; 10 significant digits, as the ledger stores them). It is None when
    the chapter has not run in this build, or ran at another profile (its numbers would differ),
    and ``reason`` says which in words. Chapter 12 compares its recomputations with these.
    """
    found = {led["chapter"]: led for led in ledgers()}
    led = found.get(str(chapter))
    if led is None:
        return None, f"chapter {int(chapter)} has not run in this build"
    if led.get("profile") != profile:
        ran = led.get("profile")
        ran = f"the {ran!r} profile" if ran else "a run that recorded no profile"
        return None, f"chapter {int(chapter)}'s ledger comes from {ran}, not from {profile!r}"

    def value(text):
        return json.loads(text) if text.startswith("[") else float(text)

    return {c["label"]: value(c["exact"]) for c in led["claims"]}, f"chapter {int(chapter)} ran at {profile!r}"
