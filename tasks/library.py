"""Garment-library tasks: plan, make one garment (in a worker process that keeps its models), finish."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict

from prefect import task

from dresscode.garment import library
from dresscode.garment.config import GarmentConfig
from dresscode_tasks.common import folder_id, kept_for_the_process, retry_transient


@task(name="plan-library", tags=["library"])
def plan_library(prompts: str, count: int, seed: int) -> list[dict]:
    """The library's garments (id, prompt, seed, folder)."""
    return [asdict(item) for item in library.plan_library(prompts, count=count, seed=seed)]


@kept_for_the_process()
def _pool(workers: int, model: str | None, texture_model: str | None, body: str | None, config: GarmentConfig):
    """The run's one pool of worker processes (each loads the models once)."""
    return library._pool(workers, {"model": model, "texture_model": texture_model, "body": body, "config": config})


def _garment_key(context, parameters) -> str:
    item = parameters["item"]
    what = json.dumps([item, asdict(parameters["config"]), parameters["model"], parameters["texture_model"],
                       parameters["body"]], sort_keys=True, default=str)
    # the library folder's id too: a deleted library is made again, not read from the cache
    return f"garment-{hashlib.sha256(what.encode()).hexdigest()[:24]}-{folder_id(parameters['out'])}"


@task(name="make-garment", tags=["library", "gpu"], retries=1, retry_delay_seconds=[5],
      retry_condition_fn=retry_transient, cache_key_fn=_garment_key, persist_result=True)
def make_garment(item: dict, out: str, config: GarmentConfig, workers: int, model: str | None,
                 texture_model: str | None, body: str | None) -> dict:
    """One garment into OUT/garments/<id>/ (a finished one with the same key is kept); its manifest row."""
    pool = _pool(max(workers, 1), model, texture_model, body, config)
    return pool.submit(library._make_in_worker, library.LibraryItem(**item), out).result()


@kept_for_the_process()
def _maker(model: str | None, texture_model: str | None, body: str | None, config: GarmentConfig):
    """The models of this process (a Ray worker's), loaded once and kept between garments."""
    import torch

    from dresscode.garment.make import GarmentMaker

    torch.set_num_threads(1)  # one garment per core, as in the worker processes of library._pool
    return GarmentMaker.load(model=model, texture_model=texture_model, body=body, config=config)


@task(name="make-garment", tags=["library", "gpu"], retries=1, retry_delay_seconds=[5],
      retry_condition_fn=retry_transient, cache_key_fn=_garment_key, persist_result=True)
def make_garment_here(item: dict, out: str, config: GarmentConfig, workers: int, model: str | None,
                      texture_model: str | None, body: str | None) -> dict:
    """``make_garment`` in this process (a Ray worker, which keeps its models): the same row and files."""
    maker = _maker(model, texture_model, body, config)
    return library.make_item(library.LibraryItem(**item), out, maker)


@task(name="finish-library", tags=["library"])
def finish_library(out: str, rows: list[dict], seconds: float) -> dict:
    """OUT/manifest.parquet, summary.json and the gallery index.html."""
    return library.finish_library(out, rows, seconds=seconds)
