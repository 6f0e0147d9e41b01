"""The garment chain and bulk libraries: one prompt -> a garment folder; a prompts file -> a library."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from dresscode.garment import GarmentConfig, GarmentMaker
from dresscode.garment.library import build_library

FAST = dict(candidates=1, rounds=1, texture_size=64, preview_size=96)


@pytest.fixture(scope="module")
def maker_textured() -> GarmentMaker:
    import torch

    torch.set_num_threads(1)
    return GarmentMaker.load(texture_model="procedural", config=GarmentConfig(**FAST))


def test_a_library_of_patterns_and_maps_resumes_for_free(tmp_path):
    prompts = tmp_path / "prompts.txt"
    prompts.write_text("a t-shirt, short sleeves in navy denim\na knee-length skirt <b>flared</b>, red gingham\n")
    config = GarmentConfig(**FAST, stages=("pattern", "texture"))
    first = build_library(prompts, tmp_path / "lib", config, count=1, texture_model="procedural")
    assert first["garments"] == 2 and first["reused"] == 0
    table = pq.read_table(tmp_path / "lib" / "manifest.parquet").to_pylist()
    assert [r["garment_id"] for r in table] == ["p00000-s000", "p00001-s000"]
    for row in table:
        folder = tmp_path / "lib" / row["folder"]
        assert row["pattern_status"] == "ok" and row["texture_status"] == "ok" and row["drape_status"] == "skipped"
        assert row["status"] == "ok" and (folder / "pattern.svg").is_file()
        assert {"diffuse.png", "normal.png", "roughness.png", "garment.json"} <= {p.name for p in folder.iterdir()}
    assert table[0]["shape_prompt"] == "a t-shirt, short sleeves" and table[0]["texture_prompt"] == "navy denim"
    html = (tmp_path / "lib" / "index.html").read_text()
    assert "<b>flared</b>" not in html and "&lt;b&gt;flared&lt;/b&gt;" in html
    before = {p: p.read_bytes() for p in (tmp_path / "lib").rglob("pattern.json")}
    again = build_library(prompts, tmp_path / "lib", config, count=1, texture_model="procedural")
    assert again["reused"] == 2 and {p: p.read_bytes() for p in before} == before


def test_the_stages_are_checked():
    with pytest.raises(ValueError, match="pattern included"):
        GarmentConfig(stages=("drape",))
    with pytest.raises(ValueError, match="add drape"):
        GarmentConfig(stages=("pattern", "render"))


def test_generate_makes_whole_garments_by_default_with_verified_sampling():
    import argparse

    from dresscode.errors import DressCodeError
    from dresscode.garment.config import STAGES
    from dresscode.generate.cli import _config, add_generate_parser, garment_config, stages_of

    parser = argparse.ArgumentParser()
    add_generate_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["generate", "prompts.txt", "--out", "lib"])
    assert stages_of(args.stages) == STAGES
    config = garment_config(args, stages_of(args.stages))
    assert (config.candidates, config.rounds, config.stages) == (4, 2, STAGES)
    patterns = parser.parse_args(["generate", "prompts.txt", "--out", "lib", "--stages", "pattern"])
    assert stages_of(patterns.stages) == ("pattern",) and _config(patterns).candidates == 1
    with pytest.raises(DressCodeError, match="add drape"):
        garment_config(args, stages_of("pattern,render"))


@pytest.mark.slow
def test_one_prompt_gives_a_draped_textured_garment(tmp_path, maker_textured):
    import trimesh

    out = tmp_path / "tee"
    record = maker_textured.make("a t-shirt, short sleeves, hip length in red gingham cotton", out, seed=0)
    assert record["texture_prompt"] == "red gingham cotton" and record["category"] == "t-shirt"
    assert record["status"] == "ok", record["reason"]
    for name in ("pattern.json", "pattern.svg", "diffuse.png", "normal.png", "roughness.png", "garment.glb",
                 "garment.obj", "garment.mtl", "preview.png", "garment.json", "stats.json"):
        assert (out / name).is_file(), name
    scene = trimesh.load(out / "garment.glb")
    garment = next(g for name, g in scene.geometry.items() if "body" not in name)
    material = garment.visual.material
    assert material.baseColorTexture is not None and material.normalTexture is not None
    assert material.metallicRoughnessTexture is not None
    assert np.allclose(np.asarray(material.baseColorFactor, float)[:3] / 255 if np.asarray(material.baseColorFactor).max() > 1
                       else np.asarray(material.baseColorFactor, float)[:3], 1.0)
    saved = json.loads((out / "garment.json").read_text())
    assert [a["attempt"] for a in saved["attempts"]] == list(range(1, len(saved["attempts"]) + 1))
    assert saved["attempts"][-1]["drape"] == "ok" and all(s["status"] == "ok" for s in saved["stages"].values())
    from PIL import Image

    preview = np.asarray(Image.open(out / "preview.png").convert("RGB"), float)
    assert preview.shape[1] == 3 * preview.shape[0]  # three views side by side
    red = (preview[..., 0] > preview[..., 1] + 40) & (preview[..., 0] > preview[..., 2] + 40)
    assert red.mean() > 0.01  # the red check shows on the garment


def test_a_failed_stage_is_a_record_not_a_crash(tmp_path, maker_textured, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("the texture model fell over")

    monkeypatch.setattr(maker_textured.materials, "make", broken)
    config = maker_textured.config
    maker = GarmentMaker(maker_textured.sampler, maker_textured.materials, maker_textured.body,
                         GarmentConfig(**{**FAST, "stages": ("pattern", "texture")}), model_dir=maker_textured.model_dir,
                         body_source="test")
    record = maker.make("a skirt", tmp_path / "skirt")
    assert record["status"] == "failed" and record["failed_stage"] == "texture"
    assert "the texture model fell over" in record["reason"] and Path(tmp_path / "skirt" / "pattern.json").is_file()
    assert config.stages == ("pattern", "drape", "texture", "render")
