"""The results tree's layout: one folder per run, ``<root>/<spec>/<profile>/<variant>/seed=<k>/``.

:class:`RunPath` builds that folder from its four names and reads them back from it; every part
of acbook that makes or takes apart a run's path goes through it. What a run folder holds:
:mod:`acbook.experiments.store`. See specs/README.md.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

SEED_GLOB = "seed=*"                    # the run folders of one variant, as a glob pattern
_SEED_DIR = re.compile(r"^seed=(\d+)$")


def seed_folder(seed: int | str) -> str:
    """The folder name of ``seed``: ``seed=<k>`` (``seed=<k>`` itself for the placeholder ``"<k>"``)."""
    return f"seed={seed}"


def seed_of(name: str) -> int | None:
    """The seed a folder name ``seed=<k>`` names, or None if it names none (``seed=0.old-...``)."""
    m = _SEED_DIR.match(name)
    return int(m.group(1)) if m else None


@dataclass(frozen=True)
class RunPath:
    """Where one run lives: ``root / spec / profile / variant / seed=<seed>``."""

    spec: str      # the spec id
    profile: str
    variant: str
    seed: int
    root: Path     # the results root (the project's results/, or a scratch folder)

    @property
    def dir(self) -> Path:
        """The run folder."""
        return Path(self.root) / self.spec / self.profile / self.variant / seed_folder(self.seed)

    @property
    def name(self) -> str:
        """The run folder below its root: ``<spec>/<profile>/<variant>/seed=<k>``."""
        return f"{self.spec}/{self.profile}/{self.variant}/{seed_folder(self.seed)}"

    def at(self, root: str | Path) -> RunPath:
        """The same run under another results root."""
        return replace(self, root=Path(root))

    @classmethod
    def parse(cls, path: str | Path) -> RunPath:
        """The run whose folder is ``path`` (its last four parts); ValueError if it is none."""
        p = Path(path)
        seed = seed_of(p.name)
        if seed is None or len(p.parts) < 4:
            raise ValueError(f"{p} is not a run folder (<results>/<spec>/<profile>/<variant>/seed=<k>)")
        spec, profile, variant = p.parts[-4:-1]
        return cls(spec, profile, variant, seed, p.parents[3])
