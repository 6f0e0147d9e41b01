"""The drape benchmark's bookkeeping: resuming from the rows of a stopped run, round-robin order."""

import json
from pathlib import Path

from benchmarks.bench_drape import done_rows, round_robin
from dresscode.drape.batch import DrapeItem


def test_done_rows_keeps_this_pass_and_mesh_and_skips_a_cut_line(tmp_path: Path):
    rows = tmp_path / "rows.jsonl"
    lines = [{"pass": "bench", "edge_cm": 2.0, "garment_id": "a", "ok": True},
             {"pass": "coarse", "edge_cm": 4.0, "garment_id": "b", "ok": True},
             {"pass": "bench", "edge_cm": 3.0, "garment_id": "c", "ok": True},
             {"pass": "bench", "edge_cm": 2.0, "garment_id": "d", "ok": False}]
    rows.write_text("\n".join(json.dumps(r) for r in lines) + '\n{"pass": "bench", "edge_cm": 2.0, "garm')
    done = done_rows(rows, "bench", 2.0)
    assert sorted(done) == ["a", "d"]  # a failed garment is a measured row too: not draped again
    assert done["d"]["ok"] is False
    assert done_rows(tmp_path / "missing.jsonl", "bench", 2.0) == {}
    assert done_rows(None, "bench", 2.0) == {}


def test_round_robin_reaches_every_category_first():
    items = [DrapeItem(f"{c}{k}", "", "", c) for c in "xyz" for k in range(3 if c != "z" else 1)]
    order = [i.garment_id for i in round_robin(items)]
    assert order == ["x0", "y0", "z0", "x1", "y1", "x2", "y2"]


def test_the_generated_prompt_set_covers_every_category_with_three_prompts():
    from benchmarks.bench_drape import generated_prompts
    from dresscode.assistant.split import split_prompt
    from dresscode.garments.categories import Category

    for n in (1, 3, 5, 16):
        counts: dict[str, int] = {}
        for category, prompt, count in generated_prompts(n):
            counts[category] = counts.get(category, 0) + count
            assert split_prompt(prompt).shape == prompt  # shape words only: nothing for the texture model
        assert counts == {c.value: n for c in Category}
    per_category: dict[str, int] = {}
    for category, _, _ in generated_prompts(100):
        per_category[category] = per_category.get(category, 0) + 1
    assert min(per_category.values()) >= 3
    assert [c for c, _, _ in generated_prompts(2, {"pants", "skirt"})] == ["pants", "pants", "skirt", "skirt"]
