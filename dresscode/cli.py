"""The ``dresscode`` command: the one door from the library to the Prefect flows.

Each command imports its flow lazily, inside the command, so that ``import dresscode`` never pulls
Prefect in. Exit codes: 0 success, 2 bad input (one line on stderr naming the input), 1 anything else.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from dresscode.errors import DressCodeError


def _prefect_defaults() -> None:
    """Embedded defaults for a fresh, offline machine: the ephemeral local API, no telemetry."""
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "180")
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
    os.environ.setdefault("PREFECT_RESULTS_PERSIST_BY_DEFAULT", "false")


def load_flow(name: str):
    """The one door from the library to the orchestration layer: ``flows.<name>``, imported on use.

    Sub-commands defined beside their library code (``dresscode/sewinggpt/cli.py`` ...) reach their
    flow through here, so that no module under ``dresscode/`` but this one imports ``flows``."""
    import importlib

    _prefect_defaults()
    return importlib.import_module(f"flows.{name}")


def cmd_ingest(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from dresscode.config import IngestConfig

    config = IngestConfig()
    changes = {k: v for k, v in {"per_category": args.per_category, "per_template": args.per_template,
                                  "seed": args.seed, "workers": args.workers,
                                  "chunk_size": args.chunk_size}.items() if v is not None}
    config = replace(config, **changes)
    for source in args.sources:  # fail fast, with the input named, before any orchestration starts
        if source != "library" and not Path(source).exists():
            raise DressCodeError(f"{source}: no such file or folder (sources are 'library' or a path)")
    if args.no_orchestrator:
        from tqdm.auto import tqdm

        from dresscode.data.ingest import build_dataset

        with tqdm(unit="garment", desc="ingest") as bar:
            summary = build_dataset(args.sources, args.out, config, progress=bar.update)
    else:
        _prefect_defaults()
        from flows.ingest import ingest_flow

        summary = ingest_flow(args.sources, str(args.out), config)
    counts = summary["counts"]
    print(f"dataset: {Path(args.out) / summary['version']}" + ("  (cached: unchanged inputs)" if summary.get("cached") else ""))
    print(f"garments: {counts['garments']} ({counts['splits']['train']} train / {counts['splits']['val']} val), "
          f"quarantined: {counts['quarantined']}, duplicates: {counts['duplicates']}")
    for cat, n in counts["per_category"].items():
        print(f"  {cat or '(no category)'}: {n}")
    for kind, n in counts["quarantine_reasons"].items():
        print(f"  quarantined as {kind}: {n}")
    if summary.get("contact_sheet"):
        print(f"contact sheet: {summary['contact_sheet']}")
    return 0


def cmd_caption(args: argparse.Namespace) -> int:
    from dresscode.data.captions import CaptionConfig
    from dresscode.data.ingest import resolve_dataset

    vdir = resolve_dataset(args.dataset)  # a clear error before any orchestration starts
    config = CaptionConfig(captioners=tuple(args.captioner or ["offline"]), per_garment=args.per_garment,
                           seed=args.seed)
    if args.no_orchestrator:
        from tqdm.auto import tqdm

        from dresscode.data.captions import caption_dataset

        with tqdm(unit="garment", desc="caption") as bar:
            summary = caption_dataset(vdir, config, progress=bar.update)
    else:
        _prefect_defaults()
        from flows.caption import caption_flow

        summary = caption_flow(str(vdir), config)
    print(f"captions: {summary['path']}")
    print(f"{summary['captions']} captions for {summary['garments']} garments "
          f"({', '.join(f'{k}: {v}' for k, v in summary['per_captioner'].items())}), failures: {summary['failures']}")
    for cat, caps in summary["examples"].items():
        print(f"  {cat}: {caps[0]}")
    return 0


def cmd_tokenize(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from dresscode.config import TokenizerConfig
    from dresscode.data.ingest import resolve_dataset

    vdir = resolve_dataset(args.dataset)
    config = TokenizerConfig()
    if args.text_encoder:
        config = replace(config, text_encoder=args.text_encoder)
    if args.shard_rows:
        config = replace(config, shard_rows=args.shard_rows)
    if args.no_orchestrator:
        from dresscode.tokens.pipeline import tokenize_dataset

        report = tokenize_dataset(vdir, args.out, config)
    else:
        _prefect_defaults()
        from flows.tokenize import tokenize_flow

        report = tokenize_flow(str(vdir), str(args.out), config)
    c, rt = report["counts"], report["roundtrip"]["all"]
    print(f"tokens: {Path(args.out) / report['version']}" + ("  (cached)" if report.get("cached") else ""))
    print(f"{c['garments']} garments ({c['train']} train / {c['val']} val), {c['captions']} captions, "
          f"{c['quarantined']} quarantined; {len(report['shards'])} shards, {report['bytes'] / 1e6:.2f} MB")
    print(f"round trip on {rt.get('garments', 0)} val garments: Panel L2 {rt.get('panel_l2_cm', float('nan')):.3f} cm, "
          f"#panels {rt.get('panel_count_accuracy', 0):.1%}, #edges {rt.get('edge_count_accuracy', 0):.1%}, "
          f"stitch P/R {rt.get('stitch_precision', 0):.2%}/{rt.get('stitch_recall', 0):.2%}")
    print(f"length histogram: {report['histogram']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dresscode", description="Text to CG-ready garments, and the batch "
                                     "pipeline around it (ingest, caption, tokenize, train, generate, drape).")
    parser.add_argument("--version", action="version", version=f"dresscode {__import__('dresscode').__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("ingest", help="build a versioned garment dataset from sources",
                       description="Build datasets/<name>/<version>/ (manifest.parquet, specs/, quarantine.parquet, "
                       "dataset.json, contact_sheet.png). SOURCE is 'library' (the built-in templates) or a path: a "
                       "2021 template folder, a 2021 dataset folder, a GarmentCodeData folder or loose spec files.")
    p.add_argument("sources", nargs="+", metavar="SOURCE")
    p.add_argument("--out", required=True, type=Path, metavar="DATASET_DIR", help="dataset root (versions go inside)")
    p.add_argument("--per-category", type=int, help="library garments per category (default 100)")
    p.add_argument("--per-template", type=int, help="samples per 2021 template (default 100)")
    p.add_argument("--seed", type=int, help="master seed (default 0)")
    p.add_argument("--workers", type=int, help="worker processes (default 1)")
    p.add_argument("--chunk-size", type=int, help="garments per task / resume point (default 256)")
    p.add_argument("--no-orchestrator", action="store_true", help="run in-process without Prefect")
    p.set_defaults(func=cmd_ingest)

    p = sub.add_parser("caption", help="caption every garment of a dataset",
                       description="Write captions.parquet beside the dataset's manifest. 'offline' captions from the "
                       "geometry-read attributes; 'vlm' asks an OpenAI-compatible vision-language service "
                       "(DRESSCODE_VLM_BASE_URL, DRESSCODE_VLM_MODEL, DRESSCODE_VLM_API_KEY) with front/back renders.")
    p.add_argument("dataset", type=Path, metavar="DATASET_DIR")
    p.add_argument("--captioner", action="append", choices=["offline", "vlm"],
                   help="captioner to run (repeatable; default offline)")
    p.add_argument("--per-garment", type=int, default=5, help="offline captions per garment (default 5)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-orchestrator", action="store_true", help="run in-process without Prefect")
    p.set_defaults(func=cmd_caption)

    p = sub.add_parser("tokenize", help="quantise a dataset into SewingGPT token shards",
                       description="Write TOKENS_DIR/<version>/shard-*.parquet (zstd), stats.json (normalisation "
                       "statistics of the training split), vocab.json and dataset.json (counts, round-trip metrics).")
    p.add_argument("dataset", type=Path, metavar="DATASET_DIR")
    p.add_argument("--out", required=True, type=Path, metavar="TOKENS_DIR")
    p.add_argument("--text-encoder", help="minilm (default) or clip:<local dir>")
    p.add_argument("--shard-rows", type=int, help="garments per shard (default 4096)")
    p.add_argument("--no-orchestrator", action="store_true", help="run in-process without Prefect")
    p.set_defaults(func=cmd_tokenize)

    from dresscode.sewinggpt.cli import add_sewinggpt_parsers

    train = sub.add_parser("train", help="train a model", description="Train a model of the pipeline.")
    train_sub = train.add_subparsers(dest="model", required=True, metavar="MODEL")
    add_sewinggpt_parsers(sub, train_subparsers=train_sub)

    from dresscode.drape.cli import add_drape_parser
    from dresscode.texture.cli import add_texture_parser, add_train_texture_parser

    add_train_texture_parser(train_sub)
    add_drape_parser(sub)
    add_texture_parser(sub)

    from dresscode.generate.cli import add_generate_parser

    add_generate_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (DressCodeError, FileNotFoundError, ValueError) as err:
        print(f"dresscode {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"dresscode {args.command}: interrupted (re-run to resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
