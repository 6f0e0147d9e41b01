"""The one door from the library to the orchestration layer.

Every command of ``dresscode`` runs its work through :func:`run`: in this process (``--no-orchestrator``)
or as a Prefect flow of the ``dresscode_flows`` package (the repository's ``flows/`` folder), imported
here on use so that ``import dresscode`` never pulls Prefect in. This module is a leaf of the library:
it imports nothing from ``dresscode`` above it and nothing in ``dresscode`` imports back through it
but the command line.

    from dresscode.orchestrate import run
    summary = run("ingest", build_dataset, sources, out, config, orchestrator=True, unit="garment")
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path, PurePath
from typing import Any, TypeVar

__all__ = ["FLOWS", "add_orchestrator_option", "load_flow", "prefect_defaults", "run"]

T = TypeVar("T")

# flow name -> "module:function" in the orchestration package; an explicit registry, never a lookup by name
FLOWS: dict[str, str] = {
    "ingest": "dresscode_flows.ingest:ingest_flow",
    "caption": "dresscode_flows.caption:caption_flow",
    "tokenize": "dresscode_flows.tokenize:tokenize_flow",
    "train_sewinggpt": "dresscode_flows.train_sewinggpt:train_flow",
    "train_texture": "dresscode_flows.train_texture:train_texture_flow",
    "generate": "dresscode_flows.generate:generate_flow",
    "drape": "dresscode_flows.drape:drape_flow",
    "library": "dresscode_flows.library:library_flow",
    "pipeline": "dresscode_flows.pipeline:pipeline_flow",
}


def prefect_defaults() -> None:
    """Embedded defaults for a fresh, offline machine: the ephemeral local API, no telemetry.

    Only unset variables are filled in: a configured ``PREFECT_API_URL`` (a real server) wins."""
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "180")
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "WARNING")
    os.environ.setdefault("PREFECT_RESULTS_PERSIST_BY_DEFAULT", "false")


# the flows that fan out over a Ray cluster with ``--ray`` (prefect-ray's RayTaskRunner; dresscode_flows.scale)
RAY_FLOWS = frozenset({"generate", "library", "drape"})


def load_flow(name: str, *, ray: str | None = None) -> Callable[..., Any]:
    """The Prefect flow registered as ``name`` (its module imported now, with the defaults set first).

    ``ray``: a Ray address ("auto" or HOST:PORT, ray://HOST:PORT): the flow's tasks then run on that
    cluster (joined now; one clear error when none answers)."""
    if name not in FLOWS:
        raise KeyError(f"no flow named {name!r} (known: {', '.join(sorted(FLOWS))})")
    module, attr = FLOWS[name].split(":")
    prefect_defaults()
    flow = getattr(importlib.import_module(module), attr)
    if ray is None:
        return flow
    if name not in RAY_FLOWS:
        raise ValueError(f"the {name} flow does not run on Ray (those that do: {', '.join(sorted(RAY_FLOWS))})")
    return importlib.import_module("dresscode_flows.scale").on_ray(flow, ray)


# The local API server's process: its own session (a Ctrl-C at the terminal interrupts the command,
# not the server, so the interrupted run is recorded and the command exits 130 at once), and a parent-
# death signal (a command killed outright takes its server with it: no orphan holds the database).
_SERVER_SHIM = ("import ctypes, os, signal, sys; ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM); "
                "os.execv(sys.executable, [sys.executable] + sys.argv[1:])")


@contextlib.contextmanager
def _local_api() -> Iterator[None]:
    """Prefect's API for the duration of one command: the configured server, else a local one started here."""
    from prefect.settings import PREFECT_API_URL, PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS, temporary_settings

    if PREFECT_API_URL.value():
        yield
        return
    import prefect
    from prefect.settings import get_current_settings

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    env = {**os.environ, **get_current_settings().to_environment_variables(exclude_unset=True),
           "PREFECT_UI_ENABLED": "0", "PREFECT__SERVER_EPHEMERAL": "1", "PREFECT__SERVER_FINAL": "1"}
    command = [sys.executable, "-m", "uvicorn", "--app-dir", str(Path(prefect.__file__).parents[1]), "--factory",
               "prefect.server.api.server:create_app", "--host", "127.0.0.1", "--port", str(port),
               "--log-level", "error", "--lifespan", "on"]
    if sys.platform == "linux":
        command = [sys.executable, "-c", _SERVER_SHIM, *command[1:]]
    server = subprocess.Popen(command, env=env, start_new_session=True)
    try:
        url = f"http://127.0.0.1:{port}/api"
        _wait_healthy(server, url, PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS.value())
        with temporary_settings(updates={PREFECT_API_URL: url}):
            yield
    finally:
        _drain_workers()
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


def _drain_workers() -> None:
    """Send the logs and events still queued for the local server before it stops (a few seconds at most)."""
    from prefect.events.worker import EventsWorker
    from prefect.logging.handlers import APILogWorker

    for worker in (APILogWorker, EventsWorker):
        try:
            worker.drain_all(timeout=5)
        except Exception:  # noqa: BLE001 - the command's own outcome matters, not a late log line
            pass


def _wait_healthy(server: subprocess.Popen, url: str, timeout: float) -> None:
    import httpx

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise RuntimeError(f"the local Prefect server exited with code {server.returncode} while starting")
        try:
            if httpx.get(f"{url}/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise RuntimeError(f"the local Prefect server did not answer within {timeout:.0f} s "
                       "(raise PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS)")


class _ReportedErrors(logging.Filter):
    """Keeps errors the command reports itself (bad input, a path it cannot write) off Prefect's console.

    The command prints one line naming the input; Prefect would print the task's and the flow's
    tracebacks and "Finished in state Failed" lines first. Its API handler still records them all."""

    def __init__(self, kinds: tuple[type[BaseException], ...]):
        super().__init__()
        self.kinds, self.messages = kinds, set()

    def filter(self, record: logging.LogRecord) -> bool:
        error = record.exc_info[1] if record.exc_info else None
        if isinstance(error, self.kinds):
            self.messages.add(str(error))
            return False
        return not (record.levelno >= logging.ERROR and any(m and m in record.getMessage() for m in self.messages))


@contextlib.contextmanager
def _quiet_reported_errors(kinds: tuple[type[BaseException], ...]) -> Iterator[None]:
    from prefect.logging.handlers import PrefectConsoleHandler

    handlers = {h for name in list(logging.root.manager.loggerDict) if name.startswith("prefect")
                for h in logging.getLogger(name).handlers if isinstance(h, PrefectConsoleHandler)}
    handlers |= {h for h in logging.getLogger().handlers if isinstance(h, PrefectConsoleHandler)}
    quiet = _ReportedErrors(kinds)
    for handler in handlers:
        handler.addFilter(quiet)
    try:
        yield
    finally:
        for handler in handlers:
            handler.removeFilter(quiet)


def _plain(value: Any) -> Any:
    """Flow parameters are validated against ``str`` hints: paths travel as strings."""
    return str(value) if isinstance(value, PurePath) else value


def run(flow: str, local: Callable[..., T], /, *args: Any, orchestrator: bool = True, unit: str | None = None,
        reported: tuple[type[BaseException], ...] | None = None, ray: str | None = None, **kwargs: Any) -> T:
    """``local(*args, **kwargs)`` in this process, or the flow ``flow`` with the same arguments.

    ``unit``: in-process only, show a progress bar counting this unit; ``local`` then takes a
    ``progress`` callback (flows draw their own bars from their task futures). ``reported``: the
    exception types the caller reports itself in one line, Prefect's console leaves them out (default:
    what the ``dresscode`` command reports: ``dresscode.errors.REPORTED``). ``ray``: a Ray address, the
    flow's tasks run on that cluster (see :func:`load_flow`); it needs the orchestrator."""
    if ray is not None and not orchestrator:
        from dresscode.errors import DressCodeError

        raise DressCodeError("--ray runs the flow's tasks on a Ray cluster through Prefect: drop --no-orchestrator")
    args = tuple(_plain(a) for a in args)
    kwargs = {k: _plain(v) for k, v in kwargs.items()}
    if orchestrator:
        from dresscode.errors import REPORTED

        flow_fn = load_flow(flow, ray=ray)
        with _local_api(), _quiet_reported_errors(REPORTED if reported is None else reported):
            return flow_fn(*args, **kwargs)
    if unit is None:
        return local(*args, **kwargs)
    from tqdm.auto import tqdm

    with tqdm(unit=unit, desc=flow) as bar:
        return local(*args, progress=bar.update, **kwargs)


def add_orchestrator_option(parser, *, ray: bool = False) -> None:
    """The ``--no-orchestrator`` flag every command that runs a flow takes (read by :func:`run`'s callers);
    ``ray``: also ``--ray auto|ADDRESS`` (for the flows of RAY_FLOWS; the caller passes ``args.ray`` on)."""
    parser.add_argument("--no-orchestrator", action="store_true",
                        help="run in this process without Prefect (same outputs, no flow-run records)")
    if ray:
        parser.add_argument("--ray", metavar="auto|ADDRESS",
                            help="run the tasks on a Ray cluster through prefect-ray: 'auto' (the cluster on this "
                                 "host or $RAY_ADDRESS) or its address (HOST:6379, ray://HOST:10001); needs the "
                                 "ray extra. The outputs are the same as without it")
