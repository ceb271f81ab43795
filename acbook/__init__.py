"""acbook: reference code for the executable textbook on actor-critic methods.

Layers point one way: math (returns, tabular, losses) <- networks <- learners <- spec/runner <- CLI.
"""

__version__ = "0.1.0"
