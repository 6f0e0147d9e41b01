"""The held-out evaluation: prompts file, metrics computed from what a sampler returns, report files."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from dresscode.evaluate import sewinggpt_eval as ev
from dresscode.garments import attributes as A
from dresscode.garments.categories import Category
from dresscode.sewinggpt.sample import Generated, Generation

VALUES = {"sleeve_length": A.SleeveLength, "garment_length": A.GarmentLength, "fit": A.Fit,
          "neckline_depth": A.NecklineDepth, "flare": A.Flare, "category": Category}


def test_prompts_cover_every_category_in_both_styles_with_valid_labels():
    prompts = ev.load_prompts()
    assert len(prompts) >= 100
    assert len({p["prompt"] for p in prompts}) == len(prompts)
    cats = Counter(p["expect"]["category"] for p in prompts)
    assert set(cats) == {c.value for c in Category} and min(cats.values()) >= 8
    assert {p["style"] for p in prompts} == {"paper", "free"}
    for p in prompts:
        for k, v in p["expect"].items():
            assert v in {e.value for e in VALUES[k]}, (p["prompt"], k, v)


def test_second_prompt_set_is_free_wording_with_valid_labels_and_new_prompts():
    second = ev.load_prompts(ev.PROMPTS_FILE.with_name("heldout_prompts_b.json"))
    first = {p["prompt"] for p in ev.load_prompts()}
    cats = Counter(p["expect"]["category"] for p in second)
    assert set(cats) == {c.value for c in Category} and min(cats.values()) >= 4
    assert {p["style"] for p in second} == {"free"} and not first & {p["prompt"] for p in second}
    for p in second:
        for k, v in p["expect"].items():
            assert v in {e.value for e in VALUES[k]}, (p["prompt"], k, v)


@pytest.fixture(scope="module")
def library_by_category():
    """One decoded (canonical) library garment per category, with its statistics."""
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template
    from dresscode.tokens.codec import decode_tokens, encode_features, pattern_features
    from dresscode.tokens.stats import fit_stats

    rng = np.random.default_rng(3)
    patterns = [Template.from_spec(s, name=n).sample(rng).pattern for n, s in templates_for().items()]
    feats = [pattern_features(p) for p in patterns]
    stats = fit_stats(feats)
    out = {}
    for f in feats:
        p = decode_tokens(encode_features(f, stats), stats)
        out.setdefault(A.read_attributes(p).category.value, p)
    return out, stats


class FixedSampler:
    """Returns a chosen pattern for each prompt: no model, so the metrics alone are under test."""

    def __init__(self, choose):
        self.choose = choose

    def generate(self, prompts, *, seed=0, config=None):
        items = [Generated(p, np.zeros(1, np.int16), self.choose(p), [], 1) for p in prompts]
        return Generation(items)


def _references(library):
    return [ev.Reference(f"ref-{c}", p, A.read_attributes(p), ev._signature(p)) for c, p in library.items()]


def test_metrics_follow_what_the_sampler_returns(library_by_category):
    library, _ = library_by_category
    prompts = [p for p in ev.load_prompts() if p["expect"]["category"] in library]
    by_prompt = {p["prompt"]: p["expect"]["category"] for p in prompts}
    refs = _references(library)

    oracle = FixedSampler(lambda prompt: library[by_prompt[prompt]])
    summary, rows = ev.evaluate(oracle, prompts, refs, samples=2)
    assert summary["first_try_validity"] == 1.0 and summary["category_accuracy"] == 1.0
    assert summary["samples"] == 2 * len(prompts)
    # identical samples: no diversity; a reference with every label of the prompt is the sample itself
    assert summary["diversity_panel_l2_cm"] == 0.0
    exact = [r for r in rows if r.get("nearest_id") == f"ref-{by_prompt[r['prompt']]}"]
    assert exact and all(r["nearest_l2_cm"] < 1e-9 for r in exact)

    skirts = FixedSampler(lambda prompt: library["skirt"])
    summary, _ = ev.evaluate(skirts, prompts, refs, samples=1)
    share = sum(p["expect"]["category"] == "skirt" for p in prompts) / len(prompts)
    assert summary["category_accuracy"] == pytest.approx(share)
    assert 0 < summary["per_attribute"]["garment_length"]["accuracy"] < 1


def test_invalid_first_draws_count_against_validity(library_by_category):
    library, _ = library_by_category
    prompts = ev.load_prompts()[:6]

    class Flaky(FixedSampler):
        def generate(self, prompts, *, seed=0, config=None):
            gen = super().generate(prompts, seed=seed, config=config)
            gen.items[0] = replace(gen.items[0], attempts=2)  # valid only on its second draw
            gen.items[1] = Generated(prompts[1], gen.items[1].tokens, None, ["decode: broken"], 4)
            gen.items[2] = replace(gen.items[2], candidates=8)  # verified: a second round of 4 was drawn
            return gen

    summary, rows = ev.evaluate(Flaky(lambda p: library["skirt"]), prompts, [], samples=1, batch=6)
    assert summary["first_try_validity"] == pytest.approx(4 / 6)
    assert summary["validity_after_retries"] == pytest.approx(5 / 6)
    assert rows[1]["problem"] == "decode: broken"
    assert summary["candidates_per_sample"] == pytest.approx((8 + 5) / 6) and rows[2]["candidates"] == 8


def test_report_files(library_by_category, tmp_path):
    import pandas as pd

    library, _ = library_by_category
    prompts = [p for p in ev.load_prompts() if p["expect"]["category"] in library][:12]
    summary, rows = ev.evaluate(FixedSampler(lambda p: library["pants"]), prompts, _references(library), samples=2)
    ev.write_report(tmp_path, summary, rows, prompts)
    assert json.loads((tmp_path / "summary.json").read_text())["samples"] == 24
    table = pd.read_parquet(tmp_path / "samples.parquet")
    assert len(table) == 24 and set(table["valid"]) == {True}
    assert (tmp_path / "samples.png").stat().st_size > 10_000


def test_a_report_cut_short_leaves_no_summary_and_no_half_file(library_by_category, tmp_path, monkeypatch):
    """summary.json is the finished mark, written last: before, it came first and a kill while the samples
    were written left a summary beside half a Parquet file."""
    import dresscode.pattern.draw as draw

    library, _ = library_by_category
    prompts = [p for p in ev.load_prompts() if p["expect"]["category"] in library][:4]
    summary, rows = ev.evaluate(FixedSampler(lambda p: library["pants"]), prompts, _references(library), samples=1)

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # the run stops while drawing the contact sheet

    monkeypatch.setattr(draw, "contact_sheet", killed)
    with pytest.raises(KeyboardInterrupt):
        ev.write_report(tmp_path, summary, rows, prompts)
    assert not (tmp_path / "summary.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["samples.parquet"]  # whole, no temp file beside it
    monkeypatch.undo()
    ev.write_report(tmp_path, summary, rows, prompts)  # run again: the same report
    assert json.loads((tmp_path / "summary.json").read_text()) == json.loads(json.dumps(summary))
