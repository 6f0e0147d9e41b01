"""The tileable latent diffusion model: its config and its diffusers components.

Components, all with circular convolutions (``circular.make_circular``):
- ``vae``: an ``AutoencoderKL`` over the diffuse map (sRGB scaled to [-1, 1]); its decoder is the
  diffuse decoder. Latents are multiplied by ``scaling_factor`` (1 / their std) for diffusion.
- ``normal_decoder``, ``roughness_decoder``: two more VAE decoders (``MapDecoder``) reading the same
  latent, trained after the VAE on its frozen encoder (DressCode's "one latent, three decoders").
- ``unet``: a ``UNet2DConditionModel`` whose cross-attention reads the text conditioner's token
  states directly (cross_attention_dim = the conditioner's width: 384 for MiniLM, 768 for SD's CLIP).
- a DDPM noise schedule for training; DDIM for sampling (``sampler()``).

With ``base`` set, the VAE, U-Net, schedule and text encoder come from a local Stable Diffusion
directory (diffusers layout); the extra decoders start as copies of its VAE decoder; the U-Net is
fine-tuned in full or through a peft LoRA adapter (``lora_rank`` > 0).

Checkpoints (``save`` / ``load``): ``config.json`` + one safetensors file per part (float16 by
default: the shipped weights stay small; computation is float32 on CPU).
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import torch
from torch import nn

from dresscode.texture.maps import TextureError
from dresscode.texture.model.circular import make_circular, require_circular

FORMAT = "dresscode-texture"
FORMAT_VERSION = 1
PARTS = ("vae", "normal_decoder", "roughness_decoder", "unet")


def import_diffusers():
    try:
        import diffusers
    except ImportError as err:
        raise TextureError("the texture model needs diffusers (pip install diffusers; it imports only "
                           "torch, numpy, safetensors and huggingface_hub here)") from err
    return diffusers


@dataclass(frozen=True)
class TextureConfig:
    """Architecture of the texture model (``PRESETS``: "tiny" for tests, ``SHIPPED_PRESET`` ships)."""

    resolution: int = 256                              # training tile (px); sampling takes multiples of stride
    vae_channels: tuple[int, ...] = (32, 48, 64, 96)   # VAE widths per level: downsampling 2^(levels-1)
    vae_layers: int = 1                                # resnet blocks per VAE level
    latent_channels: int = 8                           # 8 channels at 1/8 resolution: 24x compression
    norm_groups: int = 16                              # GroupNorm groups in the VAE and the map decoders
    decoder_channels: tuple[int, ...] = (32, 48, 64, 96)   # normal / roughness decoder widths
    unet_channels: tuple[int, ...] = (32, 64, 128)     # U-Net widths per level
    unet_layers: int = 1                               # resnet blocks per U-Net level
    unet_cross_attention: tuple[bool, ...] = (False, True, True)   # text cross-attention per level
    unet_norm_groups: int = 16
    head_dim: int = 32                                 # attention head width (heads = width / head_dim)
    text: str = "minilm"                               # conditioner: "minilm", "clip:<dir>" ("sd" with base)
    train_timesteps: int = 1000
    beta_schedule: str = "squaredcos_cap_v2"           # cosine: small latents lose detail early under linear
    prediction_type: str = "v_prediction"              # the U-Net predicts v = sqrt(a) eps - sqrt(1 - a) x0
    sample_steps: int = 30                             # DDIM steps at sampling
    guidance: float = 4.0                              # classifier-free guidance scale
    base: str = ""                                     # a local Stable Diffusion directory, or ""
    lora_rank: int = 0                                 # with base: 0 = full U-Net fine-tuning, r > 0 = LoRA

    @property
    def vae_stride(self) -> int:
        return 2 ** (len(self.vae_channels) - 1)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TextureConfig:
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise TextureError(f"texture config: unknown fields {unknown}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


PRESETS: dict[str, TextureConfig] = {
    "tiny": TextureConfig(resolution=32, vae_channels=(8, 16), latent_channels=4, norm_groups=4,
                          decoder_channels=(8, 16), unet_channels=(16, 32), unet_cross_attention=(False, True),
                          unet_norm_groups=4, head_dim=8, sample_steps=4),
    # the 1/8 latent grid (a 4-level VAE): the baseline of the texture latent benchmark
    "small": TextureConfig(),
    # the shipped models/texture-small: a 1/4 grid (a 3-level VAE, finer weave) with one more U-Net level, so
    # that the innermost grid stays 1/32
    "small-f4": TextureConfig(vae_channels=(32, 48, 96), decoder_channels=(32, 48, 96), unet_channels=(32, 64, 128, 128),
                              unet_cross_attention=(False, False, True, True)),
    "sd": TextureConfig(resolution=512, text="sd", lora_rank=8),      # needs base=<dir>
}
SHIPPED_PRESET = "small-f4"   # the architecture of models/texture-small, what a run trains by default


class MapDecoder(nn.Module):
    """latent (B, C, h, w) -> map (B, out, f h, f w) in [-1, 1]: a VAE decoder of its own."""

    def __init__(self, latent_channels: int, out_channels: int, channels: tuple[int, ...], layers: int, groups: int):
        super().__init__()
        from diffusers.models.autoencoders.vae import Decoder

        self.post_quant_conv = nn.Conv2d(latent_channels, latent_channels, 1)
        self.decoder = Decoder(in_channels=latent_channels, out_channels=out_channels,
                               up_block_types=("UpDecoderBlock2D",) * len(channels), block_out_channels=channels,
                               layers_per_block=layers, norm_num_groups=groups, act_fn="silu")

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.post_quant_conv(z))

    @classmethod
    def from_vae(cls, vae, out_channels: int) -> MapDecoder:
        """A copy of ``vae``'s decoder (the paper fine-tunes SD's); a 1-channel head averages its RGB rows."""
        decoder = cls.__new__(cls)
        nn.Module.__init__(decoder)
        decoder.post_quant_conv = copy.deepcopy(vae.post_quant_conv) if vae.post_quant_conv is not None else nn.Identity()
        decoder.decoder = copy.deepcopy(vae.decoder)
        conv = decoder.decoder.conv_out
        if conv.out_channels != out_channels:
            new = nn.Conv2d(conv.in_channels, out_channels, conv.kernel_size, padding=conv.padding)
            with torch.no_grad():
                new.weight.copy_(conv.weight.mean(0, keepdim=True).repeat(out_channels, 1, 1, 1))
                new.bias.copy_(conv.bias.mean().repeat(out_channels))
            decoder.decoder.conv_out = new
        return decoder


def build_vae(config: TextureConfig):
    diffusers = import_diffusers()
    levels = len(config.vae_channels)
    return diffusers.AutoencoderKL(in_channels=3, out_channels=3, down_block_types=("DownEncoderBlock2D",) * levels,
                                   up_block_types=("UpDecoderBlock2D",) * levels, block_out_channels=config.vae_channels,
                                   layers_per_block=config.vae_layers, latent_channels=config.latent_channels,
                                   norm_num_groups=config.norm_groups, sample_size=config.resolution)


def build_unet(config: TextureConfig, cross_attention_dim: int):
    diffusers = import_diffusers()
    down = tuple("CrossAttnDownBlock2D" if a else "DownBlock2D" for a in config.unet_cross_attention)
    up = tuple("CrossAttnUpBlock2D" if a else "UpBlock2D" for a in reversed(config.unet_cross_attention))
    heads = tuple(max(1, c // config.head_dim) for c in config.unet_channels)
    # diffusers names the head COUNT attention_head_dim (a historical misnomer it keeps for SD configs)
    return diffusers.UNet2DConditionModel(
        sample_size=config.resolution // config.vae_stride, in_channels=config.latent_channels,
        out_channels=config.latent_channels, down_block_types=down, up_block_types=up,
        block_out_channels=config.unet_channels, layers_per_block=config.unet_layers,
        cross_attention_dim=cross_attention_dim, attention_head_dim=heads, norm_num_groups=config.unet_norm_groups)


def build_noise_scheduler(config: TextureConfig):
    diffusers = import_diffusers()
    return diffusers.DDPMScheduler(num_train_timesteps=config.train_timesteps, beta_schedule=config.beta_schedule,
                                   prediction_type=config.prediction_type, clip_sample=False)


def add_lora(unet, rank: int) -> None:
    """A peft LoRA adapter on the U-Net's attention projections (then re-circularised: idempotent)."""
    from peft import LoraConfig

    unet.requires_grad_(False)
    unet.add_adapter(LoraConfig(r=rank, lora_alpha=rank, init_lora_weights="gaussian",
                                target_modules=["to_k", "to_q", "to_v", "to_out.0"]))
    make_circular(unet)


@dataclass
class TextureModel:
    """The four networks, the schedule and the latent scale, with their config."""

    config: TextureConfig
    vae: nn.Module
    normal_decoder: nn.Module
    roughness_decoder: nn.Module
    unet: nn.Module
    scheduler_config: dict
    scaling_factor: float = 1.0
    conditioner_spec: dict = field(default_factory=dict)
    trained: dict = field(default_factory=dict)        # stage -> summary (steps, seconds, losses, metrics)

    @property
    def parts(self) -> dict[str, nn.Module]:
        return {name: getattr(self, name) for name in PARTS}

    @property
    def vae_stride(self) -> int:
        """Pixels per latent pixel (8 for Stable Diffusion's VAE and the small preset)."""
        return 2 ** (len(self.vae.config.block_out_channels) - 1)

    @property
    def latent_channels(self) -> int:
        return int(self.vae.config.latent_channels)

    @property
    def stride(self) -> int:
        """Pixel sizes must be multiples of this (VAE downsampling x U-Net downsampling)."""
        return self.vae_stride * 2 ** (len(self.unet.config.block_out_channels) - 1)

    @property
    def device(self) -> torch.device:
        return next(self.unet.parameters()).device

    def to(self, device) -> TextureModel:
        for module in self.parts.values():
            module.to(device)
        return self

    def eval(self) -> TextureModel:
        for module in self.parts.values():
            module.eval().requires_grad_(False)
        return self

    def noise_scheduler(self):
        return import_diffusers().DDPMScheduler.from_config(self.scheduler_config)

    def sampler(self, solver: str = "ddim"):
        """A sampling scheduler on the training schedule (trailing spacing: the first step starts at
        t = T - 1): ``"ddim"`` (first order, the model's default) or ``"dpm++"`` (DPM-Solver++ 2M,
        second order: the same quality in fewer steps, as ``benchmarks/bench_texture.py --solvers`` measures)."""
        diffusers = import_diffusers()
        if solver == "ddim":
            return diffusers.DDIMScheduler.from_config(self.scheduler_config, timestep_spacing="trailing",
                                                       set_alpha_to_one=False, clip_sample=False)
        if solver == "dpm++":
            return diffusers.DPMSolverMultistepScheduler.from_config(
                self.scheduler_config, algorithm_type="dpmsolver++", solver_order=2, timestep_spacing="trailing",
                lower_order_final=True)
        raise ValueError(f"unknown texture solver {solver!r}: ddim or dpm++")

    # -- latents <-> maps ------------------------------------------------------------------------
    def encode(self, diffuse: torch.Tensor, *, sample: bool = False, generator=None) -> torch.Tensor:
        """(B, 3, H, W) sRGB [0, 1] -> (B, C, H/f, W/f) scaled latents (the posterior mean unless ``sample``)."""
        dist = self.vae.encode(diffuse * 2 - 1).latent_dist
        z = dist.sample(generator=generator) if sample else dist.mean
        return z * self.scaling_factor

    def decode(self, latents: torch.Tensor) -> dict[str, torch.Tensor]:
        """(B, C, h, w) scaled latents -> diffuse (B, 3, H, W) [0, 1], normal (B, 3, H, W) unit, roughness (B, 1, H, W)."""
        z = latents / self.scaling_factor
        diffuse = (self.vae.decode(z).sample.clamp(-1, 1) + 1) / 2
        normal = self.normal_decoder(z)
        normal = torch.cat([normal[:, :2], normal[:, 2:3].clamp(min=0.05)], 1)   # facing out of the surface
        normal = normal / normal.norm(dim=1, keepdim=True).clamp(min=1e-6)
        roughness = (self.roughness_decoder(z)[:, :1].clamp(-1, 1) + 1) / 2
        return {"diffuse": diffuse, "normal": normal, "roughness": roughness}

    # -- building --------------------------------------------------------------------------------
    @classmethod
    def build(cls, config: TextureConfig, *, cross_attention_dim: int, conditioner_spec: dict | None = None) -> TextureModel:
        """A fresh model: random weights, or the Stable Diffusion components of ``config.base``."""
        if config.base:
            vae, unet, scheduler_config = _load_base(config.base)
            if unet.config.cross_attention_dim != cross_attention_dim:
                raise TextureError(f"{config.base}: the U-Net cross-attends to width {unet.config.cross_attention_dim}, "
                                   f"the text conditioner gives {cross_attention_dim} (use text='sd')")
            normal, rough = MapDecoder.from_vae(vae, 3), MapDecoder.from_vae(vae, 1)
            scaling = float(vae.config.scaling_factor)
            if config.lora_rank:
                add_lora(unet, config.lora_rank)
        else:
            vae, unet = build_vae(config), build_unet(config, cross_attention_dim)
            normal, rough = (MapDecoder(config.latent_channels, out, config.decoder_channels, config.vae_layers,
                                        config.norm_groups) for out in (3, 1))
            scheduler_config = dict(build_noise_scheduler(config).config)
            scaling = 1.0
        model = cls(config, vae, normal, rough, unet, scheduler_config, scaling, conditioner_spec or {})
        for name, module in model.parts.items():
            make_circular(module)
            require_circular(module, name)
        return model

    # -- checkpoints -----------------------------------------------------------------------------
    def save(self, directory: str | Path, *, dtype: torch.dtype = torch.float16, parts=PARTS) -> dict:
        """Write config.json and the parts' safetensors files (atomically); returns config.json's content."""
        from safetensors.torch import save_file

        from dresscode.data.atomic import atomic_path, atomic_write_text

        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        meta = _read_json(directory / "config.json").get("parts", {})
        for name in parts:
            state = part_state(self, name)
            tensors = {k: v.detach().to("cpu", dtype if v.is_floating_point() else v.dtype).contiguous()
                       for k, v in state.items()}
            file = f"{name}{'_lora' if name == 'unet' and self.config.lora_rank and self.config.base else ''}.safetensors"
            with atomic_path(directory / file) as tmp:
                save_file(tensors, str(tmp), metadata={"format": FORMAT, "part": name})
            meta[name] = {"file": file, "sha256": _sha256(directory / file),
                          "parameters": int(sum(t.numel() for t in tensors.values())), "dtype": str(dtype)}
        document = {"format": FORMAT, "format_version": FORMAT_VERSION, "config": self.config.to_dict(),
                    "conditioner": self.conditioner_spec, "scaling_factor": self.scaling_factor,
                    "cross_attention_dim": int(self.unet.config.cross_attention_dim),
                    "scheduler": _jsonable(self.scheduler_config), "parts": meta, "trained": self.trained}
        atomic_write_text(directory / "config.json", json.dumps(document, indent=2))
        return document

    @classmethod
    def load(cls, directory: str | Path, *, device: str | torch.device = "cpu", parts=PARTS) -> TextureModel:
        """Rebuild from ``save``'s files (float32 on ``device``); parts without a file keep their init."""
        from safetensors.torch import load_file

        directory = Path(directory)
        document = _read_json(directory / "config.json")
        if document.get("format") != FORMAT:
            raise TextureError(f"{directory}: not a texture model (config.json format {document.get('format')!r})")
        if document.get("format_version") != FORMAT_VERSION:
            raise TextureError(f"{directory}: texture model format {document.get('format_version')}, "
                               f"this code reads {FORMAT_VERSION}")
        config = TextureConfig.from_dict(document["config"])
        dim = document.get("cross_attention_dim") or _conditioner_dim(document.get("conditioner", {}), config)
        model = cls.build(config, cross_attention_dim=dim, conditioner_spec=document.get("conditioner", {}))
        model.scheduler_config = document["scheduler"]
        model.scaling_factor = float(document["scaling_factor"])
        model.trained = document.get("trained", {})
        for name in parts:
            info = document.get("parts", {}).get(name)
            if info is None:
                continue
            path = directory / str(info["file"])
            try:
                tensors = load_file(str(path))
            except Exception as err:  # noqa: BLE001 - truncated, a pickle, another format: one line naming the file
                raise TextureError(f"{path}: not a readable safetensors file ({type(err).__name__}: "
                                   f"{str(err).splitlines()[0] if str(err) else 'unreadable'})") from None
            state = {k: v.float() if v.is_floating_point() else v for k, v in tensors.items()}
            try:
                load_part_state(model, name, state)
            except (RuntimeError, KeyError, ValueError) as err:
                raise TextureError(f"{path}: weights do not fit this model's {name} "
                                   f"({str(err).splitlines()[0][:200]})") from None
        return model.to(device)


def part_state(model: TextureModel, name: str) -> dict[str, torch.Tensor]:
    """The tensors a part saves (the LoRA adapter only, for a LoRA-tuned base U-Net)."""
    module = getattr(model, name)
    if name == "unet" and model.config.base and model.config.lora_rank:
        from peft.utils import get_peft_model_state_dict

        return get_peft_model_state_dict(module)
    return module.state_dict()


def load_part_state(model: TextureModel, name: str, state: dict[str, torch.Tensor]) -> None:
    module = getattr(model, name)
    if name == "unet" and model.config.base and model.config.lora_rank:
        from peft.utils import set_peft_model_state_dict

        result = set_peft_model_state_dict(module, state)
        unexpected = getattr(result, "unexpected_keys", [])
        if unexpected:
            raise TextureError(f"LoRA weights do not fit the U-Net: unexpected {unexpected[:3]}")
        return
    missing, unexpected = module.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise TextureError(f"{name} weights do not fit its config: missing {missing[:3]}, unexpected {unexpected[:3]}")


def _load_base(base: str):
    diffusers = import_diffusers()
    path = Path(base)
    for sub in ("vae", "unet", "scheduler"):
        if not (path / sub).is_dir():
            raise TextureError(f"Stable Diffusion directory {path}: no {sub}/ folder (diffusers layout expected)")
    vae = diffusers.AutoencoderKL.from_pretrained(str(path), subfolder="vae", local_files_only=True)
    unet = diffusers.UNet2DConditionModel.from_pretrained(str(path), subfolder="unet", local_files_only=True)
    scheduler = diffusers.DDPMScheduler.from_pretrained(str(path), subfolder="scheduler", local_files_only=True)
    return vae, unet, dict(scheduler.config)


def _conditioner_dim(spec: dict, config: TextureConfig) -> int:
    encoder = spec.get("encoder")
    if isinstance(encoder, dict) and "dim" in encoder:
        return int(encoder["dim"])
    if spec.get("kind") == "sd" or config.base:
        diffusers = import_diffusers()
        return int(diffusers.UNet2DConditionModel.load_config(config.base, subfolder="unet")["cross_attention_dim"])
    raise TextureError(f"texture model config: cannot tell the text width from conditioner {spec}")


def _read_json(path: Path) -> dict:
    if not path.is_file():
        if path.name == "config.json" and not path.parent.is_dir():
            raise TextureError(f"{path.parent}: no such model directory")
        return {}
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as err:
        raise TextureError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(document, dict):
        raise TextureError(f"{path}: expected a JSON object, got {type(document).__name__}")
    return document


def _jsonable(config: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dict(config).items()
            if isinstance(v, (int, float, str, bool, list, tuple, type(None)))}


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
