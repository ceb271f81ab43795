"""Where the repository, its specs and its results live, whatever the working directory."""

from pathlib import Path


def repo_root() -> Path:
    """The checkout that holds ``_config.yml`` and ``acbook/``: found upward from here, else the package's parent."""
    for d in (Path.cwd(), *Path.cwd().parents):
        if (d / "_config.yml").is_file() and (d / "acbook").is_dir():
            return d
    return Path(__file__).resolve().parents[1]


def results_dir() -> Path:
    return repo_root() / "results"


def specs_dir() -> Path:
    return repo_root() / "specs"
