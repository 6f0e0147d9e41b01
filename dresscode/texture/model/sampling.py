"""Generation and editing with a TextureModel: text -> (diffuse, normal, roughness), inpainting, img2img.

All three keep tileability: the U-Net and the decoders are circular, latent masks are taken with
wrap-around, and the mask feathering blurs with wrap-around.

- ``generate``: DDIM from pure noise with classifier-free guidance; one latent, three decoders.
  ``precision``: the U-Net's and decoders' arithmetic (float32, bfloat16, float16, or auto: bfloat16
  on a CPU that computes it natively, float32 elsewhere); the command line uses auto.
- ``inpaint``: blended latent diffusion. Outside the mask, the latent is reset at every step to the
  original's latent noised to that step's level, so the new content is generated in context; at the
  end the decoded maps are composited in pixel space with a weight that is exactly 0 outside the
  mask: unmasked pixels keep their values bit for bit.
- ``img2img``: SDEdit. The (optionally sketched-over) diffuse map is encoded, noised to
  ``strength`` of the schedule and denoised with the prompt; with a mask, composited as inpainting.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F

from dresscode.texture.maps import MaterialMaps, TextureError, unit_normals
from dresscode.texture.model.circular import circular_blur


def _states(conditioner, prompts: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
    """[unconditional rows; conditional rows] states (2B, L, D) and mask (2B, L), padded to one width."""
    cond_s, cond_m = conditioner.encode(list(prompts))
    null_s, null_m = conditioner.encode([""] * len(prompts))
    width = max(cond_s.shape[1], null_s.shape[1])

    def pad(s, m):
        return F.pad(s, (0, 0, 0, width - s.shape[1])), F.pad(m, (0, width - m.shape[1]), value=False)

    (cs, cm), (ns, nm) = pad(cond_s, cond_m), pad(null_s, null_m)
    return torch.cat([ns, cs]), torch.cat([nm, cm])


@torch.no_grad()
def denoise(model, conditioner, prompts: Sequence[str], latents: torch.Tensor, *, steps: int, guidance: float,
            start: int = 0, known: torch.Tensor | None = None, free: torch.Tensor | None = None,
            generator: torch.Generator | None = None, solver: str = "ddim") -> torch.Tensor:
    """Run sampler steps ``start`` .. ``steps`` - 1 on ``latents`` (B, C, h, w) with guidance
    (``solver``: ``TextureModel.sampler``'s, DDIM by default).

    known / free: inpainting. ``known`` (B, C, h, w) clean latents of the original, ``free``
    (B, 1, h, w) 1 where new content is generated; elsewhere the latent follows ``known`` noised to
    the current level.
    """
    device = latents.device
    sampler = model.sampler(solver)
    sampler.set_timesteps(steps, device=device)
    timesteps = sampler.timesteps[start:]
    states, mask = _states(conditioner, prompts)
    states, mask = states.to(device), mask.to(device)
    noise = None if known is None else torch.randn(known.shape, generator=generator, device="cpu").to(device)
    for i, t in enumerate(timesteps):
        pred = model.unet(torch.cat([latents, latents]), t.expand(2 * latents.shape[0]),
                          encoder_hidden_states=states, encoder_attention_mask=mask).sample.float()  # (2B, C, h, w)
        uncond, cond = pred.chunk(2)
        pred = uncond + guidance * (cond - uncond)                     # classifier-free guidance
        latents = sampler.step(pred, t, latents).prev_sample
        if known is not None:
            if i + 1 < len(timesteps):                                  # the original at the next noise level
                reference = sampler.add_noise(known, noise, timesteps[i + 1:i + 2].expand(known.shape[0]))
            else:
                reference = known
            latents = free * latents + (1 - free) * reference
    return latents


def _check_size(model, size: tuple[int, int]) -> None:
    stride = model.stride
    if size[0] % stride or size[1] % stride:
        raise TextureError(f"texture size {size[0]}x{size[1]}: must be a multiple of {stride} px for this model")


def _noise(model, count: int, size: tuple[int, int], generator: torch.Generator) -> torch.Tensor:
    f = model.vae_stride
    shape = (count, model.latent_channels, size[0] // f, size[1] // f)
    return torch.randn(shape, generator=generator).to(model.device)


def to_materials(decoded: dict[str, torch.Tensor], prompts: Sequence[str], *, meta: dict | None = None) -> list[MaterialMaps]:
    """Decoder outputs (B, C, H, W) -> MaterialMaps (labels read from the prompt)."""
    from dresscode.texture.procedural.materials import parse_prompt

    out = []
    for k, prompt in enumerate(prompts):
        family, colour = parse_prompt(prompt)
        out.append(MaterialMaps(decoded["diffuse"][k].permute(1, 2, 0).float().cpu().numpy(),
                                unit_normals(decoded["normal"][k].permute(1, 2, 0).float().cpu().numpy()),
                                decoded["roughness"][k, 0].float().cpu().numpy(), None, caption=prompt,
                                family=family or "", colour=colour or "", meta=dict(meta or {})))
    return out


PRECISIONS = {"float32": None, "bfloat16": torch.bfloat16, "float16": torch.float16}


def native_bfloat16(device: torch.device) -> bool:
    """Whether ``device`` computes bfloat16 natively: a CUDA card that supports it, or a CPU with AVX-512 BF16
    or AMX (where oneDNN runs it; elsewhere bfloat16 is emulated and slower than float32)."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    try:
        return device.type == "cpu" and bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def check_precision(precision: str, what: str = "precision") -> str:
    """``precision`` if it is "auto" or a PRECISIONS name, else a TextureError naming ``what`` (the setting)."""
    if precision != "auto" and precision not in PRECISIONS:
        raise TextureError(f"{what} {precision!r}: choose auto or one of {', '.join(PRECISIONS)}")
    return precision


def resolve_precision(device: torch.device, precision: str = "auto") -> str:
    """"auto" -> bfloat16 on a CPU that computes it natively, else float32; other names are checked.

    Measured (the model card): on a 2-core AVX-512 BF16 CPU a 512 x 512 set took 12.6 s in bfloat16 against
    19.8 s in float32; on an H100 the same small model took 1.35 s against 0.76 s. There each kernel is small and
    the time goes to launches, which autocast's casts add to, so CUDA stays in float32 unless asked."""
    if check_precision(precision) == "auto":
        return "bfloat16" if device.type == "cpu" and native_bfloat16(device) else "float32"
    return precision


def autocast(device: torch.device, precision: str):
    """The U-Net's and the decoders' arithmetic in ``precision`` (the scheduler's stays float32). bfloat16
    judged the same families and colours of the 42 evaluation prompts as float32 (see the model card)."""
    dtype = PRECISIONS[resolve_precision(device, precision)]
    return torch.autocast(device.type, dtype=dtype, enabled=dtype is not None)


@torch.no_grad()
def generate(model, conditioner, prompts: Sequence[str], *, size: int | tuple[int, int] = 512, steps: int | None = None,
             guidance: float | None = None, seed: int = 0, batch_size: int = 4,
             precision: str = "float32", solver: str = "ddim") -> list[MaterialMaps]:
    """One tileable material per prompt (``precision``: see ``autocast``; ``solver``: ddim or dpm++)."""
    size = (size, size) if isinstance(size, int) else tuple(size)
    _check_size(model, size)
    steps, guidance = steps or model.config.sample_steps, model.config.guidance if guidance is None else guidance
    precision = resolve_precision(model.device, precision)
    out = []
    for start in range(0, len(prompts), batch_size):
        chunk = list(prompts[start:start + batch_size])
        generator = torch.Generator().manual_seed(seed + start)
        latents = _noise(model, len(chunk), size, generator)
        latents = latents * model.sampler(solver).init_noise_sigma
        with autocast(model.device, precision):
            latents = denoise(model, conditioner, chunk, latents, steps=steps, guidance=guidance, generator=generator,
                              solver=solver)
            decoded = model.decode(latents)
        out += to_materials(decoded, chunk, meta={"seed": seed + start, "steps": steps, "guidance": guidance,
                                                  "solver": solver, "size": list(size), "precision": precision})
    return out


def _pixel_tensor(material: MaterialMaps, device) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(material.diffuse.transpose(2, 0, 1)))[None].float().to(device)


def _mask_tensor(mask: np.ndarray, size: tuple[int, int]) -> torch.Tensor:
    """(h, w) or (h, w, C) mask image (white = edit) -> (1, 1, H, W) {0, 1} at the material's size."""
    m = np.asarray(mask, dtype=np.float32)
    m = m[..., :3].mean(-1) if m.ndim == 3 else m
    t = torch.from_numpy(m)[None, None]
    if t.shape[-2:] != size:
        t = F.interpolate(t, size=size, mode="nearest")
    return (t > 0.5).float()


def composite(original: MaterialMaps, edited: MaterialMaps, weight: np.ndarray) -> MaterialMaps:
    """weight (H, W) in [0, 1], 0 = keep the original pixel exactly."""
    w = weight[..., None]
    keep = weight <= 0

    def mix(a, b, w_):
        out = w_ * b + (1 - w_) * a
        return np.where(keep[..., None] if a.ndim == 3 else keep, a, out).astype(np.float32)

    normal = mix(original.normal, edited.normal, w)
    normal[~keep] = unit_normals(normal[~keep])
    return MaterialMaps(mix(original.diffuse, edited.diffuse, w), normal,
                        mix(original.roughness, edited.roughness, weight), None, caption=edited.caption,
                        family=edited.family, colour=edited.colour,
                        meta={**original.meta, **edited.meta, "edited_from": original.caption})


def feather(mask: torch.Tensor, pixels: float) -> np.ndarray:
    """(1, 1, H, W) {0, 1} -> (H, W) weight: 1 deep inside, ramping to 0 at the mask border, 0 outside."""
    blurred = circular_blur(mask, pixels)
    return (mask * (2 * blurred - 1).clamp(0, 1))[0, 0].cpu().numpy() if pixels > 0 else mask[0, 0].cpu().numpy()


def _latent_mask(mask: torch.Tensor, stride: int) -> torch.Tensor:
    """Pixel mask (1, 1, H, W) -> latent mask (1, 1, H/f, W/f): any edited pixel frees its latent,
    dilated by one latent pixel with wrap-around (room to blend)."""
    m = F.max_pool2d(mask, stride)
    return F.max_pool2d(F.pad(m, (1, 1, 1, 1), mode="circular"), 3, stride=1)


@torch.no_grad()
def inpaint(model, conditioner, material: MaterialMaps, mask: np.ndarray, prompt: str, *, steps: int | None = None,
            guidance: float | None = None, seed: int = 0, feather_px: float = 3.0,
            precision: str = "float32") -> MaterialMaps:
    """Regenerate the masked part of ``material`` (mask: white = regenerate) following ``prompt``."""
    return img2img(model, conditioner, material, prompt, strength=1.0, mask=mask, steps=steps, guidance=guidance,
                   seed=seed, feather_px=feather_px, precision=precision)


def apply_sketch(diffuse: np.ndarray, sketch: np.ndarray) -> np.ndarray:
    """Paint a sketch over a diffuse map: RGBA sketches by their alpha, RGB ones where not near-white."""
    s = np.asarray(sketch, dtype=np.float32)
    if s.shape[:2] != diffuse.shape[:2]:
        from dresscode.texture.data.ingest import resize_periodic

        s = resize_periodic(s, diffuse.shape[0]) if diffuse.shape[0] == diffuse.shape[1] else s
    if s.ndim == 2:
        s = np.repeat(s[..., None], 3, -1)
    alpha = s[..., 3:4] if s.shape[-1] == 4 else (s[..., :3].min(-1, keepdims=True) < 0.95).astype(np.float32)
    return (alpha * s[..., :3] + (1 - alpha) * diffuse).astype(np.float32)


@torch.no_grad()
def img2img(model, conditioner, material: MaterialMaps, prompt: str, *, strength: float = 0.6,
            sketch: np.ndarray | None = None, mask: np.ndarray | None = None, steps: int | None = None,
            guidance: float | None = None, seed: int = 0, feather_px: float = 3.0,
            precision: str = "float32") -> MaterialMaps:
    """Re-draw ``material`` (with ``sketch`` painted over its diffuse first) following ``prompt``.

    strength: the share of the schedule re-run (0 = unchanged, 1 = from pure noise).
    mask: only the white part changes (the rest is kept exactly).
    """
    if not 0.0 < strength <= 1.0:
        raise TextureError(f"strength must be in (0, 1], got {strength}")
    size = material.size
    _check_size(model, size)
    steps, guidance = steps or model.config.sample_steps, model.config.guidance if guidance is None else guidance
    device = model.device
    precision = resolve_precision(device, precision)
    generator = torch.Generator().manual_seed(seed)
    init = material if sketch is None else MaterialMaps(apply_sketch(material.diffuse, sketch), material.normal,
                                                         material.roughness, material.height)
    clean = model.encode(_pixel_tensor(init, device))                         # (1, C, h, w)
    sampler = model.sampler()
    sampler.set_timesteps(steps, device=device)
    start = min(round(steps * (1 - strength)), steps - 1)
    noise = torch.randn(clean.shape, generator=generator).to(device)
    t0 = sampler.timesteps[start:start + 1]
    latents = noise * sampler.init_noise_sigma if strength >= 1.0 else sampler.add_noise(clean, noise, t0)
    pixel_mask = None if mask is None else _mask_tensor(mask, size).to(device)
    free = None if pixel_mask is None else _latent_mask(pixel_mask, model.vae_stride)
    with autocast(device, precision):
        latents = denoise(model, conditioner, [prompt], latents, steps=steps, guidance=guidance, start=start,
                          known=None if free is None else clean, free=free, generator=generator)
        decoded = model.decode(latents)
    edited = to_materials(decoded, [prompt], meta={"seed": seed, "strength": strength, "steps": steps,
                                                   "guidance": guidance, "precision": precision})[0]
    if pixel_mask is None:
        return edited
    return composite(material, edited, feather(pixel_mask, feather_px))
