"""Experiments, as a pipeline in five stages: `spec` (a YAML file becomes a validated `Spec`; the
algorithm registry `spec.algos`) -> `run` (one seed: runner, checkpoint, warm start, signals,
handoff) -> `store` (the files a run leaves: artifacts, the results layout, integrity, staleness,
verify) -> `sweep` (many seeds: a process pool or Ray) -> `stats` (IQM, bootstrap intervals, curves).
Imports learners through the registry; never the other way round."""
