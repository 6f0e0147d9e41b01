"""Scale-out on Ray: the same flows with prefect-ray's ``RayTaskRunner`` instead of their thread pools.

    flow = on_ray(drape_flow, "auto")          # or "127.0.0.1:6379", "ray://head:10001"
    flow(source, out, config)

``on_ray`` connects first (one clear error when no cluster answers), then hands back the flow with a
Ray task runner; the flow sees it through :func:`running_on_ray` and fans its tasks out one Ray task
each, with :func:`resources` asking Ray for a GPU on the tasks tagged "gpu" where the cluster has GPUs
and for one CPU otherwise (so a CPU cluster runs one drape per core). Every task writes its files
under the folders the flow names, so the flows pass absolute paths (:func:`absolute`) to tasks that
may run in another process or on another host that mounts the same storage at the same path.
"""

from __future__ import annotations

import contextlib
import os
import socket
from collections.abc import Iterator
from pathlib import Path

from dresscode.errors import DressCodeError

ADDRESS_ENV = "RAY_ADDRESS"  # what a deployment's flow run joins when its own parameters say nothing
INSTALL_HINT = "install the ray extra: pip install -e '.[ray]'"


def _ray():
    try:
        import ray
    except ImportError:
        raise DressCodeError(f"--ray: Ray is not installed ({INSTALL_HINT})") from None
    return ray


def connect(address: str) -> None:
    """Join the Ray cluster at ``address`` ("auto": the one running on this host or named by $RAY_ADDRESS).

    Raises one DressCodeError naming the address when no cluster answers (never starts a new one)."""
    ray = _ray()
    if ray.is_initialized():
        return
    _probe(address)
    try:
        ray.init(address=address, namespace="prefect", log_to_driver=False, logging_level="WARNING")
    except (ConnectionError, RuntimeError, ValueError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise DressCodeError(f"--ray {address}: no Ray cluster answered ({first}); start one with "
                             "'ray start --head' or give its address") from None


def _probe(address: str) -> None:
    """A HOST:PORT (or ray://HOST:PORT) that accepts no connection is refused now (ray.init would retry for
    minutes)."""
    if address == "auto":
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise DressCodeError(f"--ray {address}: not a Ray address (auto, HOST:PORT or ray://HOST:PORT)")
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as err:
        raise DressCodeError(f"--ray {address}: no Ray cluster answered ({err.strerror or err}); start one with "
                             "'ray start --head' or give its address") from None


def ray_runner(address: str):
    """prefect-ray's task runner for the cluster at ``address`` (never a temporary local cluster)."""
    try:
        from prefect_ray.task_runners import RayTaskRunner
    except ImportError:
        raise DressCodeError(f"--ray: prefect-ray is not installed ({INSTALL_HINT})") from None
    return RayTaskRunner(init_kwargs={"address": address, "log_to_driver": False, "logging_level": "WARNING"})


def on_ray(flow, address: str):
    """``flow`` with its tasks on the Ray cluster at ``address`` (connected now: a bad address fails here)."""
    connect(address)
    return flow.with_options(task_runner=ray_runner(address))


def deployment_address() -> str:
    """The cluster a deployment's Ray flow joins: $RAY_ADDRESS, else the one running on the worker's host."""
    return os.environ.get(ADDRESS_ENV) or "auto"


def running_on_ray() -> bool:
    """Whether the flow run in progress has a Ray task runner."""
    from prefect.context import FlowRunContext

    context = FlowRunContext.get()
    runner = getattr(context, "task_runner", None) if context else None
    return type(runner).__name__ == "RayTaskRunner"


def absolute(path: str | None) -> str | None:
    """A path as every Ray worker reads it (their working directory is not the flow's); "library" stays."""
    if path is None or path == "library":
        return path
    return str(Path(path).expanduser().resolve())


def _cluster_gpus() -> float:
    import ray

    return float(ray.cluster_resources().get("GPU", 0.0))


@contextlib.contextmanager
def resources(task, *, gpu: bool | None = None) -> Iterator[dict]:
    """Ray resource requests for the submissions of ``task`` made inside this block (nothing off Ray).

    A task tagged "gpu" asks for one GPU where the cluster has any (``gpu``: the caller knows better,
    e.g. a drape forced onto the CPU); every other task asks for one CPU: one task per core."""
    if not running_on_ray():
        yield {}
        return
    from prefect_ray.context import remote_options

    wants_gpu = ("gpu" in task.tags) if gpu is None else gpu
    options = {"num_gpus": 1, "num_cpus": 1} if wants_gpu and _cluster_gpus() > 0 else {"num_cpus": 1}
    with remote_options(**options):
        yield options
