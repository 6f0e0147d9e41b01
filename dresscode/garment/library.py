"""Bulk garments: a prompts file -> a garment library with a manifest and a gallery.

    build_library("prompts.txt", "out/library", GarmentConfig(), count=2, workers=2)

    LIBRARY/garments/<garment_id>/   one garment folder each (dresscode.garment.make)
    LIBRARY/manifest.parquet         one row per garment: prompts, category, status, the failed stage and
                                     its reason, and each stage's status, seconds and reason
    LIBRARY/summary.json             counts, attempts, seconds per stage, garments per hour
    LIBRARY/index.html               the gallery (dresscode.gallery)

Garment ids are ``p<prompt>-s<sample>`` (the prompt's line among the prompts, its sample number): unique
by construction, and stable when the file grows at its end. Every garment's seed derives from the run's
seed and its id. A finished garment whose record carries the same key (prompt, seed, config, models,
code) is kept, not made again: a killed run resumes, a re-run is free. A failed garment is a row with
its reason; the others go on. With ``workers`` > 1 each worker process loads the models once.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import dresscode
from dresscode.data.atomic import atomic_write_text, atomic_write_with
from dresscode.garment.config import STAGES, GarmentConfig

__all__ = ["LibraryItem", "build_library", "finish_library", "make_item", "plan_library"]

MANIFEST_COLUMNS = ("garment_id", "prompt", "shape_prompt", "texture_prompt", "category", "status", "failed_stage",
                    "reason", "folder", "attempts", "seconds")


@dataclass(frozen=True)
class LibraryItem:
    """One garment of a library: its id, prompt, seed and where it goes (small, picklable)."""

    garment_id: str
    prompt: str
    seed: int
    folder: str  # relative to the library


def plan_library(prompts: str | os.PathLike, *, count: int = 1, seed: int = 0) -> list[LibraryItem]:
    """The garments of a prompts file (``count`` samples of each prompt whose line gives none)."""
    from dresscode.generate.plan import garment_id, sample_seed
    from dresscode.generate.prompts import read_prompts

    items = []
    for p, spec in enumerate(read_prompts(prompts, count=count)):
        for s in range(spec.count):
            gid = garment_id(p, s)
            items.append(LibraryItem(gid, spec.prompt, sample_seed(seed, p, s), f"garments/{gid}"))
    return items


def item_key(item: LibraryItem, config: GarmentConfig, models: dict) -> str:
    """What decides a garment: its prompt and seed, the config, the models' contents, the code."""
    payload = json.dumps({"prompt": item.prompt, "seed": item.seed, "config": asdict(config),
                          "models": {k: v["sha256"] for k, v in models.items()}, "code": dresscode.__version__},
                         sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:24]


def _finished(folder: Path, key: str) -> dict | None:
    try:
        record = json.loads((folder / "garment.json").read_text())
    except (OSError, ValueError):
        return None
    return record if record.get("key") == key else None


def make_item(item: LibraryItem, library: str | os.PathLike, maker) -> dict:
    """Make one garment into its folder (or find it finished); returns its manifest row."""
    folder = Path(library) / item.folder
    key = item_key(item, maker.config, maker.models)
    record = _finished(folder, key)
    reused = record is not None
    if record is None:
        record = {**maker.make(item.prompt, folder, seed=item.seed), "key": key, "garment_id": item.garment_id}
        atomic_write_text(folder / "garment.json", json.dumps(record, indent=1) + "\n")
    return {**_row(item, record), "reused": reused}


def _row(item: LibraryItem, record: dict) -> dict:
    row = {"garment_id": item.garment_id, "prompt": item.prompt, "shape_prompt": record["shape_prompt"],
           "texture_prompt": record["texture_prompt"], "category": record["category"], "status": record["status"],
           "failed_stage": record["failed_stage"], "reason": record["reason"], "folder": item.folder,
           "attempts": len(record["attempts"]), "seconds": record["seconds"]}
    for stage in STAGES:
        entry = record["stages"][stage]
        row.update({f"{stage}_status": entry["status"], f"{stage}_seconds": entry["seconds"],
                    f"{stage}_reason": entry["reason"]})
    return row


# --- worker processes: the models loaded once per process -------------------------------------------

_MAKER = None


def _init_worker(options: dict) -> None:
    global _MAKER  # noqa: PLW0603 - the one maker of this worker process, loaded at its start
    from dresscode.garment.make import GarmentMaker

    import torch

    torch.set_num_threads(1)
    _MAKER = GarmentMaker.load(**options)


def _make_in_worker(item: LibraryItem, library: str) -> dict:
    return make_item(item, library, _MAKER)


def _pool(workers: int, options: dict) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_init_worker, initargs=(options,))


# --- the whole run ----------------------------------------------------------------------------------

def finish_library(library: str | os.PathLike, rows: Sequence[dict], *, seconds: float) -> dict:
    """LIBRARY/manifest.parquet, summary.json and index.html from the garments' rows."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from dresscode.gallery import write_gallery

    library = Path(library)
    rows = sorted(rows, key=lambda r: r["garment_id"])
    columns = list(MANIFEST_COLUMNS) + [f"{s}_{k}" for s in STAGES for k in ("status", "seconds", "reason")]
    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows]) if rows else pa.table({})
    atomic_write_with(library / "manifest.parquet", lambda tmp: pq.write_table(table, tmp, compression="zstd"))
    made = [r for r in rows if not r.get("reused")]
    per_stage = {s: round(sum(r[f"{s}_seconds"] or 0.0 for r in made), 3) for s in STAGES}
    failures: dict[str, int] = {}
    for r in rows:
        if r["status"] != "ok":
            failures[str(r["failed_stage"])] = failures.get(str(r["failed_stage"]), 0) + 1
    summary = {"library": str(library), "garments": len(rows), "ok": sum(r["status"] == "ok" for r in rows),
               "reused": len(rows) - len(made), "failed_by_stage": failures,
               "attempts_mean": round(sum(r["attempts"] for r in rows) / len(rows), 3) if rows else None,
               "seconds": round(seconds, 3), "stage_seconds": per_stage,
               "garments_per_hour": round(3600 * len(made) / seconds, 1) if made and seconds > 0 else None}
    atomic_write_text(library / "summary.json", json.dumps(summary, indent=1) + "\n")
    summary["gallery"] = str(write_gallery(library))
    return summary


def build_library(prompts: str | os.PathLike, out: str | os.PathLike, config: GarmentConfig = GarmentConfig(), *,
                  count: int = 1, seed: int = 0, workers: int = 1, model: str | None = None,
                  texture_model: str | None = None, body: str | None = None,
                  progress: Callable[[int], None] | None = None) -> dict:
    """Every garment of ``prompts`` into ``out`` (see the module doc); returns the summary."""
    from dresscode.garment.make import GarmentMaker

    started = time.perf_counter()
    items = plan_library(prompts, count=count, seed=seed)
    options = {"model": model, "texture_model": texture_model, "body": body, "config": config}
    rows: list[dict] = []
    if workers <= 1:
        maker = GarmentMaker.load(**options)
        for item in items:
            rows.append(make_item(item, out, maker))
            if progress:
                progress(1)
    else:
        with _pool(workers, options) as pool:  # rows as garments finish (the manifest sorts them by id)
            for future in as_completed([pool.submit(_make_in_worker, item, str(out)) for item in items]):
                rows.append(future.result())
                if progress:
                    progress(1)
    return finish_library(out, rows, seconds=time.perf_counter() - started)
