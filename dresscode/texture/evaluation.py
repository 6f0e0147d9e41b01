"""The evaluation at the end of a training run, and the model card.

Measured on held-out procedural materials (``data.EVAL_SEEDS``):
- reconstruction through the shared latent: diffuse PSNR, normal angular error, roughness MAE;
- generation from the held-out captions: seam ratios of the generated diffuse / normal / roughness
  maps, against two baselines measured in the same run (the same model with its circular padding
  switched back to zeros, and random crops of non-periodic photographs);
- prompt adherence: family and colour accuracy of the generated maps by the judge, next to the
  judge's accuracy on the real held-out materials (its ceiling).

Writes ``metrics.json``, ``samples.png`` (generated maps, tiled 2 x 2) and ``model_card.md``.
"""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from dresscode.texture.data import split_maps


def _reconstructions(model, pool, count: int, batch_size: int):
    """(the pool's maps split into parts, the VAE's encode-decode of their diffuse) per batch of the first ``count``."""
    for start in range(0, min(count, len(pool)), batch_size):
        parts = split_maps(pool.maps[start:start + batch_size].float().to(model.device))
        yield parts, model.decode(model.encode(parts["diffuse"]))


@torch.no_grad()
def reconstruction_metrics(model, pool, *, count: int = 64, batch_size: int = 16) -> dict[str, float]:
    """Diffuse PSNR, normal angle and roughness MAE through the shared latent, each beside the baseline that
    knows nothing of the detail: a flat normal map (0, 0, 1), and each material's own median roughness (the best
    constant under an absolute error)."""
    psnr, angle, flat, rough, level = [], [], [], [], []
    for parts, out in _reconstructions(model, pool, count, batch_size):
        mse = ((out["diffuse"] - parts["diffuse"]) ** 2).mean(dim=(1, 2, 3))
        psnr += (-10 * torch.log10(mse.clamp(min=1e-10))).tolist()
        cos = (out["normal"] * parts["normal"]).sum(1).clamp(-1, 1)
        angle += torch.rad2deg(torch.acos(cos)).mean(dim=(1, 2)).tolist()
        flat += torch.rad2deg(torch.acos(parts["normal"][:, 2].clamp(-1, 1))).mean(dim=(1, 2)).tolist()
        target = parts["roughness"]
        rough += (out["roughness"] - target).abs().mean(dim=(1, 2, 3)).tolist()
        median = target.flatten(1).median(dim=1).values[:, None, None, None]
        level += (target - median).abs().mean(dim=(1, 2, 3)).tolist()
    return {"diffuse_psnr_db": float(np.mean(psnr)), "normal_angle_deg": float(np.mean(angle)),
            "normal_angle_flat_map_deg": float(np.mean(flat)), "roughness_mae": float(np.mean(rough)),
            "roughness_mae_own_median": float(np.mean(level)), "count": len(psnr)}


@torch.no_grad()
def judged_reconstructions(model, judge, pool, *, count: int = 128, batch_size: int = 16) -> dict[str, float]:
    """The judge on the VAE's reconstructions of held-out materials: the most a U-Net generating in this
    latent space can score (a VAE that blurs the weave away caps family accuracy, whatever the U-Net does)."""
    from dresscode.evaluate.texture_metrics import prompt_adherence

    maps = [m.permute(1, 2, 0).cpu().numpy() for _, out in _reconstructions(model, pool, count, batch_size)
            for m in out["diffuse"].clamp(0, 1)]
    return prompt_adherence(judge, maps, pool.families[:len(maps)], pool.colours[:len(maps)])


def _seams(materials) -> dict:
    from dresscode.evaluate.texture_metrics import material_seam_ratios, summarise

    ratios = [material_seam_ratios(m) for m in materials]
    return {key: summarise(r[key] for r in ratios) for key in ("diffuse", "normal", "roughness", "all")}


def evaluate_model(model, conditioner, judge, pool, *, prompts: int = 42, size: int = 256, steps: int | None = None,
                   baseline_prompts: int = 8, seed: int = 0, guidances: tuple[float, ...] = (),
                   precision: str = "float32") -> tuple[dict, list]:
    """The metrics dict and the generated materials (see the module docstring). ``guidances``: more
    classifier-free guidance scales at which the same prompts are generated and judged (a sweep);
    ``precision``: the generations' arithmetic (``sample.generate``), recorded under ``generation``."""
    from dresscode.evaluate.texture_metrics import prompt_adherence, untiled_baseline
    from dresscode.texture.circular import make_zero_padded
    from dresscode.texture.judge import judge_accuracy
    from dresscode.texture.sample import generate, resolve_precision

    model.eval()
    precision = resolve_precision(model.device, precision)
    # round-robin over the families: every family is judged, as evenly as the pool allows
    by_family: dict[str, list[int]] = {}
    for i, family in enumerate(pool.families):
        by_family.setdefault(family, []).append(i)
    rows: list[int] = []
    k = 0
    while len(rows) < prompts and any(k < len(v) for v in by_family.values()):
        rows += [v[k] for _, v in sorted(by_family.items()) if k < len(v)]
        k += 1
    rows = rows[:prompts]
    captions = [pool.captions[i] for i in rows]
    started = time.time()
    generated = generate(model, conditioner, captions, size=size, steps=steps, seed=seed, batch_size=8,
                         precision=precision)
    seconds = time.time() - started
    metrics = {"reconstruction": reconstruction_metrics(model, pool),
               "generation": {"prompts": len(captions), "size": size, "steps": steps or model.config.sample_steps,
                              "precision": precision, "seconds_per_material": seconds / max(len(captions), 1)},
               "tileability": {"generated": _seams(generated)}}
    zero = copy.deepcopy(model)
    for module in zero.parts.values():
        make_zero_padded(module)
    flat = generate(zero, conditioner, captions[:baseline_prompts], size=size, steps=steps, seed=seed, batch_size=8,
                    precision=precision)
    metrics["tileability"]["zero_padded_same_model"] = _seams(flat)
    metrics["tileability"]["untiled_photo_crops"] = untiled_baseline(size, 32, seed=seed)
    if judge is not None:
        def adherence_of(materials):
            return prompt_adherence(judge, [m.diffuse for m in materials], [pool.families[i] for i in rows],
                                    [pool.colours[i] for i in rows])

        metrics["adherence"] = {"generated": adherence_of(generated), "judge_on_real_held_out": judge_accuracy(judge, pool),
                                "judge_on_vae_reconstructions": judged_reconstructions(model, judge, pool),
                                "guidance": model.config.guidance}
        sweep = {str(g): adherence_of(generate(model, conditioner, captions, size=size, steps=steps, seed=seed,
                                         batch_size=8, guidance=g, precision=precision)) for g in guidances}
        if sweep:
            metrics["adherence"]["by_guidance"] = sweep
    return metrics, generated


def samples_sheet(materials, *, columns: int = 6, tile: int = 2) -> np.ndarray:
    """(rows * 2 S', columns * S', 3) uint8: each material's diffuse over its normal map, tiled."""
    from dresscode.texture.maps import encode_normal

    cells = []
    for m in materials:
        d = np.tile(m.diffuse, (tile, tile, 1))
        n = np.tile(encode_normal(m.normal), (tile, tile, 1))
        cells.append(np.concatenate([d, n], axis=0))
    while len(cells) % columns:
        cells.append(np.ones_like(cells[0]))
    rows = [np.concatenate(cells[i:i + columns], axis=1) for i in range(0, len(cells), columns)]
    return (np.clip(np.concatenate(rows, axis=0), 0, 1) * 255 + 0.5).astype(np.uint8)


def evaluate_run(session) -> dict:
    """Evaluate a training Session's model; write metrics.json, samples.png, model_card.md."""
    from dresscode.data.atomic import atomic_write_text, atomic_write_with
    from dresscode.texture.judge import Judge

    judge_path = session.out / "judge.safetensors"
    judge = Judge.load(judge_path, device=session.device) if judge_path.is_file() else None
    metrics, generated = evaluate_model(session.model, session.conditioner, judge, session.pools["eval"],
                                        prompts=session.train.eval_prompts, size=session.train.eval_size,
                                        seed=session.train.seed, guidances=session.train.eval_guidance,
                                        steps=session.train.eval_steps or None,
                                        precision=session.train.eval_precision)
    metrics["hardware"] = {"device": str(session.device), "name": _device_name(session.device)}
    atomic_write_text(session.out / "metrics.json", json.dumps(metrics, indent=2))
    try:
        from PIL import Image
    except ImportError:
        print("samples.png skipped: Pillow is not installed", flush=True)
    else:
        sheet = Image.fromarray(samples_sheet(generated[:12])).quantize(256, method=Image.Quantize.MEDIANCUT)
        # 256 colours, dithered: a third of the bytes (6.2 MB -> 2.1 MB for the 1/4-grid model's sheet), which ships
        atomic_write_with(session.out / "samples.png", lambda p: sheet.save(p, format="PNG", optimize=True))
    session.model.trained["metrics"] = metrics
    session.model.save(session.out, parts=())
    write_model_card(session.out, session.model, metrics)
    print(f"metrics: {json.dumps(headline(metrics))}", flush=True)
    return metrics


def _device_name(device: torch.device) -> str:
    return torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"


def headline(metrics: dict) -> dict:
    """The few numbers a reader wants first."""
    tile = metrics.get("tileability", {})
    out = {"seam_ratio_generated_mean": tile.get("generated", {}).get("all", {}).get("mean"),
           "seam_ratio_zero_padded_mean": tile.get("zero_padded_same_model", {}).get("all", {}).get("mean"),
           "seam_ratio_untiled_photos_median": tile.get("untiled_photo_crops", {}).get("median")}
    if "adherence" in metrics:
        out.update({"family_accuracy": metrics["adherence"]["generated"]["family_accuracy"],
                    "colour_accuracy": metrics["adherence"]["generated"]["colour_accuracy"],
                    "judge_ceiling_family": metrics["adherence"]["judge_on_real_held_out"]["family_accuracy"]})
    out.update({k: metrics.get("reconstruction", {}).get(k) for k in ("diffuse_psnr_db", "normal_angle_deg",
                                                                       "normal_angle_flat_map_deg")})
    return {k: (round(v, 4) if isinstance(v, float) and math.isfinite(v) else v) for k, v in out.items()}


def family_table(adherence: dict) -> list[str]:
    """Markdown lines: per prompted family, the judge's verdict on the generated maps beside its accuracy on the
    real held-out maps and on their VAE reconstructions (what the latent space leaves the U-Net to find)."""
    generated = adherence.get("generated", {}).get("by_family")
    if not generated:
        return []
    real = adherence.get("judge_on_real_held_out", {}).get("by_family", {})
    recon = adherence.get("judge_on_vae_reconstructions", {}).get("by_family", {})

    def pct(row: dict | None, key: str) -> str:
        value = (row or {}).get(key)
        return "" if value is None or not math.isfinite(value) else f"{100 * value:.0f}%"

    lines = ["## Prompt adherence by family", "",
             "| family | prompts | family | colour | judged instead | judge on real | judge on VAE recon. |",
             "|---|---|---|---|---|---|---|"]
    for family, row in generated.items():
        instead = ", ".join(f"{k} {v}" for k, v in row.get("seen_as", {}).items())
        lines.append(f"| {family} | {row['count']} | {pct(row, 'family_accuracy')} | {pct(row, 'colour_accuracy')} | "
                     f"{instead} | {pct(real.get(family), 'family_accuracy')} | "
                     f"{pct(recon.get(family), 'family_accuracy')} |")
    return lines + [""]


def write_model_card(directory: Path, model, metrics: dict) -> Path:
    from dresscode.data.atomic import atomic_write_text

    config = json.loads((Path(directory) / "config.json").read_text())
    parts = config.get("parts", {})
    sizes = {name: (Path(directory) / p["file"]).stat().st_size / 1e6 for name, p in parts.items()
             if (Path(directory) / p["file"]).is_file()}
    trained = {k: v for k, v in model.trained.items() if k != "metrics"}
    settings = config.get("config", {})
    encoder = config.get("conditioner", {}).get("encoder", config.get("conditioner"))
    lines = [
        "# DressCode tileable PBR texture model", "",
        ("Text -> tileable diffuse, normal (OpenGL, Y+) and roughness maps: a latent diffusion U-Net (diffusers "
         "`UNet2DConditionModel`) over an `AutoencoderKL` latent, decoded by three VAE decoders; every convolution "
         "circular (forward override), so maps tile."), "",
        "## Data", "",
        ("The project's procedural material library (`dresscode.texture.materials`: 14 fabric families x 16 colours), "
         "generated on the fly from seeds; the judge trains on a disjoint seed range, evaluation uses a third."), "",
        "## Config", "", "| field | value |", "|---|---|"]
    lines += [f"| {k} | `{json.dumps(v)}` |" for k, v in settings.items()]
    lines += ["", f"Text conditioner: `{json.dumps(encoder)[:200]}`", "",
              "## Weights", "", "| part | parameters | file | MB |", "|---|---|---|---|"]
    lines += [f"| {n} | {p['parameters']:,} | {p['file']} | {sizes.get(n, 0):.1f} |" for n, p in parts.items()]
    lines += ["", "## Training", "", "| stage | steps | seconds | first loss | final loss | device |", "|---|---|---|---|---|---|"]
    lines += [f"| {s} | {t.get('steps')} | {t.get('seconds')} | {t.get('first_loss')} | {t.get('final_loss')} | "
              f"{t.get('hardware', t.get('device', ''))} |" for s, t in trained.items()]
    lines += ["", "## Metrics", "", "```json", json.dumps(headline(metrics), indent=1), "```", "",
              ("Full numbers: `metrics.json`. Seam ratio: wrap-around seam gradient energy / interior gradient "
               "energy (1.0 = seamless); baselines measured in the same run."), ""]
    lines += family_table(metrics.get("adherence", {}))
    atomic_write_text(Path(directory) / "model_card.md", "\n".join(lines))
    return Path(directory) / "model_card.md"
