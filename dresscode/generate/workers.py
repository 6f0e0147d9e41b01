"""Workers: one per device, each loading the model once; chunk ``i`` runs on worker ``i mod N``.

With one device the worker is this process (no start-up cost). With several, each worker is one
process of torch.multiprocessing's "spawn" context (CUDA does not survive a fork) that loads the
sampler when it starts and keeps it between chunks. Which worker runs a chunk never changes what it
generates (see :mod:`dresscode.generate.plan`).
"""

from __future__ import annotations

import contextlib
import threading
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Callable, Sequence

from dresscode.generate.chunk import load_sampler, run_chunk
from dresscode.generate.config import GenerateConfig
from dresscode.generate.plan import Chunk, Plan

_SAMPLER: dict = {}  # in a worker process: its model, device and sampler (set once by _start)


@contextlib.contextmanager
def torch_threads(n: int):
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _start(model: str, device: str, threads: int) -> None:
    """Worker-process initializer: pin the threads and the CUDA device, load the model once."""
    import torch

    torch.set_num_threads(threads)
    if device.startswith("cuda"):
        torch.cuda.set_device(torch.device(device))
    _SAMPLER.update(device=device, sampler=load_sampler(model, device))


def _run(chunk: Chunk, out: str, config: GenerateConfig) -> dict:
    return run_chunk(chunk, out, config, _SAMPLER["sampler"], _SAMPLER["device"])


class DeviceWorker:
    """Runs chunks on one device: here (``spawn=False``) or in its own spawned process."""

    def __init__(self, model: str, device: str, *, threads: int = 1, spawn: bool = False):
        self.model, self.device, self.threads = model, device, threads
        self._lock = threading.Lock()  # one chunk at a time on an in-process worker
        self._pool = None
        if spawn:
            import torch.multiprocessing as tmp

            self._pool = ProcessPoolExecutor(1, mp_context=tmp.get_context("spawn"), initializer=_start,
                                             initargs=(model, device, threads))

    def submit(self, chunk: Chunk, out: str, config: GenerateConfig) -> Future:
        if self._pool is not None:
            return self._pool.submit(_run, chunk, out, config)
        future: Future = Future()
        try:
            with self._lock, torch_threads(self.threads):
                future.set_result(run_chunk(chunk, out, config, load_sampler(self.model, self.device), self.device))
        except Exception as err:  # noqa: BLE001 - handed to the caller through the future, as a process's would be
            future.set_exception(err)
        return future

    def run(self, chunk: Chunk, out: str, config: GenerateConfig) -> dict:
        return self.submit(chunk, out, config).result()

    def close(self, *, wait: bool = True) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=not wait)


def make_workers(model: str, devices: Sequence[str], *, threads: int = 1) -> list[DeviceWorker]:
    """One worker per device: in this process when there is one, else one spawned process each."""
    return [DeviceWorker(model, d, threads=threads, spawn=len(devices) > 1) for d in devices]


def run_chunks(plan: Plan, todo: Sequence[int], workers: Sequence[DeviceWorker],
               progress: Callable[[int], None] | None = None) -> tuple[list[dict], list[dict]]:
    """Run chunks ``todo`` of ``plan``, chunk i on ``workers[i % N]``; (results, failures).

    A chunk that raises is a failure ``{"index", "error"}`` (the others go on); a re-run resumes it."""
    results, failures = [], []
    if len(workers) == 1:  # in-process: one after the other (and an interrupt stops right here)
        for i in todo:
            future = workers[0].submit(plan.chunks[i], plan.out, plan.config)
            _collect(i, future, results, failures, progress, len(plan.chunks[i].items))
        return results, failures
    futures = {workers[plan.worker_of(i)].submit(plan.chunks[i], plan.out, plan.config): i for i in todo}
    for fut in as_completed(futures):
        i = futures[fut]
        _collect(i, fut, results, failures, progress, len(plan.chunks[i].items))
    return sorted(results, key=lambda r: r["index"]), sorted(failures, key=lambda f: f["index"])


def _collect(index: int, future: Future, results: list, failures: list, progress, count: int) -> None:
    try:
        results.append(future.result())
    except Exception as err:  # noqa: BLE001 - one chunk's crash is recorded; the batch goes on
        failures.append({"index": index, "error": f"{type(err).__name__}: {err}"})
    if progress:
        progress(count)
