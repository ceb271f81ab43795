"""A wrong expected value in a chapter must fail the chapter run (the nbval path `make test` uses)."""

import re
import subprocess
import sys
from pathlib import Path

import jupytext
import pytest

ROOT = Path(__file__).resolve().parents[1]
# A `check(...)` call whose last positional argument is a literal number: the lecture's claim.
CLAIM = re.compile(r"(check\((?:[^()]|\([^()]*\))*?,\s*)(-?\d+(?:\.\d+)?)(\s*(?:,\s*tol=[^)]*)?\))")


def _mutate_first_claim(text: str) -> tuple[str, str, str]:
    m = CLAIM.search(text)
    assert m, "no check(..., <number>) call found to mutate"
    old = m.group(2)
    new = repr(float(old) + 1.0)
    return text[: m.start(2)] + new + text[m.end(2):], old, new


@pytest.mark.parametrize("chapter", ["intro.md", "01_recap.md"])
def test_wrong_lecture_number_fails_the_chapter(chapter, tmp_path):
    src = ROOT / "book" / chapter
    if not src.exists():
        pytest.skip(f"{chapter} not written yet")
    mutated, old, new = _mutate_first_claim(src.read_text())
    nb = jupytext.reads(mutated, fmt="md:myst")
    path = tmp_path / (src.stem + "_mutated.ipynb")
    jupytext.write(nb, path)
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "--nbval-lax", "-p", "no:cacheprovider", str(path)],
        capture_output=True, text=True, cwd=tmp_path, timeout=600,
    )
    assert run.returncode != 0, f"changing the claim {old} -> {new} did not fail the chapter:\n{run.stdout}"
    assert "ClaimMismatch" in run.stdout, run.stdout[-3000:]
    assert f"the lecture states {new.rstrip('0').rstrip('.')}" in run.stdout
