"""The garment chain: prompt -> shape + fabric -> pattern -> drape (resampling on failure) -> maps -> files.

``GarmentMaker.load()`` loads SewingGPT, the texture model and the body once; ``make`` then writes one
garment folder:

    pattern.json  pattern.svg             the sewing pattern (SewingGPT, verified sampling)
    diffuse.png  normal.png  roughness.png  material.json   the tileable PBR maps
    garment.glb                           glTF 2.0 metallic-roughness, every texture slot filled, the body a node
    garment.obj  garment.mtl  stats.json  the same mesh for DCC tools; the drape's gates
    preview.png                           the textured garment on the body from each view
    garment.json                          prompts, seeds, model hashes, attempts and reasons, seconds per stage

A pattern whose drape fails its gates is replaced by the next draw, up to ``config.attempts`` (as
DressCode resamples until the simulation succeeds); every attempt and its reason is recorded. The
solver's own retry of a failed drape with safer settings (several times the cost of a drape, and
rarely a rescue: docs/benchmarks/drape-cpu.md) runs for the last attempt's pattern only.
"""

from __future__ import annotations

import json
import logging
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from dresscode.data.atomic import atomic_write_text, atomic_write_with
from dresscode.garment.config import STAGES, GarmentConfig
from dresscode.garment.record import folder_sha256, garment_record

__all__ = ["GarmentMaker", "Outcome"]

log = logging.getLogger(__name__)

SEED_STRIDE = 1_000_003  # attempt k draws with seed + k x this (the sampler's own retry stride)


@dataclass
class Outcome:
    """What one garment run did, stage by stage (the record's raw material)."""

    stages: dict = field(default_factory=lambda: {s: {"status": "skipped", "seconds": None, "reason": None}
                                                  for s in STAGES})
    attempts: list = field(default_factory=list)
    files: dict = field(default_factory=dict)
    gates: dict | None = None
    category: str | None = None

    @contextmanager
    def stage(self, name: str):
        started = time.perf_counter()
        entry = self.stages[name]
        try:
            yield entry
        except Exception as err:
            entry.update(status="failed", reason=entry.get("reason") or f"{type(err).__name__}: {err}")
            raise
        finally:  # a stage run once per attempt adds up
            entry["seconds"] = round((entry["seconds"] or 0.0) + time.perf_counter() - started, 3)
        if entry["status"] == "skipped":
            entry["status"] = "ok"

    @property
    def failed_stage(self) -> str | None:
        return next((s for s in STAGES if self.stages[s]["status"] == "failed"), None)


class GarmentMaker:
    """The loaded models and body of the chain; ``make`` runs it for one prompt."""

    def __init__(self, sampler, materials, body, config: GarmentConfig, *, model_dir: Path, body_source: str):
        if config.texture_size is None:  # the texture model's own resolution, recorded as the size it is
            config = replace(config, texture_size=materials.native_size)
        self.sampler, self.materials, self.body, self.config = sampler, materials, body, config
        self.model_dir, self.body_source = model_dir, body_source
        self.models = {"sewinggpt": {"path": str(model_dir), "sha256": folder_sha256(model_dir)},
                       "texture": {"path": materials.source,
                                   "sha256": None if materials.model_dir is None else folder_sha256(materials.model_dir)}}

    @classmethod
    def load(cls, *, model: str | Path | None = None, texture_model: str | None = None, body: str | Path | None = None,
             config: GarmentConfig = GarmentConfig()) -> GarmentMaker:
        """SewingGPT from ``model`` (default: the shipped one), the texture model from ``texture_model``
        (a folder, "procedural", default: the shipped one), the body from an OBJ (default: the project's)."""
        from dresscode.body import default_body, load_body_obj
        from dresscode.sewinggpt.cli import default_model_dir
        from dresscode.sewinggpt.sample import PatternSampler
        from dresscode.texture.maker import MaterialMaker

        model_dir = Path(model) if model else default_model_dir()
        sampler = PatternSampler.from_dir(model_dir, device=config.device)
        materials = MaterialMaker.load(texture_model, device=config.device)
        figure = default_body() if body is None else load_body_obj(body)
        return cls(sampler, materials, figure, config, model_dir=model_dir,
                   body_source="parametric default" if body is None else str(body))

    def make(self, prompt: str, out: str | Path, *, texture: str | None = None, seed: int = 0) -> dict:
        """Run the chain for ``prompt`` into ``out``; returns (and writes) garment.json's record."""
        from dresscode.assistant.split import split_prompt
        from dresscode.generate.prompts import check_prompt

        prompt = check_prompt(prompt)
        split = split_prompt(prompt)
        fabric = check_prompt(texture) if texture else split.texture
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        outcome, started, stages = Outcome(), time.perf_counter(), self.config.stages
        try:
            result = self._pattern_and_drape(split.shape, seed, outcome, out, drape="drape" in stages)
            material = self._texture(fabric, seed, outcome, out) if "texture" in stages else None
            if result is not None and result.stats.ok and "render" in stages:
                self._export_and_render(result, material, outcome, out)
        except Exception as err:  # noqa: BLE001 - the stage recorded its failure: this garment ends, a batch goes on
            log.warning("%s: %s failed: %s: %s", out, outcome.failed_stage, type(err).__name__, err)
        record = garment_record(prompt=prompt, shape=split.shape, texture=fabric, texture_given=bool(texture) or
                                split.texture_given, seed=seed, config=self.config, models=self.models,
                                body=self.body_source, outcome=outcome, seconds=time.perf_counter() - started)
        atomic_write_text(out / "garment.json", json.dumps(record, indent=1) + "\n")
        return record

    # --- stages ----------------------------------------------------------------------------------

    def _pattern_and_drape(self, shape: str, seed: int, outcome: Outcome, out: Path, *, drape: bool):
        """Draw a pattern, drape it; on a failed drape draw the next, up to ``attempts``. The last drape
        (None when no pattern was valid, or ``drape`` is off: then the first valid pattern is kept)."""
        from dresscode.data.sources import garment_id_from
        from dresscode.drape.run import drape_pattern
        from dresscode.garments.attributes import read_attributes
        from dresscode.pattern.draw import save_svg
        from dresscode.pattern.spec import save_pattern

        sample_config, result = self.config.sample_config(), None
        for attempt in range(self.config.attempts):
            draw_seed = seed + SEED_STRIDE * attempt
            with outcome.stage("pattern") as entry:
                item = self.sampler.generate([shape], seed=draw_seed, config=sample_config).items[0]
                if item.pattern is None or not item.valid:
                    problem = item.problems[0] if item.problems else "no pattern decoded"
                    outcome.attempts.append({"attempt": attempt + 1, "seed": draw_seed, "pattern": "invalid",
                                             "reason": problem})
                    entry.update(status="failed", reason=f"no valid pattern: {problem}")
                    continue
                entry.update(status="ok", reason=None)
                pattern = item.pattern.with_(name=garment_id_from(out.name))  # names it in logs and the GLB
                pattern, fit = self._fit(pattern)
                outcome.category = str(read_attributes(pattern).as_dict().get("category") or "") or None
                outcome.files["pattern"] = save_pattern(pattern, out / "pattern.json").name
                outcome.files["svg"] = save_svg(pattern, out / "pattern.svg").name
            fitted = {"fit": fit} if fit else {}
            if not drape:
                outcome.attempts.append({"attempt": attempt + 1, "seed": draw_seed, "pattern": "valid", **fitted})
                return None
            with outcome.stage("drape") as entry:
                # the solver's own retry (safer settings, several times the cost) only for the last pattern: a
                # failing pattern is replaced by the next draw, which costs one drape
                result = drape_pattern(pattern, self.body, config=self.config.drape, device=self.config.drape_device,
                                       retry=attempt == self.config.attempts - 1)
                stats = result.stats
                outcome.attempts.append({"attempt": attempt + 1, "seed": draw_seed, "pattern": "valid", **fitted,
                                         "drape": "ok" if stats.ok else stats.reason, "reason": stats.message or None,
                                         "seconds": stats.seconds})
                outcome.gates = stats.to_dict()
                entry.update(status="ok" if stats.ok else "failed",
                             reason=None if stats.ok else f"{stats.reason}: {stats.message}")
            if stats.ok:
                break
        return result

    def _fit(self, pattern):
        """(the pattern to drape, the fit's record or None): ``dresscode.garment.fit.fit_for_drape``."""
        from dresscode.garment.fit import fit_for_drape

        return fit_for_drape(pattern, self.body, self.config.drape) if self.config.fit else (pattern, None)

    def _texture(self, fabric: str, seed: int, outcome: Outcome, out: Path):
        from dresscode.texture.export import write_material

        with outcome.stage("texture"):
            material = self.materials.make(fabric, size=self.config.texture_size, seed=seed,
                                           precision=self.config.precision)
            files = write_material(out, material, preview=False, info={"prompt": fabric, "model": self.materials.source,
                                                                       "seed": seed})
            outcome.files.update(files)
        return material

    def _export_and_render(self, result, material, outcome: Outcome, out: Path) -> None:
        from PIL import Image

        from dresscode.drape.export import write_garment
        from dresscode.render.views import render_mesh_views, side_by_side

        with outcome.stage("render"):
            paths = write_garment(result, out, body=True, material=material)  # material None: untextured
            outcome.files.update({k: Path(v).name for k, v in paths.items()})
            size = (self.config.preview_size, self.config.preview_size)
            views = render_mesh_views(out / "garment.glb", self.body, views=self.config.views, size=size)
            row = Image.fromarray(side_by_side(views))
            outcome.files["preview"] = atomic_write_with(out / "preview.png", lambda tmp: row.save(tmp, format="PNG")).name
