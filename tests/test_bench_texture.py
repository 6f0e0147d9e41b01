"""The texture generation benchmark end to end at a tiny size: each precision timed, its maps compared to float32."""

import json
from pathlib import Path

from benchmarks.texture import main


def test_texture_benchmark_times_each_precision_against_float32(tmp_path: Path, capsys):
    out = tmp_path / "texture.json"
    assert main(["--model", str(tmp_path / "none"), "--size", "32", "--steps", "2", "--count", "2",
                 "--devices", "cpu", "--precision", "float32", "bfloat16", "--json", str(out)]) == 0
    cpu = json.loads(out.read_text())["cpu"]
    assert cpu["precision"] == "float32" and cpu["model"].startswith("random small")
    runs = cpu["by_precision"]
    assert set(runs) == {"float32", "bfloat16"} and all(r["s_per_set"] > 0 for r in runs.values())
    assert runs["float32"]["mean_abs_diff_vs_float32"] == {"diffuse": 0.0, "normal": 0.0, "roughness": 0.0}
    diff = runs["bfloat16"]["mean_abs_diff_vs_float32"]
    assert 0 < diff["diffuse"] < 0.05 and 0 < diff["normal"] < 0.05, diff    # rounded, not another texture
    assert runs["bfloat16"]["seam_ratio"]["count"] == 2
    assert "bfloat16:" in capsys.readouterr().out
