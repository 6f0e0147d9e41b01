"""Losses of the three texture trainers, the latent bank, and the loop they share.

- VAE: L1 reconstruction of the diffuse map + L1 of its wrap-around gradients (sharpness without a
  perceptual network, which would need downloaded weights) + a small KL term (SD uses 1e-6).
- Extra decoders: on the frozen encoder's latents; normal: L1 + (1 - cosine) + gradient L1;
  roughness: L1 + gradient L1.
- U-Net: the epsilon- or v-prediction MSE of latent diffusion, text dropped for classifier-free
  guidance.

``run_loop`` runs one stage for a wall-clock budget: AdamW, linear warm-up then a cosine decay over
the stage's total seconds (resumed runs continue the schedule), gradient clipping, bf16 autocast on
CUDA, optional EMA, progress lines, and a checkpoint (``checkpoint.save_train_state`` + the caller's
``save``) every ``save_every_s`` and at the end.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import nn

from dresscode.texture.checkpoint import load_train_state, save_train_state
from dresscode.texture.data import dihedral, roll_batch, split_maps


def _randn(shape, *, like: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
    if generator is None:
        return torch.randn(shape, device=like.device, dtype=like.dtype)
    return torch.randn(shape, generator=generator, device=generator.device).to(like.device, like.dtype)


def gradient_l1(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean L1 between the wrap-around x/y finite differences of two (B, C, H, W) images."""
    def grads(x):
        return x - torch.roll(x, 1, dims=-1), x - torch.roll(x, 1, dims=-2)
    (px, py), (tx, ty) = grads(pred), grads(target)
    return 0.5 * ((px - tx).abs().mean() + (py - ty).abs().mean())


# ---------------------------------------------------------------------------------------------
# losses: each takes (model, batch, ...) and returns (loss, {name: float-able tensor})


def spectrum_l1(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean L1 between the 2D spectra (orthonormal FFT) of two (B, C, H, W) images: every frequency's
    error counts alike, so losing a weave's fine period costs as much as a colour shift (pixel L1 hardly
    notices a blur: the fine detail holds little of the energy). The FFT is periodic, like the maps."""
    return (torch.fft.rfft2(pred, norm="ortho") - torch.fft.rfft2(target, norm="ortho")).abs().mean()


def vae_loss(model, maps: torch.Tensor, *, kl_weight: float = 1e-6, grad_weight: float = 0.5,
             spectrum_weight: float = 0.0, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
    x = split_maps(maps)["diffuse"] * 2 - 1                                     # (B, 3, H, W) in [-1, 1]
    posterior = model.vae.encode(x).latent_dist
    z = posterior.mean + posterior.std * _randn(posterior.mean.shape, like=posterior.mean, generator=generator)
    recon = model.vae.decode(z).sample                                          # (B, 3, H, W)
    l1 = (recon.float() - x).abs().mean()
    grad = gradient_l1(recon.float(), x)
    kl = posterior.kl().mean() / x[0].numel()                                   # per pixel, like the L1
    # LDM's weighting: summed reconstruction + kl_weight * summed KL, both divided here by the pixel count
    loss, logs = l1 + grad_weight * grad + kl_weight * kl, {"l1": l1, "grad": grad, "kl": kl}
    if spectrum_weight:
        logs["spectrum"] = spectrum_l1(recon.float(), x)
        loss = loss + spectrum_weight * logs["spectrum"]
    return loss, logs


def decoders_loss(model, maps: torch.Tensor, *, grad_weight: float = 0.5,
                  generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
    parts = split_maps(maps)
    with torch.no_grad():                                                       # the encoder is frozen
        posterior = model.vae.encode(parts["diffuse"] * 2 - 1).latent_dist
        z = posterior.mean + posterior.std * _randn(posterior.mean.shape, like=posterior.mean, generator=generator)
    normal = model.normal_decoder(z).float()                                    # (B, 3, H, W)
    target_n = parts["normal"]
    cosine = F.cosine_similarity(normal, target_n, dim=1).mean()
    loss_n = (normal - target_n).abs().mean() + (1 - cosine) + grad_weight * gradient_l1(normal, target_n)
    rough = model.roughness_decoder(z).float()[:, :1]                           # (B, 1, H, W)
    target_r = parts["roughness"] * 2 - 1
    loss_r = (rough - target_r).abs().mean() + grad_weight * gradient_l1(rough, target_r)
    return loss_n + loss_r, {"normal": loss_n, "roughness": loss_r, "cosine": cosine}


def diffusion_loss(model, latents: torch.Tensor, states: torch.Tensor, mask: torch.Tensor, scheduler, *,
                   generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
    """latents (B, C, h, w) scaled clean latents; states (B, L, D) / mask (B, L) already text-dropped."""
    b = latents.shape[0]
    noise = _randn(latents.shape, like=latents, generator=generator)
    if generator is None:
        t = torch.randint(0, scheduler.config.num_train_timesteps, (b,), device=latents.device)
    else:
        t = torch.randint(0, scheduler.config.num_train_timesteps, (b,), generator=generator,
                          device=generator.device).to(latents.device)
    # the forward diffusion process: z_t = sqrt(abar_t) z_0 + sqrt(1 - abar_t) eps
    noisy = scheduler.add_noise(latents, noise, t)
    if scheduler.config.prediction_type == "v_prediction":
        target = scheduler.get_velocity(latents, noise, t)                      # v = sqrt(abar) eps - sqrt(1-abar) z_0
    else:
        target = noise
    pred = model.unet(noisy, t, encoder_hidden_states=states, encoder_attention_mask=mask).sample
    loss = F.mse_loss(pred.float(), target.float())
    return loss, {"mse": loss}


def drop_text(states: torch.Tensor, mask: torch.Tensor, null_states: torch.Tensor, null_mask: torch.Tensor,
              p: float, generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Replace each row by the empty caption with probability p (classifier-free guidance training)."""
    b = states.shape[0]
    if generator is None:
        drop = torch.rand(b, device=states.device) < p
    else:
        drop = (torch.rand(b, generator=generator, device=generator.device) < p).to(states.device)
    return (torch.where(drop[:, None, None], null_states.expand_as(states), states),
            torch.where(drop[:, None], null_mask.expand_as(mask), mask))


# ---------------------------------------------------------------------------------------------
# the latent bank: the pool encoded once under the 8 symmetries (the U-Net stage never runs the encoder)


@dataclass
class LatentBank:
    """Posterior mean and std of every pool map under each symmetry: (N * 8, C, h, w) each."""

    mean: torch.Tensor
    std: torch.Tensor
    rows: torch.Tensor        # (N * 8,) pool row of each entry

    def batch(self, batch_size: int, scaling: float, *, generator: torch.Generator | None = None):
        """Scaled latent samples (B, C, h, w) rolled by random latent pixels, and their pool rows."""
        device = self.mean.device
        n = self.mean.shape[0]
        if generator is None:
            pick = torch.randint(0, n, (batch_size,), device=device)
            shift = torch.randint(0, self.mean.shape[-1], (batch_size, 2), device=device)
        else:
            pick = torch.randint(0, n, (batch_size,), generator=generator, device=generator.device).to(device)
            shift = torch.randint(0, self.mean.shape[-1], (batch_size, 2), generator=generator, device=generator.device)
        mean, std = self.mean[pick].float(), self.std[pick].float()
        z = mean + std * _randn(mean.shape, like=mean, generator=generator)
        return roll_batch(z, shift) * scaling, self.rows[pick]


@torch.no_grad()
def encode_bank(model, pool, *, batch_size: int = 64, symmetries: int = 8) -> LatentBank:
    device = model.device
    dtype = torch.float16 if device.type == "cuda" else torch.float32
    means, stds, rows = [], [], []
    for start in range(0, len(pool), batch_size):
        idx = list(range(start, min(start + batch_size, len(pool))))
        maps = pool.maps[idx].float().to(device)
        for k in range(symmetries):
            x = split_maps(dihedral(maps, k))["diffuse"] * 2 - 1
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=device.type == "cuda"):
                dist = model.vae.encode(x).latent_dist
            means.append(dist.mean.to(dtype))
            stds.append(dist.std.to(dtype))
            rows.append(torch.tensor(idx, device=device))
    return LatentBank(torch.cat(means), torch.cat(stds), torch.cat(rows))


# ---------------------------------------------------------------------------------------------
# the loop


@dataclass
class LoopSpec:
    """What ``run_loop`` needs to know about one stage."""

    name: str                              # stage name: its train_state file
    modules: dict[str, nn.Module]          # trained modules (saved in the train state)
    lr: float
    seconds: float                         # wall-clock budget of this call
    max_steps: int = 0                     # 0 = no step limit (tests: 2)
    warmup: int = 100
    weight_decay: float = 0.01
    ema: tuple[str, ...] = ()              # modules to keep an EMA of (the U-Net)
    ema_decay: float = 0.999
    log_every: int = 50
    save_every_s: float = 60.0
    extra_info: dict = field(default_factory=dict)


def run_loop(spec: LoopSpec, step_fn: Callable[[int], tuple[torch.Tensor, dict]], *, run_dir, device: torch.device,
             resume: bool, save: Callable[[dict[str, nn.Module]], None]) -> tuple[dict, dict[str, nn.Module]]:
    """Train until the budget is spent; ``save(ema_or_modules)`` exports the shipped weights.

    Returns (summary, the shipped modules: the EMA copies where kept, else the trained modules)."""
    params = [p for m in spec.modules.values() for p in m.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=spec.lr, betas=(0.9, 0.99), weight_decay=spec.weight_decay)
    ema = {name: copy.deepcopy(spec.modules[name]).requires_grad_(False) for name in spec.ema}
    info = load_train_state(run_dir, spec.name, spec.modules, optimizer, ema=ema) if resume else None
    step, trained = (info["step"], info["seconds"]) if info else (0, 0.0)
    losses: list[float] = list(info.get("losses", [])) if info else []
    total = trained + spec.seconds                          # the cosine runs over all the stage's seconds
    amp = device.type == "cuda"
    for m in spec.modules.values():
        m.train()
    start = last_save = time.time()
    running, count, first_step = None, 0, step
    print(f"[{spec.name}] {'resuming at step ' + str(step) if info else 'starting'}: {spec.seconds:.0f} s budget, "
          f"{sum(p.numel() for p in params) / 1e6:.2f} M trainable parameters", flush=True)

    def checkpoint(done: bool) -> None:
        seconds = trained + time.time() - start
        save_train_state(run_dir, spec.name, spec.modules, optimizer,
                         {"step": step, "seconds": round(seconds, 1), "losses": losses[-200:], "done": done,
                          **spec.extra_info}, ema=ema)
        save(ema or spec.modules)

    while True:
        elapsed = time.time() - start
        if elapsed >= spec.seconds or (spec.max_steps and step - first_step >= spec.max_steps):
            break
        frac = min(1.0, (trained + elapsed) / max(total, 1e-9))
        lr = spec.lr * min(1.0, (step + 1) / max(spec.warmup, 1)) * (0.1 + 0.45 * (1 + math.cos(math.pi * frac)))
        for group in optimizer.param_groups:
            group["lr"] = lr
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=amp):
            loss, logs = step_fn(step)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        optimizer.step()
        if ema:
            decay = min(spec.ema_decay, (1 + step) / (10 + step))
            with torch.no_grad():
                for name, shadow in ema.items():
                    for s, p in zip(shadow.parameters(), spec.modules[name].parameters()):
                        s.lerp_(p.detach(), 1 - decay)
        step += 1
        detached = loss.detach()
        running = detached if running is None else running + detached
        count += 1
        if step % spec.log_every == 0 or step - first_step == 1:
            mean = float(running) / count                    # one device sync per log line
            losses.append(round(mean, 5))
            rate = (step - first_step) / max(time.time() - start, 1e-9)
            details = " ".join(f"{k} {float(v.detach() if torch.is_tensor(v) else v):.4f}" for k, v in logs.items())
            print(f"[{spec.name}] step {step} loss {mean:.4f} ({details}) lr {lr:.2e} {rate:.1f} it/s "
                  f"{time.time() - start:.0f}/{spec.seconds:.0f} s", flush=True)
            running, count = None, 0
        if time.time() - last_save >= spec.save_every_s:
            checkpoint(done=False)
            last_save = time.time()
    if running is not None and count:
        losses.append(round(float(running) / count, 5))
    checkpoint(done=True)
    for m in spec.modules.values():
        m.eval()
    summary = {"steps": step, "seconds": round(trained + time.time() - start, 1),
               "final_loss": losses[-1] if losses else None, "first_loss": losses[0] if losses else None}
    return summary, (ema or spec.modules)
