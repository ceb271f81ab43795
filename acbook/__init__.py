"""acbook: reference code for the executable textbook on actor-critic methods.

Layers point one way: math (returns, tabular, losses, ...) <- networks and envs (nets, envs)
<- learners (acbook.learners) <- experiments (acbook.experiments: spec, runner, sweep) <- the
book's helpers (acbook.book: check, display, plots, profiles, evidence, report) <- CLI.
"""

__version__ = "0.1.0"
