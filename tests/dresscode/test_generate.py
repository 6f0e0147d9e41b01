"""Bulk generation (dresscode.generate) with a tiny SewingGPT trained on CPU in seconds.

The files of a run; resuming after a kill (finished chunks skipped, the same manifest); two worker
processes and another chunking give the same samples as one; failing samples are rows; prompt files
and their errors; the ``dresscode generate`` command.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import torch

from dresscode.generate.config import GenerateConfig
from dresscode.generate.library import generate_library
from dresscode.generate.plan import make_chunks, sample_seed
from dresscode.generate.prompts import PromptsError, PromptSpec, read_prompts
from tests.dresscode.test_sewinggpt import TINY, build_tokens

PROMPTS = ["pants", "skirt 2 panels", "sleeveless top"]
# 3 prompts x 2 samples, batches of 2, chunks of 2: three chunks; short garments, two draws at most
CONFIG = GenerateConfig(samples_per_prompt=2, batch_size=2, shard_size=2, max_attempts=2, max_panels=3,
                        devices=("cpu",), contact_sheet_count=4)
CATEGORIES = {"dress", "dress with waistband", "hooded jacket", "jacket", "jumpsuit", "pants", "skirt",
              "sleeveless dress", "sleeveless jacket", "sleeveless top", "t-shirt"}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> Path:
    """A tiny model trained long enough (160 steps, ~7 s) that some of its samples validate."""
    from dresscode.sewinggpt.train import train

    root = tmp_path_factory.mktemp("model")
    tokens = build_tokens(root / "tokens")
    train(tokens, root / "run", replace(TINY, steps=160, log_every=40, eval_every=160))
    return root / "run" / "model"


@pytest.fixture(scope="module")
def prompts_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("prompts") / "prompts.txt"
    path.write_text("# garments\n" + "\n".join(PROMPTS) + "\n\n")
    return path


@pytest.fixture(scope="module")
def reference(model, prompts_file, tmp_path_factory) -> Path:
    """One uninterrupted run with one in-process worker: what every other run must reproduce."""
    out = tmp_path_factory.mktemp("reference")
    generate_library(prompts_file, out, CONFIG, model=model)
    return out


def manifest(out: Path, drop=("seconds",)) -> list[dict]:
    """The manifest rows without the columns that may differ between equal runs (wall time)."""
    return pq.read_table(out / "manifest.parquet").drop_columns(list(drop)).to_pylist()


def test_a_run_writes_patterns_manifest_summary_and_contact_sheet(reference):
    from PIL import Image

    from dresscode.pattern.spec import load_pattern

    rows = manifest(reference)
    assert [r["garment_id"] for r in rows] == [f"p{p:05d}-s{s:03d}" for p in range(3) for s in range(2)]
    assert [r["prompt"] for r in rows] == [p for p in PROMPTS for _ in range(2)]
    assert sum(r["valid"] for r in rows) >= 1, "the 160-step tiny model is expected to validate some samples"
    for r in rows:
        assert r["valid"] == (r["problem"] is None) == (r["problem_kind"] is None)
        assert r["seed"] == sample_seed(0, r["prompt_index"], 0)  # one batch per prompt: its first sample's seed
        folder = reference / "patterns" / r["garment_id"]
        if r["panel_count"]:
            spec = json.loads((folder / "pattern.json").read_text())
            assert len(spec["pattern"]["panels"]) == r["panel_count"] and spec["pattern"]["stitches"] is not None
            assert (folder / "pattern.svg").read_text().lstrip().startswith("<")
        if r["valid"]:
            assert load_pattern(folder / "pattern.json").panel_count == r["panel_count"]  # the strict reader agrees
            assert r["category"] in CATEGORIES or r["attributes_error"]
            assert r["attr_fit"] is not None or r["attributes_error"]
        else:
            assert r["attempts"] == CONFIG.max_attempts and r["category"] is None
    summary = json.loads((reference / "summary.json").read_text())
    assert (summary["planned"], summary["garments"], summary["chunks"], summary["generated"]) == (6, 6, 3, 6)
    assert summary["valid"] + summary["invalid"] == 6 and summary["valid"] == sum(r["valid"] for r in rows)
    assert summary["failed_chunks"] == [] and summary["missing_chunks"] == [] and summary["garments_per_hour"] > 0
    assert sum(summary["problem_kinds"].values()) == summary["invalid"]
    with Image.open(summary["contact_sheet"]) as sheet:
        assert sheet.width >= 256 and sheet.height >= 256
    assert sorted(p.name for p in (reference / "chunks").iterdir()) == [f"chunk-0000{i}.parquet" for i in range(3)]
    assert not list(reference.rglob(".tmp-*"))


def test_resume_after_a_kill_skips_finished_chunks_and_gives_the_same_manifest(model, prompts_file, reference,
                                                                               tmp_path):
    out = tmp_path / "lib"
    done = []

    def killed_after_two_chunks(count):
        done.append(count)
        if sum(done) >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate_library(prompts_file, out, CONFIG, model=model, progress=killed_after_two_chunks)
    assert not (out / "manifest.parquet").exists() and not (out / "chunks" / "chunk-00002.parquet").exists()
    # as if the kill had come inside chunk 1: its patterns written, its record not, a temp file left over
    (out / "chunks" / "chunk-00001.parquet").unlink()
    stale = out / "patterns" / "p00001-s000" / ".tmp-pattern.json.abc123"
    stale.write_text("{half a file")
    kept = {p: p.stat().st_mtime_ns for p in [out / "chunks" / "chunk-00000.parquet",
                                              *(out / "patterns" / "p00000-s000").iterdir()]}

    seen = []
    summary = generate_library(prompts_file, out, CONFIG, model=model, progress=seen.append)
    assert seen[0] == 2 and sum(seen) == 6  # chunk 0 counted as done before any work
    assert summary["reused_chunks"] == 1 and summary["generated"] == 4 and summary["garments"] == 6
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # chunk 0 was not redone: nothing written is lost
    assert not stale.exists() and not list(out.rglob(".tmp-*"))
    assert manifest(out) == manifest(reference)

    again = generate_library(prompts_file, out, CONFIG, model=model)  # a finished run is all reused
    assert again["reused_chunks"] == 3 and again["generated"] == 0 and manifest(out) == manifest(reference)


def test_two_cpu_worker_processes_give_the_same_manifest_as_one(model, prompts_file, reference, tmp_path):
    summary = generate_library(prompts_file, tmp_path / "two", replace(CONFIG, devices=("cpu", "cpu")), model=model)
    assert summary["devices"] == ["cpu", "cpu"] and summary["failed_chunks"] == []
    assert manifest(tmp_path / "two") == manifest(reference)
    for r in manifest(reference):
        if r["panel_count"]:
            name = Path(r["garment_id"], "pattern.json")
            assert (tmp_path / "two" / "patterns" / name).read_bytes() == (reference / "patterns" / name).read_bytes()


def test_the_chunking_does_not_change_the_samples(model, prompts_file, reference, tmp_path):
    summary = generate_library(prompts_file, tmp_path / "big", replace(CONFIG, shard_size=4), model=model)
    assert summary["chunks"] == 2
    assert manifest(tmp_path / "big", drop=("seconds", "chunk")) == manifest(reference, drop=("seconds", "chunk"))


def test_samples_without_a_valid_pattern_are_rows_with_their_reason(model, tmp_path):
    noise = replace(CONFIG, temperature=50.0, top_p=1.0)  # (near) uniform tokens: outlines that cross themselves
    summary = generate_library([PromptSpec("pants", 2), PromptSpec("skirt 2 panels", 1)], tmp_path / "noise", noise,
                               model=model)
    rows = manifest(tmp_path / "noise")
    assert len(rows) == 3 and summary["failed_chunks"] == [] and summary["invalid"] == 3
    for r in rows:
        assert not r["valid"] and r["attempts"] == 2 and r["problem"] and r["problem_kind"]
    assert summary["problem_kinds"] and sum(summary["problem_kinds"].values()) == 3


def test_chunk_keys_follow_what_changes_the_samples():
    specs = [PromptSpec("pants", 3), PromptSpec("a skirt", 2)]
    chunks = make_chunks(specs, CONFIG, "m" * 64)
    assert [[i.garment_id for i in c.items] for c in chunks] == [["p00000-s000", "p00000-s001"],
                                                                 ["p00000-s002", "p00001-s000"], ["p00001-s001"]]
    key = [c.key for c in chunks]
    elsewhere = replace(CONFIG, devices=("cuda:0", "cuda:1"), threads=4)
    assert [c.key for c in make_chunks(specs, elsewhere, "m" * 64)] == key
    for other in (make_chunks(specs, replace(CONFIG, temperature=0.5), "m" * 64), make_chunks(specs, CONFIG, "n" * 64),
                  make_chunks([PromptSpec("trousers", 3), specs[1]], CONFIG, "m" * 64),
                  make_chunks(specs, replace(CONFIG, candidates=4), "m" * 64)):
        assert other[0].key != key[0]
    assert make_chunks([specs[0], PromptSpec("a dress", 2)], CONFIG, "m" * 64)[0].key == key[0]
    assert "candidates" not in CONFIG.result_fields()  # runs from before verified sampling keep their keys
    assert CONFIG.sample_config().candidates == 1 and replace(CONFIG, candidates=3).sample_config().candidates == 3
    with pytest.raises(ValueError, match="multiple of batch size"):
        GenerateConfig(batch_size=4, shard_size=6)


def test_prompt_files_text_and_jsonl(tmp_path):
    text = tmp_path / "p.txt"
    text.write_text("# comment\na skirt\n\n  a t-shirt, short sleeves  \n")
    assert read_prompts(text, count=3) == [PromptSpec("a skirt", 3), PromptSpec("a t-shirt, short sleeves", 3)]
    jsonl = tmp_path / "p.jsonl"
    jsonl.write_text('{"prompt": "a skirt", "count": 4}\n{"prompt": "pants"}\n')
    assert read_prompts(jsonl, count=2) == [PromptSpec("a skirt", 4), PromptSpec("pants", 2)]
    bad = {"missing.txt": None, "empty.txt": "\n# nothing\n", "broken.jsonl": '{"prompt": "a"}\n{"prompt": \n',
           "count.jsonl": '{"prompt": "a", "count": 0}\n', "noprompt.jsonl": '{"count": 2}\n',
           "latin1.txt": "jupe pliss\xe9e\n".encode("latin-1")}
    for name, content in bad.items():
        path = tmp_path / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        elif content is not None:
            path.write_text(content)
        with pytest.raises(PromptsError, match=str(path)):
            read_prompts(path)
    with pytest.raises(PromptsError, match=r"broken\.jsonl:2: not JSON"):
        read_prompts(tmp_path / "broken.jsonl")


def test_cli_generate_reports_a_bad_prompts_file_in_one_line(tmp_path, capsys, model):
    from dresscode.cli import main

    bad = tmp_path / "prompts.jsonl"
    bad.write_text('{"prompt": "a skirt"}\nnot json\n')
    assert main(["generate", str(bad), "--out", str(tmp_path / "out"), "--model", str(model)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{bad}:2" in err and err.startswith("dresscode generate: error:")
    assert not (tmp_path / "out" / "plan.json").exists()


def test_cli_generate_without_orchestrator(tmp_path, capsys, model, prompts_file):
    from dresscode.cli import main

    out = tmp_path / "cli"
    code = main(["generate", str(prompts_file), "--out", str(out), "--model", str(model), "--count", "1",
                 "--seed", "3", "--devices", "cpu", "--stages", "pattern", "--batch-size", "1", "--attempts", "1", "--max-panels", "3",
                 "--no-orchestrator"])
    assert code == 0 and "library:" in capsys.readouterr().out
    rows = manifest(out)
    assert [r["seed"] for r in rows] == [sample_seed(3, i, 0) for i in range(3)]  # batch 1: each its own seed
    assert main(["generate", "--prompt", "a skirt", "--out", str(tmp_path / "one"), "--model", str(model),
                 "--devices", "cpu", "--stages", "pattern", "--attempts", "1", "--max-panels", "3",
                 "--no-orchestrator"]) == 0
    assert manifest(tmp_path / "one")[0]["prompt"] == "a skirt"
