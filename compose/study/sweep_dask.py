"""Sweep episodes on a dask.distributed cluster (``cosim sweep --executor dask``).

Episodes go out in small batches as futures and come back as they finish; the sweep
writes them as they arrive and rewrites ``episodes.csv`` in grid order at the end, so the
file is byte-identical to a local run's. A worker lost mid-sweep costs only the batches
it held: the scheduler re-runs them elsewhere (up to ``distributed``'s
``allowed-failures``), and an episode is a pure function of its seed, so the re-run gives
the same row. Without ``--scheduler`` a ``LocalCluster`` of ``workers`` single-threaded
processes on loopback is started and stopped with the sweep. :func:`check_executor` runs
before the sweep makes its folder, so a missing dask.distributed or an unreachable
scheduler leaves nothing behind.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from protocol.errors import CosimError

__all__ = ["BATCH", "CONNECT_TIMEOUT", "check_executor", "run_on_dask"]

BATCH = 8
"""Episodes per future: enough to hide the scheduler's per-task cost (about 1 ms)."""
CONNECT_TIMEOUT = 30.0
"""Seconds to reach ``--scheduler`` before giving up."""


def _batch(episode: Callable[[Any], Any], jobs: Sequence[Any]) -> list[Any]:
    return [episode(job) for job in jobs]


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise CosimError("--executor dask needs dask.distributed: "
                         'pip install -e ".[cluster]"') from None
    return distributed


def _connect(scheduler: str) -> Any:
    try:
        return _distributed().Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise CosimError(f"--scheduler {scheduler}: cannot reach it: {exc}") from None


def check_executor(scheduler: str | None) -> None:
    """Raise CosimError unless dask.distributed is there and ``scheduler`` (when given)
    answers; run before anything is written."""
    _distributed()
    if scheduler is not None:
        _connect(scheduler).close()


def _client(scheduler: str | None, workers: int) -> tuple[Any, Any]:
    distributed = _distributed()
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None)
        return Client(cluster), cluster
    return _connect(scheduler), None


def run_on_dask(episode: Callable[[Any], Any], jobs: Sequence[Any], scheduler: str | None,
                workers: int) -> Iterator[Any]:
    """Yield ``episode(job)`` for every job, in the order they finish."""
    from distributed import as_completed

    client, cluster = _client(scheduler, workers)
    try:
        batches = [list(jobs[i:i + BATCH]) for i in range(0, len(jobs), BATCH)]
        futures = [client.submit(_batch, episode, b, pure=False) for b in batches]
        for future in as_completed(futures):  # type: ignore[no-untyped-call]
            yield from future.result()
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
