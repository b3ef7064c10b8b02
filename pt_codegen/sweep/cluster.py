"""The Dask side of a sweep's start: a client of ``--scheduler``, or a LocalCluster, started in a
background thread while the driver generates and builds (:class:`ClusterStart`), so the worker
processes' own start (a Python interpreter importing this package) overlaps the driver's work.

Ctrl-C in a terminal signals the whole process group; only the driver is to stop (it cancels the
work and closes the cluster).  The worker processes therefore start with SIGINT blocked: the
starting thread blocks it (``pthread_sigmask``), and the threads and processes it starts inherit
that mask, while the driver's main thread keeps receiving it.
"""
from __future__ import annotations

import logging
import os
import signal
import threading

from pt_codegen.core.spec import DesignError, shown

#: Imported by each worker process as it starts (before any task arrives).
PRELOAD = "pt_codegen.sweep.worker"


def _client(workers: int | None, scheduler: str | None, timeout: float):
    """(client, cluster or None): a Dask client on ``scheduler``, else on a LocalCluster of
    ``workers`` processes."""
    import dask
    from distributed import Client, LocalCluster

    dask.config.set({"distributed.worker.daemon": False, "distributed.admin.tick.limit": "10s"})
    if scheduler:
        try:
            return Client(scheduler, timeout=timeout), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise DesignError(f"--scheduler {shown(repr(scheduler))}: cannot reach a Dask scheduler there "
                              f"({type(exc).__name__}: {shown(str(exc).splitlines()[0]) if str(exc) else 'no answer'}); "
                              "give tcp://HOST:PORT of a running `dask scheduler`") from None
    n = workers or os.cpu_count() or 1
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.CRITICAL, preload=[PRELOAD])
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    return Client(cluster), cluster


def _shutdown(client, cluster) -> None:
    """Close the client and the local cluster, if any."""
    try:
        client.close()
        if cluster is not None:
            cluster.close()
    except Exception:  # noqa: BLE001 (a cluster torn down by Ctrl-C: nothing left to keep)
        pass


class ClusterStart:
    """:func:`_client` in a background thread: ``result()`` waits for it (and raises what it
    raised), ``close()`` shuts down what it started (also when the driver failed meanwhile)."""

    def __init__(self, workers: int | None, scheduler: str | None, timeout: float) -> None:
        self._args = (workers, scheduler, timeout)
        self._value = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._start, name="pt-codegen cluster start", daemon=True)
        self._thread.start()

    def _start(self) -> None:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            self._value = _client(*self._args)
        except BaseException as exc:  # noqa: BLE001 (handed to the main thread by result())
            self._error = exc

    def failed(self) -> BaseException | None:
        """What the start raised already (None while it runs or once it succeeded)."""
        return self._error if not self._thread.is_alive() else None

    def result(self):
        """(client, cluster), once started; the caller shuts them down from then on."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        value, self._value = self._value, None
        return value

    def close(self) -> None:
        """Shut down what was started and not handed out by :meth:`result`."""
        self._thread.join()
        if self._value is not None:
            _shutdown(*self._value)
            self._value = None
