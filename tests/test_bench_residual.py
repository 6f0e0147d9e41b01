"""The residual-stream numerics benchmark end to end on CPU: the trainer twice under bf16 autocast, curves compared."""

import json
import math
from pathlib import Path

from benchmarks.residual import main
from tests.dresscode.test_sewinggpt import build_tokens


def test_residual_benchmark_trains_both_streams_under_autocast_and_compares_their_curves(tmp_path: Path):
    tokens = build_tokens(tmp_path / "tokens", per=4)
    out = tmp_path / "bench"
    assert main([str(tokens), "--out", str(out), "--steps", "8", "--batch", "4", "--layers", "2", "--d", "32",
                 "--heads", "2", "--threads", "1", "--text-encoder", "hashing", "--log-every", "2"]) == 0
    report = json.loads((out / "residual.json").read_text())
    f32, b16 = report["runs"]["float32"], report["runs"]["bfloat16"]
    for run in (f32, b16):
        assert math.isfinite(run["train_loss_last5"]) and math.isfinite(run["val_loss"])
    # each stream is a run of its own (its checkpoint and metrics), and the stream dtype is what differs
    for name in ("float32", "bfloat16"):
        config = json.loads((out / name / "train_config.json").read_text())
        assert config["residual"] == name and (out / name / "metrics.parquet").exists()
    assert 0 <= report["max_curve_gap"] < 0.1 and abs(report["val_loss_ratio_bf16_over_f32"] - 1) < 0.05
    assert (out / "residual.png").stat().st_size > 10_000
