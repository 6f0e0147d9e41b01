"""Process-wide task resources: one per process, however many tasks the runner starts at once."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

from dresscode_tasks.common import kept_for_the_process


def test_tasks_started_together_share_one_resource():
    made = []
    lock = threading.Lock()

    @kept_for_the_process()
    def pool(workers: int) -> object:
        time.sleep(0.05)  # making one takes a while (processes start, models load): every thread misses together
        with lock:
            made.append(workers)
        return object()

    with ThreadPoolExecutor(16) as runner:  # a task runner starting 16 garment tasks at once
        got = list(runner.map(lambda _: pool(2), range(16)))
    assert made == [2] and all(g is got[0] for g in got)
    assert pool(3) is not got[0] and made == [2, 3]  # other arguments: another resource
    pool.cache_clear()
    assert pool(2) is not got[0]
