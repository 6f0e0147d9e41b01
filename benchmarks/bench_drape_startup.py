"""Drape start-up paid once: one ``dresscode drape`` process for a batch against one process per garment.

The same N library garments (one per category, the first N categories) are draped twice, in the same run:

- the baseline, one process per garment: ``dresscode drape SPEC.json`` N times, each a fresh process that
  starts Python, imports the package, warp and newton, loads the kernels and builds the body before its drape;
- the worker: one ``dresscode drape library --limit N`` process that pays that once and drapes the N
  garments one after another (the bulk path; ``dresscode generate`` workers do the same per worker).

Both run ``--no-orchestrator`` by default (``--orchestrator`` adds a Prefect flow run to each process, as a
user's default command line does). warp's kernel cache is warmed first, so neither pays the compilation.
Prints seconds per garment of each and their ratio, and writes a JSON report.

    .venv/bin/python -m benchmarks.bench_drape_startup                    # 4 garments, 2 CPU cores
    .venv/bin/python -m benchmarks.bench_drape_startup --count 6 --json out/bench/drape-startup.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _dresscode(args: list[str], log: Path) -> float:
    """Wall seconds of ``python -m dresscode ARGS`` in a fresh process (a crash raises, naming its log)."""
    started = time.perf_counter()
    with open(log, "w") as out:
        done = subprocess.run([sys.executable, "-m", "dresscode", *args], stdout=out, stderr=subprocess.STDOUT,
                              cwd=ROOT, check=False)
    if done.returncode not in (0, 1):  # 1: a garment failed its gates, recorded as such
        raise SystemExit(f"dresscode {' '.join(args[:2])} failed with rc {done.returncode}: see {log}")
    return time.perf_counter() - started


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=4, help="garments (one per category; default 4)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--orchestrator", action="store_true", help="run each process through a Prefect flow")
    ap.add_argument("--out", type=Path, help="keep the drapes here (default: a temp folder)")
    ap.add_argument("--json", type=Path, help="write the report here")
    args = ap.parse_args(argv)
    common = ["--device", args.device] + ([] if args.orchestrator else ["--no-orchestrator"])
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        from dresscode.drape.batch import plan_items

        items = plan_items("library", out / "plan", per_category=1, seed=0, limit=args.count)
        print(f"{len(items)} garments: {', '.join(i.category for i in items)}; device {args.device}", flush=True)
        _dresscode(["drape", items[0].spec_path, "--out", str(out / "warm"), *common], out / "warm.log")  # kernels
        per = []
        for k, item in enumerate(items):
            seconds = _dresscode(["drape", item.spec_path, "--out", str(out / "single" / item.garment_id), *common],
                                 out / f"single-{k}.log")
            per.append(round(seconds, 2))
            print(f"  one process, {item.garment_id}: {seconds:.1f} s", flush=True)
        batch = _dresscode(["drape", "library", "--per-category", "1", "--seed", "0", "--limit", str(len(items)),
                            "--out", str(out / "batch"), *common], out / "batch.log")
        summary = json.loads((out / "batch" / "drape_summary.json").read_text())
    single, worker = sum(per) / len(per), batch / len(items)
    report = {"device": args.device, "cpu_count": os.cpu_count(), "garments": [i.garment_id for i in items],
              "orchestrator": args.orchestrator, "one_process_per_garment_s": per,
              "one_process_per_garment_mean_s": round(single, 2), "worker_total_s": round(batch, 2),
              "worker_per_garment_s": round(worker, 2), "ratio": round(single / worker, 3),
              "worker_ok": summary.get("ok"), "command": " ".join(["python -m benchmarks.bench_drape_startup",
                                                                    *(argv if argv is not None else sys.argv[1:])])}
    print(f"one process per garment: {single:.1f} s a garment; one worker for {len(items)}: {worker:.1f} s a garment "
          f"(x{report['ratio']:.2f}); start-up saved {single - worker:.1f} s a garment")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
