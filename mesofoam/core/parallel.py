"""Where tasks run: a Dask distributed client (a ``LocalCluster`` by default, or a scheduler address),
or :class:`SerialClient`, everything in this process (no Dask). One factory for every ensemble and sweep.

Results never depend on the client: tasks carry their own seeds (``SeedSequence.spawn``), and callers
collect results by task, not by completion order.
"""
from __future__ import annotations

import contextlib
import os

from .errors import InputError

CONNECT_TIMEOUT = "20s"  # to reach a scheduler address


class _Done:
    """A finished "future" of :class:`SerialClient`: the result, or the exception it raised."""

    def __init__(self, fn, args):
        try:
            self._result, self._error = fn(*args), None
        except Exception as exc:  # raised again by result(), as a Dask future does
            self._result, self._error = None, exc

    def result(self):
        if self._error is not None:
            raise self._error
        return self._result


class SerialClient:
    """A stand-in for a Dask client that runs each task at once, in this process, in submission order."""

    loop = None

    def map(self, fn, items, pure=False):
        return [_Done(fn, (x,)) for x in items]

    def submit(self, fn, *args, pure=False, key=None):
        return _Done(fn, args)

    def gather(self, futures):
        return [f.result() for f in futures]

    def scatter(self, data, hash=False):
        return data

    def close(self):
        pass


def as_completed(futures, client):
    """The futures as they finish (in submission order for a :class:`SerialClient`)."""
    if isinstance(client, SerialClient):
        return iter(list(futures))
    from dask.distributed import as_completed as dask_as_completed

    return dask_as_completed(futures, loop=client.loop)


@contextlib.contextmanager
def client(workers: int = 2, scheduler: str = "", given=None):
    """A client for the duration of the block: ``given`` if not None (not closed here), else one for
    ``scheduler`` (an address such as ``tcp://host:8786``), else a LocalCluster of ``workers``
    single-threaded processes; ``workers = 0`` is a :class:`SerialClient`. Never the process default
    (a stale default client would reroute later xarray writes)."""
    if given is not None:
        yield given
        return
    if not scheduler and workers == 0:
        yield SerialClient()
        return
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            cl = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except OSError as exc:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        try:
            yield cl
        finally:
            cl.close()
        return
    import dask

    # distributed starts its workers with MALLOC_TRIM_THRESHOLD_ set, which turns off glibc's adaptive mmap
    # threshold: every array above 128 KiB (the solvers' Krylov bases) is then mapped and unmapped afresh,
    # page faults and all (a 400-bubble calibration run: 12 % of its time in the kernel). Its workers run
    # with the allocator of a plain process instead. (A Nanny also copies its setting into this process's
    # os.environ, so an earlier cluster's leaves it there: it is taken out while this cluster runs.)
    environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()
               if k != "MALLOC_TRIM_THRESHOLD_"}
    saved = os.environ.pop("MALLOC_TRIM_THRESHOLD_", None)  # until the cluster closes (restarted workers)
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0")
        cl = Client(cluster, set_as_default=False)
        try:
            yield cl
        finally:
            cl.close()
            cluster.close()
    finally:
        if saved is not None:
            os.environ["MALLOC_TRIM_THRESHOLD_"] = saved
