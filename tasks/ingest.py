"""Ingestion tasks: plan, one chunk, assemble. Each wraps one ``dresscode.data.ingest`` call."""

from __future__ import annotations

import hashlib
import json
from concurrent.futures import ProcessPoolExecutor
from functools import lru_cache
from pathlib import Path

from prefect import task

from dresscode.config import IngestConfig
from dresscode.data import ingest
from dresscode.data.sources import IngestItem, ItemKind
from dresscode_tasks.common import folder_id, kept_for_the_process, retry_transient


def _item_from_dict(d: dict) -> IngestItem:
    return IngestItem(**{**d, "kind": ItemKind(d["kind"])})


@task(name="plan-dataset", tags=["ingest"])
def plan_dataset(sources: list[str], out: str, config: IngestConfig) -> dict:
    """List the work items and fix the dataset version; the plan is written beside the dataset."""
    plan = ingest.plan_dataset(sources, out, config)
    vdir = Path(plan.version_dir)
    complete = ingest.is_complete(vdir)
    if not complete:
        vdir.mkdir(parents=True, exist_ok=True)
        ingest.sweep_temp_files(vdir)
        items = [{**i.__dict__, "kind": i.kind.value} for i in plan.items]
        ingest.atomic_write_text(vdir / "plan.json", json.dumps({"version": plan.version, "layouts": plan.layouts,
                                                                 "items": items}))
    chunks = (len(plan.items) + config.chunk_size - 1) // config.chunk_size
    return {"version": plan.version, "version_dir": str(vdir), "chunks": chunks, "items": len(plan.items),
            "complete": complete}


@lru_cache(maxsize=4)
def _load_plan(version_dir: str) -> ingest.Plan:
    data = json.loads((Path(version_dir) / "plan.json").read_text())
    return ingest.Plan(data["version"], version_dir, tuple(_item_from_dict(d) for d in data["items"]), data["layouts"])


@kept_for_the_process(maxsize=1)
def _pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(workers)


def _chunk_cache_key(context, parameters) -> str:
    plan = _load_plan(parameters["version_dir"])
    config = parameters["config"]
    i = parameters["index"]
    items = plan.items[i * config.chunk_size:(i + 1) * config.chunk_size]
    # the output folder is part of the key (a cached result names a part file in it), by path and by its
    # id: a dataset folder deleted and built again is not served from the cache
    where = hashlib.sha256(str(Path(parameters["version_dir"]).resolve()).encode()).hexdigest()[:12]
    return f"ingest-chunk-{ingest.chunk_key(items, config)}-{i}-{where}-{folder_id(parameters['version_dir'])}"


@task(name="ingest-chunk", tags=["ingest"], retries=2, retry_delay_seconds=[2, 10],
      retry_condition_fn=retry_transient, cache_key_fn=_chunk_cache_key, persist_result=True)
def run_chunk(version_dir: str, index: int, config: IngestConfig) -> dict:
    """Sample or load, validate and write one chunk of garments (in a worker process when workers > 1)."""
    plan = _load_plan(version_dir)
    items = list(plan.items[index * config.chunk_size:(index + 1) * config.chunk_size])
    if config.workers > 1:
        return _pool(config.workers).submit(ingest.run_chunk, items, config, version_dir, index).result()
    return ingest.run_chunk(items, config, version_dir, index)


@task(name="assemble-dataset", tags=["ingest"])
def assemble(version_dir: str, config: IngestConfig, parts: list[str], started: float) -> dict:
    """Merge part files into manifest, quarantine, dataset.json and the contact sheet."""
    return ingest.assemble(_load_plan(version_dir), config, parts, started=started)


@task(name="read-dataset-summary", tags=["ingest"])
def read_summary(version_dir: str) -> dict:
    """The dataset.json of a finished dataset."""
    return json.loads((Path(version_dir) / "dataset.json").read_text())
