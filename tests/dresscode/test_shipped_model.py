"""The shipped SewingGPT model: its files, its text encoder record, and patterns from it on CPU."""

from __future__ import annotations

import json

import numpy as np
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


def test_panels_over_the_size_cap_are_drawn_again_while_sampling(sampler):
    """With a cap at the 90th percentile of the panel sizes drawn without one, finished panels over it are
    redrawn in place: fewer remain. (A cap at the median flags most panels of a model that is sure of its
    sizes, the 7M one shipped since 2026-12-19: its redraws then find no smaller panel for that place.)"""
    from dataclasses import replace

    from dresscode.sewinggpt.sample import SampleConfig
    from dresscode.tokens.codec import panel_extents

    prompts, config = ["a knee-length skirt, flared", "pants, ankle-length"] * 2, SampleConfig(panel_redraws=0)
    cap, sampler.extent_cap = sampler.extent_cap, None
    try:
        plain, _ = sampler.sample_tokens(prompts, seed=1, config=config)
        sampler.extent_cap = np.quantile(np.concatenate([panel_extents(q, sampler.stats) for q in plain]), 0.9,
                                         axis=0)
        capped, counters = sampler.sample_tokens(prompts, seed=1, config=replace(config, panel_redraws=3))
        over = [int(sum((panel_extents(q, sampler.stats) > sampler.extent_cap).any(axis=1).sum() for q in qs))
                for qs in (plain, capped)]
    finally:
        sampler.extent_cap = cap
    assert counters["panel_redraws"] > 0 and over[1] < over[0], (counters, over)
