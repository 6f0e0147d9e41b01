"""Text -> a tileable PBR material, with the texture model loaded once (or the procedural library).

    maker = MaterialMaker.load()                       # $DRESSCODE_TEXTURE_MODEL, else models/texture-small
    material = maker.make("red gingham cotton", seed=0)   # size: the model's own resolution (maker.native_size)

``dresscode texture`` and the garment chain both draw their maps through here; a bulk run keeps one
maker (one model in memory) for all its garments.
"""

from __future__ import annotations

import os
from pathlib import Path

from dresscode.texture.maps import MaterialMaps, TextureError

__all__ = ["MODEL_ENV", "PROCEDURAL_SIZE", "SHIPPED_MODEL", "SIZE_HELP", "MaterialMaker", "resolve_model_dir"]

MODEL_ENV = "DRESSCODE_TEXTURE_MODEL"
SHIPPED_MODEL = Path(__file__).resolve().parents[2] / "models" / "texture-small"
PROCEDURAL_SIZE = 512  # px per side of a procedural material when no size is asked for
SIZE_HELP = ("px per side of each map (default: the resolution the texture model was trained at, 512 for the "
             "procedural library); the fabric's scale is the same at every size (512 px = 25 cm): a larger map is "
             "a larger tile, repeating less often, and takes longer")


def resolve_model_dir(option: str | os.PathLike | None, *, quiet: bool = False) -> Path | None:
    """The model folder to use, or None for the procedural library.

    ``option``: a folder, "procedural", or None for ``$DRESSCODE_TEXTURE_MODEL`` / the shipped model
    (a missing default falls back to the procedural library with a line saying so)."""
    if option is not None and str(option) == "procedural":
        return None
    path = Path(option or os.environ.get(MODEL_ENV) or SHIPPED_MODEL)
    if (path / "config.json").is_file():
        return path
    if option:
        raise TextureError(f"{path}: no texture model here (config.json missing)")
    if not quiet:
        print(f"no trained texture model at {path}: using the procedural library")
    return None


class MaterialMaker:
    """Makes materials from prompts with one loaded model (``model_dir`` None: procedural)."""

    def __init__(self, model_dir: Path | None, model=None, conditioner=None):
        self.model_dir, self.model, self.conditioner = model_dir, model, conditioner

    @classmethod
    def load(cls, option: str | os.PathLike | None = None, *, device: str = "auto", quiet: bool = False) -> MaterialMaker:
        model_dir = resolve_model_dir(option, quiet=quiet)
        if model_dir is None:
            return cls(None)
        from dresscode.texture.model.conditioning import make_conditioner
        from dresscode.texture.model.network import TextureModel
        from dresscode.torchkit import resolve_device

        device = resolve_device(device)
        model = TextureModel.load(model_dir, device=device).eval()
        return cls(model_dir, model, make_conditioner(model.conditioner_spec, device=device))

    @property
    def source(self) -> str:
        """"procedural" or the model folder (recorded beside every material made)."""
        return "procedural" if self.model_dir is None else str(self.model_dir)

    @property
    def native_size(self) -> int:
        """The map size (px) made when none is asked for: the resolution the model was trained at (256 for
        the shipped one; larger sizes sample the same fabric scale over a larger, slower tile), 512 for the
        procedural library."""
        return PROCEDURAL_SIZE if self.model is None else int(self.model.config.resolution)

    def make(self, prompt: str, *, size: int | None = None, seed: int = 0, steps: int | None = None,
             guidance: float | None = None, precision: str = "auto") -> MaterialMaps:
        """One material for ``prompt`` (the procedural library reads its family and colour words);
        ``size`` px per side, None: ``native_size``."""
        size = size or self.native_size
        if self.model is None:
            from dresscode.texture.procedural.materials import parse_prompt, sample_material

            family, colour = parse_prompt(prompt)
            material = sample_material(seed, size, family=family, colour=colour)
            material.caption = prompt
            return material
        from dresscode.texture.model.sampling import generate

        return generate(self.model, self.conditioner, [prompt], size=size, steps=steps, guidance=guidance, seed=seed,
                        precision=precision)[0]
