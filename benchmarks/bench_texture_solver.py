"""Texture sampling solvers: DPM-Solver++ at fewer steps against the model's DDIM at its 30, same prompts and seeds.

For every prompt (two colours of each of the procedural families, as the captioner words them) each
solver setting makes one material set from the same seed. Per setting: seconds per set, the judge's
family and colour adherence (``models/texture-small/judge.safetensors``), the seam ratio of the maps,
and the mean absolute difference of the maps from the baseline's (DDIM at 30 steps, in the same run):
a solver that reaches the same image in fewer steps has a small difference and the same adherence.

    .venv/bin/python -m benchmarks.bench_texture_solver                          # CPU, 256 px, 28 prompts
    .venv/bin/python -m benchmarks.bench_texture_solver --settings ddim:30 dpm++:15 dpm++:10 --size 512
    python -m benchmarks.bench_texture_solver --device cuda --size 512 --json out/solver-gpu.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from dresscode.evaluate.texture_metrics import material_seam_ratios, prompt_adherence, summarise
from dresscode.texture.evaluation.judge import Judge
from dresscode.texture.model.conditioning import make_conditioner
from dresscode.texture.model.network import TextureModel
from dresscode.texture.model.sampling import generate
from dresscode.texture.procedural.materials import FAMILIES, PALETTE, sample_material

MODEL = Path(__file__).resolve().parents[1] / "models" / "texture-small"


def prompts(per_family: int, seed: int) -> list[tuple[str, str, str]]:
    """(caption, family, colour) rows: ``per_family`` seeded captions of each family, as the captioner says them."""
    rows = []
    for k, family in enumerate(sorted(FAMILIES)):
        for j in range(per_family):
            m = sample_material(10_000 + seed + 97 * k + j, 16, family=family,
                                colour=FAMILIES[family].colours[(3 * k + 5 * j) % len(FAMILIES[family].colours)])
            rows.append((m.caption, m.family, m.colour))
    return rows


def run(model, conditioner, rows, *, solver: str, steps: int, size: int, precision: str) -> tuple[float, list]:
    """(seconds per set, materials) of one setting, one prompt at a time (seed k for prompt k)."""
    sync = torch.cuda.synchronize if model.device.type == "cuda" else (lambda: None)
    made, seconds = [], 0.0
    for k, (caption, _, _) in enumerate(rows):
        sync()
        started = time.perf_counter()
        made += generate(model, conditioner, [caption], size=size, steps=steps, seed=k, precision=precision,
                         solver=solver)
        sync()
        seconds += time.perf_counter() - started
    return seconds / len(rows), made


def difference(made, reference) -> float:
    """Mean absolute difference of the diffuse maps (sRGB, 0-1) of two sets from the same prompts and seeds."""
    return float(np.mean([np.abs(a.diffuse - b.diffuse).mean() for a, b in zip(made, reference)]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", type=Path, default=MODEL)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--per-family", type=int, default=2)
    ap.add_argument("--settings", nargs="+", default=["ddim:30", "dpm++:20", "dpm++:15", "dpm++:10"],
                    help="SOLVER:STEPS; the first is the baseline")
    ap.add_argument("--precision", default="auto")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    model = TextureModel.load(args.model, device=args.device).eval()
    conditioner = make_conditioner(model.conditioner_spec, device=args.device)
    judge = Judge.load(args.model / "judge.safetensors", device=args.device)
    rows = prompts(args.per_family, 0)
    generate(model, conditioner, [rows[0][0]], size=64, steps=2, precision=args.precision)  # warm-up
    results, reference = [], None
    print(f"{len(rows)} prompts, {args.size} px, device {args.device}", flush=True)
    for setting in args.settings:
        solver, steps = setting.split(":")
        seconds, made = run(model, conditioner, rows, solver=solver, steps=int(steps), size=args.size,
                            precision=args.precision)
        reference = reference or (seconds, made)
        adherence = prompt_adherence(judge, [m.diffuse for m in made], [r[1] for r in rows], [r[2] for r in rows])
        seams = summarise(material_seam_ratios(m)["all"] for m in made)
        row = {"solver": solver, "steps": int(steps), "seconds_per_set": round(seconds, 3),
               "speedup_vs_baseline": round(reference[0] / seconds, 2),
               "family_accuracy": adherence["family_accuracy"], "colour_accuracy": adherence["colour_accuracy"],
               "seam_ratio_median": seams["median"],
               "diffuse_mad_vs_baseline": round(difference(made, reference[1]), 4)}
        results.append(row)
        print(f"{solver:6s} {steps:>3s} steps: {seconds:6.2f} s/set (x{row['speedup_vs_baseline']:.2f}), family "
              f"{100 * row['family_accuracy']:.0f}%, colour {100 * row['colour_accuracy']:.0f}%, seam ratio "
              f"{row['seam_ratio_median']:.2f}, diffuse MAD vs baseline {row['diffuse_mad_vs_baseline']:.4f}",
              flush=True)
    if args.json:
        device = (torch.cuda.get_device_name(0) if args.device.startswith("cuda")
                  else f"cpu, {torch.get_num_threads()} threads")
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"device": device, "size": args.size, "prompts": len(rows),
                                         "palette": len(PALETTE), "results": results}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
