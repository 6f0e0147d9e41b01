"""kill -9 in the middle of every stage, then the same command again: the result is the uninterrupted one.

Each test runs a command in its own process, waits until some but not all of its resume units are
on disk (ingest parts, caption parts and renders, the text-embedding part, training checkpoints,
generation chunk records, drapes), kills it with SIGKILL, plants the temp files a write killed
before its rename leaves, and runs the same command to its end. A second folder gets the same
command uninterrupted. Every command runs in its own working folder with the same relative
arguments, so that the paths the outputs record are the same in both folders. Caption and drape,
which do not sweep temp files yet, have their planted-file checks apart (strict xfails).

Compared: the tables (sorted by id), the spec / pattern / mesh files byte for byte, the reports
without their timings; no id twice, no temp file left, and the units finished before the kill
reused (their files untouched), not redone. Generation also runs once through the default
orchestrator (Prefect's local server, a fresh PREFECT_HOME), whose result cache must not hand back
a chunk the killed run never finished.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from tests.reliability.commands import (command_env, dresscode, file_bytes, kill_when, leftovers, plant_temp_file,
                                        start)
from tests.reliability.fake_vlm import GOOD_CAPTION, FakeVLM

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="process sessions and SIGKILL: Linux")


def _table(path: Path, by: list[str], drop: tuple[str, ...] = ()) -> pd.DataFrame:
    frame = pq.read_table(path).to_pandas().drop(columns=list(drop))
    return frame.sort_values(by, kind="stable").reset_index(drop=True)


def _json(path: Path, drop: tuple[str, ...] = ()) -> dict:
    return {k: v for k, v in json.loads(path.read_text()).items() if k not in drop}


def _mtimes(paths) -> dict[str, int]:
    return {str(p): Path(p).stat().st_mtime_ns for p in paths}


def _safetensors(path: Path) -> tuple[dict, bytes]:
    """(header, tensor bytes): the header's metadata is a Rust HashMap, written in a per-process order."""
    import struct

    data = path.read_bytes()
    (n,) = struct.unpack("<Q", data[:8])
    return json.loads(data[8:8 + n]), data[8 + n:]


def _folders(tmp_path: Path) -> tuple[Path, Path, dict]:
    killed, whole = tmp_path / "killed", tmp_path / "whole"
    killed.mkdir()
    whole.mkdir()
    return killed, whole, command_env(tmp_path / "prefect")


def _only(folder: Path, pattern: str) -> Path:
    (found,) = folder.glob(pattern)
    return found


# --- ingest ----------------------------------------------------------------------------------------


def test_ingest_resumes_from_its_finished_parts(tmp_path):
    killed, whole, env = _folders(tmp_path)
    args = ["ingest", "library", "--out", "ds", "--per-category", "20", "--chunk-size", "8", "--no-orchestrator"]
    running = start(args, killed, env)
    parts = lambda: list(killed.glob("ds/v-*/parts/part-*.parquet"))  # noqa: E731
    kill_when(running, lambda: len(parts()) >= 3, done=lambda: (killed / "ds" / "LATEST").exists())
    vdir = _only(killed / "ds", "v-*")
    before = _mtimes(parts())
    assert 3 <= len(before) < 28  # 220 garments in chunks of 8: some parts, not all
    plant_temp_file(vdir / "parts", f"part-{len(before):05d}.parquet")
    plant_temp_file(vdir / "specs", "lib_tshirt_00019.json")

    dresscode(args, killed, env)
    dresscode(args, whole, env)
    assert _mtimes(before) == before, "a part finished before the kill was written again"
    other = _only(whole / "ds", "v-*")
    assert vdir.name == other.name
    manifest = _table(vdir / "manifest.parquet", ["garment_id"])
    assert manifest["garment_id"].is_unique and len(manifest) == 220
    pd.testing.assert_frame_equal(manifest, _table(other / "manifest.parquet", ["garment_id"]))
    pd.testing.assert_frame_equal(_table(vdir / "quarantine.parquet", ["input"]),
                                  _table(other / "quarantine.parquet", ["input"]))
    specs = file_bytes(vdir, "specs/*.json")
    assert len(specs) == 220 and specs == file_bytes(other, "specs/*.json")
    assert _json(vdir / "dataset.json", ("seconds",)) == _json(other / "dataset.json", ("seconds",))
    assert (vdir / "contact_sheet.png").read_bytes() == (other / "contact_sheet.png").read_bytes()
    assert leftovers(killed / "ds") == []


# --- caption ---------------------------------------------------------------------------------------


def _dataset(cwd: Path, env: dict, per_category: int = 1) -> Path:
    dresscode(["ingest", "library", "--out", "ds", "--per-category", str(per_category), "--no-orchestrator"], cwd, env)
    return _only(cwd / "ds", "v-*")


def test_caption_resumes_from_its_parts_and_renders(tmp_path):
    """Offline, then VLM captions (a local fake service): killed while the VLM captioner renders."""
    killed, whole, env = _folders(tmp_path)
    with FakeVLM() as vlm:
        env.update(DRESSCODE_VLM_BASE_URL=vlm.url, DRESSCODE_VLM_MODEL="fake-vlm", DRESSCODE_VLM_API_KEY="sk-resume")
        vdirs = [_dataset(cwd, env) for cwd in (killed, whole)]
        args = ["caption", "ds", "--captioner", "offline", "--captioner", "vlm", "--no-orchestrator"]
        running = start(args, killed, env)
        renders = lambda: list(vdirs[0].glob("renders/*.png"))  # noqa: E731
        kill_when(running, lambda: len(renders()) >= 6, done=lambda: (vdirs[0] / "caption_parts" / "vlm").exists())
        offline_part = _mtimes(vdirs[0].glob("caption_parts/offline/*.parquet"))
        rendered = _mtimes(renders())
        assert len(offline_part) == 1 and 6 <= len(rendered) < 22  # 11 garments, front and back

        dresscode(args, killed, env)
        dresscode(args, whole, env)
    assert _mtimes(offline_part) == offline_part and _mtimes(rendered) == rendered, "finished work was redone"
    # created_at is the wall-clock second each chunk ran: the one column that is not deterministic
    keys = ["garment_id", "captioner", "caption"]
    captions = [_table(v / "captions.parquet", keys, drop=("created_at",)) for v in vdirs]
    pd.testing.assert_frame_equal(*captions)
    vlm_rows = captions[0][captions[0]["captioner"] == "vlm"]
    assert vlm_rows["garment_id"].is_unique and len(vlm_rows) == 11 and set(vlm_rows["caption"]) == {GOOD_CAPTION}
    assert not captions[0].duplicated(keys).any()
    assert all(pq.read_table(v / "caption_failures.parquet").num_rows == 0 for v in vdirs)
    assert leftovers(vdirs[0]) == []


def test_caption_sweeps_what_a_killed_write_left(tmp_path):
    env = command_env(tmp_path / "prefect")
    vdir = _dataset(tmp_path, env)
    dresscode(["caption", "ds", "--no-orchestrator"], tmp_path, env)
    plant_temp_file(vdir / "caption_parts" / "offline", "part-00000.parquet")
    plant_temp_file(vdir / "renders", "lib_tshirt_00000_front.png")
    dresscode(["caption", "ds", "--per-garment", "2", "--no-orchestrator"], tmp_path, env)
    assert leftovers(vdir) == []


# --- tokenize --------------------------------------------------------------------------------------


def test_tokenize_resumes_its_text_encoding(tmp_path):
    killed, whole, env = _folders(tmp_path)
    for cwd in (killed, whole):
        _dataset(cwd, env, per_category=8)
    args = ["tokenize", "ds", "--out", "tok", "--shard-rows", "8", "--no-orchestrator"]
    running = start(args, killed, env)
    embedded = lambda: list(killed.glob("tok/t-*/embed_parts/part-*.npy"))  # noqa: E731
    kill_when(running, lambda: bool(embedded()), done=lambda: bool(list(killed.glob("tok/t-*/dataset.json"))))
    tdir = _only(killed / "tok", "t-*")
    part = _mtimes(embedded())
    plant_temp_file(tdir, "shard-00003.parquet")
    plant_temp_file(tdir / "embed_parts", "part-00001-0123456789abcdef.npy")

    dresscode(args, killed, env)
    dresscode(args, whole, env)
    assert _mtimes(part) == part, "the finished text-embedding part was computed again"
    other = _only(whole / "tok", "t-*")
    assert tdir.name == other.name
    shards = file_bytes(tdir, "shard-*.parquet")
    assert len(shards) == 11 and shards == file_bytes(other, "shard-*.parquet")  # 88 garments, 8 a shard
    ids = pd.concat([pq.read_table(tdir / s, columns=["garment_id"]).to_pandas() for s in shards])["garment_id"]
    assert ids.is_unique and len(ids) == 88
    for name in ("stats.json", "vocab.json"):
        assert (tdir / name).read_bytes() == (other / name).read_bytes()
    timings = ("seconds", "embed_seconds")
    assert _json(tdir / "dataset.json", timings) == _json(other / "dataset.json", timings)
    assert leftovers(killed / "tok") == []


# --- train -----------------------------------------------------------------------------------------


def test_training_resumes_from_its_last_checkpoint(tmp_path):
    """Checkpoints every logged step (--checkpoint-minutes 0); killed after the second, resumed with --resume.

    The tiny preset has no dropout, the batch order and caption draws are seeded by (seed, epoch, step)
    and the resume state is fp32 weights with AdamW's moments: the resumed run is the uninterrupted one
    bit for bit. What is not deterministic: wall-clock fields (metrics' seconds and tokens_per_s, the
    summary's minutes, the card's training time and config.json's created) and the order of the keys
    in a safetensors header's metadata."""
    from tests.dresscode.test_sewinggpt import build_tokens

    killed, whole, env = _folders(tmp_path)
    for cwd in (killed, whole):
        build_tokens(cwd / "tokens", per=8)
    steps = 40
    args = ["train", "sewinggpt", "tokens", "--out", "run", "--preset", "tiny", "--steps", steps, "--batch-size", "4",
            "--lr", "3e-3", "--warmup-steps", "3", "--log-every", "1", "--eval-every", "10", "--eval-batches", "2",
            "--checkpoint-minutes", "0", "--text-encoder", "hashing", "--workers", "0", "--device", "cpu",
            "--resume", "--no-orchestrator"]
    running = start(args, killed, env)
    state = killed / "run" / "resume" / "state.json"

    def checkpointed() -> int:
        try:
            return json.loads(state.read_text())["step"]
        except (OSError, ValueError):  # not there yet (written by a rename: never half a file)
            return 0

    kill_when(running, lambda: checkpointed() >= 2, done=lambda: (killed / "run" / "summary.json").exists()
              and json.loads((killed / "run" / "summary.json").read_text())["final"])
    at_kill = checkpointed()
    assert 2 <= at_kill < steps
    plant_temp_file(killed / "run", "metrics.parquet")

    resumed = dresscode(args, killed, env)
    assert f"resumed at step {at_kill}" in resumed.stdout
    dresscode(args, whole, env)
    runs = [cwd / "run" for cwd in (killed, whole)]
    summaries = [json.loads((r / "summary.json").read_text()) for r in runs]
    assert summaries[0]["steps"] == steps and summaries[0]["final"]
    wall = ("minutes", "tokens_per_s", "model_bytes")
    assert {k: v for k, v in summaries[0].items() if k not in wall} == {k: v for k, v in summaries[1].items()
                                                                       if k not in wall}
    metrics = [_table(r / "metrics.parquet", ["step"], drop=("seconds", "tokens_per_s")) for r in runs]
    assert metrics[0]["step"].tolist() == list(range(1, steps + 1))  # every step once: none lost, none twice
    pd.testing.assert_frame_equal(*metrics)
    for name in ("model/model.safetensors", "resume/model.safetensors", "resume/optimizer.safetensors"):
        assert _safetensors(runs[0] / name) == _safetensors(runs[1] / name), name
    for name in ("model/stats.json", "resume/optimizer.json"):
        assert (runs[0] / name).read_bytes() == (runs[1] / name).read_bytes(), name
    assert leftovers(runs[0]) == []


# --- generate --------------------------------------------------------------------------------------

GENERATE = ["generate", "--prompt", "a knee-length skirt, flared", "--prompt", "t-shirt, short sleeves",
            "--prompt", "wide-leg pants", "--out", "lib", "--count", "1", "--batch-size", "1", "--shard-size", "1",
            "--attempts", "2", "--stages", "pattern"]


def _generate_killed_and_resumed(tmp_path: Path, extra: list[str]) -> tuple[Path, Path]:
    killed, whole, env = _folders(tmp_path)
    args = GENERATE + extra
    running = start(args, killed, env)
    records = lambda: list(killed.glob("lib/chunks/chunk-*.parquet"))  # noqa: E731
    kill_when(running, lambda: bool(records()), done=lambda: (killed / "lib" / "manifest.parquet").exists())
    before = _mtimes(records())
    assert 1 <= len(before) < 3  # three chunks of one sample
    plant_temp_file(killed / "lib" / "chunks", "chunk-00002.parquet")
    plant_temp_file(killed / "lib" / "patterns" / "p00002-s000", "pattern.json")

    again = dresscode(args, killed, env)
    assert f"{len(before)} of 3 chunks reused" in again.stdout
    dresscode(args, whole, env)
    assert _mtimes(before) == before, "a finished chunk was generated again"
    # seconds (wall clock) is the one manifest column that is not deterministic
    manifests = [_table(cwd / "lib" / "manifest.parquet", ["garment_id"], drop=("seconds",)) for cwd in (killed, whole)]
    assert manifests[0]["garment_id"].is_unique and len(manifests[0]) == 3
    pd.testing.assert_frame_equal(*manifests)
    patterns = [file_bytes(cwd / "lib", "patterns/*/pattern.*") for cwd in (killed, whole)]
    assert patterns[0] and patterns[0] == patterns[1]
    assert (killed / "lib" / "contact_sheet.png").is_file()
    assert leftovers(killed / "lib") == []
    return killed, whole


def test_generate_resumes_from_its_finished_chunks(tmp_path):
    _generate_killed_and_resumed(tmp_path, ["--no-orchestrator"])


@pytest.mark.long
def test_generate_through_prefect_resumes_and_its_cache_holds_only_finished_chunks(tmp_path):
    """The default orchestrator: chunk tasks persist their results and cache by chunk key + run id."""
    killed, _ = _generate_killed_and_resumed(tmp_path, [])
    summary = json.loads((killed / "lib" / "summary.json").read_text())
    assert summary["missing_chunks"] == [] and summary["failed_chunks"] == [] and summary["garments"] == 3


# --- drape -----------------------------------------------------------------------------------------


@pytest.mark.long
def test_drape_resumes_from_its_finished_garments(tmp_path):
    """Two small garments (a 2-panel skirt, a sleeveless top); killed once the first is draped.

    The drape itself is deterministic on the CPU (warp's CPU kernels run in one thread in a fixed
    order), so the meshes of both folders are the same bytes; stats.json's seconds and timings are wall clock."""
    killed, whole, env = _folders(tmp_path)
    library = _dataset(tmp_path, env)
    picks = tmp_path / "picks"
    picks.mkdir()
    for name in ("lib_skirt_2_panels_00000.json", "lib_sleeveless_top_00000.json"):
        shutil.copy(library / "specs" / name, picks / name)
    for cwd in (killed, whole):
        dresscode(["ingest", str(picks), "--out", "ds", "--no-orchestrator"], cwd, env)
    args = ["drape", "ds", "--out", "drapes", "--limit", "3", "--device", "cpu", "--no-orchestrator"]
    running = start(args, killed, env)
    # a garment is finished once its stats.json carries its key (write_garment writes it without one first)
    draped = lambda: [p for p in killed.glob("drapes/*/stats.json") if '"key"' in p.read_text()]  # noqa: E731
    kill_when(running, lambda: bool(draped()), done=lambda: (killed / "drapes" / "drape_manifest.parquet").exists(),
              timeout=900)
    first = _mtimes(p.parent / n for p in draped() for n in ("stats.json", "garment.glb", "garment.obj"))
    assert len(draped()) == 1

    again = dresscode(args, killed, env, timeout=1200)
    assert "cached 1" in again.stdout
    dresscode(args, whole, env, timeout=1200)
    assert _mtimes(first) == first, "the garment draped before the kill was draped again"
    # seconds is wall clock; cached and out_dir say how this run got its rows
    manifests = [_table(cwd / "drapes" / "drape_manifest.parquet", ["garment_id"], drop=("seconds", "cached"))
                 for cwd in (killed, whole)]
    assert manifests[0]["garment_id"].is_unique and len(manifests[0]) == 2
    pd.testing.assert_frame_equal(*manifests)
    meshes = [file_bytes(cwd / "drapes", "*/garment.*") for cwd in (killed, whole)]
    assert len(meshes[0]) == 6 and meshes[0] == meshes[1]  # glb, obj, mtl of each
    for gid in manifests[0]["garment_id"]:
        stats = [_json(cwd / "drapes" / gid / "stats.json", ("seconds", "timings")) for cwd in (killed, whole)]
        assert stats[0] == stats[1]
    assert leftovers(killed / "drapes") == []


def test_drape_sweeps_what_a_killed_write_left(tmp_path):
    """A batch whose garments are all finished (stats.json with their key, as a drape writes it) re-runs in
    seconds; what a write killed before its rename left must be gone after it."""
    from dresscode.drape.batch import drape_key, plan_items
    from dresscode.drape.config import DrapeConfig

    env = command_env(tmp_path / "prefect")
    _dataset(tmp_path, env)
    items = plan_items(str(tmp_path / "ds"), tmp_path / "drapes", limit=2)
    for item in items:
        Path(item.out_dir).mkdir(parents=True)
        (Path(item.out_dir) / "stats.json").write_text(json.dumps({"ok": True, "key": drape_key(item, DrapeConfig(),
                                                                                               None)}))
    plant_temp_file(tmp_path / "drapes", "drape_manifest.parquet")
    plant_temp_file(Path(items[0].out_dir), "garment.glb")
    done = dresscode(["drape", "ds", "--out", "drapes", "--limit", "2", "--no-orchestrator"], tmp_path, env)
    assert "cached 2" in done.stdout
    assert leftovers(tmp_path / "drapes") == []
