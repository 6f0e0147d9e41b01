"""``dresscode drape``: drape one pattern (or a batch) and write the garment files.

    dresscode drape PATTERN.json --out DIR [--body OBJ]       -> DIR/garment.glb, garment.obj, stats.json
    dresscode drape library --per-category 2 --out DIR        -> DIR/<garment>/..., drape_manifest.parquet
    dresscode drape DATASET_DIR --out DIR --limit 50

Wired into ``dresscode/cli.py`` with ``add_drape_parser(subparsers)``; the work goes through
``dresscode.orchestrate.run`` (the drape flow, or ``drape_batch`` in this process).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from dresscode.errors import DressCodeError
from dresscode.orchestrate import add_orchestrator_option, run

__all__ = ["add_drape_parser", "cmd_drape"]


def _config(args: argparse.Namespace):
    from dresscode.drape.config import DrapeConfig

    config = DrapeConfig()
    changes = {k: v for k, v in {"edge_cm": args.edge_cm, "self_contact": args.self_contact,
                                 "attach_waist": args.attach_waist}.items() if v is not None}
    return replace(config, **changes)


def cmd_drape(args: argparse.Namespace) -> int:
    """Run the drape flow on a pattern file, a dataset or the library; print where things went."""
    source = str(args.source)
    if source != "library" and not Path(source).exists():
        raise DressCodeError(f"{source}: no such file or folder (a pattern JSON, a dataset or 'library')")
    if args.body is not None and not Path(args.body).is_file():
        raise DressCodeError(f"{args.body}: no such body OBJ")
    from dresscode.drape.batch import drape_batch

    summary = run("drape", drape_batch, source, args.out, _config(args), body=args.body, device=args.device,
                  per_category=args.per_category, seed=args.seed, limit=args.limit, force=args.force,
                  orchestrator=not args.no_orchestrator, unit="garment", ray=getattr(args, "ray", None))
    _report(summary, Path(args.out))
    return 0 if summary["ok"] == summary["garments"] else 1


def _report(summary: dict, out: Path) -> None:
    rows = summary.get("rows") or []
    if summary["garments"] == 1 and rows:
        row = rows[0]
        print(f"garment: {out / 'garment.glb'}  ({'ok' if row['ok'] else 'FAILED: ' + str(row['message'])})")
        print(json.dumps({k: row.get(k) for k in ("seam_gap_mm", "inside_share", "self_collisions", "max_stretch",
                                                  "seconds")}))
        return
    rate = summary.get("success_rate")
    print(f"draped {summary['ok']}/{summary['garments']} ({'n/a' if rate is None else f'{100 * rate:.0f}%'}) "
          f"into {out}; cached {summary.get('cached', 0)}")
    for reason, n in (summary.get("failure_reasons") or {}).items():
        print(f"  failed as {reason}: {n}")


def add_drape_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``drape`` command to ``dresscode``'s subparsers."""
    p = subparsers.add_parser(
        "drape", help="drape sewing patterns on the body (cloth simulation)",
        description="Mesh the panels, sew them around the body, drape under gravity (newton VBD cloth, warp on "
                    "CPU or CUDA) and write DIR/garment.glb (PBR, panel UVs), garment.obj + .mtl and stats.json "
                    "(seam gap, penetration, stretch, self-collisions, seconds). SOURCE is a pattern JSON, a "
                    "dataset folder or 'library'; batches write DIR/<garment>/ and DIR/drape_manifest.parquet.")
    p.add_argument("source", metavar="PATTERN.json|DATASET_DIR|library")
    p.add_argument("--out", required=True, type=Path, metavar="DIR")
    p.add_argument("--body", metavar="OBJ", help="body OBJ in metres (default: the project's parametric body)")
    p.add_argument("--device", help="cpu, cuda or cuda:N (default: CUDA when present)")
    p.add_argument("--edge-cm", type=float, help="target mesh edge length, cm (default 2)")
    p.add_argument("--self-contact", action=argparse.BooleanOptionalAction, default=None,
                   help="cloth self-collision (default on)")
    p.add_argument("--attach-waist", action=argparse.BooleanOptionalAction, default=None,
                   help="pin the waist edge of skirts and trousers (default on)")
    p.add_argument("--per-category", type=int, default=2, help="library garments per category (default 2)")
    p.add_argument("--seed", type=int, default=0, help="library sampling seed (default 0)")
    p.add_argument("--limit", type=int, help="drape at most this many garments")
    p.add_argument("--force", action="store_true", help="re-drape garments that have a matching stats.json")
    add_orchestrator_option(p, ray=True)
    p.set_defaults(func=cmd_drape)
    return p
