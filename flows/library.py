"""The garment-library flow: plan -> one task per garment (worker processes keep their models) -> manifest + gallery.

On Ray (``dresscode_flows.scale.on_ray``) every garment is a Ray task made in the Ray worker's own process
(which keeps its models), asking for a GPU where the cluster has GPUs, else for one CPU.
"""

from __future__ import annotations

import time

from prefect import flow, unmapped
from prefect.futures import as_completed
from prefect.task_runners import ThreadPoolTaskRunner
from tqdm.auto import tqdm

from dresscode.garment.config import GarmentConfig
from dresscode_flows.artifacts import publish_library
from dresscode_flows.scale import absolute, resources, running_on_ray
from dresscode_tasks import library as t


@flow(name="library", task_runner=ThreadPoolTaskRunner(max_workers=16), log_prints=True)
def library_flow(prompts: str, out: str, config: GarmentConfig | None = None, count: int = 1, seed: int = 0,
                 workers: int = 1, model: str | None = None, texture_model: str | None = None,
                 body: str | None = None, show_progress: bool = True) -> dict:
    """Every garment of the prompts file into ``out``; a failed garment is a row, the rest go on."""
    config = config or GarmentConfig()
    started = time.perf_counter()
    ray = running_on_ray()
    if ray:  # the garments are made in other processes, maybe on other hosts: no relative paths
        prompts, out, body = absolute(prompts), absolute(out), absolute(body)
        model = absolute(model)
        texture_model = texture_model if texture_model == "procedural" else absolute(texture_model)
    items = t.plan_library(prompts, count, seed)
    make = t.make_garment_here if ray else t.make_garment
    with resources(make):
        futures = make.map(items, unmapped(out), unmapped(config), unmapped(workers), unmapped(model),
                           unmapped(texture_model), unmapped(body))
    rows = []
    with tqdm(total=len(items), unit="garment", desc="library", disable=not show_progress) as bar:
        for future in as_completed(futures):  # as garments finish: the manifest sorts the rows by id
            row = future.result()  # a Prefect cache hit ("Cached") is a reused garment too
            rows.append({**row, "reused": row["reused"] or future.state.name == "Cached"})
            bar.update(1)
    summary = t.finish_library(out, rows, time.perf_counter() - started)
    publish_library(summary)
    return summary
