"""Run budgets: every chapter takes a papermill parameter ``profile`` (see the introduction).

``smoke`` runs in seconds (CI), ``short`` in minutes on a laptop, ``full`` is the lecture's budget.
"""

from acbook.experiments.spec import PROFILES   # the one list: every spec has these three


def budget(profile: str, *, smoke, short, full=None):
    """Pick the value for ``profile``; ``full`` defaults to ``short``."""
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; expected one of {', '.join(PROFILES)}")
    return {"smoke": smoke, "short": short, "full": short if full is None else full}[profile]
