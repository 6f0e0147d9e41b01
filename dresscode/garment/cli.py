"""``dresscode garment``: one prompt -> one CG-ready garment folder.

    dresscode garment "a knee-length skirt with a waistband in red gingham cotton" --out DIR
                      [--texture "TEXTURE PROMPT"] [--body OBJ] [--seed S] [--attempts 4]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dresscode.errors import DressCodeError
from dresscode.garment.config import FIT_HELP, TEXTURE_SIZE_HELP

__all__ = ["add_garment_parser", "cmd_garment"]


def cmd_garment(args: argparse.Namespace) -> int:
    import torch

    from dresscode.garment import GarmentConfig, GarmentMaker

    if args.body is not None and not Path(args.body).is_file():
        raise DressCodeError(f"{args.body}: no such body OBJ")
    if args.threads:
        torch.set_num_threads(args.threads)
    config = GarmentConfig(attempts=args.attempts, candidates=args.candidates, texture_size=args.size,
                           preview_size=args.preview_size, device=args.device, drape_device=args.drape_device,
                           fit=not args.no_fit)
    maker = GarmentMaker.load(model=args.model, texture_model=args.texture_model, body=args.body, config=config)
    record = maker.make(args.prompt, args.out, texture=args.texture, seed=args.seed)
    out = Path(args.out)
    print(f"garment: {out}  ({record['status']}{', ' + record['reason'] if record['reason'] else ''})")
    print(f"  shape: {record['shape_prompt']!r}  texture: {record['texture_prompt']!r}  "
          f"category: {record['category'] or 'unknown'}")
    for attempt in record["attempts"]:
        fit = attempt.get("fit") or {}
        band, hips = fit.get("waistband"), fit.get("hips")
        print(f"  attempt {attempt['attempt']}: pattern {attempt['pattern']}"
              + (f", waistband let out {band['band_cm']:.1f} -> {band['target_cm']:.1f} cm" if band else "")
              + (f", hips graded {hips['band_cm']:.1f} -> {hips['target_cm']:.1f} cm" if hips else "")
              + (f", drape {attempt['drape']}" if "drape" in attempt else "")
              + (f" ({attempt['reason']})" if attempt.get("reason") and attempt.get("drape") != "ok" else ""))
    seconds = ", ".join(f"{s} {v['seconds']:.1f} s" for s, v in record["stages"].items() if v["seconds"] is not None)
    print(f"  {seconds}; {record['seconds']:.1f} s in all")
    for name in ("glb", "preview"):
        if name in record["files"]:
            print(f"  {name}: {out / record['files'][name]}")
    return 0 if record["status"] == "ok" else 1


def add_garment_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``garment`` command to ``dresscode``'s subparsers."""
    p = subparsers.add_parser(
        "garment", help="one prompt -> a draped, textured garment (pattern, PBR maps, GLB, previews)",
        description="Split PROMPT into a shape and a fabric, draw the pattern with SewingGPT (verified sampling), "
                    "drape it on the body (a pattern whose drape fails its gates is replaced by the next draw, "
                    "up to --attempts), paint the PBR maps, and write DIR/pattern.json, pattern.svg, diffuse.png, "
                    "normal.png, roughness.png, garment.glb, garment.obj + .mtl, preview.png and garment.json.")
    p.add_argument("prompt", metavar="PROMPT")
    p.add_argument("--out", required=True, type=Path, metavar="DIR")
    p.add_argument("--texture", metavar="TEXTURE_PROMPT", help="the fabric (default: read from PROMPT)")
    p.add_argument("--body", metavar="OBJ", help="body OBJ in metres (default: the project's parametric body)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--attempts", type=int, default=4, help="patterns tried until one drapes (default 4)")
    p.add_argument("--candidates", type=int, default=4, help="verified sampling: patterns per attempt (default 4)")
    p.add_argument("--model", type=Path, metavar="DIR", help="SewingGPT model folder (default: the shipped one)")
    p.add_argument("--texture-model", metavar="DIR", help="texture model folder or 'procedural' (default: shipped)")
    p.add_argument("--size", type=int, default=None, help=TEXTURE_SIZE_HELP)
    p.add_argument("--preview-size", type=int, default=384, help="px per view in preview.png (default 384)")
    p.add_argument("--device", default="auto", help="SewingGPT and texture model: auto, cpu or cuda")
    p.add_argument("--drape-device", help="cloth solver: cpu, cuda or cuda:N (default: CUDA when present)")
    p.add_argument("--threads", type=int, default=0, help="CPU threads for torch (0: torch's default)")
    p.add_argument("--no-fit", action="store_true", help=FIT_HELP)
    p.set_defaults(func=cmd_garment)
    return p
