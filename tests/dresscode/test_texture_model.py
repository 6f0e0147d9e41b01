"""The tileable latent diffusion model on tiny random configs: circularity, training, checkpoints, editing."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import torch
from torch import nn

from dresscode.evaluate.texture_metrics import material_seam_ratios, summarise
from dresscode.texture.data.pool import build_pool
from dresscode.texture.maps import TextureError
from dresscode.texture.model.circular import (
    circular_report,
    make_circular,
    make_zero_padded,
    require_circular,
)
from dresscode.texture.model.conditioning import make_conditioner
from dresscode.texture.model.network import PRESETS, SHIPPED_PRESET, TextureModel
from dresscode.texture.model.sampling import generate, img2img, inpaint, native_bfloat16, resolve_precision, to_materials
from dresscode.texture.procedural.materials import sample_material
from dresscode.texture.train.checkpoint import load_train_state, stage_info
from dresscode.texture.train.config import TrainConfig
from dresscode.texture.train.loop import LoopSpec, run_loop
from dresscode.texture.train.losses import decoders_loss, diffusion_loss, spectrum_l1, vae_loss
from dresscode.texture.train.stages import setup, train

TINY = {"preset": "tiny", "pool_size": 8, "judge_pool_size": 8, "eval_pool_size": 4, "batch_vae": 2,
        "batch_decoders": 2, "batch_unet": 4, "batch_judge": 4, "eval_prompts": 2, "eval_size": 32, "workers": 1,
        "warmup_steps": 1, "log_every": 1, "device": "cpu"}


@pytest.fixture(scope="module")
def text():
    return make_conditioner("minilm")


@pytest.fixture()
def tiny_model():
    torch.manual_seed(0)
    return TextureModel.build(PRESETS["tiny"], cross_attention_dim=384).eval()


def test_circular_convolutions_commute_with_rolls():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Conv2d(3, 8, 3, padding=1), nn.SiLU(), nn.Conv2d(8, 8, 3, stride=2, padding=1),
                        nn.SiLU(), nn.Conv2d(8, 4, 5, padding=2))
    x = torch.randn(2, 3, 16, 16)
    flat = copy.deepcopy(net)
    assert make_circular(net)["conv2d"] == 3 and make_circular(net)["already"] == 3       # idempotent
    roll = lambda t, s: torch.roll(t, (s, -s), dims=(2, 3))
    torch.testing.assert_close(net(roll(x, 4)), roll(net(x), 2))
    assert (flat(roll(x, 4)) - roll(flat(x), 2)).abs().max() > 1e-3                      # zeros break it
    net[0].padding_mode = "circular"                                                     # the flag alone is not used
    torch.testing.assert_close(net(roll(x, 4)), roll(net(x), 2))


def test_every_part_is_circular_including_the_encoder_downsample_pad(tiny_model):
    for name, module in tiny_model.parts.items():
        report = circular_report(module)
        assert report["zero_padded"] == 0 and report["circular"] > 0, (name, report)
    x = torch.rand(1, 3, 32, 32)
    with torch.no_grad():
        z = tiny_model.vae.encode(x * 2 - 1).latent_dist.mean                  # stride 2: the (0,1,0,1) pad
        z_rolled = tiny_model.vae.encode(torch.roll(x, (6, 2), (2, 3)) * 2 - 1).latent_dist.mean
        torch.testing.assert_close(z_rolled, torch.roll(z, (3, 1), (2, 3)), atol=1e-5, rtol=1e-4)
        latents = torch.randn(1, 4, 8, 8)
        states = torch.randn(1, 5, 384)
        out = tiny_model.unet(latents, torch.tensor([300]), encoder_hidden_states=states).sample
        out_rolled = tiny_model.unet(torch.roll(latents, (2, 4), (2, 3)), torch.tensor([300]),
                                     encoder_hidden_states=states).sample
        torch.testing.assert_close(out_rolled, torch.roll(out, (2, 4), (2, 3)), atol=1e-5, rtol=1e-4)
    zero = copy.deepcopy(tiny_model.vae)
    make_zero_padded(zero)
    with pytest.raises(RuntimeError, match="pad with zeros"):
        require_circular(zero, "vae")


def test_random_model_maps_tile_and_a_zero_padded_one_does_not(tiny_model, text):
    made = generate(tiny_model, text, ["red gingham", "black leather"], size=32, steps=2, seed=3)
    assert summarise(material_seam_ratios(m)["all"] for m in made)["mean"] < 1.35
    zero = copy.deepcopy(tiny_model)
    for module in zero.parts.values():
        make_zero_padded(module)
    materials = [sample_material(s, 32, family="polka_dots") for s in range(3)]
    with torch.no_grad():
        def seams(model):
            x = torch.from_numpy(np.stack([m.diffuse.transpose(2, 0, 1) for m in materials]))
            out = to_materials(model.decode(model.encode(x)), ["dots"] * len(materials))
            return summarise(material_seam_ratios(m)["all"] for m in out)["mean"]
        circular, padded = seams(tiny_model), seams(zero)
    assert circular < 1.35 and padded > 1.3 * circular, (circular, padded)


def test_bfloat16_generation_makes_what_float32_makes_and_a_bad_precision_is_refused(tiny_model, text):
    kwargs = {"size": 32, "steps": 3, "seed": 5}
    full = generate(tiny_model, text, ["navy stripes", "tan leather"], **kwargs)
    half = generate(tiny_model, text, ["navy stripes", "tan leather"], precision="bfloat16", **kwargs)
    for a, b in zip(full, half):
        assert b.meta["precision"] == "bfloat16" and b.diffuse.dtype == np.float32
        assert 0 < np.abs(a.diffuse - b.diffuse).mean() < 0.02           # rounded, not another texture
        np.testing.assert_allclose(np.linalg.norm(b.normal, axis=-1), 1.0, atol=1e-3)
    with pytest.raises(TextureError, match="precision 'half'"):
        generate(tiny_model, text, ["x"], precision="half", **kwargs)


def test_dpm_solver_follows_the_same_schedule_and_an_unknown_solver_is_refused(tiny_model, text):
    kwargs = {"size": 32, "seed": 5}
    ddim = generate(tiny_model, text, ["navy stripes"], steps=40, **kwargs)[0]
    dpm = generate(tiny_model, text, ["navy stripes"], steps=12, solver="dpm++", **kwargs)[0]
    one = generate(tiny_model, text, ["navy stripes"], steps=1, **kwargs)[0]  # one step: far from converged
    assert dpm.meta["solver"] == "dpm++" and ddim.meta["solver"] == "ddim"
    # the second-order solver at 12 steps lands nearer 40 DDIM steps than a single step does
    assert np.abs(dpm.diffuse - ddim.diffuse).mean() < np.abs(one.diffuse - ddim.diffuse).mean()
    with pytest.raises(ValueError, match="unknown texture solver"):
        generate(tiny_model, text, ["x"], steps=2, solver="euler", **kwargs)


def test_auto_precision_is_bfloat16_only_on_a_cpu_that_computes_it():
    cpu = torch.device("cpu")
    assert resolve_precision(cpu) == ("bfloat16" if native_bfloat16(cpu) else "float32")
    assert resolve_precision(torch.device("cuda")) == "float32"   # slower in bfloat16 on an H100 (model card)
    assert resolve_precision(torch.device("cuda"), "bfloat16") == "bfloat16"


def _fixed(loss_fn, *args, seed=0):
    return loss_fn(*args, generator=torch.Generator().manual_seed(seed))[0]


def test_two_steps_of_each_trainer_lower_its_loss_and_checkpoint(tmp_path, tiny_model, text):
    pool = build_pool(4, 32, workers=1)
    maps = pool.maps[:4].float()
    states, mask = text.encode(pool.captions[:4])
    scheduler = tiny_model.noise_scheduler()
    cases = {
        "vae": ({"vae": tiny_model.vae}, lambda: _fixed(vae_loss, tiny_model, maps)),
        "decoders": ({"normal_decoder": tiny_model.normal_decoder, "roughness_decoder": tiny_model.roughness_decoder},
                     lambda: _fixed(decoders_loss, tiny_model, maps)),
        "unet": ({"unet": tiny_model.unet},
                 lambda: _fixed(diffusion_loss, tiny_model, tiny_model.encode(maps[:, :3]).detach(), states, mask,
                                scheduler)),
    }
    saved = []
    for name, (modules, loss) in cases.items():
        for m in modules.values():
            m.requires_grad_(True)
        with torch.no_grad():
            before = float(loss())
        spec = LoopSpec(name, modules, lr=3e-3, seconds=600, max_steps=2, warmup_steps=1, ema=("unet",) if name == "unet" else ())
        summary, _ = run_loop(spec, lambda step, loss=loss: (loss(), {}), run_dir=tmp_path, device=torch.device("cpu"),
                                    resume=False, save=lambda mods: saved.append(sorted(mods)))
        with torch.no_grad():
            after = float(loss())
        assert summary["steps"] == 2 and after < before, (name, before, after)
        assert stage_info(tmp_path, name)["done"] is True
        restored = {k: copy.deepcopy(v) for k, v in modules.items()}
        for v in restored.values():
            for p in v.parameters():
                p.data.zero_()
        assert load_train_state(tmp_path, name, restored)["step"] == 2
        for k in modules:
            torch.testing.assert_close(restored[k].state_dict(), modules[k].state_dict())
    assert saved[-1] == ["unet"]


def test_spectrum_loss_sees_a_lost_weave_more_than_a_colour_shift(tiny_model):
    """Per unit of pixel L1, a blur that removes fine detail costs the spectrum term far more than a
    colour offset does (one DC coefficient); the VAE loss adds the term only when weighted."""
    g = torch.Generator().manual_seed(0)
    x = torch.rand(1, 3, 64, 64, generator=g)  # fine-grained, all frequencies
    blurred = torch.nn.functional.avg_pool2d(torch.nn.functional.pad(x, (1, 1, 1, 1), mode="circular"), 3, 1)
    shifted = x + 0.1
    per_l1 = [float(spectrum_l1(y, x) / (y - x).abs().mean()) for y in (blurred, shifted)]
    assert per_l1[0] > 10 * per_l1[1]
    maps = torch.rand(2, 8, 32, 32)
    torch.manual_seed(0)
    plain, logs = vae_loss(tiny_model, maps)
    torch.manual_seed(0)
    weighted, logs_w = vae_loss(tiny_model, maps, spectrum_weight=2.0)
    assert "spectrum" not in logs and torch.isclose(weighted, plain + 2.0 * logs_w["spectrum"])


def test_reconstruction_metrics_report_the_flat_normal_and_mean_roughness_baselines():
    from dresscode.texture.data.pool import build_pool
    from dresscode.texture.evaluation.metrics import reconstruction_metrics

    pool = build_pool(4, 32, workers=1).to("cpu")

    class Flat:  # decodes every material to a flat normal map and one roughness: the baselines themselves
        device = torch.device("cpu")

        def encode(self, diffuse):
            return diffuse

        def decode(self, diffuse):
            normal = torch.zeros_like(diffuse)
            normal[:, 2] = 1
            return {"diffuse": diffuse, "normal": normal, "roughness": torch.full_like(diffuse[:, :1], 0.5)}

    m = reconstruction_metrics(Flat(), pool, count=4, batch_size=2)
    assert m["count"] == 4 and m["diffuse_psnr_db"] > 90                       # the diffuse went through unchanged
    assert m["normal_angle_flat_map_deg"] > 1 and m["normal_angle_deg"] == pytest.approx(m["normal_angle_flat_map_deg"])
    assert m["roughness_mae"] >= m["roughness_mae_own_median"] > 0              # no constant beats the median


def test_adherence_by_family_counts_what_the_judge_saw_instead():
    from dresscode.evaluate.texture_metrics import by_family

    rows = by_family(["satin", "leather", "leather", "twill", "twill"], ["red", "red", "grey", "navy", "navy"],
                     ["satin", "satin", "satin", "twill", None], ["red", "grey", "grey", "navy", "navy"])
    assert list(rows) == ["satin", "twill"]                              # unlabelled rows are left out
    assert rows["satin"]["count"] == 3 and rows["satin"]["family_accuracy"] == pytest.approx(1 / 3)
    assert rows["satin"]["colour_accuracy"] == pytest.approx(2 / 3) and rows["satin"]["seen_as"] == {"leather": 2}
    assert rows["twill"] == {"count": 1, "family_accuracy": 1.0, "colour_accuracy": 1.0, "seen_as": {}}


def test_checkpoint_round_trip(tmp_path, tiny_model):
    tiny_model.scaling_factor = 0.7
    tiny_model.save(tmp_path, dtype=torch.float32)
    doc = json.loads((tmp_path / "config.json").read_text())
    assert set(doc["parts"]) == {"vae", "normal_decoder", "roughness_decoder", "unet"}
    back = TextureModel.load(tmp_path).eval()
    assert back.config == tiny_model.config and back.scaling_factor == pytest.approx(0.7)
    latents = torch.randn(1, 4, 8, 8)
    with torch.no_grad():
        a, b = tiny_model.decode(latents), back.decode(latents)
    for key in a:
        torch.testing.assert_close(a[key], b[key])
    for name in back.parts:
        assert circular_report(getattr(back, name))["zero_padded"] == 0


def test_inpainting_keeps_unmasked_pixels_and_edits_tile(tiny_model, text):
    original = sample_material(1, 32, family="gingham")
    mask = np.zeros((32, 32), np.float32)
    mask[8:24, 4:20] = 1.0
    edited = inpaint(tiny_model, text, original, mask, "black leather", steps=3, seed=1)
    keep = mask == 0
    np.testing.assert_array_equal(edited.diffuse[keep], original.diffuse[keep])
    np.testing.assert_array_equal(edited.normal[keep], original.normal[keep])
    np.testing.assert_array_equal(edited.roughness[keep], original.roughness[keep])
    assert np.abs(edited.diffuse[12:20, 8:16] - original.diffuse[12:20, 8:16]).mean() > 1e-3
    np.testing.assert_allclose(np.linalg.norm(edited.normal, axis=-1), 1.0, atol=0.011)
    sketch = np.ones((32, 32, 3), np.float32)
    sketch[:, 14:18] = (0.8, 0.1, 0.1)                       # a red stripe drawn on white
    redrawn = img2img(tiny_model, text, original, "red stripes", strength=0.5, sketch=sketch, steps=4, seed=2)
    assert redrawn.size == original.size and np.isfinite(redrawn.diffuse).all()
    with pytest.raises(Exception, match="multiple of"):
        generate(tiny_model, text, ["x"], size=30, steps=1)


def test_train_end_to_end_then_resume_one_stage(tmp_path):
    run = tmp_path / "run"
    summary = train(run, TrainConfig(**TINY, max_steps=2, minutes=5))
    for name in ("config.json", "vae.safetensors", "normal_decoder.safetensors", "roughness_decoder.safetensors",
                 "unet.safetensors", "judge.safetensors", "metrics.json", "model_card.md", "train.json"):
        assert (run / name).is_file(), name
    assert {s: summary[s]["steps"] for s in ("vae", "decoders", "unet", "judge")} == dict.fromkeys(
        ("vae", "decoders", "unet", "judge"), 2)
    metrics = json.loads((run / "metrics.json").read_text())
    assert {"reconstruction", "tileability", "adherence", "generation"} <= set(metrics)
    assert metrics["tileability"]["untiled_photo_crops"]["median"] > 1.5
    ceiling = metrics["adherence"]["judge_on_vae_reconstructions"]  # what the latent space leaves to find
    assert ceiling["count"] > 0 and 0.0 <= ceiling["family_accuracy"] <= 1.0
    judged = metrics["adherence"]["generated"]["by_family"]
    assert sum(row["count"] for row in judged.values()) == metrics["adherence"]["generated"]["count"]
    card = (run / "model_card.md").read_text()
    assert "## Prompt adherence by family" in card and all(f"| {family} |" in card for family in judged)
    model = TextureModel.load(run)
    assert model.trained["unet"]["steps"] == 2 and model.scaling_factor != 1.0
    with pytest.raises(Exception, match="already holds"):
        setup(run, TrainConfig(**TINY))
    again = train(run, TrainConfig(**{**TINY, "stages": ("unet",), "eval_prompts": 0}, max_steps=2), resume=True)
    assert again["unet"]["steps"] == 4                                 # continued from its train state
    from dresscode.texture.train.__main__ import main

    assert main(["--out", str(run), "--preset", "tiny", "--evaluate", "--eval-guidance", "1.5", "--eval-steps", "3",
                 "--eval-precision", "bfloat16"]) == 0
    evaluated = json.loads((run / "metrics.json").read_text())  # evaluation alone, at 3 DDIM steps, in bfloat16
    assert set(evaluated["adherence"]["by_guidance"]) == {"1.5"} and evaluated["generation"]["steps"] == 3
    assert evaluated["generation"]["precision"] == "bfloat16"
    with pytest.raises(TextureError, match="eval_precision 'half'"):
        TrainConfig(**TINY, eval_precision="half")
    card = (run / "model_card.md").read_text()
    assert "| unet |" in card and "Metrics" in card


def test_vae_stage_trains_on_windows_and_shares_are_checked(tmp_path, monkeypatch, capsys):
    import dresscode.texture.train.stages as T
    from dresscode.texture.train.__main__ import main
    from dresscode.texture.train.config import stage_seconds

    seen = []

    def recording_loss(model, maps, **kw):
        seen.append(tuple(maps.shape[-2:]))
        return vae_loss(model, maps, **kw)

    monkeypatch.setattr(T, "vae_loss", recording_loss)
    crop = PRESETS["tiny"].resolution // 2
    options = {**TINY, "stages": ("vae",), "eval_prompts": 0, "crop_vae": crop, "shares": (1.0, 0.0, 0.0, 0.0)}
    summary = train(tmp_path / "run", TrainConfig(**options, max_steps=2))
    assert summary["vae"]["steps"] == 2 and seen == [(crop, crop)] * 2      # windows, not whole tiles
    assert stage_seconds(TrainConfig(**options, minutes=2)) == {"vae": 120.0}
    with pytest.raises(SystemExit) as exited:                            # the flag's count: the parser says so
        main(["--out", str(tmp_path / "other"), "--shares", "1,2"])
    assert exited.value.code == 2 and "--shares: '1,2': give 4" in capsys.readouterr().err
    assert main(["--out", str(tmp_path / "other"), "--shares", "0,0,0,0"]) == 2  # the values: the config says so
    assert "shares (0.0, 0.0, 0.0, 0.0): give 4 non-negative numbers" in capsys.readouterr().err


def test_the_training_path_imports_no_export_or_orchestration_packages():
    """The GPU training machine has torch, numpy, transformers, safetensors (+ a carried diffusers)."""
    import subprocess
    import sys

    code = ("import sys; import dresscode.texture.train.__main__, dresscode.texture.evaluation.report, "
            "dresscode.texture.evaluation.judge, dresscode.texture.model.conditioning; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'OpenImageIO', 'trimesh', 'prefect', 'pyarrow', "
            "'pandas', 'skimage', 'dresscode.text'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]", out


@pytest.mark.parametrize("name", ["small", SHIPPED_PRESET])
def test_shipped_size_presets_keep_every_weight_file_under_16_mb_and_the_innermost_grid(name):
    config = PRESETS[name]
    model = TextureModel.build(config, cross_attention_dim=384)
    for part, module in model.parts.items():
        assert 2 * sum(p.numel() for p in module.parameters()) < 16e6, (name, part)  # float16 files
    assert model.stride == 32  # the U-Net's innermost grid: 8 x 8 for a 256 px tile, whatever the VAE's stride
    assert config.vae_stride * 2 ** (len(config.unet_channels) - 1) == 32
