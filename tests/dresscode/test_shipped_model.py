"""The shipped SewingGPT model: its files, its text encoder record, and patterns from it on CPU."""

from __future__ import annotations

import json

import pytest
import torch

from dresscode.sewinggpt.cli import default_model_dir

MODEL = default_model_dir()


def test_files_are_there_and_small_enough_to_ship():
    for name in ("config.json", "model.safetensors", "stats.json", "model_card.md"):
        assert (MODEL / name).is_file(), name
    assert (MODEL / "model.safetensors").stat().st_size <= 16 * 1024 * 1024
    config = json.loads((MODEL / "config.json").read_text())
    assert config["text_encoder"]["name"] == "minilm"


@pytest.fixture(scope="module")
def sampler():
    from dresscode.sewinggpt.sample import PatternSampler

    torch.set_num_threads(1)
    return PatternSampler.from_dir(MODEL, device="cpu")  # the packaged MiniLM weights, checked by fingerprint


def test_prompts_give_valid_patterns_of_the_asked_category(sampler):
    from dresscode.garments.attributes import read_attributes
    from dresscode.sewinggpt.sample import SampleConfig

    prompts = {"a knee-length skirt, flared": "skirt", "pants, ankle-length, straight cut": "pants"}
    gen = sampler.generate(list(prompts), seed=0, config=SampleConfig(max_attempts=4))
    assert gen.failed == 0
    got = [read_attributes(item.pattern).category.value for item in gen.items]
    assert got == list(prompts.values())
