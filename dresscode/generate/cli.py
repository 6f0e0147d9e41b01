"""``dresscode generate``: bulk garments, or mass generation of sewing patterns, from a prompts file.

    dresscode generate PROMPTS_FILE --out DIR [--count N] [--seed S] [--workers N] [--stages ...]
                       [--model DIR] [--texture-model DIR] [--body OBJ] [--no-orchestrator | --ray auto|ADDRESS]

PROMPTS_FILE: one prompt a line, or JSONL ``{"prompt": ..., "count": ...}``; ``--prompt TEXT``
(repeatable) instead writes DIR/prompts.jsonl and uses that. By default every garment gets every
stage (pattern, drape, texture, render: :mod:`dresscode.garment.library`): DIR/garments/<id>/,
DIR/manifest.parquet, DIR/summary.json and the gallery DIR/index.html. ``--stages pattern`` samples
patterns only, in batches (:mod:`dresscode.generate.library`): DIR/patterns/<id>/pattern.json +
pattern.svg, DIR/manifest.parquet, DIR/summary.json, DIR/contact_sheet.png, one worker process per
``--devices`` entry. Either way re-running the same command resumes (finished work is kept). The
work goes through ``dresscode.orchestrate.run``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dresscode.errors import DressCodeError
from dresscode.garment.config import FIT_HELP, STAGES, TEXTURE_SIZE_HELP
from dresscode.orchestrate import add_orchestrator_option, run
from dresscode.sewinggpt.verify import ROUNDS_HELP

__all__ = ["add_generate_parser", "cmd_generate", "garment_config", "stages_of"]


def _config(args: argparse.Namespace):
    from dresscode.generate.config import GenerateConfig

    devices = [d.strip() for d in args.devices.split(",") if d.strip()] if args.devices else ["auto"]
    return GenerateConfig(samples_per_prompt=args.count, seed=args.seed, temperature=args.temperature,
                          top_p=args.top_p, guidance=args.guidance, max_attempts=args.attempts,
                          max_panels=args.max_panels, candidates=args.candidates or 1, rounds=args.rounds or 1,
                          batch_size=args.batch_size,
                          shard_size=args.shard_size or 16 * args.batch_size,
                          devices=tuple(devices * args.workers), threads=args.threads)


def _prompts_file(args: argparse.Namespace) -> Path:
    """PROMPTS_FILE, checked now (one error naming it), or the --prompt texts written to DIR/prompts.jsonl
    (JSON lines: a prompt that starts with "#" or "{" stays a prompt)."""
    import json

    from dresscode.data.atomic import atomic_write_text
    from dresscode.generate.prompts import PromptsError, check_prompt, read_prompts

    if bool(args.prompts_file) == bool(args.prompt):
        raise DressCodeError("give a PROMPTS_FILE or --prompt TEXT (not both)")
    if args.prompt:
        checked = []
        for n, text in enumerate(args.prompt, 1):
            try:
                checked.append(check_prompt(text))
            except PromptsError as err:
                raise PromptsError(f"--prompt #{n}: {err}") from None
        path = Path(args.out) / "prompts.jsonl"
        atomic_write_text(path, "".join(json.dumps({"prompt": p}) + "\n" for p in checked))
        return path
    read_prompts(args.prompts_file)  # PromptsError naming the file and line, before any model or flow
    return Path(args.prompts_file)


def cmd_generate(args: argparse.Namespace) -> int:
    from dresscode.generate.plan import model_sha256
    from dresscode.sewinggpt.cli import MODEL_ENV, default_model_dir

    config = _config(args)
    prompts = _prompts_file(args)
    model = Path(args.model) if args.model else default_model_dir()
    if not (model / "config.json").is_file():
        raise DressCodeError(f"{model}: no SewingGPT model there (train one: dresscode train sewinggpt TOKENS_DIR "
                             f"--out RUN, then pass --model RUN/model or set {MODEL_ENV})")
    model_sha256(model)  # a bad model folder fails here, naming it
    stages = stages_of(args.stages)
    if stages != ("pattern",):
        return _garments(args, prompts, model, stages)
    from dresscode.generate.library import generate_library

    summary = run("generate", generate_library, prompts, args.out, config, model=model,
                  orchestrator=not args.no_orchestrator, unit="garment", ray=getattr(args, "ray", None))
    _report(summary)
    return 1 if summary["failed_chunks"] or summary["missing_chunks"] else 0


def stages_of(text: str) -> tuple[str, ...]:
    """The --stages list checked (pattern included) and in the chain's order."""
    stages = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in stages if s not in STAGES]
    if bad or "pattern" not in stages:
        raise DressCodeError(f"--stages {text}: choose from {','.join(STAGES)} (pattern included)")
    return tuple(s for s in STAGES if s in stages)


def garment_config(args: argparse.Namespace, stages: tuple[str, ...]):
    """The GarmentConfig of the options: verified sampling on unless --candidates/--rounds say otherwise."""
    from dresscode.garment.config import GarmentConfig

    try:
        return GarmentConfig(attempts=args.attempts, candidates=args.candidates or GarmentConfig.candidates,
                             rounds=args.rounds or GarmentConfig.rounds, temperature=args.temperature,
                             top_p=args.top_p, guidance=args.guidance, stages=stages, texture_size=args.texture_size,
                             preview_size=args.preview_size, fit=not args.no_fit)
    except ValueError as err:
        raise DressCodeError(str(err)) from None


def _garments(args: argparse.Namespace, prompts: Path, model: Path, stages: tuple[str, ...]) -> int:
    """The garment chain per garment (pattern, drape, texture, render) into a library with a gallery."""
    from dresscode.garment.library import build_library

    if args.body is not None and not Path(args.body).is_file():
        raise DressCodeError(f"{args.body}: no such body OBJ")
    config = garment_config(args, stages)
    s = run("library", build_library, prompts, args.out, config, count=args.count, seed=args.seed,
            workers=args.workers, model=str(model), texture_model=args.texture_model, body=args.body,
            orchestrator=not args.no_orchestrator, unit="garment", ray=getattr(args, "ray", None))
    print(f"library: {s['library']}  ({s['ok']}/{s['garments']} garments with every stage ok, {s['reused']} reused, "
          f"{s['attempts_mean']} attempts each; {s['garments_per_hour'] or 'n/a'} garments/hour)")
    for stage, n in s["failed_by_stage"].items():
        print(f"  failed at {stage}: {n}")
    print(f"gallery: {s['gallery']}")
    return 0  # a garment that failed a stage is a row with its reason, as a quarantined spec is in ingest


def _report(s: dict) -> None:
    rate = "n/a" if s["valid_rate"] is None else f"{100 * s['valid_rate']:.0f}%"
    speed = f", {s['garments_per_hour']:,.0f} garments/hour" if s.get("garments_per_hour") else ""
    print(f"library: {s['out']}  ({s['garments']}/{s['planned']} garments from {s['prompts']} prompts, "
          f"{s['valid']} valid = {rate}; {s['reused_chunks']} of {s['chunks']} chunks reused{speed})")
    print(f"manifest: {s['manifest']}")
    if s.get("contact_sheet"):
        print(f"contact sheet: {s['contact_sheet']}")
    for kind, n in s["problem_kinds"].items():
        print(f"  invalid as {kind}: {n}")
    for failure in s["failed_chunks"]:
        print(f"  chunk {failure['index']} failed: {failure['error']} (re-run to retry)")


def add_generate_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``generate`` command to ``dresscode``'s subparsers."""
    p = subparsers.add_parser(
        "generate", help="generate a garment library (pattern, PBR maps, draped GLB, previews) from a prompts file",
        description="Make COUNT garments per prompt into DIR/garments/<id>/ (pattern.json/.svg, diffuse/normal/"
                    "roughness.png, garment.glb/.obj, preview.png, garment.json), with DIR/manifest.parquet (one row "
                    "per garment: status, failed stage, reason, each stage's seconds), summary.json and the gallery "
                    "DIR/index.html. --stages pattern: sample patterns only, in batches, into DIR/patterns/<id>/ with "
                    "a contact sheet (one worker process per device; the samples do not depend on how many run "
                    "them). Resumable: re-run to go on.")
    p.add_argument("prompts_file", nargs="?", type=Path, metavar="PROMPTS_FILE",
                   help='one prompt a line, or JSONL {"prompt": ..., "count": ...}')
    p.add_argument("--prompt", action="append", metavar="TEXT", help="a prompt instead of a file (repeatable)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR")
    p.add_argument("--model", type=Path, metavar="DIR", help="model folder (default: $DRESSCODE_SEWINGGPT_MODEL "
                   "or models/sewinggpt-small)")
    p.add_argument("--count", type=int, default=1, help="patterns per prompt where the file gives no count (default 1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--devices", help="comma-separated devices, one worker process each (e.g. cuda:0,cuda:1; "
                   "default: CUDA when present, else CPU)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (per device with --stages pattern), each loading the models once")
    p.add_argument("--temperature", type=float, default=0.7)
    p.add_argument("--top-p", type=float, default=0.95)
    p.add_argument("--guidance", type=float, default=2.0, help="classifier-free guidance scale (1 = off)")
    p.add_argument("--attempts", type=int, default=4, help="draws before a sample is recorded as invalid")
    p.add_argument("--max-panels", type=int, default=30, help="at most this many panels (the format's limit: 30)")
    p.add_argument("--candidates", type=int, help="patterns drawn per sample, the one whose geometry agrees best "
                   "with the prompt kept (verified sampling; default: 4 for garments, 1 (off) with --stages pattern)")
    p.add_argument("--rounds", type=int, help=f"{ROUNDS_HELP} (default: 2 for garments, 1 with --stages pattern)")
    p.add_argument("--batch-size", type=int, default=16, help="samples decoded together (default 16)")
    p.add_argument("--shard-size", type=int, help="samples per chunk / resume point (default 16 x batch size)")
    p.add_argument("--threads", type=int, default=1, help="CPU threads per worker")
    p.add_argument("--stages", default=",".join(STAGES), help="what each garment gets (default: all, "
                   f"{','.join(STAGES)}: DIR/garments/<id>/ with the pattern, PBR maps, draped GLB and previews, "
                   "DIR/index.html, the gallery); 'pattern' alone samples patterns in batches into DIR/patterns/")
    p.add_argument("--texture-model", metavar="DIR", help="with texture: a texture model folder or 'procedural'")
    p.add_argument("--texture-size", type=int, default=None, help="with texture: " + TEXTURE_SIZE_HELP)
    p.add_argument("--preview-size", type=int, default=384, help="with render: px per view of preview.png "
                   "(default 384)")
    p.add_argument("--body", metavar="OBJ", help="with drape: body OBJ in metres (default: the parametric body)")
    p.add_argument("--no-fit", action="store_true", help=FIT_HELP)
    add_orchestrator_option(p, ray=True)
    p.set_defaults(func=cmd_generate)
    return p
