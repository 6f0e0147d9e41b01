"""Scale-out on Ray: the same bulk drape on the flow's local runner and on a local Ray cluster, in one run.

The job: N library garments (one per category, the first N categories) draped with the default settings
on the CPU, through the drape flow, twice:

- the baseline, the flow's own task runner (a thread pool of one: a drape keeps a core busy, and the
  solver's own threads the other);
- prefect-ray's RayTaskRunner on a Ray cluster started here on 127.0.0.1 with ``--workers`` CPU slots
  (default 2): one drape task per slot, each in a Ray worker process.

warp's kernel cache is warmed first (one drape), so neither pays the compilation; the Ray workers still
load warp, newton and the kernels once each, which is part of what the overhead counts. Prints, for each:
wall seconds, garments per hour, the drape seconds the garments themselves report (``seconds`` in
drape_manifest.parquet) and the overhead per task = (wall x slots - sum of drape seconds) / garments,
the time a slot spent on anything but draping; then the Ray/local ratio of garments per hour, and whether
the two manifests are the same (ids, gates, keys). Writes a JSON report with ``--json``.

    .venv/bin/python -m benchmarks.scale                         # 4 garments, 2 Ray CPU workers
    .venv/bin/python -m benchmarks.scale --count 6 --json docs/benchmarks/scale-cpu-DATE.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

BIN = Path(sys.executable).parent


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_cluster(root: Path, cpus: int) -> tuple[subprocess.Popen, str]:
    """``ray start --head --block`` on 127.0.0.1 with ``cpus`` CPU slots and its own token; (process, address).

    Everything it writes stays under ``root`` (the token, ray.log, Ray's session folder). That folder
    holds AF_UNIX sockets, whose paths may not pass 107 bytes: keep ``root`` short (under /tmp, not under
    pytest's per-worker temp folders). Sets $RAY_AUTH_TOKEN_PATH in this process so that it can join."""
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "OMP_NUM_THREADS": "1"}
    subprocess.run([str(BIN / "ray"), "get-auth-token", "--generate"], env={**env, "HOME": str(root)},
                   capture_output=True, check=True, timeout=60)
    os.environ["RAY_AUTH_TOKEN_PATH"] = env["RAY_AUTH_TOKEN_PATH"] = str(root / ".ray" / "auth_token")
    port, log = free_port(), root / "ray.log"
    head = subprocess.Popen([str(BIN / "ray"), "start", "--head", "--block", "--num-cpus", str(cpus), "--num-gpus",
                             "0", "--port", str(port), "--node-ip-address", "127.0.0.1", "--include-dashboard",
                             "false", "--temp-dir", str(root / "t"), "--disable-usage-stats"],
                            env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + 180
    while "Ray runtime started" not in log.read_text():
        if head.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"ray start failed: {log.read_text()[-2000:]}")
        time.sleep(0.5)
    return head, f"127.0.0.1:{port}"


def stop_cluster(head: subprocess.Popen) -> None:
    import ray

    if ray.is_initialized():
        ray.shutdown()
    if head.poll() is not None:  # it stopped on its own (or never started)
        return
    os.killpg(head.pid, signal.SIGTERM)  # --block: the head stops its own processes on SIGTERM
    try:
        head.wait(timeout=30)
    except subprocess.TimeoutExpired:
        os.killpg(head.pid, signal.SIGKILL)
        head.wait()


def measure(flow, out: Path, count: int, slots: int) -> dict:
    """One run of the bulk drape into ``out``: its figures, from the wall clock and the manifest it wrote."""
    started = time.perf_counter()
    summary = flow("library", str(out), None, device="cpu", per_category=1, limit=count, show_progress=False)
    wall = time.perf_counter() - started
    rows = pq.read_table(out / "drape_manifest.parquet").to_pylist()
    busy = sum(r["seconds"] or 0.0 for r in rows)
    return {"garments": len(rows), "ok": summary["ok"], "slots": slots, "wall_s": round(wall, 2),
            "garments_per_hour": round(3600 * len(rows) / wall, 1), "drape_s_sum": round(busy, 2),
            "drape_s_mean": round(busy / len(rows), 2),
            "overhead_per_task_s": round((wall * slots - busy) / len(rows), 2)}


def _manifest(out: Path) -> list[dict]:
    keep = ("garment_id", "category", "ok", "reason", "key", "seam_gap_mm", "self_collisions")
    rows = pq.read_table(out / "drape_manifest.parquet").to_pylist()
    return sorted(({k: r.get(k) for k in keep} for r in rows), key=lambda r: r["garment_id"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=4, help="garments (one per category; default 4)")
    ap.add_argument("--workers", type=int, default=2, help="CPU slots of the Ray cluster (default 2)")
    ap.add_argument("--json", type=Path, help="write the report here")
    args = ap.parse_args(argv)
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
    from prefect.testing.utilities import prefect_test_harness

    from dresscode.drape.batch import drape_batch
    from dresscode.orchestrate import load_flow

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        drape_batch("library", root / "warm", device="cpu", per_category=1, limit=1)  # warp's kernel cache
        head, address = start_cluster(root / "ray", args.workers)
        try:
            with prefect_test_harness(server_startup_timeout=300):
                local = measure(load_flow("drape"), root / "local", args.count, 1)
                print(f"local runner: {json.dumps(local)}", flush=True)
                ray = measure(load_flow("drape", ray=address), root / "ray-out", args.count, args.workers)
                print(f"ray ({args.workers} CPU workers): {json.dumps(ray)}", flush=True)
        finally:
            stop_cluster(head)
        same = _manifest(root / "local") == _manifest(root / "ray-out")
    ratio = round(ray["garments_per_hour"] / local["garments_per_hour"], 2)
    print(f"garments/hour on Ray / local: {ratio} x; same manifest: {same}")
    report = {"benchmark": "scale", "job": f"drape of {args.count} library garments, default settings, CPU",
              "machine": {"cpus": os.cpu_count(), "processor": platform.machine(), "python": platform.python_version()},
              "local": local, "ray": ray, "ray_over_local_garments_per_hour": ratio, "same_manifest": same,
              "date": time.strftime("%Y-%m-%d")}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")
        print(f"report: {args.json}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
