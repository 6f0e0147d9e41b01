"""``dresscode texture``: generate or edit a tileable PBR material; ``dresscode train texture``.

    dresscode texture "navy blue denim twill" --out DIR [--size PX] [--model DIR] [--seed S] [--exr] [--tx]
    dresscode texture edit DIR --mask MASK.png "red floral print" --out DIR2       (inpainting)
    dresscode texture edit DIR --sketch SKETCH.png "red floral print" --out DIR2   (sketch-guided img2img)
    dresscode train texture --out RUN_DIR [--minutes 5] [--base SD_DIR] [--resume] [--batch-unet 64 ...]

``--model`` defaults to $DRESSCODE_TEXTURE_MODEL, else the shipped ``models/texture-small``; with no
trained model there (or ``--model procedural``) a prompt is drawn by the procedural library instead
(family and colour read from its words). The training command takes the options of ``python -m
dresscode.texture.train`` (one per ``TrainConfig`` field) and runs the ``train_texture`` flow through
``dresscode.orchestrate``; ``--no-orchestrator`` trains in-process.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from dresscode.configargs import defer_arguments
from dresscode.orchestrate import add_orchestrator_option, run
from dresscode.texture.maker import SIZE_HELP, MaterialMaker
from dresscode.texture.maps import TextureError



class _IntermixedParser(argparse.ArgumentParser):
    """Lets the prompt follow options (``texture edit DIR --mask M "PROMPT" --out D``): argparse's
    plain parser takes one run of positionals only. Installed on the ``texture`` sub-parser."""

    _inner = False

    def parse_known_args(self, args=None, namespace=None):
        if self._inner:
            return super().parse_known_args(args, namespace)
        self._inner = True
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self._inner = False


def add_texture_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "texture", help="generate (or edit) a tileable PBR material from text",
        description="Write DIR/diffuse.png, normal.png (OpenGL, Y+), roughness.png, preview.png (tiled 3x3) and "
        "material.json; --exr adds float height/normal EXR, --tx mipmapped .tx files. 'texture edit DIR' re-draws "
        "the white part of --mask (inpainting) or follows --sketch (img2img) with the prompt; maps stay tileable.")
    p.__class__ = _IntermixedParser
    p.add_argument("words", nargs="+", metavar="PROMPT", help='"PROMPT", or: edit DIR "PROMPT"')
    p.add_argument("--out", required=True, type=Path, metavar="DIR")
    p.add_argument("--size", type=int, default=None, help=SIZE_HELP)
    p.add_argument("--model", help="model folder, or 'procedural' (default: the shipped models/texture-small)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, help="DDIM steps (default: the model's)")
    p.add_argument("--guidance", type=float, help="classifier-free guidance scale (default: the model's)")
    # the names of sampling.PRECISIONS, spelled out: the parser is built without importing torch
    p.add_argument("--precision", default="auto", choices=["auto", "float32", "bfloat16", "float16"],
                   help="U-Net and decoder arithmetic (default auto: bfloat16 on a CPU that computes it natively, "
                   "float32 on CUDA, where it measured faster)")
    p.add_argument("--mask", type=Path, help="edit: PNG whose white part is re-drawn")
    p.add_argument("--sketch", type=Path, help="edit: PNG painted over the diffuse map first (RGBA or on white)")
    p.add_argument("--strength", type=float, default=0.6, help="edit with --sketch: share of the schedule re-run")
    p.add_argument("--exr", action="store_true", help="also write height.exr and normal.exr (float)")
    p.add_argument("--tx", action="store_true", help="also write mipmapped .tx textures (OpenImageIO)")
    p.add_argument("--device", default="auto")
    p.set_defaults(func=cmd_texture)
    return p


def cmd_texture(args: argparse.Namespace) -> int:
    from dresscode.generate.prompts import check_prompt
    from dresscode.texture.export import read_image, read_material, write_material

    words = list(args.words)
    started = time.time()
    if words[0] == "edit":
        if len(words) < 3:
            raise TextureError('texture edit: usage: dresscode texture edit DIR --mask MASK.png "PROMPT" --out DIR2')
        source, prompt = Path(words[1]), check_prompt(" ".join(words[2:]))
        if not (args.mask or args.sketch):
            raise TextureError("texture edit: give --mask (inpainting) and/or --sketch (img2img)")
        for path in (args.mask, args.sketch):
            if path is not None and not path.is_file():
                raise TextureError(f"{path}: no such image")
        maker = MaterialMaker.load(args.model, device=args.device, quiet=True)
        if maker.model is None:
            raise TextureError("texture edit needs a trained texture model (--model DIR)")
        original = read_material(source)
        model, conditioner, model_dir = maker.model, maker.conditioner, maker.model_dir
        from dresscode.texture.model.sampling import img2img, inpaint

        mask = read_image(args.mask) if args.mask else None
        if args.sketch:
            material = img2img(model, conditioner, original, prompt, strength=args.strength, sketch=read_image(args.sketch),
                               mask=mask, steps=args.steps, guidance=args.guidance, seed=args.seed,
                               precision=args.precision)
        else:
            material = inpaint(model, conditioner, original, mask, prompt, steps=args.steps, guidance=args.guidance,
                               seed=args.seed, precision=args.precision)
        info = {"prompt": prompt, "edited_from": str(source), "model": str(model_dir), "seed": args.seed}
    else:
        prompt = check_prompt(" ".join(words))
        maker = MaterialMaker.load(args.model, device=args.device)
        material = maker.make(prompt, size=args.size, seed=args.seed, steps=args.steps, guidance=args.guidance,
                              precision=args.precision)
        source = maker.source
        info = {"prompt": prompt, "model": source, "seed": args.seed}
    if "precision" in material.meta:
        info["precision"] = material.meta["precision"]
    info["seconds"] = round(time.time() - started, 2)
    files = write_material(args.out, material, exr=args.exr, tx=args.tx, info=info)
    print(f"material: {args.out} ({', '.join(files.values())}) in {info['seconds']} s")
    return 0


# ---------------------------------------------------------------------------------------------
# dresscode train texture


def add_train_texture_parser(train_subparsers) -> argparse.ArgumentParser:
    """``texture`` under the ``train`` command's sub-parsers: the options of ``python -m dresscode.texture.train``
    (added when the command runs, so that building the parser imports no torch) and ``--no-orchestrator``."""
    p = train_subparsers.add_parser(
        "texture", help="train the tileable PBR texture model",
        description="Train the VAE, the normal and roughness decoders, the U-Net and the adherence judge on the "
        "procedural library (generated on the fly) for --minutes; --resume continues RUN_DIR; --base trains from a "
        "local Stable Diffusion directory (LoRA by default). The default preset is the shipped model's "
        "architecture; the tiny preset also shrinks the pools and batches to CPU size.")
    defer_arguments(p, _train_texture_arguments)
    p.set_defaults(func=cmd_train_texture)
    return p


def _train_texture_arguments(p: argparse.ArgumentParser) -> None:
    from dresscode.texture.train.config import add_train_arguments

    add_train_arguments(p)
    add_orchestrator_option(p)


def cmd_train_texture(args: argparse.Namespace) -> int:
    from dresscode.texture.evaluation.report import headline
    from dresscode.texture.train.config import config_from_args
    from dresscode.texture.train.stages import train

    config = config_from_args(args)
    summary = run("train_texture", train, args.out, config, resume=args.resume, orchestrator=not args.no_orchestrator)
    metrics = summary.get("metrics", {})
    print(f"texture model: {args.out}")
    for key, value in (headline(metrics) if metrics else {}).items():
        print(f"  {key}: {value}")
    return 0
