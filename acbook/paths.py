"""Where the project, its specs and its results live: one rule, whatever the working directory.

The project root is the checkout the `acbook` package is imported from (the folder holding
``_config.yml`` and ``acbook/``), or the folder named by the environment variable ``ACBOOK_ROOT``
(a project kept elsewhere, a test's temporary project). Default results, the specs folder and a
spec's `report:` path are all relative to it. See specs/README.md.
"""

import os
from pathlib import Path


def repo_root() -> Path:
    """$ACBOOK_ROOT, else the checkout holding this package, else the working directory."""
    if os.environ.get("ACBOOK_ROOT"):
        return Path(os.environ["ACBOOK_ROOT"]).resolve()
    return checkout_root() or Path.cwd()


def checkout_root() -> Path | None:
    """The checkout holding this package (None when acbook is installed outside one)."""
    root = Path(__file__).resolve().parents[1]
    return root if (root / "_config.yml").is_file() else None


def results_dir() -> Path:
    return repo_root() / "results"


def specs_dir() -> Path:
    return repo_root() / "specs"


def from_root(path: str | Path) -> Path:
    """A project-relative path (a spec's `report:`) as an absolute one; absolute paths stay."""
    return Path(path) if Path(path).is_absolute() else repo_root() / path
