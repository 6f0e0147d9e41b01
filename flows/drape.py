"""The drape flow: plan -> one GPU-tagged task per garment (cached, isolated) -> manifest -> artifact.

Locally one garment at a time (a drape keeps the cores busy); on Ray (``dresscode_flows.scale.on_ray``)
every garment is a Ray task asking for one GPU, or one CPU on a cluster without GPUs or with
``device="cpu"``: one drape per core.
"""

from __future__ import annotations

import time

from prefect import flow, unmapped
from prefect.task_runners import ThreadPoolTaskRunner
from tqdm.auto import tqdm

from dresscode.drape.config import DrapeConfig
from dresscode_flows.artifacts import publish_drape
from dresscode_flows.scale import absolute, resources, running_on_ray
from dresscode_tasks import drape as t


@flow(name="drape", task_runner=ThreadPoolTaskRunner(max_workers=1), log_prints=True)
def drape_flow(source: str, out: str, config: DrapeConfig | None = None, body: str | None = None,
               device: str | None = None, per_category: int = 2, seed: int = 0, limit: int | None = None,
               force: bool = False, show_progress: bool = True) -> dict:
    """Drape a pattern file, a dataset or the library into ``out``; one garment's failure is a row."""
    config = config or DrapeConfig()
    started = time.time()
    if running_on_ray():  # the tasks run in other processes, maybe on other hosts: no relative paths
        source, out, body = absolute(source), absolute(out), absolute(body)
    items = t.plan_drape(source, out, per_category, seed, limit)
    with resources(t.drape_garment, gpu=False if device == "cpu" else None):
        futures = t.drape_garment.map(items, unmapped(config), unmapped(body), unmapped(device), unmapped(force))
    rows = []
    with tqdm(total=len(items), unit="garment", desc="drape", disable=not show_progress) as bar:
        for item, fut in zip(items, futures):
            fut.wait()
            if fut.state.is_completed():  # a Prefect cache hit ("Cached") is a reused garment too
                rows.append({**fut.result(), "cached": fut.result()["cached"] or fut.state.name == "Cached"})
            else:
                rows.append(_crashed(item, fut))
            bar.update(1)
    single = len(items) == 1 and source != "library"
    summary = ({"garments": 1, "ok": int(rows[0]["ok"]), "success_rate": float(rows[0]["ok"])} if single
               else t.write_manifest(out, rows, config))
    summary.update(rows=rows, seconds=round(time.time() - started, 3))
    publish_drape(summary)
    return summary


def _crashed(item: dict, future) -> dict:
    """The row of a garment whose task raised (a bug or a crash, not a failed drape)."""
    try:
        future.result()
        message = "unknown"
    except Exception as err:  # noqa: BLE001 -- isolate this garment; the batch goes on
        message = f"{type(err).__name__}: {err}"
    return {"garment_id": item["garment_id"], "category": item["category"], "ok": False, "reason": "error",
            "message": message, "seconds": None, "cached": False, "key": "", "out_dir": item["out_dir"]}
