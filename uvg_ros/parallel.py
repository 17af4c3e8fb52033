"""Independent evaluations in parallel on Dask (dask.distributed).

``evaluation_client`` gives a ``dask.distributed.Client``: on a LocalCluster of this
machine's cores (one single-threaded worker process each, listening on 127.0.0.1 only,
no dashboard) by default, or on an existing cluster by its scheduler address; ``None``
for serial runs in this process (``workers=1``), which give the same results. ``map_tasks``
runs a function over items on either and yields each result as it finishes, so callers
can show progress and cache each one at once. Dask is imported only when a cluster is
used. A stop (Ctrl-C: ``cli.stopping.Stopped``) or an error inside the block ends a
LocalCluster's workers at once instead of waiting for the tasks they are computing
(``benchmarks/bench_stop.py`` times it).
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
    except BaseException:
        # A stop (or a failure): what the workers are computing is of no use, and a
        # plain close would wait for it (an IPOPT solve, a walk): end them now.
        _end_at_once(client, cluster)
        raise
    client.close()
    cluster.close()


#: How long a worker process may take to stop once asked before it is killed, and to
#: be joined after (s); a plain close gives it 4 s to finish its task.
KILL_AFTER_S = 0.2


def _end_at_once(client, cluster) -> None:
    """Close the cluster's workers at once (each process killed if it does not stop
    within KILL_AFTER_S), then the client and the cluster; the cluster's complaints
    about the tasks it lost on the way are not logged (the caller says it stopped)."""
    import asyncio

    logging.getLogger("distributed").setLevel(logging.CRITICAL)

    async def close_workers():
        await asyncio.gather(*(worker.close(timeout=KILL_AFTER_S)
                               for worker in list(cluster.workers.values())),
                             return_exceptions=True)

    try:
        cluster.sync(close_workers)
        client.close(timeout=1)
        cluster.close(timeout=1)
    except Exception:  # noqa: BLE001 - already ending: a late close is not the error
        pass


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
