"""The configuration of the garment chain (one frozen dataclass, saved in every garment.json)."""

from __future__ import annotations

from dataclasses import dataclass, field

from dresscode.drape.config import DrapeConfig
from dresscode.texture.maker import SIZE_HELP as TEXTURE_SIZE_HELP  # noqa: F401 - the CLIs' help

STAGES = ("pattern", "drape", "texture", "render")
FIT_HELP = ("drape the pattern as drawn: do not let out a waistband shorter than the body's girth where it sits, "
            "nor widen trousers or skirts narrower than the hips (dresscode.garment.fit)")


@dataclass(frozen=True)
class GarmentConfig:
    """How a garment is sampled, draped, textured and shown."""

    attempts: int = 4                  # patterns tried until one drapes through its gates (DressCode resamples)
    candidates: int = 4                # verified sampling: patterns drawn per attempt, the best-agreeing kept
    rounds: int = 2                    # verified sampling: more candidates while the best still disagrees
    temperature: float = 0.7           # SewingGPT sampling (the paper's)
    top_p: float = 0.95
    guidance: float = 2.0              # classifier-free guidance scale; 1 = off
    texture_size: int | None = None    # px per side of each PBR map (None: the texture model's own resolution)
    precision: str = "auto"            # texture model arithmetic (dresscode texture --precision)
    preview_size: int = 384            # px per side of each view in preview.png
    views: tuple[str, ...] = ("front", "left", "back")  # dresscode.render.scene.VIEWS names
    device: str = "auto"               # SewingGPT and the texture model
    drape_device: str | None = None    # the cloth solver (default: CUDA when present)
    fit: bool = True                   # let a short waistband out, grade narrow hips, before the drape (garment.fit)
    stages: tuple[str, ...] = STAGES   # what runs: pattern always; render needs drape (and shows the maps if textured)
    drape: DrapeConfig = field(default_factory=DrapeConfig)

    def __post_init__(self):
        for name in ("attempts", "candidates", "rounds", "texture_size", "preview_size"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise ValueError(f"GarmentConfig.{name} must be >= 1, got {getattr(self, name)}")
        object.__setattr__(self, "views", tuple(self.views))
        object.__setattr__(self, "stages", tuple(self.stages))
        unknown = [s for s in self.stages if s not in STAGES]
        if unknown or "pattern" not in self.stages:
            raise ValueError(f"stages {','.join(self.stages)}: choose from {','.join(STAGES)}, pattern included")
        if "render" in self.stages and "drape" not in self.stages:
            raise ValueError("the render stage shows the draped garment: add drape to the stages")

    def sample_config(self):
        """The SewingGPT SampleConfig of these settings."""
        from dresscode.sewinggpt.sample import SampleConfig

        return SampleConfig(temperature=self.temperature, top_p=self.top_p, guidance=self.guidance,
                            candidates=self.candidates, rounds=self.rounds)
