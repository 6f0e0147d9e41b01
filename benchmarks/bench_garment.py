"""Garments per hour: one prompt to a finished garment, once cold and in bulk, against three separate commands.

The baseline, measured in the same run, is what a user did before the garment chain existed: three
commands, each a fresh process that loads its own models, for one garment (``dresscode pattern``,
``dresscode texture``, ``dresscode drape``). Then the product: one cold ``dresscode garment`` (a fresh
process, every start-up paid), and a bulk ``dresscode generate --count N --workers W`` whose start-up
is paid once per worker. Each is a real command line run as a subprocess; the stage seconds come from
the garment.json / summary.json files it wrote. Prints a table and the ratios against the baseline,
and writes a JSON report.

    .venv/bin/python -m benchmarks.bench_garment                                    # 2 CPU cores: 6 in bulk
    .venv/bin/python -m benchmarks.bench_garment --count 4 --workers 2 --json out/bench/garment-cpu.json
    .venv/bin/python -m benchmarks.bench_garment --device cuda --count 40 --workers 4   # one GPU

A bulk garment whose drape fails its gates takes the next pattern (up to 4 attempts), as in real use,
so garments per hour count garments finished with every stage ok and all garments attempted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROMPTS = ROOT / "docs" / "examples" / "prompts.txt"
STAGES = ("pattern", "drape", "texture", "render")


def _dresscode(args: list[str], log: Path) -> float:
    """Run ``dresscode ARGS`` as a fresh process; its wall seconds (a failure raises, naming its log)."""
    started = time.perf_counter()
    with open(log, "w") as out:
        done = subprocess.run([sys.executable, "-m", "dresscode", *args], stdout=out, stderr=subprocess.STDOUT,
                              cwd=ROOT, check=False)
    seconds = time.perf_counter() - started
    if done.returncode not in (0, 1):  # 1: a garment that failed its gates, recorded as such
        raise SystemExit(f"dresscode {' '.join(args[:2])} failed with rc {done.returncode}: see {log}")
    return seconds


def _prompts(path: Path) -> list[str]:
    return [line.strip() for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]


def baseline(prompt: str, out: Path, device: str) -> dict:
    """The three separate commands of one garment, each a cold process."""
    from dresscode.assistant.split import split_prompt

    split = split_prompt(prompt)
    out.mkdir(parents=True, exist_ok=True)
    seconds = {
        "pattern": _dresscode(["pattern", split.shape, "--out", str(out / "pattern"), "--device", device],
                              out / "pattern.log"),
        "texture": _dresscode(["texture", split.texture, "--out", str(out / "texture"), "--device", device],
                              out / "texture.log"),
        "drape": _dresscode(["drape", str(out / "pattern" / "pattern.json"), "--out", str(out / "drape"),
                             "--device", device, "--no-orchestrator"], out / "drape.log"),
    }
    return {"commands": seconds, "seconds": round(sum(seconds.values()), 2)}


def cold_garment(prompt: str, out: Path, device: str) -> dict:
    """One ``dresscode garment`` in a fresh process, and the stage seconds its garment.json records."""
    drape_device = "cuda" if device == "cuda" else "cpu"
    wall = _dresscode(["garment", prompt, "--out", str(out), "--device", device, "--drape-device", drape_device],
                      out.parent / f"{out.name}.log")
    record = json.loads((out / "garment.json").read_text())
    return {"seconds": round(wall, 2), "status": record["status"], "attempts": len(record["attempts"]),
            "stage_seconds": {s: v["seconds"] for s, v in record["stages"].items()}}


def bulk(prompts: Path, out: Path, count: int, workers: int) -> dict:
    """``dresscode generate`` of every garment stage, ``count`` per prompt, in ``workers`` processes."""
    wall = _dresscode(["generate", str(prompts), "--out", str(out), "--count", str(count), "--workers", str(workers),
                       "--no-orchestrator"], out.parent / f"{out.name}.log")
    summary = json.loads((out / "summary.json").read_text())
    n = summary["garments"]
    stage = summary["stage_seconds"]
    busy = sum(stage.values()) or 1.0
    return {"seconds": round(wall, 2), "garments": n, "ok": summary["ok"], "attempts_mean": summary["attempts_mean"],
            "workers": workers, "seconds_per_garment": round(wall / n, 2),
            "garments_per_hour": round(3600 * n / wall, 1), "ok_per_hour": round(3600 * summary["ok"] / wall, 1),
            "stage_seconds": stage, "stage_share": {s: round(v / busy, 3) for s, v in stage.items()},
            "failed_by_stage": summary["failed_by_stage"]}


def _device_name(device: str) -> str:
    if device == "cuda":
        import torch

        return torch.cuda.get_device_name(0)
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--prompts", type=Path, default=PROMPTS, help="prompts file of the bulk run (default: the demo's)")
    ap.add_argument("--count", type=int, default=1, help="garments per prompt in bulk (default 1)")
    ap.add_argument("--workers", type=int, default=2, help="bulk worker processes (default 2)")
    ap.add_argument("--device", default="cpu", help="cpu or cuda (SewingGPT, texture model and cloth solver)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "bench" / "garment")
    ap.add_argument("--json", type=Path, help="report path (default: OUT/garment.json)")
    ap.add_argument("--skip-baseline", action="store_true", help="measure the product only")
    args = ap.parse_args(argv)
    prompt = _prompts(args.prompts)[0]
    args.out.mkdir(parents=True, exist_ok=True)
    report = {"device": args.device, "device_name": _device_name(args.device), "prompt": prompt,
              "prompts_file": str(args.prompts), "command": " ".join(["python -m benchmarks.bench_garment", *(argv or
                                                                                                          sys.argv[1:])])}
    stamp = time.strftime("%Y%m%d-%H%M%S")
    if not args.skip_baseline:
        report["baseline"] = baseline(prompt, args.out / f"baseline-{stamp}", args.device)
        print(f"baseline, three commands: {report['baseline']['seconds']:.1f} s "
              + ", ".join(f"{k} {v:.1f} s" for k, v in report["baseline"]["commands"].items()), flush=True)
    report["garment"] = cold_garment(prompt, args.out / f"garment-{stamp}", args.device)
    print(f"dresscode garment, cold: {report['garment']['seconds']:.1f} s ({report['garment']['status']}, "
          f"{report['garment']['attempts']} attempts)", flush=True)
    report["bulk"] = bulk(args.prompts, args.out / f"bulk-{stamp}", args.count, args.workers)
    b = report["bulk"]
    print(f"bulk: {b['garments']} garments ({b['ok']} ok, {b['attempts_mean']} attempts each) in {b['seconds']:.1f} s "
          f"= {b['seconds_per_garment']:.1f} s/garment, {b['garments_per_hour']:.0f} garments/hour with {b['workers']} "
          "workers")
    print("  share of stage seconds: " + ", ".join(f"{s} {100 * v:.0f}%" for s, v in b["stage_share"].items()))
    if "baseline" in report:
        base = report["baseline"]["seconds"]
        report["ratios"] = {"garment_vs_baseline": round(base / report["garment"]["seconds"], 3),
                            "bulk_vs_baseline": round(base / b["seconds_per_garment"], 3)}
        print(f"speed-up against the three commands: cold garment x{report['ratios']['garment_vs_baseline']:.2f}, "
              f"bulk x{report['ratios']['bulk_vs_baseline']:.2f} per garment")
    path = args.json or args.out / "garment.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=1) + "\n")
    print(f"report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
