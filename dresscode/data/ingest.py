"""Dataset ingestion: plan -> chunks (sample or load, validate, write) -> assemble.

Output (docs/DESIGN.md section 2): ``<out>/<version>/`` with ``manifest.parquet``, ``specs/<id>.json``,
``quarantine.parquet``, ``dataset.json`` and ``contact_sheet.png``; ``<out>/LATEST`` names the
newest version. The version is a hash of the config, the sources, every item (with the sha256 of
each spec and template file's bytes) and the code version, so an unchanged re-run finds its dataset
and returns at once, and an edited file makes a new version.

One bad input costs that input: whatever reading, parsing, validating or describing one garment
raises is a quarantine row (kind and a one-line reason naming the file), except a transient I/O
error, which fails the chunk so that it is tried again (a row would be cached as if the file were
bad). Errors writing the dataset (read-only folder, full disk) stop the run, naming the path. A
contact sheet that cannot be drawn is recorded in ``dataset.json``; the dataset still completes.

Resuming: every chunk of ``config.chunk_size`` garments ends with an atomic part file
``parts/part-<k>.parquet`` keyed by the chunk's content; a killed run redoes only chunks without a
matching part. Spec files are written atomically (rename) before their part.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

import dresscode
from dresscode.config import IngestConfig, config_hash, config_to_dict
from dresscode.data import tables
from dresscode.data.atomic import atomic_write_text, atomic_write_with, sweep_temp_files
from dresscode.data.sources import IngestItem, ItemKind, Layout, check_unique_ids, plan_source, read_regular
from dresscode.errors import PatternError, is_transient
from dresscode.pattern.core import Pattern
from dresscode.pattern.spec import dumps_pattern, load_pattern, pattern_from_spec, unique_keys
from dresscode.pattern.validate import find_problems

Progress = Callable[[int], None]  # called with the number of garments just finished


# --- templates, cached per process ---------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _library_templates(body) -> dict:
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    return {name: Template.from_spec(spec, name=name, source=f"library:{name}")
            for name, spec in templates_for(body).items()}


def library_categories(body=None) -> dict[str, str]:
    """Library template name -> category, for planning."""
    from dresscode.config import BodyMeasurements
    from dresscode.garments.library import templates_for

    return {name: str(spec["properties"]["category"]) for name, spec in templates_for(body or BodyMeasurements()).items()}


@functools.lru_cache(maxsize=256)
def _file_template(path: str, sha256: str):
    """A 2021 template file, cached by path and content (an edited file is read again)."""
    from dresscode.garments.template import Template

    return Template.from_spec(read_spec(path, sha256), name=Path(path).stem, source=path)


# --- reading one file ----------------------------------------------------------------------------

_INT64 = (-2 ** 63, 2 ** 64)  # what a spec can hold: orjson writes no integer outside it


def _parse_int(text: str) -> int:
    if len(text) > 21 or not _INT64[0] <= (value := int(text)) < _INT64[1]:
        raise OverflowError(f"integer of {len(text.lstrip('-'))} digits is out of the 64-bit range")
    return value


def read_spec(path: str, sha256: str = ""):
    """The parsed JSON of a spec or template file whose bytes have ``sha256`` (when given).

    Raises :class:`PatternError` (unreadable, not a regular file, too large, changed since planned,
    invalid JSON, a key twice in one object), ``UnicodeDecodeError``, ``RecursionError`` (nested too
    deeply) or ``OverflowError`` (an integer beyond 64 bits): :func:`quarantine_reason` names each with
    the file."""
    data = read_regular(path)
    if sha256 and hashlib.sha256(data).hexdigest() != sha256:
        raise PatternError("changed since the dataset was planned (re-run to ingest it)", kind="changed",
                           source=path)
    text = data.decode("utf-8")
    try:
        return json.loads(text, parse_int=_parse_int, object_pairs_hook=unique_keys(path))
    except json.JSONDecodeError as exc:
        raise PatternError(f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}",
                           kind="invalid_json", source=path) from None


def quarantine_reason(item: IngestItem, err: Exception) -> tuple[str, str]:
    """(kind, one-line reason naming the file) for whatever producing ``item`` raised."""
    where = item.path or item.garment_id
    if isinstance(err, PatternError):
        kind, reason = err.kind, str(err)
    elif isinstance(err, RecursionError):
        kind, reason = "too_deep", f"{where}: nested too deeply to read"
    elif isinstance(err, UnicodeDecodeError):
        kind, reason = "not_utf8", f"{where}: not UTF-8 text (byte 0x{err.object[err.start]:02x} at offset {err.start})"
    elif isinstance(err, OverflowError):  # math's carry (errno, message) as their arguments
        detail = err.args[-1] if len(err.args) == 2 and isinstance(err.args[0], int) else err
        kind, reason = "overflow", f"{where}: number out of range ({detail})"
    elif isinstance(err, OSError):
        kind, reason = "unreadable", f"{where}: cannot read: {err.strerror or err}"
    else:
        kind, reason = "error", f"{where}: {type(err).__name__}: {err}"
    return kind, _one_line(reason)


def _one_line(text: str) -> str:
    """Printable on one line and storable as UTF-8 (file names may hold undecodable bytes, newlines)."""
    return "".join(c if c.isprintable() else " " for c in text.encode("utf-8", "backslashreplace").decode("utf-8"))


# --- one garment ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Garment:
    pattern: Pattern
    parameters: dict
    tries: int


def produce(item: IngestItem, config: IngestConfig) -> Garment:
    """Sample or load one garment and validate it; raises (:class:`PatternError` and others) to quarantine it."""
    if item.problem_kind:
        raise PatternError(item.problem, kind=item.problem_kind)
    if item.kind is ItemKind.FILE:
        pattern = pattern_from_spec(read_spec(item.path, item.sha256), source=item.path, name=item.garment_id,
                                    curve_tolerance=config.curve_tolerance_cm)
        problems = find_problems(pattern, config.validation, first_only=True)
        if problems:
            raise problems[0]
        return Garment(pattern, {}, 1)
    template = (_library_templates(config.body)[item.template] if item.source == "library"
                else _file_template(item.path, item.sha256))
    rng = np.random.default_rng(item.seed)
    last: PatternError | None = None
    for attempt in range(1, config.max_tries + 1):
        sample = template.sample(rng)
        problems = find_problems(sample.pattern, config.validation, first_only=True)
        if not problems:
            return Garment(sample.pattern.with_(name=item.garment_id), dict(sample.parameters), attempt)
        last = problems[0]
    raise PatternError(f"no valid sample in {config.max_tries} tries; last: {last.detail}", kind=last.kind,
                       source=item.garment_id, panel=last.panel, edge=last.edge)


def _parameters_column(params: dict) -> list[tuple[str, list[float]]]:
    out = []
    for k, v in sorted(params.items()):
        vals = list(v) if isinstance(v, (list, tuple, np.ndarray)) else [v]
        out.append((k, [float(x) for x in vals]))
    return out


def _attributes_json(pattern: Pattern, config: IngestConfig) -> str:
    from dresscode.garments.attributes import read_attributes

    attrs = read_attributes(pattern, body=config.body).as_dict()
    for key in ("panel_roles", "floor_frame"):  # inspection data, not garment attributes
        attrs.pop(key, None)
    return json.dumps(attrs, default=str)


def process_item(item: IngestItem, config: IngestConfig, specs_dir: Path) -> dict:
    """One part-file row: the garment written to ``specs_dir``, or its quarantine reason.

    Any failure of the item itself is its quarantine row; a transient I/O error and any error
    writing the spec propagate (the chunk is retried, or the run stops naming the path)."""
    row = {"garment_id": item.garment_id, "source": item.source, "template": item.template,
           "category": item.category, "parameters": [], "spec_sha256": "", "panel_count": 0, "edge_count": 0,
           "max_panel_edges": 0, "stitch_count": 0, "tries": 0, "attributes_json": None,
           "quarantine_kind": None, "quarantine_reason": None}
    try:
        garment = produce(item, config)
        text = dumps_pattern(garment.pattern)
        attributes = _attributes_json(garment.pattern, config)
    except Exception as err:  # noqa: BLE001 - one bad input costs that input, never the batch
        if is_transient(err):
            raise
        kind, reason = quarantine_reason(item, err)
        row.update(quarantine_kind=kind, quarantine_reason=reason)
        return row
    atomic_write_text(specs_dir / f"{item.garment_id}.json", text, durable=False)
    p = garment.pattern
    row.update(parameters=_parameters_column(garment.parameters),
               spec_sha256=hashlib.sha256(text.encode()).hexdigest(), panel_count=p.panel_count,
               edge_count=p.edge_count(), max_panel_edges=max(x.edge_count for x in p.panels.values()),
               stitch_count=len(p.stitches), tries=garment.tries, attributes_json=attributes)
    return row


# --- chunks --------------------------------------------------------------------------------------

def items_digest(items: Sequence[IngestItem]) -> str:
    """sha256 of everything that makes the items' rows: ids, paths, seeds, file contents, known problems."""
    payload = json.dumps([[i.garment_id, i.source, i.kind.value, i.template, i.category, i.path, i.index, i.seed,
                           i.sha256, i.problem_kind, i.problem] for i in items])
    return hashlib.sha256(payload.encode()).hexdigest()


def chunk_key(items: Sequence[IngestItem], config: IngestConfig) -> str:
    """Content key of a chunk: its items (with their files' sha256), the config and the code version."""
    return config_hash(config, extra={"items": items_digest(items), "code": dresscode.__version__})


def run_chunk(items: Sequence[IngestItem], config: IngestConfig, version_dir: str | os.PathLike,
              index: int) -> dict:
    """Produce one chunk and write its part file; a finished matching part is reused (resume)."""
    version_dir = Path(version_dir)
    part = version_dir / "parts" / f"part-{index:05d}.parquet"
    key = chunk_key(items, config)
    if part.exists():
        meta = pq.read_schema(part).metadata or {}
        if meta.get(b"chunk_key", b"").decode() == key:
            return {"index": index, "part": str(part), "count": len(items), "reused": True}
    specs_dir = version_dir / "specs"
    specs_dir.mkdir(parents=True, exist_ok=True)
    rows = [process_item(item, config, specs_dir) for item in items]
    table = pa.Table.from_pylist(rows, schema=tables.PART).replace_schema_metadata({"chunk_key": key})
    atomic_write_with(part, lambda tmp: pq.write_table(table, tmp, compression="zstd"))
    return {"index": index, "part": str(part), "count": len(items), "reused": False}


def _run_chunk_star(args):
    return run_chunk(*args)


def chunked(items: Sequence[IngestItem], size: int) -> list[list[IngestItem]]:
    return [list(items[i:i + size]) for i in range(0, len(items), size)]


# --- plan / assemble -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Plan:
    version: str
    version_dir: str
    items: tuple[IngestItem, ...]
    layouts: dict  # source -> layout value


def plan_dataset(sources: Sequence[str], out: str | os.PathLike, config: IngestConfig) -> Plan:
    """Detect layouts, list every item, and fix the dataset version."""
    items: list[IngestItem] = []
    layouts = {}
    lib = library_categories(config.body) if "library" in sources else None
    for source in sources:
        layout, found = plan_source(source, per_category=config.per_category, per_template=config.per_template,
                                    seed=config.seed, library_templates=lib)
        layouts[source] = layout.value
        items.extend(found)
    check_unique_ids(items)
    version = "v-" + config_hash(config, extra={"sources": list(sources), "code": dresscode.__version__,
                                                "items": items_digest(items)})
    return Plan(version, str(Path(out) / version), tuple(items), layouts)


def is_complete(version_dir: str | os.PathLike) -> bool:
    return (Path(version_dir) / "dataset.json").exists() and (Path(version_dir) / "manifest.parquet").exists()


def assign_splits(garment_ids: Sequence[str], categories: Sequence[str | None], val_fraction: float) -> list[str]:
    """Per-category split by id hash: in each category the lowest-hash ``val_fraction`` is 'val'."""
    order: dict[str, list[tuple[str, int]]] = {}
    for i, (gid, cat) in enumerate(zip(garment_ids, categories)):
        order.setdefault(cat or "", []).append((hashlib.sha256(gid.encode()).hexdigest(), i))
    split = ["train"] * len(garment_ids)
    for members in order.values():
        members.sort()
        n_val = int(round(val_fraction * len(members)))
        for _, i in members[:n_val]:
            split[i] = "val"
    return split


def assemble(plan: Plan, config: IngestConfig, parts: Iterable[str], *, started: float | None = None) -> dict:
    """Merge part files into manifest / quarantine (dedupe by spec hash, splits), write dataset.json."""
    vdir = Path(plan.version_dir)
    table = pa.concat_tables([pq.read_table(p) for p in sorted(parts)]).to_pandas()
    bad = table[table["quarantine_kind"].notna()]
    good = table[table["quarantine_kind"].isna()].sort_values("garment_id", kind="stable")
    dup_mask = good.duplicated("spec_sha256", keep="first")
    dups = good[dup_mask]
    first_of = good[~dup_mask].set_index("spec_sha256")["garment_id"]
    good = good[~dup_mask].reset_index(drop=True)
    for gid in dups["garment_id"]:
        (vdir / "specs" / f"{gid}.json").unlink(missing_ok=True)

    attrs = [json.loads(a) for a in good["attributes_json"]]
    attr_names = sorted({k for a in attrs for k in a})
    manifest = {f.name: _column(good, f.name) for f in tables.MANIFEST_BASE if f.name != "split"}
    manifest["split"] = assign_splits(manifest["garment_id"], manifest["category"], config.val_fraction)
    for name in attr_names:
        manifest[f"attr_{name}"] = [a.get(name) for a in attrs]
    schema = tables.MANIFEST_BASE
    for name in attr_names:
        schema = schema.append(pa.field(f"attr_{name}", pa.array([a.get(name) for a in attrs]).type))
    mtable = pa.Table.from_pydict(manifest, schema=schema)
    atomic_write_with(vdir / "manifest.parquet", lambda tmp: pq.write_table(mtable, tmp, compression="zstd"))

    q_rows = [{"input": r.garment_id, "source": r.source, "kind": r.quarantine_kind, "reason": r.quarantine_reason}
              for r in bad.itertuples()]
    q_rows += [{"input": r.garment_id, "source": r.source, "kind": "duplicate",
                "reason": f"{r.garment_id}: same spec as {first_of[r.spec_sha256]}"} for r in dups.itertuples()]
    qtable = pa.Table.from_pylist(q_rows, schema=tables.QUARANTINE)
    atomic_write_with(vdir / "quarantine.parquet", lambda tmp: pq.write_table(qtable, tmp, compression="zstd"))

    summary = {
        "name": Path(plan.version_dir).parent.name, "version": plan.version, "created_by": "dresscode ingest",
        "code_version": dresscode.__version__, "config": config_to_dict(config), "sources": plan.layouts,
        "counts": {"planned": len(plan.items), "garments": len(good), "quarantined": len(bad),
                   "duplicates": int(len(dups)),
                   "per_category": {str(k): int(v) for k, v in good["category"].fillna("").value_counts().sort_index().items()},
                   "splits": {s: manifest["split"].count(s) for s in ("train", "val")},
                   "quarantine_reasons": {str(k): int(v) for k, v in bad["quarantine_kind"].value_counts().items()}},
        "seconds": None if started is None else round(time.time() - started, 3),
    }
    try:
        summary.update(contact_sheet=_contact_sheet(vdir, good, config), contact_sheet_error=None)
    except Exception as err:  # noqa: BLE001 - a preview: its failure is recorded, never fails the dataset
        summary.update(contact_sheet=None, contact_sheet_error=_one_line(f"{type(err).__name__}: {err}"))
    atomic_write_text(vdir / "dataset.json", json.dumps(summary, indent=1))
    atomic_write_text(Path(plan.version_dir).parent / "LATEST", plan.version + "\n")
    return summary


def _column(frame, name: str) -> list:
    """A pandas column as a list with missing values as None (pandas turns None into NaN)."""
    return [None if (isinstance(v, float) and v != v) else v for v in frame[name].tolist()]


def _contact_sheet(vdir: Path, good, config: IngestConfig) -> str | None:
    """A PNG grid of garments spread over the categories; returns its path."""
    from dresscode.pattern.draw import contact_sheet

    if good.empty:
        return None
    picks, by_cat = [], {c: g["garment_id"].tolist() for c, g in good.groupby(good["category"].fillna(""))}
    while len(picks) < min(config.contact_sheet_count, len(good)):
        for cat in sorted(by_cat):
            if by_cat[cat] and len(picks) < config.contact_sheet_count:
                picks.append((cat, by_cat[cat].pop(0)))
        if not any(by_cat.values()):
            break
    patterns = [load_pattern(vdir / "specs" / f"{gid}.json") for _, gid in picks]
    path = vdir / "contact_sheet.png"
    contact_sheet(patterns, path, titles=[f"{gid}" + (f" ({cat})" if cat else "") for cat, gid in picks])
    return str(path)


def resolve_dataset(path: str | os.PathLike) -> Path:
    """A dataset root (with LATEST) or a version folder -> the version folder."""
    path = Path(path)
    if (path / "dataset.json").exists():
        return path
    latest = path / "LATEST"
    if latest.exists():
        return path / latest.read_text().strip()
    raise FileNotFoundError(f"{path}: not a dataset (no dataset.json or LATEST)")


# --- the whole job without an orchestrator -------------------------------------------------------

def build_dataset(sources: Sequence[str], out: str | os.PathLike, config: IngestConfig | None = None, *,
                  progress: Progress | None = None) -> dict:
    """Plan, run every chunk (``config.workers`` processes), assemble. Cached and resumable."""
    config = config or IngestConfig()
    started = time.time()
    plan = plan_dataset(sources, out, config)
    if is_complete(plan.version_dir):
        summary = json.loads((Path(plan.version_dir) / "dataset.json").read_text())
        summary["cached"] = True
        return summary
    Path(plan.version_dir).mkdir(parents=True, exist_ok=True)
    sweep_temp_files(plan.version_dir)
    chunks = chunked(plan.items, config.chunk_size)
    jobs = [(c, config, plan.version_dir, i) for i, c in enumerate(chunks)]
    results = []
    if config.workers > 1 and len(chunks) > 1:
        with ProcessPoolExecutor(config.workers) as pool:
            for res in pool.map(_run_chunk_star, jobs):
                results.append(res)
                if progress:
                    progress(res["count"])
    else:
        for job in jobs:
            res = run_chunk(*job)
            results.append(res)
            if progress:
                progress(res["count"])
    summary = assemble(plan, config, [r["part"] for r in results], started=started)
    summary["cached"] = False
    summary["reused_chunks"] = sum(r["reused"] for r in results)
    return summary


__all__ = ["Layout", "Plan", "assemble", "build_dataset", "chunk_key", "chunked", "items_digest", "plan_dataset",
           "process_item", "produce", "quarantine_reason", "read_spec", "resolve_dataset", "run_chunk"]
