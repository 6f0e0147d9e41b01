"""The generate flow: plan -> one cached, retryable task per chunk (chunk i on worker i mod N) -> manifest.

On Ray (``dresscode_flows.scale.on_ray``) every chunk is a Ray task of its own, run in the Ray worker's
process on a GPU Ray gives it (or a CPU): what a chunk generates never depends on where it runs.
"""

from __future__ import annotations

import time

from prefect import allow_failure, flow
from prefect.task_runners import ThreadPoolTaskRunner
from tqdm.auto import tqdm

from dresscode.generate.config import GenerateConfig
from dresscode.sewinggpt.cli import default_model_dir
from dresscode_flows.artifacts import publish_generate
from dresscode_flows.scale import absolute, resources, running_on_ray
from dresscode_tasks import generate as t

MAX_WORKERS = 16  # devices that run at once; chunks of one worker run one after the other, in order


@flow(name="generate", task_runner=ThreadPoolTaskRunner(max_workers=MAX_WORKERS), log_prints=True)
def generate_flow(prompts: str, out: str, config: GenerateConfig | None = None, model: str | None = None,
                  show_progress: bool = True) -> dict:
    """Generate the patterns of the prompts file into ``out``; a failed chunk is reported, the rest go on.

    ``model``: a SewingGPT model folder (default: the shipped one)."""
    config = config or GenerateConfig()
    model = model or str(default_model_dir())
    ray = running_on_ray()
    if ray:  # the chunks run in other processes, maybe on other hosts: no relative paths
        prompts, out, model = absolute(prompts), absolute(out), absolute(model)
    plan = t.plan_generation(prompts, out, model, config)
    started = time.perf_counter()
    futures = _on_ray(out, plan) if ray else _on_workers(out, plan)
    results, failures = [], []
    with tqdm(total=plan["items"], unit="garment", desc="generate", disable=not show_progress) as bar:
        for index, future in enumerate(futures):
            future.wait()
            if future.state.is_completed():  # a Prefect cache hit ("Cached") is a reused chunk too
                result = future.result()
                results.append({**result, "reused": result["reused"] or future.state.name == "Cached"})
            else:
                failures.append({"index": index, "error": _error(future)})
            bar.update(plan["sizes"][index])
    summary = t.assemble(out, results, failures, time.perf_counter() - started)
    publish_generate(summary)
    return summary


def _on_workers(out: str, plan: dict) -> list:
    """Chunk i on the run's worker i mod N, one chunk at a time per worker."""
    chunk_task = t.chunk_task(plan["cuda"])
    futures, last = [], {}
    for index in range(len(plan["sizes"])):
        slot = index % plan["workers"]
        after = [allow_failure(last[slot])] if slot in last else []
        last[slot] = chunk_task.submit(out, index, wait_for=after)
        futures.append(last[slot])
    return futures


def _on_ray(out: str, plan: dict) -> list:
    """Every chunk at once; Ray runs as many as the cluster has GPUs (CUDA runs) or CPUs for."""
    chunk_task = t.ray_chunk_task(plan["cuda"])
    with resources(chunk_task):
        return [chunk_task.submit(out, index) for index in range(len(plan["sizes"]))]


def _error(future) -> str:
    """The message of a chunk task that raised (after its retries)."""
    try:
        future.result()
    except Exception as err:  # noqa: BLE001 - this chunk only; the batch goes on
        return f"{type(err).__name__}: {err}"
    return f"not completed ({future.state.name})"
