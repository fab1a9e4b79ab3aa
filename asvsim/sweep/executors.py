"""Executors of a sweep's tasks: ``submit(fn, *args) -> future`` and ``as_completed``.

- ``local``: a :class:`concurrent.futures.ProcessPoolExecutor` of ``workers`` processes
  (spawned, one numba thread each: the processes are the parallelism);
- ``dask``: a Dask ``LocalCluster`` of ``workers`` single-threaded processes, or, with a
  scheduler address, the workers of a running Dask cluster (``asvsim[dask]`` extra).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from asvsim.errors import SweepError

SCHEDULER_TIMEOUT_S = 10.0


@contextlib.contextmanager
def _local_executor(workers: int, scheduler: str | None) -> Iterator[tuple[Callable, Callable]]:
    import concurrent.futures as cf
    import multiprocessing as mp

    if scheduler:
        raise SweepError("--scheduler needs --executor dask")
    # spawn: the parent may already run numba threads, which fork would copy half-alive
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        yield pool.submit, cf.as_completed


@contextlib.contextmanager
def _dask_executor(workers: int, scheduler: str | None) -> Iterator[tuple[Callable, Callable]]:
    try:
        import logging

        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise SweepError("--executor dask needs the optional extra: pip install 'asvsim[dask]'") from None
    with contextlib.ExitStack() as stack:
        if scheduler:
            try:
                client = stack.enter_context(Client(scheduler, timeout=SCHEDULER_TIMEOUT_S))
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        else:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            )
            client = stack.enter_context(Client(cluster))

        def submit(fn, *args):
            return client.submit(fn, *args, pure=False)

        yield submit, as_completed


EXECUTORS: dict[str, Callable] = {"local": _local_executor, "dask": _dask_executor}
