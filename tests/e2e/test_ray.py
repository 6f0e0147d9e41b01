"""End to end on a real Ray cluster: bulk generation and draping through prefect-ray's RayTaskRunner.

The fixture starts ``ray start --head --block`` on 127.0.0.1 (2 CPUs, a free port, its own temp folder
and authentication token) and stops it at the end. The flows run under one Prefect test harness; their
tasks run in the cluster's worker processes, which report to the harness's API. Each job runs twice, on
the flow's own thread pool and on Ray (through ``dresscode.orchestrate.load_flow(..., ray=ADDRESS)``, what
the command line's ``--ray`` calls), and the two manifests must be the same (ids, rows, files). A bad
address given to the command line is refused in one line.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from benchmarks.scale import free_port, start_cluster, stop_cluster

pytest.importorskip("prefect_ray", reason="the ray extra is not installed (pip install -e '.[ray]')")
pytestmark = pytest.mark.xdist_group("ray-cluster")  # one cluster: every test of this module on one xdist worker

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
MODEL = str(REPO / "models" / "sewinggpt-small")


@pytest.fixture(scope="module")
def cluster():
    """A 2-CPU Ray cluster on 127.0.0.1 (``benchmarks.scale.start_cluster``); its address (this process joins
    it with the cluster's token)."""
    saved = os.environ.get("RAY_AUTH_TOKEN_PATH")
    # a short folder of its own: under pytest-xdist's per-worker temp paths Ray's socket paths passed 107 bytes
    root = Path(tempfile.mkdtemp(prefix="ray-", dir="/tmp" if os.path.isdir("/tmp") else None))
    head = None
    try:
        head, address = start_cluster(root, 2)
        yield {"address": address}
    finally:
        if head is not None:
            stop_cluster(head)
        shutil.rmtree(root, ignore_errors=True)
        if saved is None:
            os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
        else:
            os.environ["RAY_AUTH_TOKEN_PATH"] = saved


@pytest.fixture(scope="module")
def harness(cluster):
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=300):
        yield


def _rows(table_path: Path, drop: tuple[str, ...], root: Path | None = None) -> list[dict]:
    rows = pq.read_table(table_path).drop_columns(list(drop)).to_pylist()
    if root is not None:  # folders named relative to the run's own output folder
        rows = [{k: (str(Path(v).relative_to(root)) if k == "out_dir" else v) for k, v in r.items()} for r in rows]
    return sorted(rows, key=lambda r: r["garment_id"])


def test_the_command_line_refuses_a_bad_address_in_one_line(tmp_path):
    done = subprocess.run([sys.executable, "-m", "dresscode.cli", "drape", "library", "--limit", "1", "--out",
                           str(tmp_path / "x"), "--ray", f"127.0.0.1:{free_port()}"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "--ray 127.0.0.1:" in done.stderr and "no Ray cluster answered" in done.stderr


def test_gpu_tasks_ask_for_one_cpu_on_a_cluster_without_gpus(cluster, harness):
    from prefect import flow, task

    from dresscode_flows.scale import on_ray, resources

    @task(tags=["gpu"])
    def assigned() -> dict:
        import ray

        return ray.get_runtime_context().get_assigned_resources()

    @flow
    def probe() -> list[dict]:
        with resources(assigned) as options:
            futures = [assigned.submit() for _ in range(2)]
        return [options] + [f.result() for f in futures]

    options, *got = on_ray(probe, cluster["address"])()
    assert options == {"num_cpus": 1} and got == [{"CPU": 1.0}, {"CPU": 1.0}]


def test_bulk_generation_on_ray_matches_the_local_runner(cluster, harness, tmp_path):
    from dresscode.generate.config import GenerateConfig
    from dresscode.orchestrate import load_flow

    generate_flow = load_flow("generate")
    prompts = tmp_path / "prompts.txt"
    prompts.write_text("pants\na knee-length skirt\n")
    config = GenerateConfig(batch_size=1, shard_size=1, max_attempts=2, devices=("cpu",), contact_sheet_count=2)
    local = generate_flow(str(prompts), str(tmp_path / "local"), config, MODEL, show_progress=False)
    ray = load_flow("generate", ray=cluster["address"])(str(prompts), str(tmp_path / "ray"), config, MODEL,
                                                          show_progress=False)
    assert (local["chunks"], ray["chunks"], ray["failed_chunks"], ray["generated"]) == (2, 2, [], 2)
    drop = ("seconds",)
    assert _rows(tmp_path / "local" / "manifest.parquet", drop) == _rows(tmp_path / "ray" / "manifest.parquet", drop)
    for gid in (r["garment_id"] for r in _rows(tmp_path / "ray" / "manifest.parquet", drop)):
        assert ((tmp_path / "local" / "patterns" / gid / "pattern.json").read_bytes()
                == (tmp_path / "ray" / "patterns" / gid / "pattern.json").read_bytes())


def test_drape_on_ray_matches_the_local_runner(cluster, harness, tmp_path):
    from dresscode.orchestrate import load_flow
    from tests.flows.test_drape_flow import TINY

    drape_flow = load_flow("drape")
    local = drape_flow("library", str(tmp_path / "local"), TINY, device="cpu", per_category=1, limit=2,
                       show_progress=False)
    ray = load_flow("drape", ray=cluster["address"])("library", str(tmp_path / "ray"), TINY, device="cpu",
                                                 per_category=1, limit=2, show_progress=False)
    assert local["garments"] == ray["garments"] == 2 and ray["ok"] == local["ok"]
    drop = ("seconds",)
    assert (_rows(tmp_path / "local" / "drape_manifest.parquet", drop, tmp_path / "local")
            == _rows(tmp_path / "ray" / "drape_manifest.parquet", drop, tmp_path / "ray"))
    for row in ray["rows"]:
        assert (Path(row["out_dir"]) / "stats.json").is_file() and not row["cached"]
