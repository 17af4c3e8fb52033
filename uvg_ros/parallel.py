"""Independent evaluations in parallel on Dask (dask.distributed).

``evaluation_client`` gives a ``dask.distributed.Client``: on a LocalCluster of this
machine's cores (one single-threaded worker process each, listening on 127.0.0.1 only,
no dashboard) by default, or on an existing cluster by its scheduler address; ``None``
for serial runs in this process (``workers=1``), which give the same results. ``map_tasks``
runs a function over items on either and yields each result as it finishes, so callers
can show progress and cache each one at once. Dask is imported only when a cluster is
used.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from uvg_ros.errors import UvgError

#: How long a scheduler given by address may take to answer (s).
CONNECT_TIMEOUT_S = 20


@contextmanager
def evaluation_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client for ``scheduler`` (an address such as ``tcp://10.0.0.5:8786``), else
    for a LocalCluster of ``workers`` processes (default: the machine's cores); None
    when ``workers == 1`` and no scheduler (serial, in this process). Closed on exit."""
    if scheduler is None and workers is not None and workers < 1:
        raise UvgError(f"--workers must be >= 1 (got {workers})")
    if scheduler is None and workers == 1:
        yield None
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as err:
            raise UvgError(f"--scheduler {scheduler}: cannot connect ({err})") from None
        try:
            yield client
        finally:
            client.close()
        return
    with _sigint_ignored():  # the workers inherit it: this process ends them
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                               threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


@contextmanager
def _sigint_ignored():
    """SIGINT ignored while the block starts the workers: a process inherits an ignored
    signal, so a Ctrl-C at the terminal, which reaches the whole process group, stops
    the caller and not the workers mid-task with a traceback each; closing the cluster
    ends them. (Signals can be set only from the main thread: elsewhere, as it is.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def map_tasks(function: Callable[..., Any], items: Sequence, client=None,
              *shared) -> Iterator[tuple[int, Any]]:
    """(index, ``function(item, *shared)``) for each of ``items``, in the order they
    finish: on the Dask ``client``'s workers, or here one after another when it is
    None. ``function`` must be importable by name (a module-level function)."""
    if client is None:
        for i, item in enumerate(items):
            yield i, function(item, *shared)
        return
    from distributed import as_completed

    futures = {client.submit(function, item, *shared, pure=False): i
               for i, item in enumerate(items)}
    for future in as_completed(futures):
        yield futures[future], future.result()
