"""One chunk: sample its batches, write each pattern's files, then record the chunk's manifest rows.

    OUT/patterns/<garment_id>/pattern.json, pattern.svg    every decoded sample (valid or not)
    OUT/chunks/chunk-NNNNN.parquet                          the chunk's rows; its key in the schema metadata

The record is written last, atomically: a chunk whose record carries its key is finished and skipped;
a chunk killed half-way runs again from its start and rewrites the same files with the same content.
A sample with no valid pattern after ``max_attempts`` draws is a row (valid false, its problem), never
an exception; errors of the sampler itself (out of memory, a bug) propagate to the caller.
"""

from __future__ import annotations

import os
import time
import typing
from enum import Enum
from functools import lru_cache
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from dresscode.data.atomic import atomic_write_with
from dresscode.errors import DressCodeError
from dresscode.garments.attributes import GarmentAttributes
from dresscode.generate.config import GenerateConfig
from dresscode.generate.plan import Chunk, Item, batches, sample_seed

SKIPPED_ATTRIBUTES = ("category", "panel_roles", "floor_frame")  # category has its own column; the rest is inspection


def _arrow_type(hint) -> pa.DataType:
    base = next(a for a in (typing.get_args(hint) or (hint,)) if a is not type(None))
    if isinstance(base, type) and issubclass(base, Enum):
        return pa.string()
    return {bool: pa.bool_(), float: pa.float64()}[base]


ATTRIBUTES = tuple((name, _arrow_type(hint)) for name, hint in typing.get_type_hints(GarmentAttributes).items()
                   if name not in SKIPPED_ATTRIBUTES)

MANIFEST = pa.schema([
    pa.field("garment_id", pa.string(), nullable=False),   # p<prompt index>-s<sample index>
    pa.field("prompt_index", pa.int32(), nullable=False),  # line order of the prompts file (0-based)
    pa.field("prompt", pa.string(), nullable=False),
    pa.field("sample_index", pa.int32(), nullable=False),
    pa.field("seed", pa.int64(), nullable=False),          # generator seed of the batch it was drawn in
    pa.field("valid", pa.bool_(), nullable=False),         # decoded and passed validation
    pa.field("attempts", pa.int16(), nullable=False),      # draws made (max_attempts when invalid)
    pa.field("problem", pa.string()),                      # the first problem of the last draw; null when valid
    pa.field("problem_kind", pa.string()),                 # PatternError kind, "decode" or "extent"; null when valid
    pa.field("panel_count", pa.int16(), nullable=False),   # 0 when nothing decoded
    pa.field("edge_count", pa.int16(), nullable=False),
    pa.field("stitch_count", pa.int16(), nullable=False),
    pa.field("category", pa.string()),                     # read_attributes of valid patterns, else null
] + [pa.field(f"attr_{name}", kind) for name, kind in ATTRIBUTES] + [
    pa.field("attributes_error", pa.string()),             # why the attributes could not be read
    pa.field("seconds", pa.float64(), nullable=False),     # its share of the batch's time + its own writing
    pa.field("device", pa.string(), nullable=False),
    pa.field("chunk", pa.int32(), nullable=False),
])


def record_path(out: str | os.PathLike, index: int) -> Path:
    return Path(out) / "chunks" / f"chunk-{index:05d}.parquet"


def is_finished(out: str | os.PathLike, chunk: Chunk) -> bool:
    path = record_path(out, chunk.index)
    if not path.is_file():
        return False
    return (pq.read_schema(path).metadata or {}).get(b"chunk_key", b"").decode() == chunk.key


@lru_cache(maxsize=4)
def load_sampler(model: str, device: str):
    """The model folder on ``device``, loaded once per process and device."""
    from dresscode.sewinggpt.sample import PatternSampler

    return PatternSampler.from_dir(model, device=device)


def run_chunk(chunk: Chunk, out: str | os.PathLike, config: GenerateConfig, sampler, device: str) -> dict:
    """Generate ``chunk`` into ``out`` (or find it finished); returns what happened to it."""
    from dresscode.assistant.split import split_prompt

    record = record_path(out, chunk.index)
    if is_finished(out, chunk):
        return {"index": chunk.index, "record": str(record), "count": len(chunk.items), "reused": True, "seconds": 0.0}
    started = time.perf_counter()
    sample_config = config.sample_config()
    rows = []
    for batch in batches(chunk.items, config.batch_size):
        seed = sample_seed(config.seed, batch[0].prompt_index, batch[0].sample_index)
        t0 = time.perf_counter()
        # SewingGPT reads the shape words only: a prompts file serves the garment chain too ("... in red denim")
        shapes = [split_prompt(item.prompt).shape for item in batch]
        generation = sampler.generate(shapes, seed=seed, config=sample_config)
        share = (time.perf_counter() - t0) / len(batch)
        for item, generated in zip(batch, generation.items):
            t1 = time.perf_counter()
            row = {"garment_id": item.garment_id, "prompt_index": item.prompt_index, "prompt": item.prompt,
                   "sample_index": item.sample_index, "seed": seed, "valid": generated.valid,
                   "attempts": generated.attempts, "device": device, "chunk": chunk.index,
                   **write_sample(Path(out), item, generated)}
            rows.append({**row, "seconds": round(share + time.perf_counter() - t1, 6)})
    table = pa.Table.from_pylist(rows, schema=MANIFEST).replace_schema_metadata({"chunk_key": chunk.key})
    atomic_write_with(record, lambda tmp: pq.write_table(table, tmp, compression="zstd"))
    return {"index": chunk.index, "record": str(record), "count": len(rows), "reused": False,
            "seconds": round(time.perf_counter() - started, 3)}


def write_sample(out: Path, item: Item, generated) -> dict:
    """Write a decoded sample's pattern.json + pattern.svg; its manifest facts (files, problem, attributes)."""
    from dresscode.pattern.draw import save_svg
    from dresscode.pattern.spec import save_pattern
    from dresscode.pattern.validate import find_problems

    facts = {"problem": None, "problem_kind": None, "panel_count": 0, "edge_count": 0, "stitch_count": 0,
             "category": None, "attributes_error": None}
    if not generated.valid:
        facts["problem"] = generated.problems[0] if generated.problems else "invalid"
    if generated.pattern is None:
        return {**facts, "problem_kind": "decode"}
    pattern = generated.pattern.with_(name=item.garment_id)
    folder = out / "patterns" / item.garment_id
    save_pattern(pattern, folder / "pattern.json")
    save_svg(pattern, folder / "pattern.svg")
    facts.update(panel_count=pattern.panel_count, edge_count=pattern.edge_count(), stitch_count=len(pattern.stitches))
    if not generated.valid:
        first = find_problems(pattern, first_only=True)
        # "extent": validation passes it, but a panel is far larger than any the model was trained on
        kind = first[0].kind if first else "extent" if facts["problem"].startswith("extent:") else "invalid"
        return {**facts, "problem_kind": kind}
    return {**facts, **attributes(pattern)}


def attributes(pattern) -> dict:
    """category + attr_* of a valid pattern (geometry-read); a reader failure is noted, not raised."""
    from dresscode.garments.attributes import read_attributes

    try:
        values = read_attributes(pattern).as_dict()
    except (DressCodeError, ArithmeticError, ValueError, IndexError, KeyError) as err:  # odd generated geometry
        return {"attributes_error": f"{type(err).__name__}: {err}"}
    return {"category": values["category"], **{f"attr_{name}": values[name] for name, _ in ATTRIBUTES}}
