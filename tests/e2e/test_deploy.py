"""End to end: infra/README.md's deploy steps against a real ``prefect server`` and a process worker.

The fixture starts ``prefect server start`` on 127.0.0.1 (a free port, a fresh PREFECT_HOME, SQLite) and
stops it at the end. The test then does what the README says: ``infra/create-pools``, ``prefect deploy
--all --prefect-file infra/prefect.yaml`` from the repository root, ``prefect deployment run
pipeline/rebuild`` (here with a one-garment-per-category config and a temporary output folder), and a
process worker on the ``cpu`` pool that runs it. It checks the deployments the server holds against
infra/prefect.yaml, the outputs, the flow-run states and the artifacts; and that bad input is refused
with one line naming it (a missing parameter by the server, a missing dataset by the flow run).
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from benchmarks.scale import free_port

REPO = Path(__file__).resolve().parents[2]
PREFECT = str(Path(sys.executable).parent / "prefect")
SPEC = yaml.safe_load((REPO / "infra" / "prefect.yaml").read_text())


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A real Prefect server on 127.0.0.1 for this module; its environment for the CLI calls."""
    home = tmp_path_factory.mktemp("prefect-server")
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env.update(PREFECT_HOME=str(home), PREFECT_SERVER_ANALYTICS_ENABLED="false", PREFECT_UI_ENABLED="false",
               PREFECT_LOGGING_LEVEL="WARNING", OMP_NUM_THREADS="1", PREFECT=PREFECT)
    log = open(home / "server.log", "w")
    proc = subprocess.Popen([PREFECT, "server", "start", "--host", "127.0.0.1", "--port", str(port)],
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}/api"
    try:
        _wait_healthy(proc, url, home / "server.log")
        yield {**env, "PREFECT_API_URL": url}
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def _wait_healthy(proc, url: str, log: Path, timeout: float = 240) -> None:
    import httpx

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"prefect server exited: {log.read_text()[-2000:]}"
        try:
            if httpx.get(f"{url}/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.5)
    raise AssertionError(f"prefect server did not answer in {timeout} s: {log.read_text()[-2000:]}")


def _cli(env: dict, *args: str, timeout: float = 300, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@contextlib.contextmanager
def _client(env: dict):
    """A client of the test's server (this process's own Prefect settings left as they are after)."""
    from prefect.client.orchestration import get_client
    from prefect.settings import PREFECT_API_URL, temporary_settings

    with temporary_settings(updates={PREFECT_API_URL: env["PREFECT_API_URL"]}), get_client(sync_client=True) as client:
        yield client


def test_deploy_then_a_process_worker_runs_the_nightly_rebuild(server, tmp_path):
    """One test for one server (xdist would start a server per worker for tests sharing a module fixture)."""
    pools = _cli(server, str(REPO / "infra" / "create-pools"))
    assert pools.returncode == 0, pools.stderr
    deploy = _cli(server, PREFECT, "--no-prompt", "deploy", "--all", "--prefect-file", "infra/prefect.yaml",
                  timeout=600)
    assert deploy.returncode == 0, deploy.stdout[-3000:] + deploy.stderr[-3000:]
    _every_deployment_is_registered_on_its_pool(server)
    _a_missing_parameter_is_refused_naming_it(server)
    _the_worker_runs_the_nightly_rebuild(server, tmp_path)


def test_create_pools_refuses_without_a_server(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    done = _cli(env, str(REPO / "infra" / "create-pools"), cwd=tmp_path)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [done.stderr.strip()] and "PREFECT_API_URL" in done.stderr


def _every_deployment_is_registered_on_its_pool(deployed):
    with _client(deployed) as client:
        pools = {p.name: p for p in client.read_work_pools()}
        deployments = client.read_deployments()
        flows = {f.id: f.name for f in client.read_flows()}
    assert {"cpu", "gpu"} <= set(pools) and pools["cpu"].type == pools["gpu"].type == "process"
    assert pools["gpu"].concurrency_limit == 1
    got = {d.name: d for d in deployments}
    assert set(got) == {d["name"] for d in SPEC["deployments"]}
    for spec in SPEC["deployments"]:
        d = got[spec["name"]]
        assert d.work_pool_name == spec["work_pool"]["name"], spec["name"]
        assert d.entrypoint == spec["entrypoint"] and d.parameters == spec.get("parameters", {}), spec["name"]
        # the worker loads the flow from the repository it was deployed from; no path at the filesystem root
        assert d.pull_steps == [{"prefect.deployments.steps.set_working_directory": {"directory": str(REPO)}}]
        assert not any(isinstance(v, str) and v.startswith("/") for v in d.parameters.values()), d.parameters
    assert flows[got["rebuild"].flow_id] == "pipeline"
    assert [s.schedule.cron for s in got["rebuild"].schedules] == ["0 2 * * *"]
    assert {got[n].work_pool_name for n in ("train-sewinggpt", "library", "generate", "drape")} == {"gpu"}
    assert {got[n].work_pool_name for n in ("ingest-library", "caption", "tokenize", "drape-ray")} == {"cpu"}


def _a_missing_parameter_is_refused_naming_it(deployed):
    done = _cli(deployed, PREFECT, "deployment", "run", "caption/caption")
    assert done.returncode != 0 and "'dataset' is a required property" in " ".join((done.stdout + done.stderr).split())


def _the_worker_runs_the_nightly_rebuild(deployed, tmp_path):
    config = tmp_path / "rebuild.toml"  # infra/rebuild.toml at one garment per category, one caption each
    text = (REPO / "infra" / "rebuild.toml").read_text()
    config.write_text(text.replace("per_category = 50", "per_category = 1").replace("per_garment = 2", "per_garment = 1"))
    assert config.read_text() != text
    out = tmp_path / "rebuild"
    run = _cli(deployed, PREFECT, "deployment", "run", "pipeline/rebuild", "--param", f"config_path={config}",
               "--param", f"out={out}")
    assert run.returncode == 0, run.stderr
    bad = _cli(deployed, PREFECT, "deployment", "run", "caption/caption", "--param", f"dataset={tmp_path / 'nowhere'}")
    assert bad.returncode == 0, bad.stderr
    worker = _cli(deployed, PREFECT, "worker", "start", "--pool", "cpu", "--type", "process", "--run-once",
                  timeout=600)
    assert worker.returncode == 0, worker.stdout[-3000:] + worker.stderr[-3000:]

    record = json.loads((out / "pipeline.json").read_text())
    assert list(record["stages"]) == ["ingest", "caption", "tokenize"]
    dataset = Path(record["stages"]["ingest"]["output"])
    assert pq.read_table(dataset / "manifest.parquet").num_rows == 11
    assert pq.read_table(dataset / "captions.parquet").num_rows == 11
    assert list(Path(record["stages"]["tokenize"]["output"]).glob("shard-*.parquet"))

    with _client(deployed) as client:
        runs = client.read_flow_runs()
        flows = {f.id: f.name for f in client.read_flows()}
        artifacts = {a.key: a for a in client.read_artifacts() if a.key}
    ran = [r for r in runs if r.state_type.value != "SCHEDULED"]  # the cron's own runs wait for 02:00
    nowhere = str(tmp_path / "nowhere")
    failed = [r for r in ran if r.parameters.get("dataset") == nowhere]
    good = [r for r in ran if r not in failed]
    assert sorted(flows[r.flow_id] for r in good) == ["caption", "ingest", "pipeline", "tokenize"], ran
    assert all(r.state.is_completed() for r in good), [(flows[r.flow_id], r.state) for r in good]
    # the flow run on a missing dataset failed with one line naming it
    assert len(failed) == 1 and failed[0].state.is_failed()
    message = failed[0].state.message.strip()
    assert nowhere in message and "\n" not in message, message
    assert {"pipeline-summary", "ingest-summary", "ingest-counts", "caption-summary", "tokenize-summary"} <= set(artifacts)
    assert "ingest --> caption" in artifacts["pipeline-summary"].data and "11 garments" in artifacts["ingest-summary"].data
