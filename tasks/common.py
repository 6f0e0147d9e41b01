"""Shared task helpers: retry only transient failures, cache keys from content, process-wide resources."""

from __future__ import annotations

import functools
import os
import threading
import uuid
from pathlib import Path

from dresscode.errors import is_transient


def kept_for_the_process(maxsize: int = 2):
    """``functools.lru_cache`` for what a task makes once per process (a pool of worker processes, loaded
    models), safe when the task runner starts many tasks at once: a plain lru_cache lets every thread that
    misses together make its own (six garment tasks made six pools, each loading the models)."""
    def wrap(make):
        cached = functools.lru_cache(maxsize=maxsize)(make)
        lock = threading.Lock()

        @functools.wraps(make)
        def get(*args):
            with lock:
                return cached(*args)

        get.cache_clear = cached.cache_clear
        return get

    return wrap


def retry_transient(task, task_run, state) -> bool:
    """Prefect ``retry_condition_fn``: retry transient I/O and network failures (EIO, timeouts, reset
    connections), never bad input, bugs or deterministic OSErrors (ENAMETOOLONG, EACCES, ENOSPC ...)."""
    try:
        state.result()
    except Exception as err:  # noqa: BLE001 - classified, not swallowed: the task has failed either way
        return is_transient(err)
    return False


def folder_id(folder: str | Path) -> str:
    """A random id kept in ``FOLDER/.cache-id``, made on first use (the folder too).

    Task cache keys that name an output folder take this id rather than the folder's path alone: a folder
    deleted and made again gets a new id, so the cache never hands back results whose files are gone
    (the work itself still resumes from whatever files are there).
    """
    path = Path(folder) / ".cache-id"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        new = uuid.uuid4().hex[:16]
        tmp = path.with_name(f".cache-id.{new}.tmp")
        tmp.write_text(new)
        try:
            os.link(tmp, path)  # the first writer wins; a concurrent one reads the winner's id
        except FileExistsError:
            pass
        finally:
            tmp.unlink()
    return path.read_text().strip()

