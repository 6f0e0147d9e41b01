"""Drape throughput and success: seconds per garment and success rate per category of the library.

Samples N garments of each of the library's 11 categories (its 13 templates), drapes each at the
benchmark mesh (default 2 cm) and, as the baseline measured in the same run, the same garments at
a coarse 4 cm mesh (the cost floor of the pipeline: same solver, sewing and gates, about a quarter
of the particles). Prints a per-category table and writes a JSON report.

    .venv/bin/python -m benchmarks.bench_drape --per-category 2                 # CPU (one core per worker)
    .venv/bin/python -m benchmarks.bench_drape --per-category 20 --device cuda  # an H100
    .venv/bin/python -m benchmarks.bench_drape --per-category 2 --workers 2     # two drapes at once on 2 cores
    .venv/bin/python -m benchmarks.bench_drape --per-category 8 --categories pants,jumpsuit
    .venv/bin/python -m benchmarks.bench_drape --per-category 20 --device cuda --workers 4 --rows rows.jsonl
    .venv/bin/python -m benchmarks.bench_drape --generated 3 --skip-baseline --out out/bench/drape-gen

``--generated N`` drapes what users drape: N patterns a category drawn by the shipped SewingGPT (verified
sampling, as ``dresscode garment`` draws them) from the prompts of ``benchmarks/generated_prompts.json``
(three or more a category, in the captions' style and in free wording), each garment counted in its
prompt's category, the first pattern only (no resampling): a pattern that decodes invalid is a failure of
reason "pattern". As in the garment chain, a waistband shorter than the body is let out and hips narrower
than the body's graded first (``dresscode.garment.fit``; ``--no-fit`` drapes the patterns as drawn). With ``--out`` a contact sheet
of front renders (``OUT/contact_sheet.png``) shows what each verdict was given to.

Kernels compile once (about a minute on an empty warp cache); a warm-up drape of the first garment
(whole, at the benchmark's settings) runs first in each worker and is not counted. ``--workers`` runs
garments in separate processes (warp's CPU backend uses one core; on CUDA the processes share the GPU,
each with its own context, started with "spawn" because a forked CUDA context is unusable). ``--rows``
appends every finished garment's row to a JSONL file as it finishes (flushed per row), so a run stopped
by a time limit keeps what it measured;
``--skip-baseline`` drops the coarse pass when time is short. Garments go round-robin over the
categories, so a stopped run has rows of every category; ``--resume`` keeps the rows already in
``--rows`` (same pass and mesh) and drapes only the garments they lack, so a second call finishes the set.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from dresscode.drape.batch import DrapeItem, drape_item, plan_items
from dresscode.drape.config import DrapeConfig

PROMPTS = Path(__file__).with_name("generated_prompts.json")


def generated_prompts(per_category: int, categories: set[str] | None = None) -> list[tuple[str, str, int]]:
    """(category, prompt, count) so that each category gets ``per_category`` patterns over its prompts."""
    sets = {k: v for k, v in json.loads(PROMPTS.read_text()).items() if not k.startswith("_")}
    out = []
    for category, prompts in sets.items():
        if categories and category not in categories:
            continue
        for k, prompt in enumerate(prompts):
            count = per_category // len(prompts) + (k < per_category % len(prompts))
            if count:
                out.append((category, prompt, count))
    return out


def generated_items(out: Path, per_category: int, seed: int, categories: set[str] | None = None, *,
                    fit: bool = True) -> list[DrapeItem]:
    """Draw the patterns (OUT/generated, resumable) and plan their drapes (OUT/drapes) by the manifest's ids,
    each garment in its prompt's category. ``fit``: as the garment chain does before its drape, the pattern is
    fitted to the body (``dresscode.garment.fit``; the fitted specs in OUT/fitted)."""
    import pyarrow.parquet as pq

    from dresscode.generate.config import GenerateConfig
    from dresscode.generate.library import generate_library
    from dresscode.generate.prompts import PromptSpec

    wanted = generated_prompts(per_category, categories)
    library = out / "generated"
    generate_library([PromptSpec(prompt, count) for _, prompt, count in wanted], library,
                     GenerateConfig(seed=seed, candidates=4, rounds=2))
    rows = pq.read_table(library / "manifest.parquet", columns=["garment_id", "prompt_index"]).to_pylist()
    category = {r["garment_id"]: wanted[r["prompt_index"]][0] for r in rows}
    items = [replace(i, category=category[i.garment_id]) for i in plan_items(str(library), out / "drapes")]
    return [fitted(i, out / "fitted") for i in items] if fit else items


def fitted(item: DrapeItem, folder: Path) -> DrapeItem:
    """The item with its pattern fitted to the default body (the garment chain's fit), or as it is."""
    import hashlib

    from dresscode.body import default_body
    from dresscode.data.atomic import atomic_write_text
    from dresscode.garment.fit import fit_for_drape
    from dresscode.pattern.spec import dumps_pattern, load_pattern

    pattern, fit = fit_for_drape(load_pattern(item.spec_path), default_body(), DrapeConfig())
    if fit is None:
        return item
    text = dumps_pattern(pattern)
    path = folder / f"{item.garment_id}.json"
    atomic_write_text(path, text)
    return replace(item, spec_path=str(path), spec_sha256=hashlib.sha256(text.encode()).hexdigest())


def contact_sheet(rows: list[dict], path: Path, size: int = 192) -> Path:
    """Front renders of the draped garments in a grid, each labelled with its id, category and verdict."""
    from PIL import Image, ImageDraw

    from dresscode.body import default_body
    from dresscode.render.views import render_mesh_views

    body, cols, label = default_body(), 8, 30
    sheet = Image.new("RGB", (cols * size, -(-len(rows) // cols) * (size + label)), "white")
    draw = ImageDraw.Draw(sheet)
    for k, row in enumerate(rows):
        x, y = k % cols * size, k // cols * (size + label)
        glb = Path(row["out_dir"]) / "garment.glb"
        if glb.is_file():
            view = render_mesh_views(glb, body, views=("front",), size=(size, size))["front"]
            sheet.paste(Image.fromarray(view), (x, y))
        verdict = "ok" if row["ok"] else str(row["reason"])
        draw.text((x + 4, y + size + 2), f"{row['garment_id']} {row['category']}"[:34], fill="black")
        draw.text((x + 4, y + size + 15), verdict, fill="darkgreen" if row["ok"] else "firebrick")
    sheet.save(path)
    return path


def _run(args: tuple) -> dict:
    item, config, device = args
    t0 = time.perf_counter()
    row = drape_item(item, config, device=device, force=True)
    row["wall"] = time.perf_counter() - t0
    return row


def drape_all(items: list[DrapeItem], config: DrapeConfig, device: str, workers: int, tag: str, *,
              rows_path: Path | None = None) -> tuple[list[dict], float]:
    """Drape every item (``workers`` processes) -> (rows in item order, wall seconds for all).

    Each finished row is appended to ``rows_path`` (JSONL, with ``pass`` = ``tag``) at once."""
    jobs = [(DrapeItem(i.garment_id, i.spec_path, f"{i.out_dir}-{tag}", i.category, i.spec_sha256), config, device)
            for i in items]
    rows: list[dict | None] = [None] * len(jobs)

    def done(k: int, row: dict) -> None:
        rows[k] = row
        if rows_path is not None:
            with open(rows_path, "a") as f:
                f.write(json.dumps({"pass": tag, "edge_cm": config.edge_cm, **row}) + "\n")
                f.flush()
        print(f"  [{tag} {sum(r is not None for r in rows)}/{len(rows)}] {row['garment_id']}: "
              f"{'ok' if row['ok'] else row['reason']} {row['wall']:.1f} s", flush=True)

    t0 = time.perf_counter()
    if workers > 1:
        # CUDA cannot survive fork (the parent may hold a context): spawn fresh interpreters there
        context = multiprocessing.get_context("spawn" if device.startswith("cuda") else None)
        with ProcessPoolExecutor(workers, mp_context=context, initializer=_warm, initargs=(jobs[0],)) as pool:
            futures = {pool.submit(_run, j): k for k, j in enumerate(jobs)}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    else:
        for k, j in enumerate(jobs):
            done(k, _run(j))
    return rows, time.perf_counter() - t0


def done_rows(rows_path: Path | None, tag: str, edge_cm: float) -> dict[str, dict]:
    """Rows of an earlier, stopped run in ``rows_path``: garment id -> row, for this pass and mesh only."""
    if rows_path is None or not rows_path.exists():
        return {}
    out = {}
    for line in rows_path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:  # a line cut by a kill mid-write
            continue
        if row.get("pass") == tag and row.get("edge_cm") == edge_cm:
            out[row["garment_id"]] = row
    return out


def _warm(job) -> None:
    """Compile and load the kernels in a worker before timing starts: one whole drape of the first garment
    at the benchmark's own settings, not counted. (A short coarse drape left kernels out: at 6 cm the sewing
    could fail before the weld and the drape phases ran, and the first counted t-shirt took 29 s on an H200
    against 2 s for the next.)"""
    item, config, device = job
    _run((DrapeItem(item.garment_id, item.spec_path, item.out_dir + "-warm", item.category), config, device))


def round_robin(items: list[DrapeItem]) -> list[DrapeItem]:
    """The first garment of each category, then the second of each, and so on (categories in their order)."""
    by: dict[str, list[DrapeItem]] = {}
    for item in items:
        by.setdefault(item.category, []).append(item)
    out = []
    for k in range(max((len(v) for v in by.values()), default=0)):
        out += [v[k] for v in by.values() if k < len(v)]
    return out


def table(rows: list[dict], base: list[dict]) -> list[dict]:
    """Per category: garments, success, mean/max seconds, baseline mean seconds and success."""
    out = []
    for cat in dict.fromkeys(r["category"] for r in rows):
        rs = [r for r in rows if r["category"] == cat]
        bs = [r for r in base if r["category"] == cat]
        out.append({"category": cat, "garments": len(rs), "success": sum(r["ok"] for r in rs) / len(rs),
                    "mean_s": sum(r["wall"] for r in rs) / len(rs), "max_s": max(r["wall"] for r in rs),
                    "particles": sum(r["particles"] or 0 for r in rs) / len(rs),
                    "base_mean_s": sum(r["wall"] for r in bs) / len(bs) if bs else None,
                    "base_success": sum(r["ok"] for r in bs) / len(bs) if bs else None,
                    "reasons": sorted({str(r["reason"]) for r in rs if not r["ok"]})})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-category", type=int, default=20)
    ap.add_argument("--generated", type=int, metavar="N", help="drape N SewingGPT patterns a category instead of "
                    "library garments (the prompts of benchmarks/generated_prompts.json)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--edge-cm", type=float, default=2.0)
    ap.add_argument("--baseline-edge-cm", type=float, default=4.0)
    ap.add_argument("--workers", type=int, default=1, help="processes (CPU: one drape per core)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, help="keep the draped garments here (default: a temp folder)")
    ap.add_argument("--report", type=Path, help="write the JSON report here")
    ap.add_argument("--rows", type=Path, help="append each finished garment's row to this JSONL file")
    ap.add_argument("--categories", help="comma-separated categories to drape (default: all)")
    ap.add_argument("--resume", action="store_true", help="keep the rows already in --rows; drape only the rest")
    ap.add_argument("--no-fit", action="store_true", help="with --generated: drape the patterns as drawn, "
                    "without the garment chain's fit (waistband, hips)")
    ap.add_argument("--skip-baseline", action="store_true", help="skip the coarse baseline pass (default: run it)")
    args = ap.parse_args()
    config = replace(DrapeConfig(), edge_cm=args.edge_cm)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        wanted = set(args.categories.split(",")) if args.categories else None
        if args.generated:
            items = generated_items(out, args.generated, args.seed, wanted, fit=not args.no_fit)
        else:
            items = plan_items("library", out, per_category=args.per_category, seed=args.seed)
            items = [i for i in items if not wanted or i.category in wanted]
        items = round_robin(items)  # a run stopped by a time limit has reached every category
        if args.workers <= 1:
            _warm((items[0], config, args.device))
        baseline = "no baseline" if args.skip_baseline else f"baseline: the same garments at {args.baseline_edge_cm} cm"
        print(f"{len(items)} garments, device {args.device}, workers {args.workers}, mesh {args.edge_cm} cm "
              f"({baseline})", flush=True)
        base, base_wall = [], 0.0
        if not args.skip_baseline:
            base, base_wall = drape_all(items, replace(config, edge_cm=args.baseline_edge_cm), args.device,
                                        args.workers, "coarse", rows_path=args.rows)
        earlier = done_rows(args.rows, "bench", config.edge_cm) if args.resume else {}
        todo = [i for i in items if i.garment_id not in earlier]
        if earlier:
            print(f"resuming: {len(items) - len(todo)} garments already in {args.rows}, {len(todo)} to drape", flush=True)
        new, wall = drape_all(todo, config, args.device, args.workers, "bench", rows_path=args.rows) if todo else ([], 0.0)
        by_id = {**earlier, **{r["garment_id"]: r for r in new}}
        rows = [by_id[i.garment_id] for i in items]
        wall = wall / len(todo) * len(rows) if todo else float("nan")  # this run's rate, over the whole set
        if args.out:
            print(f"contact sheet: {contact_sheet(rows, args.out / 'contact_sheet.png')}", flush=True)
    rep = table(rows, base)
    print(f"\n{'category':22s} {'n':>3s} {'success':>8s} {'mean s':>8s} {'max s':>8s} {'particles':>9s} "
          f"{'base s':>7s} {'base ok':>7s}  failures")
    for r in rep:
        base_cols = (f"{r['base_mean_s']:7.1f} {100 * r['base_success']:6.0f}%" if r["base_mean_s"] is not None
                     else f"{'-':>7s} {'-':>7s}")
        print(f"{r['category']:22s} {r['garments']:3d} {100 * r['success']:7.0f}% {r['mean_s']:8.1f} {r['max_s']:8.1f} "
              f"{r['particles']:9.0f} {base_cols}  {','.join(r['reasons'])}")
    ok = sum(r["ok"] for r in rows)
    base_text = (f"baseline {base_wall / len(base):.1f} s, {100 * sum(r['ok'] for r in base) / len(base):.0f}% ok"
                 if base else "no baseline")
    print(f"\nall: {ok}/{len(rows)} ok ({100 * ok / len(rows):.0f}%), {wall / len(rows):.1f} s per garment "
          f"(wall / garments, {args.workers} worker(s)); {base_text}")
    if args.report:
        args.report.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "categories": rep,
                                           "rows": rows, "baseline_rows": base, "wall": wall,
                                           "baseline_wall": base_wall, "cpu_count": os.cpu_count()}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
