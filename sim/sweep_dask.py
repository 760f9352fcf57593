"""A sweep's runs on a Dask distributed cluster (``--dask ADDRESS`` or ``--dask local``).

The same interface as :class:`sim.sweep_pool.LocalPool`: :meth:`DaskPool.run` submits each
:class:`~sim.sweep_pool.RunTask` to the cluster and yields the figures as they come back,
so only this process (the client) writes the rows. A worker that dies mid-run loses no
run: the scheduler hands its tasks to another worker (up to its
``distributed.scheduler.allowed-failures``, then the task is a ``crashed`` row), and a task
that raises is retried (``retries``; :func:`~sim.sweep_pool.fly_task` itself never
raises). ``local`` starts a :class:`distributed.LocalCluster` of ``jobs`` single-threaded
worker processes here; an address joins a running scheduler, whose workers need hexlink
installed (the same version: a task is a ``hexsim run`` command line).

``distributed`` is an optional dependency (``pip install 'hexlink[cluster]'``), imported
only here and only when a Dask pool is made.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

from hexlink.errors import UserError
from sim.sweep_pool import RunTask, crashed_figures, default_jobs, fly_task, preload

if TYPE_CHECKING:  # annotations only (typing.Self is 3.11+)
    from typing_extensions import Self

__all__ = ["RETRIES", "DaskPool"]

RETRIES = 2
"""How many times the cluster flies a task again that raised (a worker's own trouble)."""


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise UserError("--dask needs the distributed package: pip install 'hexlink[cluster]'") from None
    return distributed


class DaskPool:
    """Runs on the cluster at ``address`` (a scheduler's ``tcp://host:port``) or, for
    ``"local"``, on a local cluster of ``jobs`` worker processes (all cores if None)."""

    def __init__(self, address: str, jobs: int | None = None):
        distributed = _distributed()
        self._distributed = distributed
        self._cluster = None
        if address == "local":
            self.jobs = default_jobs() if jobs is None else jobs
            self._cluster = distributed.LocalCluster(n_workers=self.jobs, threads_per_worker=1, processes=True,
                                                     dashboard_address=None, silence_logs=logging.ERROR)
            self._client = distributed.Client(self._cluster)
            self.description = f"a local Dask cluster of {self.jobs} workers"
        else:
            try:
                self._client = distributed.Client(address, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
            self.jobs = max(1, sum(self._client.nthreads().values()))
            self.description = f"the Dask cluster at {address} ({self.jobs} threads)"

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Wait until every worker has imported what a flight needs (:func:`~sim.sweep_pool.
        preload`), as the local pool's fork server has before it forks a worker (a sweep
        need not: its first runs import it; :mod:`sim.sweep_throughput` times it apart)."""
        if self._cluster is not None:
            self._client.wait_for_workers(self.jobs)
        self._client.run(preload)

    def run(self, tasks: Sequence[RunTask], fly: Callable[[RunTask], dict] = fly_task) -> Iterator[tuple[RunTask, dict]]:
        """Fly every task on the cluster; yields ``(task, figures)`` as each finishes."""
        futures = {self._client.submit(fly, task, retries=RETRIES, pure=False): task for task in tasks}
        try:
            for future in self._distributed.as_completed(list(futures)):
                task = futures[future]
                try:
                    figures = future.result()
                except self._distributed.KilledWorker:
                    figures = crashed_figures(None)  # the scheduler gave up on it
                yield task, figures
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                self._client.cancel(pending)

    def close(self) -> None:
        """Disconnect; a local cluster is shut down with its workers."""
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()
