"""The Ray backend of a sweep: one task per seed, asking for the resources its spec needs.

A task asks for the CPUs its seed really uses: the larger of torch's threads (`train.threads`)
and EnvPool's (`env.threads`, backend envpool; the two take turns, collecting then learning),
and one GPU for
`train.device: cuda` (for `auto`: one when the cluster has any). SIGINT/SIGTERM cancel the tasks not yet finished. See specs/README.md.
"""

from __future__ import annotations

from typing import Callable

from acbook.experiments.run import signals
from acbook.experiments.spec import Spec


def task_resources(spec: Spec, threads: int | None = None, cluster_gpus: float = 0.0) -> dict[str, float]:
    """{"num_cpus": ..., "num_gpus": ...} for one seed of `spec` (see the module docstring);
    `threads` overrides `train.threads`."""
    torch_threads = spec.train.threads if threads is None else threads
    env_threads = spec.env.threads if spec.env.backend == "envpool" else 1
    cpus = max(1, torch_threads, env_threads)
    device = spec.train.device
    gpus = 1.0 if device == "cuda" or (device == "auto" and cluster_gpus > 0) else 0.0
    return {"num_cpus": float(cpus), "num_gpus": gpus}


def sweep_ray(args: list[tuple], jobs: int, address: str | None, ray_init: dict,
              job: Callable, report: Callable) -> list:
    try:
        import ray
    except ImportError:
        raise RuntimeError("the ray backend needs Ray: pip install 'acbook[ray]' "
                           "(or use --backend process)") from None
    started = not ray.is_initialized()
    if started:
        kwargs = {"num_cpus": max(jobs, 1), "include_dashboard": False, "log_to_driver": False, **ray_init}
        if address:   # an existing cluster brings its own resources
            kwargs.pop("num_cpus")
            kwargs.pop("include_dashboard")
            ray.init(address=address, **kwargs)
        else:
            ray.init(**kwargs)
    try:
        gpus = ray.cluster_resources().get("GPU", 0.0)
        remote = ray.remote(job)
        refs = [remote.options(**task_resources(a[0], cluster_gpus=gpus)).remote(*a) for a in args]
        out: list = [None] * len(refs)
        pending = dict(zip(refs, range(len(refs))))
        while pending:
            if signals.requested():
                for ref in pending:
                    ray.cancel(ref)
                break
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
            for ref in ready:
                i = pending.pop(ref)
                out[i] = ray.get(ref)
                report(out[i])
        return out
    finally:
        if started:
            ray.shutdown()
