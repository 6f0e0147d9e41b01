"""Tokenize a dataset version into shards: ``<out>/<version>/shard-*.parquet`` + stats, vocab, report.

Steps: load every spec, fit > K-edge panels (merge edges, else quarantine), fit the normalisation
statistics on the training split, quantise every garment, decode a sample of the validation split
back and measure the round trip (NeuralTailor's metrics, per category), embed every caption with the
text encoder (pooled vectors only), write zstd shards atomically, and a report with a
sequence-length histogram.

The version is a hash of (dataset version, tokenizer config, text encoder config, token format):
an unchanged re-run finds its shards and returns at once.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow.parquet as pq

from dresscode.config import TokenizerConfig, config_hash, config_to_dict
from dresscode.data.atomic import atomic_write_text, sweep_temp_files
from dresscode.data.ingest import resolve_dataset
from dresscode.errors import DressCodeError, PatternError
from dresscode.pattern.spec import load_pattern
from dresscode.tokens import format as F
from dresscode.tokens.codec import (TokenError, decode_tokens, encode_features, features_to_pattern,
                                    pattern_features)
from dresscode.tokens.shards import write_shards
from dresscode.tokens.simplify import fit_to_k
from dresscode.tokens.stats import NormStats, fit_stats

Progress = Callable[[str, int, int], None]  # (stage, done, total)


def dataset_captions(vdir: Path) -> dict[str, list[str]]:
    """garment_id -> captions from captions.parquet, or offline captions made now when it is missing."""
    path = vdir / "captions.parquet"
    if path.exists():
        df = pq.read_table(path, columns=["garment_id", "caption"]).to_pandas()
        return {gid: g["caption"].tolist() for gid, g in df.groupby("garment_id")}
    from dresscode.data.captioning.offline import OfflineCaptioner
    from dresscode.data.captions import garment_requests

    results = OfflineCaptioner().caption_batch(garment_requests(vdir))
    return {r.garment_id: list(r.captions) for r in results}


def tokens_version(vdir: Path, config: TokenizerConfig, encoder_config: dict) -> str:
    dataset = json.loads((vdir / "dataset.json").read_text())
    captions = vdir / "captions.parquet"
    cap_stamp = captions.stat().st_size if captions.exists() else "offline"
    return "t-" + config_hash(config, extra={"dataset": dataset["version"], "captions": cap_stamp, "shards": 2,
                                             "encoder": encoder_config, "format": F.TOKEN_FORMAT_VERSION})


def _features(vdir: Path, manifest, config: TokenizerConfig, progress):
    out, quarantine, merged = {}, [], 0
    for k, row in enumerate(manifest.itertuples(index=False)):
        try:
            pattern = load_pattern(vdir / "specs" / f"{row.garment_id}.json")
            pattern, merges = fit_to_k(pattern, tolerance_cm=config.k_fit_tolerance_cm)
            merged += merges > 0
            out[row.garment_id] = pattern_features(pattern)
        except (TokenError, PatternError) as err:
            quarantine.append({"garment_id": row.garment_id, "reason": str(err)})
        if progress and k % 256 == 0:
            progress("quantise", k, len(manifest))
    return out, quarantine, merged


def _roundtrip(manifest, features: dict, tokens: dict, stats: NormStats, sample: int) -> dict:
    from dresscode.evaluate.pattern_metrics import compare_patterns, summarize

    val = manifest[manifest["split"] == "val"]
    val = val[val["garment_id"].isin(tokens)]
    rng = np.random.default_rng(0)
    pick = val.iloc[rng.permutation(len(val))[:sample]] if len(val) > sample else val
    per_cat: dict[str, list] = {}
    for row in pick.itertuples(index=False):
        reference = features_to_pattern(features[row.garment_id], name=row.garment_id)
        decoded = decode_tokens(tokens[row.garment_id], stats, name=row.garment_id)
        per_cat.setdefault(row.category or "", []).append(
            compare_patterns(reference, decoded, order=list(reference.panels)))
    report = {cat: summarize(c) for cat, c in sorted(per_cat.items())}
    report["all"] = summarize([c for cs in per_cat.values() for c in cs])
    return report


EMBED_CHUNK = 8192  # captions per resumable embedding part


def _embed_resumable(encoder, texts: list[str], folder: Path, batch_size: int, progress) -> np.ndarray:
    """Pooled embeddings (N, d) float32, in parts of EMBED_CHUNK captions saved atomically as they finish,
    so that a killed run resumes the slowest step (text encoding) instead of starting it again. A part
    is reused only when it holds the embeddings of exactly the same captions (content hash)."""
    import hashlib

    from dresscode.data.atomic import atomic_write_with

    folder.mkdir(parents=True, exist_ok=True)
    parts = []
    for k, lo in enumerate(range(0, len(texts), EMBED_CHUNK)):
        chunk = texts[lo:lo + EMBED_CHUNK]
        key = hashlib.sha256("\0".join(chunk).encode()).hexdigest()[:16]
        path = folder / f"part-{k:05d}-{key}.npy"
        if path.exists():
            parts.append(np.load(path))
        else:
            emb = encoder.encode_pooled(chunk, batch_size=batch_size).cpu().numpy().astype(np.float32)
            atomic_write_with(path, lambda tmp, emb=emb: np.save(open(tmp, "wb"), emb))
            parts.append(emb)
        if progress:
            progress("embed", lo + len(chunk), len(texts))
    return np.concatenate(parts) if parts else np.zeros((0, encoder.pooled_dim), np.float32)


def _histogram(lengths: list[int], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dresscode.data.atomic import atomic_write_with

    fig, ax = plt.subplots(figsize=(7, 3.2), dpi=110)
    panels = (np.asarray(lengths) - 2) // F.PANEL_TOKENS
    ax.hist(panels, bins=np.arange(panels.min(), panels.max() + 2) - 0.5, color="#4c72b0", rwidth=0.85)
    ax.set_xlabel(f"panels per garment (sequence length = {F.PANEL_TOKENS} x panels + 2)")
    ax.set_ylabel("garments")
    ax.set_title(f"{len(lengths)} sequences, {min(lengths)}-{max(lengths)} tokens, mean {np.mean(lengths):.0f}")
    fig.tight_layout()
    atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png"))
    plt.close(fig)


def tokenize_dataset(dataset: str | os.PathLike, out: str | os.PathLike, config: TokenizerConfig = TokenizerConfig(),
                     *, encoder=None, progress: Progress | None = None) -> dict:
    """Tokenize a dataset version (see module doc); returns the report written as dataset.json."""
    from dresscode.text import make_text_encoder

    started = time.time()
    vdir = resolve_dataset(dataset)
    encoder = encoder or make_text_encoder(config.text_encoder)
    version = tokens_version(vdir, config, encoder.config())
    tdir = Path(out) / version
    if (tdir / "dataset.json").exists():
        return {**json.loads((tdir / "dataset.json").read_text()), "cached": True}
    tdir.mkdir(parents=True, exist_ok=True)
    sweep_temp_files(tdir)
    manifest = pq.read_table(vdir / "manifest.parquet").to_pandas().sort_values("garment_id").reset_index(drop=True)
    # loose specs have no category: null in the manifest, NaN in pandas, and null again in the shards
    manifest["category"] = manifest["category"].astype(object).where(manifest["category"].notna(), None)
    features, quarantine, merged = _features(vdir, manifest, config, progress)
    train_ids = [g for g in manifest.loc[manifest["split"] == "train", "garment_id"] if g in features]
    if not train_ids:
        raise DressCodeError(f"{vdir}: no tokenizable training garments")
    stats = fit_stats(features[g] for g in train_ids)
    tokens = {g: encode_features(f, stats) for g, f in features.items()}
    roundtrip = _roundtrip(manifest, features, tokens, stats, config.roundtrip_sample)

    captions = dataset_captions(vdir)
    kept = manifest[manifest["garment_id"].isin(tokens)]
    texts = [c for g in kept["garment_id"] for c in captions.get(g, [])]
    if progress:
        progress("embed", 0, len(texts))
    t_embed = time.time()
    pooled = _embed_resumable(encoder, texts, tdir / "embed_parts", config.text_batch_size, progress)
    embed_seconds = time.time() - t_embed

    def rows():
        k = 0
        for row in kept.itertuples(index=False):
            caps = captions.get(row.garment_id, [])
            mean = pooled[k:k + len(caps)].mean(axis=0) if caps else np.zeros(dim, np.float32)
            mean = mean / max(float(np.linalg.norm(mean)), 1e-12)
            yield {"garment_id": row.garment_id, "split": row.split, "category": row.category,
                   "tokens": tokens[row.garment_id], "captions": caps, "embedding": mean.astype(np.float16)}
            k += len(caps)

    dim = pooled.shape[1] if len(pooled) else encoder.pooled_dim
    shards = write_shards(rows(), tdir, shard_rows=config.shard_rows, dim=dim)
    stats.save(tdir / "stats.json")
    atomic_write_text(tdir / "vocab.json", json.dumps(F.vocab(), indent=1))
    lengths = [len(t) for t in tokens.values()]
    _histogram(lengths, tdir / "lengths.png")
    report = {
        "version": version, "format": F.TOKEN_FORMAT_VERSION, "dataset": str(vdir),
        "config": config_to_dict(config), "text_encoder": encoder.config(),
        "counts": {"garments": len(kept), "train": int((kept["split"] == "train").sum()),
                   "val": int((kept["split"] == "val").sum()), "captions": len(texts),
                   "quarantined": len(quarantine), "simplified": merged},
        "quarantine": quarantine[:200],
        "shards": [{"path": p.name, "bytes": p.stat().st_size} for p in shards],
        "bytes": int(sum(p.stat().st_size for p in shards)),
        "lengths": {"min": min(lengths), "max": max(lengths), "mean": float(np.mean(lengths))},
        "roundtrip": roundtrip, "seconds": round(time.time() - started, 2), "embed_seconds": round(embed_seconds, 2),
        "histogram": str(tdir / "lengths.png"),
    }
    atomic_write_text(tdir / "dataset.json", json.dumps(report, indent=1, default=str))
    atomic_write_text(Path(out) / "LATEST", version + "\n")
    return {**report, "cached": False}
