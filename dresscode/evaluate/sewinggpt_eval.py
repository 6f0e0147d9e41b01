"""SewingGPT on held-out prompts: validity, category and attribute accuracy, Panel L2, diversity.

The prompts (``heldout_prompts.json`` beside this file) were written for evaluation, half in the
paper's caption style and half in a user's own words, and labelled by hand with the category and
the attributes each asks for. Each prompt is sampled ``samples`` times (seeds differ); then

- **validity**: share of samples whose *first* draw decodes to a pattern that passes validation
  (the regeneration the sampler does afterwards is counted separately);
- **category / attribute accuracy**: the geometry attribute reader
  (:func:`dresscode.garments.attributes.read_attributes`) judges each valid sample against the
  prompt's labels (per attribute: only the samples whose prompt states it);
- **Panel L2 (cm)**: against the nearest validation garment "of the same caption": among the
  validation split of the token shards, decoded like the samples, those the reader gives every
  label of the prompt; nearest = smallest mean Panel L2 over panels paired in token order, among
  references with the sample's panel and edge counts (the share that had one is reported);
- **diversity**: mean pairwise Panel L2 (cm) between the valid samples of one prompt with the same
  panel and edge counts, and the mean number of distinct panel counts per prompt.

    python -m dresscode.evaluate.sewinggpt_eval models/sewinggpt-small --tokens out/train/tokens --out out/eval
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import numpy as np

from dresscode.sewinggpt.verify import ROUNDS_HELP

PROMPTS_FILE = Path(__file__).with_name("heldout_prompts.json")
ATTRIBUTES = ("sleeve_length", "garment_length", "fit", "neckline_depth", "flare")


def load_prompts(path: str | Path = PROMPTS_FILE) -> list[dict]:
    return json.loads(Path(path).read_text())["prompts"]


def _value(attrs, name: str):
    v = getattr(attrs, name)
    return getattr(v, "value", v)


def matches(attrs, expect: dict) -> dict[str, bool]:
    """Per expected attribute: does the reader's value equal the label?"""
    return {k: _value(attrs, k) == v for k, v in expect.items()}


def _signature(pattern) -> tuple:
    """Panel count and edge count of each panel, in token order (panels pair by position)."""
    from dresscode.tokens.codec import panel_order

    return tuple(pattern.panels[n].edge_count for n in panel_order(pattern))


def pattern_l2(a, b) -> float:
    """Mean Panel L2 (cm) of two canonical patterns with the same signature, panels in token order."""
    from dresscode.evaluate.pattern_metrics import panel_l2
    from dresscode.tokens.codec import panel_order

    return float(np.mean([panel_l2(a.panels[na], b.panels[nb]) for na, nb in zip(panel_order(a), panel_order(b))]))


@dataclass
class Reference:
    garment_id: str
    pattern: object
    attributes: object
    signature: tuple


def load_references(tokens_dir, stats, *, split: str = "val") -> list[Reference]:
    """The validation garments of a tokens version, decoded with the model's statistics."""
    from dresscode.garments.attributes import read_attributes
    from dresscode.tokens.codec import decode_tokens
    from dresscode.tokens.shards import read_rows, shard_paths

    tokens_dir = Path(tokens_dir)
    if (tokens_dir / "LATEST").is_file():  # a tokens root: its newest version
        tokens_dir = tokens_dir / (tokens_dir / "LATEST").read_text().strip()
    refs = []
    for path in shard_paths(tokens_dir):
        for row in read_rows(path, columns=("garment_id", "split", "tokens")):
            if row["split"] != split:
                continue
            p = decode_tokens(row["tokens"], stats, name=row["garment_id"])
            refs.append(Reference(row["garment_id"], p, read_attributes(p), _signature(p)))
    return refs


def evaluate(sampler, prompts: list[dict], references: list[Reference], *, samples: int = 4, seed: int = 0,
             config=None, batch: int = 64, progress=None) -> tuple[dict, list[dict]]:
    """Sample every prompt ``samples`` times; returns (summary, one row per sample)."""
    from dresscode.garments.attributes import read_attributes
    from dresscode.sewinggpt.sample import SampleConfig

    config = config or SampleConfig()
    jobs = [(i, s) for i in range(len(prompts)) for s in range(samples)]
    rows, started, regenerated, failed = [], time.perf_counter(), 0, 0
    flagged = stitched = panel_redraws = 0  # stitch-flagged edges of the valid samples, and how many got a partner
    for lo in range(0, len(jobs), batch):
        chunk = jobs[lo:lo + batch]
        gen = sampler.generate([prompts[i]["prompt"] for i, _ in chunk], seed=seed + lo, config=config)
        regenerated, failed = regenerated + gen.regenerated, failed + gen.failed
        panel_redraws += gen.counters.get("panel_redraws", 0)
        for (i, s), item in zip(chunk, gen.items):
            row = {"prompt_index": i, "sample": s, "prompt": prompts[i]["prompt"], "style": prompts[i]["style"],
                   "first_try_valid": item.valid and item.attempts == 1, "valid": item.valid,
                   "attempts": item.attempts, "problem": item.problems[0] if item.problems else None,
                   "candidates": item.candidates, "pattern": item.pattern if item.valid else None}
            if item.valid:
                attrs = read_attributes(item.pattern)
                row["read"] = {k: _value(attrs, k) for k in ("category",) + ATTRIBUTES}
                row["correct"] = matches(attrs, prompts[i]["expect"])
                row["signature"] = _signature(item.pattern)
                flags = _flag_count(item.tokens)
                flagged, stitched = flagged + flags, stitched + 2 * len(item.pattern.stitches)
            rows.append(row)
        if progress:
            progress(min(lo + batch, len(jobs)), len(jobs))
    seconds = time.perf_counter() - started
    _nearest(rows, prompts, references)
    summary = summarize(rows, prompts)
    summary.update(samples_per_prompt=samples, seconds=seconds, regenerated=regenerated, failed_after_retries=failed,
                   references=len(references), sample_config=config.__dict__, panel_redraws=panel_redraws,
                   flagged_edges_stitched=stitched / flagged if flagged else None)
    return summary, rows


def _flag_count(tokens) -> int:
    """Stitch-flagged edges of a token sequence (flag tokens C + 1 in the real panels)."""
    import numpy as np

    from dresscode.tokens import format as F

    seq = np.asarray(tokens)
    n = (len(seq) - 2) // F.PANEL_TOKENS
    blocks = seq[1:1 + n * F.PANEL_TOKENS].reshape(n, F.PANEL_TOKENS)
    return int((blocks[:, F.U_OFF:] == F.C + 1).sum())


def _nearest(rows: list[dict], prompts: list[dict], references: list[Reference]) -> None:
    """Panel L2 of each valid sample to the nearest reference with every label of its prompt."""
    by_prompt: dict[int, list[Reference]] = {}
    for i, p in enumerate(prompts):
        by_prompt[i] = [r for r in references if all(matches(r.attributes, p["expect"]).values())]
    for row in rows:
        refs = by_prompt[row["prompt_index"]]
        row["references"] = len(refs)
        if row["pattern"] is None:
            continue
        same = [r for r in refs if r.signature == row["signature"]]
        if same:
            best = min(same, key=lambda r: pattern_l2(r.pattern, row["pattern"]))
            row["nearest_id"], row["nearest_l2_cm"] = best.garment_id, pattern_l2(best.pattern, row["pattern"])


def summarize(rows: list[dict], prompts: list[dict]) -> dict:
    valid = [r for r in rows if r["valid"]]
    per_attr: dict[str, list[bool]] = defaultdict(list)
    for r in valid:
        for k, ok in r["correct"].items():
            per_attr[k].append(ok)
    l2 = [r["nearest_l2_cm"] for r in valid if "nearest_l2_cm" in r]
    div, distinct = [], []
    for i in range(len(prompts)):
        mine = [r for r in valid if r["prompt_index"] == i]
        distinct.append(len({len(r["signature"]) for r in mine}) if mine else 0)
        pairs = [pattern_l2(a["pattern"], b["pattern"]) for a, b in combinations(mine, 2)
                 if a["signature"] == b["signature"]]
        if pairs:
            div.append(float(np.mean(pairs)))
    by_style = {}
    for style in sorted({p["style"] for p in prompts}):
        rs = [r for r in valid if r["style"] == style]
        by_style[style] = {"samples": sum(r["style"] == style for r in rows),
                           "first_try_valid": float(np.mean([r["first_try_valid"] for r in rows if r["style"] == style])),
                           "category_accuracy": float(np.mean([r["correct"]["category"] for r in rs])) if rs else None}
    attrs = {k: {"accuracy": float(np.mean(v)), "samples": len(v)} for k, v in sorted(per_attr.items())}
    non_cat = [ok for k, v in per_attr.items() if k != "category" for ok in v]
    return {"prompts": len(prompts), "samples": len(rows),
            "first_try_validity": float(np.mean([r["first_try_valid"] for r in rows])),
            "validity_after_retries": float(np.mean([r["valid"] for r in rows])),
            # verified sampling: patterns drawn per sample (k a round; more rounds only where the best disagrees)
            "candidates_per_sample": float(np.mean([r["candidates"] for r in rows])),
            "category_accuracy": attrs.get("category", {}).get("accuracy"),
            "attribute_accuracy_pooled": float(np.mean(non_cat)) if non_cat else None,
            "attribute_accuracy_min": min((v["accuracy"] for k, v in attrs.items() if k != "category"), default=None),
            "per_attribute": attrs,
            "panel_l2_nearest_cm": float(np.mean(l2)) if l2 else None,
            "panel_l2_nearest_median_cm": float(np.median(l2)) if l2 else None,
            "nearest_found_share": len(l2) / max(len(valid), 1),
            "diversity_panel_l2_cm": float(np.mean(div)) if div else None,
            "distinct_panel_counts_per_prompt": float(np.mean(distinct)),
            "by_style": by_style}


def write_report(out: Path, summary: dict, rows: list[dict], prompts: list[dict], *, sheet_prompts: int = 22) -> None:
    """samples.parquet (one row per sample), a contact sheet of the first sample per prompt, then summary.json.

    Every file is written atomically and summary.json last: a reader that finds it finds the others whole, and
    a run killed before it leaves no summary (the evaluation is deterministic: run it again)."""
    import pandas as pd

    from dresscode.data.atomic import atomic_write_text, atomic_write_with
    from dresscode.pattern.draw import contact_sheet

    out.mkdir(parents=True, exist_ok=True)
    table = [{k: (json.dumps(v) if isinstance(v, (dict, tuple)) else v) for k, v in r.items() if k != "pattern"}
             for r in rows]
    frame = pd.DataFrame(table)
    atomic_write_with(out / "samples.parquet", lambda tmp: frame.to_parquet(tmp, index=False))
    step = max(1, len(prompts) // sheet_prompts)
    picks = [r for r in rows if r["sample"] == 0 and r["pattern"] is not None and r["prompt_index"] % step == 0]
    if picks:
        patterns = [r["pattern"] for r in picks[:sheet_prompts]]
        titles = [r["prompt"] for r in picks[:sheet_prompts]]
        contact_sheet(patterns, out / "samples.png", columns=6, titles=titles)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1))


def main(argv: list[str] | None = None) -> int:
    import torch

    from dresscode.sewinggpt.sample import PatternSampler, SampleConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path)
    ap.add_argument("--tokens", required=True, type=Path, help="tokens dir whose validation split is the reference")
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--prompts", type=Path, default=PROMPTS_FILE)
    ap.add_argument("--samples", type=int, default=4, help="samples per prompt")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--guidance", type=float, default=SampleConfig.guidance)
    ap.add_argument("--temperature", type=float, default=SampleConfig.temperature)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int)
    ap.add_argument("--candidates", type=int, default=SampleConfig.candidates,
                    help="patterns drawn per sample, the one the prompt's parsed attributes agree with kept "
                         "(verified sampling; 1: the model alone)")
    ap.add_argument("--rounds", type=int, default=SampleConfig.rounds, help=ROUNDS_HELP)
    ap.add_argument("--panel-redraws", type=int, default=SampleConfig.panel_redraws,
                    help="draws again of a finished panel validation would reject (0: off, for comparison)")
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    sampler = PatternSampler.from_dir(args.model, device=args.device)
    prompts = load_prompts(args.prompts)
    refs = load_references(args.tokens, sampler.stats)
    from tqdm import tqdm

    bar = tqdm(total=len(prompts) * args.samples, unit="pattern", desc="held-out")
    config = SampleConfig(guidance=args.guidance, temperature=args.temperature, panel_redraws=args.panel_redraws,
                          candidates=args.candidates, rounds=args.rounds)
    summary, rows = evaluate(sampler, prompts, refs, samples=args.samples, seed=args.seed, batch=args.batch,
                             config=config, progress=lambda done, total: bar.update(done - bar.n))
    bar.close()
    summary.update(model=str(args.model), device=str(sampler.device),
                   card=torch.cuda.get_device_name(0) if sampler.device.type == "cuda" else "cpu")
    write_report(args.out, summary, rows, prompts)
    print(json.dumps({k: v for k, v in summary.items() if k not in ("per_attribute", "sample_config")}, indent=1))
    print(json.dumps(summary["per_attribute"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
