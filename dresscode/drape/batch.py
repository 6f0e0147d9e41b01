"""Batch draping: plan the garments of a source, drape one garment to a folder, write the manifest.

Sources: one spec file, a dataset (``manifest.parquet`` + ``specs/<id>.json``, docs/DESIGN.md section 2),
the output of ``dresscode generate`` (ids from its manifest), or ``"library"`` (samples of the project's
templates, written to ``OUT/specs`` first). A batch first removes the temp files a killed run left in
OUT. Every garment goes to ``OUT/<garment_id>/`` (garment.glb, garment.obj/.mtl, stats.json); a finished garment whose
``stats.json`` carries the same key (spec sha256, body, config) is reused, not re-draped. A garment
that fails is recorded with its reason; it never stops the batch. A spec is validated before it is
meshed (the checks of ingest): an invalid one is a row of reason "pattern" naming the problem, and
nothing is simulated.

Every garment id of a plan is a safe file name (:func:`dresscode.data.sources.check_garment_id`) and
every path a plan writes resolves inside OUT; a plan that breaks either is refused whole.

    items = plan_items("library", "out/drape", per_category=2)
    row = drape_item(items[0], DrapeConfig())
    write_manifest("out/drape", [row])       # OUT/drape_manifest.parquet + drape_summary.json
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from dresscode.data.atomic import atomic_write_text, atomic_write_with, sweep_temp_files
from dresscode.drape.config import DrapeConfig
from dresscode.drape.quality import FailureReason
from dresscode.errors import DressCodeError, PatternError

__all__ = ["DrapeItem", "body_key", "drape_batch", "drape_item", "drape_key", "plan_items", "write_manifest"]


@dataclass(frozen=True)
class DrapeItem:
    """One garment to drape: its spec file, where its results go, and what it is."""

    garment_id: str
    spec_path: str
    out_dir: str
    category: str = ""
    spec_sha256: str = ""


def _sha256(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _spec_sha256(path: str | None) -> str:
    """The spec's sha256, or "unreadable" (its drape then fails on reading it, naming the problem)."""
    try:
        return _sha256(path)
    except (OSError, TypeError):
        return "unreadable"


@lru_cache(maxsize=8)
def body_key(body_path: str | None) -> str:
    """Cache key part of a body: "default" or the OBJ's content hash."""
    return "default" if body_path is None else "obj-" + _sha256(body_path)[:16]


def drape_key(item: DrapeItem, config: DrapeConfig, body_path: str | None) -> str:
    """The cache key of one drape: spec content, body, config (device-independent)."""
    payload = json.dumps({"spec": item.spec_sha256 or _spec_sha256(item.spec_path), "body": body_key(body_path),
                          "config": config.hashable()}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:24]


def plan_items(source: str, out: str | os.PathLike, *, per_category: int = 2, seed: int = 0,
               limit: int | None = None) -> list[DrapeItem]:
    """The garments of ``source`` (a spec file, a dataset folder, a generate output or "library") ->
    DrapeItems. Removes the temp files a killed run left in ``out`` first (every file is written
    atomically: what a reader finds is whole)."""
    from dresscode.data.sources import check_garment_id, garment_id_from

    out = Path(out)
    if out.is_dir():
        sweep_temp_files(out)
    if source == "library":
        items = _library_items(out, per_category, seed)
    elif Path(source).is_file():
        p = Path(source)
        items = [DrapeItem(garment_id_from(p.stem), str(p), str(out), "", _sha256(p))]
    elif _is_generated(source):
        items = _generated_items(source, out)
    else:
        items = _dataset_items(source, out)
    for item in items:
        check_garment_id(item.garment_id, source=source)
        _check_inside(out, item.out_dir, item.garment_id)
    return items[:limit] if limit is not None else items


def _check_inside(out: Path, path: str | os.PathLike, garment_id: str) -> None:
    """Refuse a path that does not resolve inside ``out`` (symbolic links followed)."""
    root, resolved = out.resolve(), Path(path).resolve()
    if resolved != root and root not in resolved.parents:
        raise DressCodeError(f"{path}: garment {garment_id!r} would be written outside {out}")


def _library_items(out: Path, per_category: int, seed: int) -> list[DrapeItem]:
    from dresscode.garments.library import CATEGORY_OF_TEMPLATE, templates_for
    from dresscode.garments.template import Template
    from dresscode.pattern.spec import dumps_pattern

    by_category: dict[str, list[str]] = {}
    for name in templates_for():
        by_category.setdefault(CATEGORY_OF_TEMPLATE[name].value, []).append(name)
    specs = templates_for()
    items = []
    for ci, (category, names) in enumerate(by_category.items()):
        rng = np.random.default_rng([seed, ci])
        for k in range(per_category):
            name = names[k % len(names)]
            pattern = Template.from_spec(specs[name], name=name).sample(rng).pattern
            gid = f"{name}_{seed}_{k:04d}"
            path = out / "specs" / f"{gid}.json"
            _check_inside(out, path, gid)
            text = dumps_pattern(pattern.with_(name=gid))
            if not path.exists() or path.read_text() != text:
                atomic_write_text(path, text)
            items.append(DrapeItem(gid, str(path), str(out / gid), category,
                                   hashlib.sha256(text.encode()).hexdigest()))
    return items


def _is_generated(source: str) -> bool:
    from dresscode.data.sources import Layout, detect_layout

    return Path(source).is_dir() and detect_layout(source) is Layout.GENERATED


def _generated_items(source: str, out: Path) -> list[DrapeItem]:
    """The patterns of a ``dresscode generate`` output, by its manifest's ids; a pattern that was invalid
    when generated is a row with that reason (its drape checks it again and simulates nothing), a row
    whose id is unsafe refuses the plan."""
    from dresscode.data.sources import plan_generated

    items = []
    for it in plan_generated(source):
        if it.problem_kind == "bad_id":
            raise DressCodeError(it.problem)
        items.append(DrapeItem(it.garment_id, it.path, str(out / it.garment_id), it.category or "", it.sha256))
    return items


def _dataset_items(source: str, out: Path) -> list[DrapeItem]:
    import pyarrow.parquet as pq

    from dresscode.data.ingest import resolve_dataset

    vdir = resolve_dataset(source)
    table = pq.read_table(vdir / "manifest.parquet", columns=["garment_id", "category", "spec_sha256"])
    return [DrapeItem(r["garment_id"], str(vdir / "specs" / f"{r['garment_id']}.json"), str(out / r["garment_id"]),
                      r["category"] or "", r["spec_sha256"]) for r in table.to_pylist()]


@lru_cache(maxsize=4)
def _body(body_path: str | None):
    from dresscode.body import default_body, load_body_obj

    return default_body() if body_path is None else load_body_obj(body_path)


def drape_item(item: DrapeItem, config: DrapeConfig, *, body_path: str | None = None,
               device: str | None = None, force: bool = False) -> dict:
    """Drape one garment into ``item.out_dir`` (or reuse a finished one with the same key).

    Returns a manifest row: garment_id, category, ok, reason, message, seconds, cached, key, out_dir
    and the gates. Bad input and failed drapes come back as rows (ok False), never as exceptions."""
    from dresscode.drape.export import write_garment
    from dresscode.drape.run import drape_pattern
    from dresscode.pattern.spec import load_pattern
    from dresscode.pattern.validate import find_problems

    key = drape_key(item, config, body_path)
    stats_path = Path(item.out_dir) / "stats.json"
    if not force and stats_path.exists():
        old = json.loads(stats_path.read_text())
        if old.get("key") == key:
            return _row(item, old, key, cached=True)
    started = time.perf_counter()
    try:
        pattern = load_pattern(item.spec_path)
        problems = find_problems(pattern, first_only=True)
        if problems:  # what ingest rejects is never meshed nor simulated
            raise problems[0]
        result = drape_pattern(pattern.with_(name=item.garment_id), _body(body_path), config=config, device=device)
    except DressCodeError as err:  # PatternError, DrapeError (meshing), BodyError: this garment only
        reason = FailureReason.PATTERN.value if isinstance(err, PatternError) else \
            getattr(getattr(err, "reason", None), "value", None) or getattr(err, "kind", None) or "error"
        stats = {"ok": False, "reason": reason, "message": str(err), "seconds": round(time.perf_counter() - started, 3),
                 "key": key}
        atomic_write_text(stats_path, json.dumps(stats, indent=2) + "\n")
        return _row(item, stats, key, cached=False)
    paths = write_garment(result, item.out_dir, body=False, stats={"key": key})  # stats.json last, with its key
    return _row(item, json.loads(paths["stats"].read_text()), key, cached=False)


_GATES = ("seam_gap_mm", "junction_gap_mm", "inside_share", "self_collisions", "max_stretch", "p99_stretch",
          "junction_stretch", "hang_p10", "top_above_cm", "knot_triangles", "particles", "attempts",
          "simulated_seconds", "device")


def _row(item: DrapeItem, stats: dict, key: str, *, cached: bool) -> dict:
    row = {"garment_id": item.garment_id, "category": item.category, "ok": bool(stats.get("ok")),
           "reason": stats.get("reason"), "message": stats.get("message", ""), "seconds": stats.get("seconds"),
           "cached": cached, "key": key, "out_dir": item.out_dir}
    row.update({k: stats.get(k) for k in _GATES})
    return row


def write_manifest(out: str | os.PathLike, rows: list[dict], *, config: DrapeConfig | None = None) -> dict:
    """OUT/drape_manifest.parquet (one row per garment) and OUT/drape_summary.json (rates, reasons)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    table = pa.Table.from_pylist(rows) if rows else pa.table({"garment_id": pa.array([], pa.string())})
    atomic_write_with(out / "drape_manifest.parquet", lambda tmp: pq.write_table(table, tmp, compression="zstd"))
    reasons: dict[str, int] = {}
    per_category: dict[str, dict] = {}
    for r in rows:
        c = per_category.setdefault(r["category"] or "(none)", {"garments": 0, "ok": 0})
        c["garments"] += 1
        c["ok"] += int(r["ok"])
        if not r["ok"]:
            reasons[str(r["reason"])] = reasons.get(str(r["reason"]), 0) + 1
    done = [r["seconds"] for r in rows if not r["cached"] and r["seconds"] is not None]
    summary = {"garments": len(rows), "ok": sum(r["ok"] for r in rows),
               "success_rate": (sum(r["ok"] for r in rows) / len(rows)) if rows else None,
               "cached": sum(r["cached"] for r in rows), "failure_reasons": reasons, "per_category": per_category,
               "mean_seconds": (sum(done) / len(done)) if done else None,
               "config": config.hashable() if config else None}
    atomic_write_text(out / "drape_summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def drape_batch(source: str, out: str | os.PathLike, config: DrapeConfig | None = None, *, body: str | None = None,
                device: str | None = None, per_category: int = 2, seed: int = 0, limit: int | None = None,
                force: bool = False, progress=None) -> dict:
    """The whole drape of ``source`` in this process: plan, one garment after another, the manifest.

    A single spec file gives ``{"garments": 1, "ok": ..., "rows": [row]}`` and no manifest; a batch
    (a dataset, "library") writes OUT/drape_manifest.parquet and returns its summary with the rows."""
    config = config or DrapeConfig()
    items = plan_items(source, out, per_category=per_category, seed=seed, limit=limit)
    rows = []
    for item in items:
        rows.append(drape_item(item, config, body_path=body, device=device, force=force))
        if progress is not None:
            progress(1)
    if len(items) == 1 and source != "library":
        return {"garments": 1, "ok": int(rows[0]["ok"]), "success_rate": float(rows[0]["ok"]), "rows": rows}
    return {**write_manifest(out, rows, config=config), "rows": rows}
