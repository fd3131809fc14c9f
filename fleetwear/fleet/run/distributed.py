"""Run the shards of a fleet as Dask tasks (``fleetwear run`` with ``workers`` or ``scheduler``).

:func:`connect` gives a client, :func:`run_shards` runs one task per shard (:func:`_shard_task`);
a shard whose worker dies is retried from its checkpoint (:data:`ALLOWED_FAILURES`), and a run the
scheduler gives up on stops with :class:`ShardFailed`, resumable. Tasks, workers and faults:
``docs/scale-out.md``, "Running on a real cluster"; ``docs/reliability.md``.
"""
from __future__ import annotations

import contextlib
import logging
import os
import threading
import uuid

from ...errors import RunFailed, UserInputError

ALLOWED_FAILURES = 3
"""Worker deaths a shard's task survives on a cluster started by :func:`connect`."""

CONNECT_TIMEOUT_S = 5
"""How long :func:`connect` tries to reach ``scheduler`` [s]."""

_TASK_LOCK = threading.Lock()   # one shard at a time per process: Taichi is per process


class ShardFailed(RunFailed):
    """A shard could not be completed on the cluster; the run directory is resumable."""


def check_local_workers(workers) -> None:
    """Refuse a local cluster of ``workers`` processes that is not an integer in 1..this machine's
    CPUs (``None``: no cluster): 99,999 of them never started and never ended (issue 31)."""
    if workers is None:
        return
    cpus = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, float)) or int(workers) != workers \
            or not 1 <= workers <= cpus:
        raise UserInputError("workers", workers, f"a number of worker processes in 1..{cpus} "
                             "(this machine's CPUs; a bigger cluster: --scheduler)")


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None):
    """A Dask ``Client``: a new ``LocalCluster`` of ``workers`` single-threaded worker
    processes, or the running cluster at ``scheduler`` (``tcp://HOST:PORT``); closed
    (and the local cluster shut down) on exit.

    Raises
    ------
    UserInputError
        ``workers`` not in 1..CPUs (:func:`check_local_workers`), both given, dask not
        installed, or no scheduler at ``scheduler``.
    """
    if workers is not None and scheduler is not None:
        raise UserInputError("workers", workers, "either `workers` or `scheduler`, not both")
    check_local_workers(workers)
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise UserInputError("workers/scheduler", workers or scheduler,
                             "dask[distributed] installed (pip install 'fleetwear[dask]')") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            first = (str(exc).splitlines() or [type(exc).__name__])[0]
            raise UserInputError("scheduler", scheduler, "the address of a running Dask scheduler, "
                                 f"tcp://HOST:PORT (could not connect: {first})") from None
        try:
            yield client
        finally:
            client.close()
        return
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        # no dashboard, and the scheduler's HTTP routes on a free local port: the default, 8787,
        # taken by another cluster (a second run at once) would print distributed's note about it
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        try:
            cluster.close()
        except KeyError:        # distributed's status watcher racing a worker lost earlier: closed all the same
            pass


def _shard_task(config, run_dir: str | None, spec, line_method: str, check_invariants: bool,
                initial=None) -> dict:
    """One shard on a worker (see the module docstring)."""
    import sys

    from .shards import run_shard
    # a local worker shares the client's stdout, where the CLI's JSON is printed: Taichi's
    # banners (printed when it is imported and initialised here) go to stderr instead
    with _TASK_LOCK, contextlib.redirect_stdout(sys.stderr):
        return run_shard(config, run_dir, spec, line_method=line_method,
                         check_invariants=check_invariants, initial=initial)


def run_shards(client, config, run_dir, layout, *, line_method: str, check_invariants: bool = False,
               progress: bool = True, initial=None) -> list[dict]:
    """Run every shard of ``layout`` as a task on ``client``'s cluster; returns their result
    dicts in shard order. Shards already complete return at once (``resume``)."""
    import sys

    from distributed import KilledWorker, as_completed
    from tqdm import tqdm
    token = uuid.uuid4().hex[:8]
    initial = initial or {}
    futures = [client.submit(_shard_task, config, None if run_dir is None else str(run_dir), spec, line_method, check_invariants,
                             {w: m for w, m in initial.items() if spec.first_wheel <= w < spec.first_wheel + spec.n_wheels},
                             key=f"fleetwear-shard-{spec.index:05d}-{token}", pure=False, retries=1)
               for spec in layout]
    index = {f.key: spec.index for f, spec in zip(futures, layout)}
    kept = (f"the run in {run_dir} is resumable with `resume`" if run_dir is not None
            else "the run was in memory only: nothing is kept")
    results = {}
    disable = not progress or not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty())
    with tqdm(total=len(futures), unit="shard", disable=disable, desc=f"{config.name}: shards") as bar:
        try:
            for fut in as_completed(futures):
                k = index[fut.key]
                try:
                    results[k] = fut.result()
                except KilledWorker as exc:
                    raise ShardFailed(
                        f"shard {k}: its worker died {ALLOWED_FAILURES + 1} times or more "
                        f"({type(exc).__name__}); {kept}") from None
                except Exception as exc:
                    if isinstance(exc, UserInputError):
                        raise
                    raise ShardFailed(f"shard {k} failed on the cluster: {type(exc).__name__}: "
                                      f"{str(exc).splitlines()[0] if str(exc) else ''}; {kept}") from exc
                bar.update(1)
        finally:
            for f in futures:
                f.cancel()
    return [results[spec.index] for spec in layout]
