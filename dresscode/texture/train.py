"""Train the texture model: VAE, extra decoders, U-Net, then the adherence judge; setup / loop / eval.

    python -m dresscode.texture.train --preset small --out runs/texture --minutes 5 --device cuda
    python -m dresscode.texture.train --preset small --out runs/texture --minutes 3 --device cuda --resume
    python -m dresscode.texture.train --out runs/texture --evaluate --eval-guidance 2,7.5 --eval-prompts 28
    python -m dresscode.texture.train --out runs/texture --resume --stages vae,decoders,unet --minutes 4 \
        --crop-vae 128 --batch-vae 64 --spectrum-weight 4 --shares 0.5,0.1,0.4,0     # retrain the VAE, then the rest
    python -m dresscode.texture.train --base /models/sd15 --lora-rank 8 --out runs/sd --minutes 30
    python -m dresscode.texture.train --write-text-cache captions.safetensors   # for a machine without MiniLM

The data is the procedural library, generated at start-up (no dataset files); ``--source DIR``
trains on an ingested material dataset instead. ``--minutes`` is the training budget of the stages
run (setup and the final evaluation come on top, about a minute on a GPU), split by ``TrainConfig.
shares``. Everything the run needs to continue lies in ``--out``: ``--resume`` skips finished stages
and continues an interrupted one from ``train_state/``. Imports on the training path: torch, numpy,
diffusers, transformers, safetensors (no OpenImageIO, no trimesh, no Prefect).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import torch

from dresscode.texture.checkpoint import stage_info
from dresscode.texture.data import EVAL_SEEDS, JUDGE_SEEDS, MaterialPool, build_pool
from dresscode.texture.maps import TextureError
from dresscode.texture.model import PRESETS, TextureConfig, TextureModel
from dresscode.texture.sample import check_precision
from dresscode.texture.trainers import (
    LoopSpec,
    decoders_loss,
    diffusion_loss,
    drop_text,
    encode_bank,
    run_loop,
    vae_loss,
)

STAGES = ("vae", "decoders", "unet", "judge")


@dataclass(frozen=True)
class TrainConfig:
    """One training run (printed at start, saved as train.json beside the model)."""

    preset: str = "small"                  # architecture: PRESETS key ("tiny" for tests and CPU runs)
    base: str = ""                         # a local Stable Diffusion directory: the SD path
    lora_rank: int = -1                    # SD path: -1 = the preset's (8), 0 = full U-Net fine-tuning
    resolution: int = 0                    # training tile in px, 0 = the preset's (256 small, 512 SD)
    stages: tuple[str, ...] = ()           # () = all (without "vae" on the SD path: its VAE is kept)
    minutes: float = 5.0                   # training budget of the stages run, wall clock
    shares: tuple[float, float, float, float] = (0.27, 0.16, 0.47, 0.10)  # of the budget: vae, decoders, unet, judge
    max_steps: int = 0                     # per stage, 0 = until the budget is spent (tests: 2)
    pool_size: int = 4096                  # procedural training materials (seeds 0 ..)
    judge_pool_size: int = 2048            # judge training materials (JUDGE_SEEDS ..)
    eval_pool_size: int = 256              # evaluation materials and prompts (EVAL_SEEDS ..)
    workers: int = 0                       # processes generating the pools, 0 = every core
    source: str = "procedural"             # or an ingested material dataset folder
    batch_vae: int = 32
    crop_vae: int = 0                      # VAE: random windows of this many px (0 = whole tiles); the VAE is fully
                                           # convolutional, and a 128 px window costs an eighth of a 256 px tile
    batch_decoders: int = 32
    batch_unet: int = 128
    batch_judge: int = 64
    lr_vae: float = 5e-4
    lr_decoders: float = 5e-4
    lr_unet: float = 4e-4                  # from scratch; the SD path uses 1e-4 (LoRA) or 1e-5 (full)
    kl_weight: float = 1e-6
    grad_weight: float = 0.5
    spectrum_weight: float = 0.0           # VAE: weight of the spectrum L1 (fine weave periods; trainers.spectrum_l1)
    cfg_dropout: float = 0.1               # share of captions replaced by "" (classifier-free guidance)
    ema_decay: float = 0.999
    warmup: int = 100
    seed: int = 0
    save_every_s: float = 60.0
    log_every: int = 50
    eval_prompts: int = 42                 # generated maps judged at the end (0 = no evaluation)
    eval_size: int = 256
    eval_guidance: tuple[float, ...] = ()  # more guidance scales judged at the end (a sweep; the config's is always)
    eval_steps: int = 0                    # DDIM steps of the evaluation's generations (0 = the model's sample_steps)
    eval_precision: str = "float32"        # arithmetic of the evaluation's generations (sample.PRECISIONS or auto)
    text_cache: str = ""                   # write_text_cache file used instead of the text encoder
    device: str = "auto"

    def __post_init__(self):  # a bad name fails here, not after the training it would have judged
        check_precision(self.eval_precision, "eval_precision")


@dataclass
class Session:
    """What the stages share: the run folder, the model, the text conditioner, the pools."""

    out: Path
    train: TrainConfig
    device: torch.device
    model: TextureModel
    conditioner: object
    pools: dict[str, MaterialPool]


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(name)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise TextureError(f"device {name} requested but CUDA is not available")
    return device


def texture_config(train: TrainConfig) -> TextureConfig:
    config = replace(PRESETS["sd"], base=str(train.base)) if train.base else PRESETS[train.preset]
    if train.base and train.lora_rank >= 0:
        config = replace(config, lora_rank=train.lora_rank)
    return replace(config, resolution=train.resolution) if train.resolution else config


def stages_to_run(train: TrainConfig) -> list[str]:
    stages = list(train.stages) or [s for s in STAGES if not (train.base and s == "vae")]
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        raise TextureError(f"unknown stages {unknown}; known: {', '.join(STAGES)}")
    return stages


# ---------------------------------------------------------------------------------------------
# setup


def setup(out: str | Path, train: TrainConfig, *, resume: bool = False, stages: list[str] | None = None,
          evaluate: bool = True) -> Session:
    """Pools first (forked workers, before CUDA starts), then the conditioner and the model.

    ``stages`` (default: the config's) and ``evaluate`` decide which pools are generated."""
    out = Path(out)
    if (out / "config.json").is_file() and not resume:
        raise TextureError(f"{out} already holds a texture model: pass --resume to continue it, or another --out")
    config = texture_config(train)
    stages = stages_to_run(train) if stages is None else stages
    torch.manual_seed(train.seed)
    print(f"texture training: {json.dumps(asdict(train))}\nmodel: {json.dumps(config.to_dict())}", flush=True)
    started = time.time()
    pools = {}
    if set(stages) & {"vae", "decoders", "unet"}:
        pools["train"] = build_pool(train.pool_size, config.resolution, source=train.source, workers=train.workers or None)
    if "judge" in stages:
        pools["judge"] = build_pool(train.judge_pool_size, config.resolution, seed_base=JUDGE_SEEDS,
                                    workers=train.workers or None)
    if evaluate and train.eval_prompts:
        pools["eval"] = build_pool(train.eval_pool_size, config.resolution, seed_base=EVAL_SEEDS,
                                   workers=train.workers or None)
    print(f"pools: {', '.join(f'{k} {len(v)}' for k, v in pools.items())} at {config.resolution} px "
          f"in {time.time() - started:.1f} s", flush=True)
    device = resolve_device(train.device)
    from dresscode.texture.conditioning import make_conditioner

    text = f"sd:{config.base}" if config.base else config.text
    conditioner = make_conditioner(text, device=device, cache=train.text_cache or None)
    if resume and (out / "config.json").is_file():
        model = TextureModel.load(out, device=device)
        if model.config != config:
            raise TextureError(f"{out}: the saved model's config differs from --preset/--base of this run")
    else:
        model = TextureModel.build(config, cross_attention_dim=conditioner.dim, conditioner_spec=conditioner.spec())
    model.conditioner_spec = conditioner.spec()
    for pool in pools.values():
        pool.to(device)
    from dresscode.data.atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "train.json", json.dumps({"train": asdict(train), "model": config.to_dict()}, indent=2))
    return Session(out, train, device, model.to(device), conditioner, pools)


# ---------------------------------------------------------------------------------------------
# the stages


def _generator(session: Session, offset: int) -> torch.Generator:
    return torch.Generator().manual_seed(session.train.seed * 1000 + offset)


def train_vae(session: Session, seconds: float, *, resume: bool) -> dict:
    model, train = session.model, session.train
    pool, gen = session.pools["train"], _generator(session, 1)
    model.vae.requires_grad_(True)

    def step(_):
        maps, _rows = pool.batch(train.batch_vae, gen, crop=train.crop_vae or None)
        return vae_loss(model, maps, kl_weight=train.kl_weight, grad_weight=train.grad_weight,
                        spectrum_weight=train.spectrum_weight)

    spec = LoopSpec("vae", {"vae": model.vae}, train.lr_vae, seconds, train.max_steps, train.warmup,
                    log_every=train.log_every, save_every_s=train.save_every_s)
    summary, _ = run_loop(spec, step, run_dir=session.out, device=session.device, resume=resume,
                          save=lambda mods: model.save(session.out, parts=("vae",)))
    model.scaling_factor = estimate_scaling(model, pool, gen)
    summary["scaling_factor"] = model.scaling_factor
    return summary


@torch.no_grad()
def estimate_scaling(model: TextureModel, pool: MaterialPool, gen: torch.Generator, *, batches: int = 8) -> float:
    """1 / std of the posterior samples (Stable Diffusion's 0.18215 is the same statistic)."""
    model.vae.eval()
    samples = []
    for _ in range(batches):
        maps, _ = pool.batch(16, gen)
        dist = model.vae.encode(maps[:, :3] * 2 - 1).latent_dist
        samples.append(dist.sample().flatten().float())
    return float(1.0 / torch.cat(samples).std().clamp(min=1e-6))


def train_decoders(session: Session, seconds: float, *, resume: bool) -> dict:
    model, train = session.model, session.train
    pool, gen = session.pools["train"], _generator(session, 2)
    model.vae.eval().requires_grad_(False)
    modules = {"normal_decoder": model.normal_decoder, "roughness_decoder": model.roughness_decoder}
    for m in modules.values():
        m.requires_grad_(True)

    def step(_):
        maps, _rows = pool.batch(train.batch_decoders, gen)
        return decoders_loss(model, maps, grad_weight=train.grad_weight)

    spec = LoopSpec("decoders", modules, train.lr_decoders, seconds, train.max_steps, train.warmup,
                    log_every=train.log_every, save_every_s=train.save_every_s)
    summary, _ = run_loop(spec, step, run_dir=session.out, device=session.device, resume=resume,
                          save=lambda mods: model.save(session.out, parts=tuple(modules)))
    return summary


def train_unet(session: Session, seconds: float, *, resume: bool) -> dict:
    model, train = session.model, session.train
    pool = session.pools["train"]
    model.vae.eval().requires_grad_(False)
    started = time.time()
    bank = encode_bank(model, pool)                              # (N * 8, C, h, w) mean / std
    captions = sorted(set(pool.captions))
    states, mask = session.conditioner.encode(captions)          # (U, L, D), (U, L)
    null_states, null_mask = session.conditioner.encode([""])
    width = states.shape[1]
    null_states = torch.nn.functional.pad(null_states, (0, 0, 0, width - null_states.shape[1]))
    null_mask = torch.nn.functional.pad(null_mask, (0, width - null_mask.shape[1]), value=False)
    index = {c: i for i, c in enumerate(captions)}
    caption_row = torch.tensor([index[c] for c in pool.captions], device=session.device)   # pool row -> caption
    print(f"[unet] latent bank {tuple(bank.mean.shape)}, {len(captions)} captions, in {time.time() - started:.1f} s",
          flush=True)
    scheduler = model.noise_scheduler()
    lr = train.lr_unet if not model.config.base else (1e-4 if model.config.lora_rank else 1e-5)
    if not model.config.lora_rank or not model.config.base:
        model.unet.requires_grad_(True)

    def step(_):
        latents, rows = bank.batch(train.batch_unet, model.scaling_factor)
        ids = caption_row[rows.to(session.device)]
        s, m = drop_text(states[ids], mask[ids], null_states, null_mask, train.cfg_dropout)
        return diffusion_loss(model, latents, s, m, scheduler)

    def save(mods):
        replace(model, unet=mods["unet"]).save(session.out, parts=("unet",))

    budget = max(seconds - (time.time() - started), 0.25 * seconds)      # the bank's encoding counts too
    spec = LoopSpec("unet", {"unet": model.unet}, lr, budget, train.max_steps,
                    train.warmup, ema=("unet",), ema_decay=train.ema_decay, log_every=train.log_every,
                    save_every_s=train.save_every_s)
    summary, shipped = run_loop(spec, step, run_dir=session.out, device=session.device, resume=resume, save=save)
    model.unet.load_state_dict(shipped["unet"].state_dict())     # sample with the EMA weights from here on
    return summary


def train_judge_stage(session: Session, seconds: float, *, resume: bool) -> dict:
    from dresscode.texture.judge import judge_accuracy, train_judge

    train = session.train
    judge, summary = train_judge(session.pools["judge"], seconds=seconds, max_steps=train.max_steps or 4000,
                                 batch_size=train.batch_judge, crop=min(128, session.model.config.resolution),
                                 seed=train.seed, log_every=train.log_every * 4)
    if "eval" in session.pools:
        summary["held_out"] = judge_accuracy(judge, session.pools["eval"])
        print(f"[judge] held-out accuracy {summary['held_out']}", flush=True)
    judge.save(session.out / "judge.safetensors", info=summary)
    return summary


RUNNERS = {"vae": train_vae, "decoders": train_decoders, "unet": train_unet, "judge": train_judge_stage}


def run_stage(session: Session, stage: str, seconds: float, *, resume: bool) -> dict:
    """One stage (skipped when resuming and it is done, unless asked for by name)."""
    info = stage_info(session.out, stage)
    explicit = stage in session.train.stages
    if resume and info and info.get("done") and not explicit:
        print(f"[{stage}] done earlier ({info.get('step')} steps): skipped", flush=True)
        return session.model.trained.get(stage, {"skipped": True})
    if stage == "vae" and "unet" in session.model.trained:
        print("[vae] warning: retraining the VAE after the U-Net changes the latents the U-Net learnt", flush=True)
    summary = RUNNERS[stage](session, seconds, resume=resume)
    session.model.trained[stage] = {**summary, "device": str(session.device), "hardware": hardware()}
    session.model.save(session.out, parts=())                    # config.json: scaling factor, summaries
    return summary


def hardware() -> str:
    if torch.cuda.is_available():
        return f"{torch.cuda.get_device_name()} (torch {torch.__version__})"
    return f"{platform.processor() or platform.machine()} CPU (torch {torch.__version__})"


def train(out: str | Path, train_config: TrainConfig, *, resume: bool = False, evaluate: bool = True) -> dict:
    """Setup, every stage in order within the budget, then the evaluation and the model card."""
    session = setup(out, train_config, resume=resume, evaluate=evaluate)
    summaries = {}
    for stage, seconds in stage_seconds(train_config).items():
        summaries[stage] = run_stage(session, stage, seconds, resume=resume)
    if evaluate and train_config.eval_prompts:
        from dresscode.texture.evaluation import evaluate_run

        summaries["metrics"] = evaluate_run(session)
    return summaries


def train_stage(out: str | Path, train_config: TrainConfig, stage: str, seconds: float, *, resume: bool) -> dict:
    """One stage in a session of its own (what an orchestrated run calls per task)."""
    session = setup(out, train_config, resume=resume, stages=[stage], evaluate=False)
    return run_stage(session, stage, seconds, resume=resume)


def evaluate_saved(out: str | Path, train_config: TrainConfig) -> dict:
    """The end-of-run evaluation of the model saved in ``out``."""
    from dresscode.texture.evaluation import evaluate_run

    return evaluate_run(setup(out, train_config, resume=True, stages=[], evaluate=True))


def stage_seconds(train_config: TrainConfig) -> dict[str, float]:
    """The wall-clock budget of each stage to run: --minutes split by the shares."""
    stages = stages_to_run(train_config)
    shares = dict(zip(STAGES, train_config.shares))
    total = sum(shares[s] for s in stages) or 1.0
    return {s: 60.0 * train_config.minutes * shares[s] / total for s in stages}


# ---------------------------------------------------------------------------------------------
# command line


def parse_shares(text: str) -> tuple[float, float, float, float]:
    try:
        shares = tuple(float(x) for x in text.split(","))
    except ValueError:
        shares = ()
    if len(shares) != len(STAGES) or min(shares) < 0 or not sum(shares):
        raise TextureError(f"--shares {text!r}: give {len(STAGES)} non-negative numbers ({','.join(STAGES)})")
    return shares


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dresscode.texture.train", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, help="run folder: the model, train_state/, metrics, model card")
    p.add_argument("--preset", default="small", choices=sorted(k for k in PRESETS if k != "sd"))
    p.add_argument("--base", default="", help="local Stable Diffusion directory (diffusers layout): the SD path")
    p.add_argument("--lora-rank", type=int, default=-1, help="SD path: LoRA rank (0 = full U-Net fine-tuning)")
    p.add_argument("--minutes", type=float, default=5.0, help="training budget of the stages run")
    p.add_argument("--stages", default="", help=f"comma-separated subset of {','.join(STAGES)}")
    p.add_argument("--device", default="auto")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--max-steps", type=int, default=0, help="per stage (0 = until the budget is spent)")
    p.add_argument("--pool-size", type=int, help="procedural training materials")
    p.add_argument("--workers", type=int, default=0, help="pool generator processes (0 = every core)")
    p.add_argument("--source", default="procedural", help="'procedural' or an ingested material dataset folder")
    p.add_argument("--text-cache", default="", help="a --write-text-cache file (no text encoder needed)")
    p.add_argument("--eval-prompts", type=int, help="generated maps judged at the end (0 = none)")
    p.add_argument("--evaluate", action="store_true", help="only evaluate the model saved in --out (metrics.json, "
                   "samples.png, model card), e.g. with --eval-guidance")
    p.add_argument("--eval-steps", type=int, help="DDIM steps of the evaluation's generations (default: the model's)")
    p.add_argument("--eval-precision", help="arithmetic of the evaluation's generations: float32 (default), "
                   "bfloat16 or auto (as dresscode texture computes on this device)")
    p.add_argument("--eval-guidance", default="", help="comma-separated guidance scales also judged at the end")
    p.add_argument("--spectrum-weight", type=float, help="VAE: weight of the spectrum L1 loss (default 0)")
    p.add_argument("--batch-unet", type=int)
    p.add_argument("--batch-vae", type=int)
    p.add_argument("--crop-vae", type=int, help="VAE: train on random windows of this many px (default: whole tiles)")
    p.add_argument("--shares", help="comma-separated shares of --minutes for vae,decoders,unet,judge "
                   f"(default {','.join(str(x) for x in TrainConfig.shares)})")
    p.add_argument("--write-text-cache", type=Path, metavar="FILE",
                   help="write the procedural vocabulary's MiniLM states to FILE and exit")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.write_text_cache:
            from dresscode.texture.conditioning import write_text_cache
            from dresscode.texture.materials import caption_vocabulary

            path = write_text_cache(args.write_text_cache, caption_vocabulary())
            print(f"text cache: {path} ({path.stat().st_size / 1e6:.1f} MB)")
            return 0
        if args.out is None:
            raise TextureError("--out is required")
        options = {"preset": args.preset, "base": args.base, "lora_rank": args.lora_rank, "minutes": args.minutes,
                   "stages": tuple(s for s in args.stages.split(",") if s), "device": args.device,
                   "max_steps": args.max_steps, "workers": args.workers, "source": args.source,
                   "text_cache": args.text_cache}
        if args.pool_size is not None:
            options["pool_size"] = args.pool_size
        if args.eval_prompts is not None:
            options["eval_prompts"] = args.eval_prompts
        if args.eval_guidance:
            options["eval_guidance"] = tuple(float(g) for g in args.eval_guidance.split(","))
        for name in ("eval_steps", "eval_precision", "spectrum_weight", "batch_unet", "batch_vae", "crop_vae"):
            if getattr(args, name) is not None:
                options[name] = getattr(args, name)
        if args.shares:
            options["shares"] = parse_shares(args.shares)
        if args.preset == "tiny":       # CPU-sized pools and batches
            options = {"pool_size": 64, "judge_pool_size": 64, "eval_pool_size": 16, "batch_vae": 8,
                       "batch_decoders": 8, "batch_unet": 16, "batch_judge": 16, "eval_size": 32,
                       "eval_prompts": 4, "log_every": 10, "warmup": 10, **options}
        if args.evaluate:
            metrics = evaluate_saved(args.out, TrainConfig(**options))
            print(json.dumps(metrics.get("adherence", {}), indent=1))
            return 0
        summary = train(args.out, TrainConfig(**options), resume=args.resume)
    except TextureError as err:
        print(f"texture training: error: {err}", file=sys.stderr)
        return 2
    print(json.dumps({k: v for k, v in summary.items() if k != "metrics"}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
