"""The VLM captioner against a real HTTP service on 127.0.0.1 that fails in every way a peer does.

Errors (500s, 429 with Retry-After, a 401), answers that are not answers (no JSON, no HTTP, JSON
nested too deep, JSON of another shape, an empty body, 10 MB), a caption that breaks the rules
(colour words, markup), answers that are too slow or trickle in a byte at a time, connections reset
before or during the answer, and a service that echoes the request's Authorization header back.
Every garment ends captioned or failed with a reason naming it; the batch finishes within the bound
its configuration sets; the API key (a unique marker) is sent, and appears in no result, file, log or
captured output.
"""

from __future__ import annotations

import io
import json
import logging
import time
import uuid
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from PIL import Image

from dresscode.data.captioning import registry
from dresscode.data.captioning.base import CaptionRequest
from dresscode.data.captioning.vlm import VLMCaptioner, VLMConfig
from tests.reliability.fake_vlm import GOOD_CAPTION, FakeVLM, Step, image_key

KEY_ENV = "DRESSCODE_VLM_API_KEY"
TIMEOUT, RETRIES, BACKOFF_MAX = 3.0, 2, 0.3  # 1 s let a loaded 2-core machine miss an ordinary answer
# a garment: at most RETRIES + 1 attempts of TIMEOUT each and RETRIES waits of at most BACKOFF_MAX
BOUND = (RETRIES + 1) * TIMEOUT + RETRIES * BACKOFF_MAX

OK = ("ok", GOOD_CAPTION)
SCENARIOS = {  # name -> (what the service does on each call, how the garment ends)
    "ok": ([Step("ok")], OK),
    "500s": ([Step("status", 500)], ("fail", "gave up after 3 attempts (HTTP 500)")),
    "503-then-ok": ([Step("status", 503), Step("ok")], OK),
    "429-retry-after-then-ok": ([Step("status", (429, "0.2")), Step("ok")], OK),
    "429-retry-after-an-hour": ([Step("status", (429, "3600"))], ("fail", "gave up after 3 attempts (HTTP 429)")),
    "401": ([Step("status", 401)], ("fail", "HTTP 401 from the captioning service")),
    "html-not-json": ([Step("garbage")], ("fail", "answered with invalid JSON")),
    "not-http": ([Step("not_http")], ("fail", "a broken HTTP answer")),
    "json-too-deep": ([Step("deep", 200_000)], ("fail", "answered with invalid JSON")),
    "json-not-a-completion": ([Step("garbage", b'{"result": "t-shirt"}')], ("fail", "not a chat completion")),
    "json-a-list": ([Step("garbage", b"[1, 2, 3]")], ("fail", "not a chat completion")),
    "content-of-another-shape": ([Step("ok", {"type": "tee"})], ("fail", "lacks a 'garment_type' string")),
    "features-not-a-list": ([Step("ok", {"garment_type": "tee", "features": "short"})],
                            ("fail", "'features' must be a list of strings")),
    "colour-words": ([Step("ok", {"garment_type": "t-shirt", "features": ["navy blue", "cotton"]})],
                     ("fail", "mentions colour or material (blue, cotton, navy)")),
    "markup": ([Step("ok", {"garment_type": "t-shirt", "features": ["[more](javascript:alert(1))"]})],
               ("fail", "caption with markup characters")),
    "empty-body": ([Step("empty")], ("fail", "answered with invalid JSON")),
    "slow": ([Step("slow", 3 * TIMEOUT)], ("fail", f"(no answer within {TIMEOUT:g} s)")),
    "trickle": ([Step("trickle", 0.05)], ("fail", f"(no answer within {TIMEOUT:g} s)")),
    "10-MB": ([Step("huge", 10_000_000)], ("fail", "bytes (at most 1,048,576)")),
    "reset": ([Step("reset")], ("fail", "gave up after 3 attempts (connection failed")),
    "reset-then-ok": ([Step("reset"), Step("ok")], OK),
    "reset-in-the-body": ([Step("reset_body")], ("fail", "gave up after 3 attempts")),
    "body-cut-short": ([Step("short_body")], ("fail", "gave up after 3 attempts (a broken HTTP answer")),
    "echoes-the-key": ([Step("echo")], ("fail", "answer quotes the API key")),
    "echoes-the-key-in-its-text": ([Step("echo_text")], ("fail", "answer quotes the API key")),
    "echoes-the-key-in-a-caption": ([Step("echo_ok")], ("fail", "answer quotes the API key")),
}


@pytest.fixture()
def key(monkeypatch) -> str:
    marker = f"sk-test-{uuid.uuid4().hex}"
    monkeypatch.setenv(KEY_ENV, marker)
    return marker


def _config(server: FakeVLM, cache: Path, **changes) -> VLMConfig:
    return VLMConfig(**{"base_url": server.url, "model": "fake-vlm", "api_key_env": KEY_ENV, "timeout_s": TIMEOUT,
                        "max_retries": RETRIES, "backoff_base_s": 0.05, "backoff_max_s": BACKOFF_MAX,
                        "concurrency": len(SCENARIOS), "cache_dir": str(cache), **changes})


def _png(width: int) -> bytes:
    buffer = io.BytesIO()
    Image.new("RGB", (width, 8), "white").save(buffer, format="PNG")
    return buffer.getvalue()


def _no_key_in(folder: Path, key: str) -> list[str]:
    return [str(p) for p in folder.rglob("*") if p.is_file() and key.encode() in p.read_bytes()]


@pytest.mark.timeout(300)
def test_every_garment_ends_captioned_or_failed_within_the_bound(tmp_path, key, capfd, caplog):
    caplog.set_level(logging.DEBUG)
    requests, ends = [], {}
    with FakeVLM() as server:
        for i, (name, (steps, end)) in enumerate(SCENARIOS.items()):
            png = _png(8 + i)
            paths = []
            for view in ("front", "back"):
                path = tmp_path / f"{name}_{view}.png"
                path.write_bytes(png)
                paths.append(str(path))
            server.script[image_key(png)] = steps
            requests.append(CaptionRequest(name, f"sha-{name}", {}, tuple(paths)))
            ends[name] = end
        captioner = VLMCaptioner(_config(server, tmp_path / "cache"))
        started = time.monotonic()
        results = captioner.caption_batch(requests)
        seconds = time.monotonic() - started
        sent = list(server.seen_auth)
    assert [r.garment_id for r in results] == list(SCENARIOS)
    for r in results:
        kind, expected = ends[r.garment_id]
        if kind == "ok":
            assert r.error is None and r.captions == (expected,), (r.garment_id, r.error)
        else:
            assert not r.captions and r.error.startswith(f"{r.garment_id}: ") and expected in r.error, \
                (r.garment_id, r.error)
            assert "\n" not in r.error and len(r.error) < 300
    # each garment's own bound shows in its reason (the trickle ends "no answer within ..."); the wall clock only
    # has to tell a bounded batch from an unbounded one (an obeyed Retry-After of an hour), whatever the CPU's
    # load: ten times the per-garment bound (a loaded 2-core machine measured 17 s against 3.6 s)
    assert seconds < 10 * BOUND, f"{seconds:.1f} s for a batch whose garments are bounded at {BOUND:.1f} s each"
    assert sent and all(a == f"Bearer {key}" for a in sent)  # the key did go to the service
    out, err = capfd.readouterr()
    texts = [r.error or "" for r in results] + [c for r in results for c in r.captions]
    assert not any(key in t for t in texts + [out, err, caplog.text, repr(captioner), repr(captioner.config)])
    assert _no_key_in(tmp_path, key) == []


@pytest.mark.timeout(300)
def test_a_dataset_captioned_by_a_failing_service_is_complete(tmp_path, key, monkeypatch, capfd, caplog):
    """caption_dataset over eleven garments, each meeting another fault: captions.parquet and
    caption_failures.parquet hold every garment once between them, and no file of the dataset the key."""
    from dresscode.config import IngestConfig
    from dresscode.data.captions import CaptionConfig, caption_dataset, garment_requests
    from dresscode.data.ingest import build_dataset, resolve_dataset

    caplog.set_level(logging.DEBUG)
    build_dataset(["library"], tmp_path / "ds", IngestConfig(per_category=1, contact_sheet_count=2))
    vdir = resolve_dataset(tmp_path / "ds")
    garments = garment_requests(vdir, renders=True, render_size=128)  # renders now, so that they can be told apart
    picks = ["ok", "500s", "429-retry-after-then-ok", "html-not-json", "json-not-a-completion", "colour-words",
             "empty-body", "trickle", "10-MB", "reset", "echoes-the-key"]
    with FakeVLM() as server:
        for request, name in zip(garments, picks):
            server.script[image_key(Path(request.images[0]).read_bytes())] = SCENARIOS[name][0]
        monkeypatch.setenv("DRESSCODE_VLM_BASE_URL", server.url)
        monkeypatch.setenv("DRESSCODE_VLM_MODEL", "fake-vlm")
        monkeypatch.setitem(registry.CAPTIONERS, "vlm", lambda **options: VLMCaptioner(
            _config(server, Path(options["cache_dir"]), concurrency=4)))
        started = time.monotonic()
        summary = caption_dataset(vdir, CaptionConfig(captioners=("vlm",), render_size=128))
        seconds = time.monotonic() - started
    captions = pq.read_table(vdir / "captions.parquet").to_pandas()
    failures = pq.read_table(vdir / "caption_failures.parquet").to_pandas()
    ids = [g.garment_id for g in garments]
    assert sorted(captions["garment_id"].tolist() + failures["garment_id"].tolist()) == sorted(ids)
    expected_ok = {g.garment_id for g, name in zip(garments, picks) if SCENARIOS[name][1][0] == "ok"}
    assert set(captions["garment_id"]) == expected_ok and set(captions["caption"]) == {GOOD_CAPTION}
    assert all(reason.startswith(f"{gid}: ") for gid, reason in zip(failures["garment_id"], failures["reason"]))
    assert summary["failures"] == len(ids) - len(expected_ok)
    assert seconds < 3 * BOUND + 10.0  # eleven garments, four at a time
    out, err = capfd.readouterr()
    assert key not in out + err + caplog.text + json.dumps(summary)
    assert _no_key_in(vdir, key) == []
