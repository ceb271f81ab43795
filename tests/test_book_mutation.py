"""A wrong expected value in a chapter must fail the chapter run (the nbval path `make test` uses)."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import jupytext
import pytest

ROOT = Path(__file__).resolve().parents[1]
def _claim_literal(tree: ast.AST):
    """The first `check(label, value, <number>, ...)` whose claim is a literal number."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) == "check":
            if len(node.args) >= 3:
                claim = node.args[2]
                inner = claim.operand if isinstance(claim, ast.UnaryOp) else claim
                if isinstance(inner, ast.Constant) and type(inner.value) in (int, float):
                    return claim
    return None


def _mutate_first_claim(text: str) -> tuple[str, str, str]:
    """Add 1 to the lecture number of the first literal claim in the chapter's code cells."""
    nb = jupytext.reads(text, fmt="md:myst")
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        claim = _claim_literal(ast.parse(cell.source))
        if claim is None:
            continue
        lines = cell.source.splitlines(keepends=True)
        line = lines[claim.lineno - 1].encode()  # ast offsets count UTF-8 bytes
        old = line[claim.col_offset:claim.end_col_offset].decode()
        new = repr(float(ast.literal_eval(old)) + 1.0)
        lines[claim.lineno - 1] = (line[:claim.col_offset] + new.encode() + line[claim.end_col_offset:]).decode()
        cell.source = "".join(lines)
        return nb, old, new
    raise AssertionError("no check(label, value, <number>) call found to mutate")


# `make test` mutates one chapter; the others prove the same path again (`make test-all`).
@pytest.mark.parametrize("chapter", [pytest.param("intro.md", marks=pytest.mark.slow), "01_recap.md",
                                     pytest.param("06_nstep_gae.md", marks=pytest.mark.slow)])
def test_wrong_lecture_number_fails_the_chapter(chapter, tmp_path):
    src = ROOT / "book" / chapter
    if not src.exists():
        pytest.skip(f"{chapter} not written yet")
    nb, old, new = _mutate_first_claim(src.read_text())
    path = tmp_path / (src.stem + "_mutated.ipynb")
    jupytext.write(nb, path)
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "--nbval-lax", "-p", "no:cacheprovider", str(path)],
        capture_output=True, text=True, cwd=tmp_path, timeout=600,
        env={**os.environ, "ACBOOK_LEDGER": str(tmp_path / "claims")},   # not _build/claims, which nbval's run writes
    )
    assert run.returncode != 0, f"changing the claim {old} -> {new} did not fail the chapter:\n{run.stdout}"
    assert "ClaimMismatch" in run.stdout, run.stdout[-3000:]
    assert f"the lecture states {new.removesuffix('.0')}" in run.stdout
