"""Where a study's runs are made: in this process, on a local process pool, or on a Dask cluster.

Each executor takes the run as ``(function, scenario, *args)`` (picklable: a module-level
function and its arguments), calls ``function(scenario, seed, *args)`` for every seed it
draws from an iterator, and yields the result rows as they finish, in whatever order.  A run
depends only on its seed, so the rows are the same whichever executor made them.

- :func:`inline_results` (one worker): the runs one after another in this process.  No process
  is started and nothing imported again, and the function's own per-process cache (the
  mission of :func:`~mpcgraph_lib.montecarlo.run_one_seed`) serves the next study too.
- :func:`local_results` (several workers): a ``spawn`` process pool; a pool broken by a dead
  worker is restarted and the runs that were in flight are made again.
- :func:`dask_results`: an existing Dask cluster (lost workers' tasks are retried by Dask).

All three keep at most :data:`IN_FLIGHT_PER_WORKER` runs per worker submitted at a time, and
all stop their workers when the caller stops early (an interrupt, an error, the generator
closed).  :mod:`~mpcgraph_lib.montecarlo` writes what they yield.
"""

from __future__ import annotations

import itertools
import re
import signal
from collections import deque
from collections.abc import Callable, Generator, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from .errors import ConfigError
from .interrupts import raised_by_signals

__all__ = ["IN_FLIGHT_PER_WORKER", "inline_results", "local_results", "dask_client", "dask_results"]

#: Runs submitted ahead per worker: enough to keep every worker busy, bounded in memory.
IN_FLIGHT_PER_WORKER = 4

#: What a Dask ``scheduler`` address may look like: ``[protocol://]host:port``.
_SCHEDULER = re.compile(r"(?:[a-z][a-z0-9+.-]*://)?[\w.\-\[\]:]+:\d{1,5}")

Rows = Generator[dict[str, Any], None, None]


def _call(run: tuple, seed: int) -> Any:
    function, scenario, *args = run
    return function(scenario, seed, *args)


def inline_results(run: tuple, todo: Iterator[int]) -> Rows:
    """Yield the rows of runs made one after another in this process.

    In the main thread, a run during which a stop signal's handler raised is not kept, even
    where the exception did not reach this loop (a library may catch it and report a failed
    call, and the run then goes on, or raise another error:
    :func:`~mpcgraph_lib.interrupts.raised_by_signals`); the handler's exception is raised here
    instead.

    Parameters
    ----------
    run : tuple
        ``(function, scenario, *args)``: each run is ``function(scenario, seed, *args)``.
    todo : iterator of int
        The noise seeds.

    Yields
    ------
    dict
        A result row per seed.
    """
    for seed in todo:
        with raised_by_signals() as raised:
            try:
                row = _call(run, seed)
            except BaseException:
                if not raised:
                    raise
        if raised:  # the interrupt itself, or caught inside the run: its row is not its true result
            raise raised[0]
        yield row


def _worker_init() -> None:
    """Pool workers ignore SIGINT: Ctrl-C reaches the whole process group, and only the main
    process should act on it (a worker interrupted inside IPOPT would go on with failed solves)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_workers(pool: Any) -> None:
    """Cancel the queued runs and end the pool's worker processes (their results are not wanted)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(5)


def local_results(run: tuple, todo: Iterator[int], workers: int, on_restart: Callable[[str], None]) -> Rows:
    """Yield the rows of runs made on a local process pool; a pool broken by a dead worker is restarted.

    When the caller stops early, the queued runs are cancelled and the workers ended, instead
    of waiting for the runs in progress.

    Parameters
    ----------
    run : tuple
        ``(function, scenario, *args)``; pickled to the worker processes.
    todo : iterator of int
        The noise seeds, drawn as the workers free up.
    workers : int
        Worker processes.
    on_restart : callable
        Called with a one-line note when the pool is restarted.

    Yields
    ------
    dict
        A result row per seed (a run lost with a broken pool is made again).
    """
    import multiprocessing as mp

    retry: deque[int] = deque()  # runs lost with a broken pool, submitted again first
    restarts = 0
    limit = IN_FLIGHT_PER_WORKER * workers
    ctx = mp.get_context("spawn")

    def next_seed() -> int | None:
        return retry.popleft() if retry else next(todo, None)

    while True:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        futs: dict[Any, int] = {}
        try:
            while True:
                while len(futs) < limit and (s := next_seed()) is not None:
                    futs[pool.submit(_call, run, s)] = s
                if not futs:
                    return
                done, _ = wait(futs, return_when=FIRST_COMPLETED)
                for f in done:
                    row = f.result()
                    del futs[f]
                    yield row
        except BrokenProcessPool:
            restarts += 1
            if restarts > 10:
                raise RuntimeError("the process pool broke more than 10 times; giving up") from None
            retry.extend(sorted(futs.values()))
            on_restart(f"a worker process died; restarting the pool ({len(retry)} runs were in progress)")
        except BaseException:
            _stop_workers(pool)
            raise
        finally:
            pool.shutdown(wait=False, cancel_futures=True)


def dask_client(address: str) -> Any:
    """A client of an existing Dask scheduler, or a one-line error (before anything is written).

    Parameters
    ----------
    address : str
        ``[protocol://]host:port`` of the scheduler, e.g. ``tcp://10.0.0.5:8786``.

    Returns
    -------
    dask.distributed.Client

    Raises
    ------
    ConfigError
        A malformed address, or no scheduler reached there within 20 s.
    """
    from dask.distributed import Client

    if not _SCHEDULER.fullmatch(address):
        raise ConfigError(
            f"scheduler must be an address such as tcp://host:8786, got {address!r}", arguments=("scheduler",)
        )
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ConfigError(
            f"scheduler {address!r}: cannot reach the Dask scheduler ({exc})", arguments=("scheduler",)
        ) from None


def dask_results(run: tuple, todo: Iterator[int], client: Any, key: str, info: dict[str, Any] | None = None) -> Rows:
    """Yield the rows of runs computed on an existing Dask cluster (lost workers' tasks are retried).

    The client is closed at the end.

    Parameters
    ----------
    run : tuple
        ``(function, scenario, *args)``; pickled to the cluster with every task.
    todo : iterator of int
        The noise seeds, drawn as the tasks finish.
    client : dask.distributed.Client
    key : str
        Prefix of the task keys (``key-seed``): it must tell studies apart, so that two studies
        sharing a cluster never share a result (the caller puts a digest of the settings in it).
    info : dict, optional
        Receives ``"workers"``: the cluster's worker threads when the study was submitted.

    Yields
    ------
    dict
        A result row per seed.
    """
    from dask.distributed import as_completed

    try:
        threads = max(1, sum(client.nthreads().values()))
        if info is not None:
            info["workers"] = threads

        def submit(s: int) -> Any:
            return client.submit(_call, run, s, key=f"{key}-{s}", pure=False, retries=3)

        queue = as_completed([submit(s) for s in itertools.islice(todo, IN_FLIGHT_PER_WORKER * threads)])
        for fut in queue:
            yield fut.result()
            s = next(todo, None)
            if s is not None:
                queue.add(submit(s))
    finally:
        client.close()
