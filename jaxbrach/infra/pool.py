"""A small thread pool that runs compiled calls several at once (XLA releases the GIL): the
search's batch calls, a grid simulation's strides (`stride.simulation`)."""

from __future__ import annotations

import os
import queue
import threading


def cpu_cores() -> int:
    """The cores this process may run on (a CPU "device" runs one program on one core)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_pool(fn, n_tasks: int, workers: int = 1, prepare=None, on_ready=None):
    """Yield (task, fn(task)) as tasks finish, `workers` threads each taking the next task.

    `prepare()` (compile, say) runs first, in the first worker; the other workers start
    once it is done, and `on_ready()` is called then.  One worker: inline, in order.  An
    exception in any worker stops the others after their current task and is raised here.
    """

    def ready():
        if prepare is not None:
            prepare()
        if on_ready is not None:
            on_ready()

    if workers == 1 or n_tasks <= 1:
        if n_tasks:
            ready()
        for i in range(n_tasks):
            yield i, fn(i)
        return
    tasks, results = queue.SimpleQueue(), queue.SimpleQueue()
    for i in range(n_tasks):
        tasks.put(i)
    stop, prepared = threading.Event(), threading.Event()

    def worker(j):
        if j > 0:
            prepared.wait()
        try:
            if j == 0:
                try:
                    ready()
                except BaseException as err:  # handed to the caller
                    stop.set()
                    results.put((None, None, err))
                    return
                prepared.set()
            while not stop.is_set():
                try:
                    i = tasks.get_nowait()
                except queue.Empty:
                    return
                try:
                    res = fn(i)
                except BaseException as err:  # handed to the caller
                    results.put((i, None, err))
                    return
                results.put((i, res, None))
        finally:
            prepared.set()  # never leave the other workers waiting

    threads = [threading.Thread(target=worker, args=(j,), daemon=True) for j in range(workers)]
    for t in threads:
        t.start()
    try:
        for _ in range(n_tasks):
            while True:
                try:
                    i, res, err = results.get(timeout=0.2)  # stays interruptible
                    break
                except queue.Empty:
                    continue
            if err is not None:
                raise err
            yield i, res
    finally:
        stop.set()
        for t in threads:
            t.join()
