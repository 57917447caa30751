"""Dask behind the ``concurrent.futures.Executor`` interface (extra ``dask``).

:class:`DaskExecutor` submits each call to a Dask ``distributed`` cluster through its
client's own executor (``Client.get_executor()``): Dask's scheduler places the calls and
runs a call again whose worker died (up to its ``distributed.scheduler.allowed-failures``).
Connect to a running scheduler by its address, hand over a ``Client`` of your own, or let
:class:`DaskExecutor` start a local cluster of worker processes.
:func:`~torch_rwpo.app.many.solve.solve_many` also takes a ``Client`` itself.

Dask's nannies start their worker processes with the environment of
``distributed.nanny.pre-spawn-environ``, which sets ``MALLOC_TRIM_THRESHOLD_=65536``: glibc
then hands freed memory back to the system at once, and torch's allocations of every
operation pay for new pages (RWPO's batches ran several times slower in such workers,
docs/performance.md). The local cluster of :class:`DaskExecutor` leaves it out; for the
workers of a cluster of your own, set
``distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_`` to null in their Dask
configuration. The nannies also write those variables into the environment of the
process that runs them (``OMP_NUM_THREADS=1`` and more): :meth:`DaskExecutor.shutdown`
puts this process's back as they were.
"""

from __future__ import annotations

import logging
import os
from concurrent.futures import Executor, Future

__all__ = ["DaskExecutor"]


class DaskExecutor(Executor):
    """A ``concurrent.futures.Executor`` whose calls run as Dask tasks.

    Parameters
    ----------
    address : str or distributed.Client, optional
        The scheduler to connect to (``"tcp://host:8786"``), or a client (left open by
        :meth:`shutdown`); when None, a local cluster of ``n_workers`` processes of one
        thread each, on 127.0.0.1 without a dashboard, that :meth:`shutdown` stops. Dask
        starts its worker processes with one OpenMP thread (``OMP_NUM_THREADS=1``), this
        one without ``MALLOC_TRIM_THRESHOLD_``.
    n_workers : int, optional
        Worker processes of a local cluster (default: Dask's, one per core).
    retries : int
        How often Dask runs a call again that raised (a call whose worker died runs again
        anyway).
    """

    def __init__(self, address=None, *, n_workers: int | None = None, retries: int = 0):
        try:
            import distributed
        except ImportError as err:
            raise ImportError("DaskExecutor needs Dask: pip install 'torch-rwpo[dask]'") from err
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"retries must be an int >= 0, got {retries!r}")
        if not (address is None or isinstance(address, (str, distributed.Client))):
            raise TypeError(f"address must be a scheduler's address (str), a "
                            f"distributed.Client or None, got {type(address).__name__}")
        self._cluster, self._environ = None, _nanny_environ()
        if isinstance(address, distributed.Client):
            self._client, self._owns_client = address, False
        else:
            if address is None:
                self._cluster = _local_cluster(distributed, n_workers)
                address = self._cluster
            self._client, self._owns_client = distributed.Client(address), True
        # pure=False: every call is its own task (a batch writes its shard), never merged
        # with an equal-looking one
        self._executor = self._client.get_executor(pure=False, retries=retries)

    @property
    def address(self) -> str:
        """The scheduler's address (for other clients of the same cluster)."""
        return self._client.scheduler.address

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Run ``fn(*args, **kwargs)`` as a Dask task; its result's future."""
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Wait for the calls (or cancel them: ``wait=False`` or ``cancel_futures``), then
        close the client this executor opened and stop the local cluster it started; a
        client handed over stays open."""
        self._executor.shutdown(wait=wait and not cancel_futures)
        if self._owns_client:
            self._client.close()
            self._owns_client = False
        if self._cluster is not None:
            # a worker slower than 4 s to exit is killed with a warning per worker: here
            # it is this executor's own, done with its work, and the warning only noise
            nanny = logging.getLogger("distributed.nanny")
            level = nanny.level
            nanny.setLevel(logging.ERROR)
            try:
                self._cluster.close()
            finally:
                nanny.setLevel(level)
            self._cluster = None
            for key, value in self._environ.items():  # what the nannies wrote here
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value


def _nanny_environ() -> dict[str, str | None]:
    """This process's values of the variables Dask's nannies set in it (None: unset)."""
    import dask

    keys = {*dask.config.get("distributed.nanny.pre-spawn-environ"), "PYTHONHASHSEED"}
    return {key: os.environ.get(key) for key in keys}


def _local_cluster(distributed, n_workers: int | None):
    """A local cluster of one-thread worker processes on 127.0.0.1 without a dashboard,
    whose workers keep glibc's default memory trimming (see the module's docstring)."""
    import dask

    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
        return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1,
                                        processes=True, host="127.0.0.1",
                                        dashboard_address=None)
