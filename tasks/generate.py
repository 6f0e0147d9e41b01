"""Generation tasks: plan the run, generate one chunk (cached by content, GPU-tagged on CUDA), assemble."""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool

from prefect import task

from dresscode.generate import library
from dresscode.generate.config import GenerateConfig
from dresscode.generate.plan import load_plan
from dresscode.generate.workers import DeviceWorker, make_workers
from dresscode_tasks.common import kept_for_the_process, retry_transient


@task(name="plan-generation", tags=["generate"])
def plan_generation(prompts: str, out: str, model: str, config: GenerateConfig) -> dict:
    """Write OUT/plan.json; return what the flow fans out over (chunk sizes, workers, CUDA or not)."""
    plan = library.prepare(prompts, out, model, config)
    return {"out": plan.out, "run_id": plan.run_id, "sizes": [len(c.items) for c in plan.chunks],
            "items": plan.item_count, "workers": len(plan.devices), "pending": len(library.pending(plan)),
            "cuda": any(d.startswith("cuda") for d in plan.devices)}


@kept_for_the_process(maxsize=4)
def _workers(model: str, devices: tuple[str, ...], threads: int) -> list[DeviceWorker]:
    """One worker per device, kept for the life of this process (each holds its loaded model)."""
    return make_workers(model, devices, threads=threads)


def _chunk_cache_key(context, parameters) -> str:
    # the chunk key hashes the model folder, the chunk's prompts and samples and the config; the run id
    # names the output folder, so that a deleted folder is generated again instead of read from the cache
    plan = load_plan(parameters["out"])
    return f"generate-chunk-{plan.chunks[parameters['index']].key}-{plan.run_id}"


def _retry(task, task_run, state) -> bool:
    """Retry transient I/O and a worker process that died (killed, out of host memory); never bugs."""
    try:
        state.result()
    except BrokenProcessPool:
        return True
    except Exception:  # noqa: BLE001 - the shared rule decides the rest
        return retry_transient(task, task_run, state)
    return False


@task(name="generate-chunk", tags=["generate"], retries=2, retry_delay_seconds=[5, 30], retry_condition_fn=_retry,
      cache_key_fn=_chunk_cache_key, persist_result=True)
def generate_chunk(out: str, index: int) -> dict:
    """Generate chunk ``index`` on worker ``index mod N`` (a finished chunk is found, not redone)."""
    plan = load_plan(out)
    workers = _workers(plan.model, plan.devices, plan.config.threads)
    slot = plan.worker_of(index)
    try:
        return workers[slot].run(plan.chunks[index], plan.out, plan.config)
    except BrokenProcessPool:  # the retry gets a fresh process
        workers[slot] = DeviceWorker(plan.model, plan.devices[slot], threads=plan.config.threads, spawn=True)
        raise


generate_chunk_gpu = generate_chunk.with_options(tags=["generate", "gpu"])


def chunk_task(cuda: bool):
    """The chunk task, tagged "gpu" when the run's devices are CUDA devices."""
    return generate_chunk_gpu if cuda else generate_chunk


def _here(device: str) -> str:
    """The device of a chunk run in a Ray worker: Ray gives the task its GPU as cuda:0 (CUDA_VISIBLE_DEVICES)."""
    return "cuda" if device.startswith("cuda") else device


@task(name="generate-chunk", tags=["generate"], retries=2, retry_delay_seconds=[5, 30], retry_condition_fn=_retry,
      cache_key_fn=_chunk_cache_key, persist_result=True)
def generate_chunk_here(out: str, index: int) -> dict:
    """Generate chunk ``index`` in this process (a Ray worker keeps its model between chunks)."""
    plan = load_plan(out)
    device = _here(plan.devices[plan.worker_of(index)])
    return _workers(plan.model, (device,), plan.config.threads)[0].run(plan.chunks[index], plan.out, plan.config)


generate_chunk_here_gpu = generate_chunk_here.with_options(tags=["generate", "gpu"])


def ray_chunk_task(cuda: bool):
    """The chunk task of a run on Ray, tagged "gpu" when the run's devices are CUDA devices."""
    return generate_chunk_here_gpu if cuda else generate_chunk_here


@task(name="assemble-library", tags=["generate"])
def assemble(out: str, results: list[dict], failures: list[dict], seconds: float) -> dict:
    """OUT/manifest.parquet, OUT/summary.json and OUT/contact_sheet.png from the finished chunks."""
    return library.assemble(load_plan(out), results, failures, seconds=seconds)
