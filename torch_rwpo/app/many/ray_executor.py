"""Ray behind the ``concurrent.futures.Executor`` interface (extra ``ray``).

:class:`RayExecutor` submits each call as a Ray task and returns the future Ray gives for
its result (``ObjectRef.future()``): Ray schedules, places and retries the calls (a task
whose worker died runs again, up to ``max_retries`` times). Connect to a cluster with
``ray.init(address=...)`` before, or let :class:`RayExecutor` start a local one.
"""

from __future__ import annotations

import signal
from concurrent.futures import Executor, Future

__all__ = ["RayExecutor"]


class RayExecutor(Executor):
    """A ``concurrent.futures.Executor`` whose calls run as Ray tasks.

    Parameters
    ----------
    address : str, optional
        The cluster to connect to (``ray.init(address=...)``: ``"auto"``, ``"ray://host:
        10001"``); a local cluster of ``num_cpus`` CPUs when None and Ray is not running.
    num_cpus : int, optional
        CPUs of a local cluster that this executor starts.
    max_retries : int
        How often Ray runs a call again whose worker died.
    """

    def __init__(self, address: str | None = None, *, num_cpus: int | None = None,
                 max_retries: int = 3):
        try:
            import ray
        except ImportError as err:
            raise ImportError("RayExecutor needs Ray: pip install 'torch-rwpo[ray]'") from err
        self._ray = ray
        self._started = not ray.is_initialized()
        # ray.init installs its own SIGTERM handler (an exit) and leaves it after shutdown,
        # where it would pre-empt a run's own (torch_rwpo.runs.interrupt): kept to restore
        self._handlers = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
        if self._started:
            ray.init(address=address, num_cpus=num_cpus, include_dashboard=False,
                     log_to_driver=False)
        self._max_retries = max_retries

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Run ``fn(*args, **kwargs)`` as a Ray task (one CPU); its result's future."""
        remote = self._ray.remote(num_cpus=1, max_retries=self._max_retries)(fn)
        return remote.remote(*args, **kwargs).future()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Disconnect from Ray if this executor initialised it: a local cluster it started
        stops, a cluster it connected to keeps running. The process's SIGTERM and SIGINT
        handlers are then the ones it had before Ray's."""
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
            self._started = False
            for signum, handler in self._handlers.items():
                if handler is not None:  # None: set outside Python, left as it is
                    signal.signal(signum, handler)
