"""Built-in batch executors: a local process pool (the default) and Dask distributed.

``local`` uses every core unless told otherwise; ``workers: 1`` runs in the calling process.
``dask`` runs the same tasks on a Dask cluster: the scheduler at ``address``, or a
``LocalCluster`` of ``workers`` single-threaded worker processes bound to 127.0.0.1 when no
address is given.  It needs the optional extra ``usvlab[dask]``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Generator, Sequence
from typing import Any, TypeVar

from pydantic import Field

from usvlab import ComponentParams, hookimpl
from usvlab.errors import UsvlabError
from usvlab.extensions import Executor

T = TypeVar("T")
R = TypeVar("R")


def _cores() -> int:
    return max(1, os.cpu_count() or 1)


def _init_worker() -> None:
    import signal

    from usvlab.storage import close_inherited_locks

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; a worker stops when told to
    signal.signal(signal.SIGTERM, _on_terminate)
    close_inherited_locks()  # the parent's folder lock must end with the parent
    _exit_with_parent()


def _on_terminate(*_: Any) -> None:
    """Unwind (so a run being saved removes its temporary files), then end the process.

    The pool's worker loop catches every exception of a task, ``SystemExit`` too, so a timer
    ends the process in any case two seconds later.
    """
    import sys
    import threading

    timer = threading.Timer(2.0, os._exit, args=(1,))
    timer.daemon = True
    timer.start()
    sys.exit(1)


def _exit_with_parent() -> None:
    """Get SIGTERM when the parent dies (Linux ``prctl``), or watch for it from a thread elsewhere."""
    import ctypes
    import signal
    import threading
    import time

    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, signal.SIGTERM, 0, 0, 0) == 0:  # PR_SET_PDEATHSIG
            if os.getppid() != parent:  # the parent died before the call
                os.kill(os.getpid(), signal.SIGTERM)
            return
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, daemon=True).start()


class LocalExecutor(Executor):
    """A pool of worker processes on this machine (``concurrent.futures``); one per core by default."""

    kind = "local"

    class Params(ComponentParams):
        workers: int = Field(0, ge=0, description="worker processes (0: one per core; 1: in the calling process)")

    params: Params

    @property
    def workers(self) -> int:
        """The number of worker processes."""
        return self.params.workers or _cores()

    def describe(self) -> str:
        return f"local, {self.workers} worker(s)"

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Generator[tuple[int, R], None, None]:
        workers = max(1, min(self.workers, len(tasks)))
        if workers == 1:
            for i, task in enumerate(tasks):
                yield i, fn(task)
            return
        yield from self._pool(fn, tasks, workers)

    def _pool(self, fn: Callable[[T], R], tasks: Sequence[T], workers: int) -> Generator[tuple[int, R], None, None]:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker)
        finished = False
        try:
            futures = {pool.submit(fn, task): i for i, task in enumerate(tasks)}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
            finished = True
        finally:
            if finished:
                pool.shutdown()
            else:  # Ctrl-C, SIGTERM or the caller stopped: cancel what has not started, stop the workers now
                pool.shutdown(wait=False, cancel_futures=True)
                children = multiprocessing.active_children()
                for child in children:
                    child.terminate()
                for child in children:
                    child.join(timeout=10)


class DaskExecutor(Executor):
    """Dask distributed: a cluster's scheduler at ``address``, or a LocalCluster on 127.0.0.1."""

    kind = "dask"

    class Params(ComponentParams):
        address: str | None = Field(None, description="scheduler address, e.g. tcp://host:8786 (none: start a LocalCluster)")
        workers: int = Field(0, ge=0, description="LocalCluster worker processes (0: one per core)")

    params: Params

    def describe(self) -> str:
        return f"dask, {self.params.address or f'LocalCluster of {self.params.workers or _cores()} worker(s)'}"

    def _client(self) -> tuple[Any, Any]:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise UsvlabError(
                "the dask executor needs Dask distributed: pip install 'usvlab[dask]' (or 'dask[distributed]')"
            ) from None
        if self.params.address:
            try:
                return Client(self.params.address, timeout="20s"), None
            except OSError as exc:
                raise UsvlabError(f"cannot reach the Dask scheduler at {self.params.address}: {exc}") from None
        cluster = LocalCluster(
            n_workers=self.params.workers or _cores(),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=40,
        )
        return Client(cluster), cluster

    def map_unordered(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Generator[tuple[int, R], None, None]:
        from distributed import as_completed

        client, cluster = self._client()
        futures: list[Any] = []
        try:
            futures = client.map(fn, list(tasks), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()
        finally:
            if futures:
                client.cancel(futures)
            client.close()
            if cluster is not None:
                cluster.close()


@hookimpl
def usvlab_register_executors(register: Callable[[type[Executor]], None]) -> None:
    register(LocalExecutor)
    register(DaskExecutor)
