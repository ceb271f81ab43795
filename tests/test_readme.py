"""README.md's Python example runs as written (with fewer steps) and prints its evaluation."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_block(marker: str) -> str:
    """The README's ```python block that contains ``marker``."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    found = [b for b in blocks if marker in b]
    assert len(found) == 1, f"{len(found)} python blocks in README.md contain {marker!r}"
    return found[0]


def test_the_readme_trains_ppo_on_cartpole_and_prints_its_evaluation():
    code = python_block("PPOConfig")
    assert "learner.learn(50_000)" in code
    quick = code.replace("learner.learn(50_000)", "learner.learn(2_048)")   # two updates: it runs, not learns
    out = subprocess.run([sys.executable, "-c", quick], capture_output=True, text=True, timeout=600,
                         cwd=README.parent)
    assert out.returncode == 0, out.stderr
    assert re.fullmatch(r"mean return over 10 episodes: \d+\.\d\n", out.stdout), out.stdout
