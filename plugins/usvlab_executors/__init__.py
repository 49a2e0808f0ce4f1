"""Built-in batch executors: a local process pool (the default) and Dask distributed.

``local`` uses every core unless told otherwise.  Its pool is supervised: the parent knows which
task each worker process holds, so a worker that dies (a segmentation fault, ``os._exit``, the
out-of-memory killer) fails only its own task, a task over the run timeout has its worker killed,
and either worker is replaced by a fresh one while the other tasks go on.  ``workers: 1`` runs
in the calling process when no timeout is given, in one supervised worker process otherwise.

``dask`` runs the same tasks on a Dask cluster: the scheduler at ``address``, or a
``LocalCluster`` of ``workers`` single-threaded worker processes bound to 127.0.0.1 when no
address is given.  It needs the optional extra ``usvlab[dask]``.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import re
from collections.abc import Callable, Generator, Iterator, Sequence
from contextlib import suppress
from typing import TYPE_CHECKING, Any, TypeVar

from pydantic import Field, field_validator

from usvlab import ComponentParams, hookimpl
from usvlab.contract.errors import UsvlabError
from usvlab.contract.extensions import Executor, TaskFailed

if TYPE_CHECKING:  # pragma: no cover
    from multiprocessing.connection import Connection
    from multiprocessing.context import ForkContext
    from multiprocessing.process import BaseProcess

T = TypeVar("T")
R = TypeVar("R")

log = logging.getLogger(__name__)

#: Seconds a worker told to stop (SIGTERM) has before it is killed (SIGKILL).
KILL_AFTER = 2.0
#: Seconds between two looks at what a Dask cluster is running (for the run timeout).
DASK_POLL = 1.0


def _cores() -> int:
    return max(1, os.cpu_count() or 1)


def _timeout_reason(timeout: float) -> str:
    return f"exceeded the run timeout of {timeout:g} s; its worker was replaced"


def _raised(exc: BaseException) -> str:
    """``Type: message`` on one line."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _init_worker() -> None:
    import signal

    from usvlab.contract.storage import close_inherited_locks

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; a worker stops when told to
    signal.signal(signal.SIGTERM, _on_terminate)
    close_inherited_locks()  # the parent's folder lock must end with the parent
    _exit_with_parent()


def _on_terminate(*_: Any) -> None:
    """Unwind (so a run being saved removes its temporary files), then end the process.

    A task may catch ``SystemExit`` (or be stuck in compiled code), so a timer ends the process
    in any case two seconds later; the parent kills it with SIGKILL soon after that.
    """
    import sys
    import threading

    timer = threading.Timer(KILL_AFTER, os._exit, args=(1,))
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


# --------------------------------------------------------------------------- local pool
def _serve(conn: Connection, fn: Callable[[Any], Any], tasks: Sequence[Any], inherited: Sequence[Connection]) -> None:
    """A worker process's loop: receive a task's index, send back ``(index, fn(task))``; ``None`` ends it.

    The process is forked, so ``fn`` and ``tasks`` are the parent's (nothing is pickled on the
    way in); only the results travel, pickled, through ``conn``.
    """
    for other in inherited:  # the parent's ends of the pipes, this worker's and the others'
        other.close()
    _init_worker()
    while True:
        try:
            index = conn.recv()
        except (EOFError, OSError):
            return
        if index is None:
            return
        try:
            message: tuple[int, Any] = (index, fn(tasks[index]))
        except Exception as exc:  # fn should not raise; if it does, the task fails, not the worker
            message = (index, TaskFailed(f"the task raised {_raised(exc)}"))
        try:
            conn.send(message)
        except OSError:  # the parent is gone
            return
        except Exception as exc:  # the result could not be pickled: nothing was sent
            conn.send((index, TaskFailed(f"its result could not be sent back: {_raised(exc)}")))


def _death(exitcode: int | None) -> str:
    """Why a worker process ended, for :class:`TaskFailed`: ``worker died: signal 11 (SIGSEGV)``."""
    import signal

    if exitcode is None:
        return "worker died: its pipe closed"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            return f"worker died: signal {-exitcode}"
        return f"worker died: signal {-exitcode} ({name})"
    return f"worker died: exit code {exitcode}"


class _Worker:
    """One process of the supervised pool, the parent's end of its pipe and the task it holds."""

    def __init__(self, process: BaseProcess, conn: Connection) -> None:
        self.process = process
        self.conn = conn
        self.task: int | None = None
        self.started = 0.0

    def give(self, index: int) -> bool:
        """Send task ``index``; ``False`` if the worker is gone (it is then reaped, holding nothing)."""
        import time

        if not self.process.is_alive():
            return False
        try:
            self.conn.send(index)
        except OSError:
            return False
        self.task, self.started = index, time.monotonic()
        return True


class _Pool:
    """The worker processes of one :meth:`LocalExecutor.map_unordered` call (fork context)."""

    def __init__(self, fn: Callable[[Any], Any], tasks: Sequence[Any], size: int) -> None:
        import multiprocessing

        self.ctx: ForkContext = multiprocessing.get_context("fork")  # numba's compiled code is inherited
        self.fn, self.tasks, self.size = fn, tasks, size
        self.workers: list[_Worker] = []
        #: Workers told to stop (SIGTERM), with when to kill them (``None``: SIGKILL was sent).
        self.stopping: list[tuple[BaseProcess, float | None]] = []
        self.started = 0

    def spawn(self) -> _Worker:
        """Start one worker process."""
        parent_end, child_end = self.ctx.Pipe()
        inherited = [w.conn for w in self.workers] + [parent_end]
        self.started += 1
        process = self.ctx.Process(
            target=_serve, args=(child_end, self.fn, self.tasks, inherited), name=f"usvlab-worker-{self.started}"
        )
        try:
            process.start()
        except BaseException:
            parent_end.close()
            raise
        finally:
            child_end.close()
        worker = _Worker(process, parent_end)
        self.workers.append(worker)
        return worker

    def retire(self, worker: _Worker, *, kill: bool) -> None:
        """Take ``worker`` out of the pool; ``kill``: it may be running, send SIGTERM (SIGKILL later)."""
        import time

        self.workers.remove(worker)
        worker.conn.close()
        if kill and worker.process.is_alive():
            worker.process.terminate()
            self.stopping.append((worker.process, time.monotonic() + KILL_AFTER))
        else:
            worker.process.join(KILL_AFTER)
            if worker.process.is_alive():  # pragma: no cover - its sentinel said it had ended
                worker.process.kill()
                worker.process.join(KILL_AFTER)

    def reap(self) -> None:
        """Join the stopped workers that have ended; kill those whose grace period is over."""
        import time

        now = time.monotonic()
        for entry in list(self.stopping):
            process, kill_at = entry
            if not process.is_alive():
                process.join(0)
                self.stopping.remove(entry)
            elif kill_at is not None and now >= kill_at:
                process.kill()
                self.stopping[self.stopping.index(entry)] = (process, None)

    def next_deadline(self, timeout: float | None) -> float | None:
        """The ``time.monotonic()`` of the next thing to do without an event: a timeout or a kill."""
        times = [kill_at for _, kill_at in self.stopping if kill_at is not None]
        if timeout is not None:
            times += [w.started + timeout for w in self.workers if w.task is not None]
        return min(times, default=None)

    def close(self, *, graceful: bool) -> None:
        """Stop every worker: ask (``graceful``: they are idle) or SIGTERM them; SIGKILL what is left after the grace period."""
        import time

        kill_at = time.monotonic() + KILL_AFTER + 0.5  # a worker's own SIGTERM timer ends it at KILL_AFTER
        ending: list[tuple[BaseProcess, float]] = []
        for worker in self.workers:
            if graceful:
                with suppress(OSError):
                    worker.conn.send(None)
            elif worker.process.is_alive():
                worker.process.terminate()
            ending.append((worker.process, kill_at))
        ending += [(process, when or 0.0) for process, when in self.stopping]
        for process, when in ending:
            process.join(max(0.0, when - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(KILL_AFTER)
        for worker in self.workers:
            worker.conn.close()
        self.workers.clear()
        self.stopping.clear()


def _supervised(
    fn: Callable[[T], R], tasks: Sequence[T], size: int, timeout: float | None
) -> Generator[tuple[int, R | TaskFailed], None, None]:
    """Run the tasks on ``size`` supervised worker processes; see :class:`LocalExecutor`."""
    # long: the supervisor's one event loop (results, deaths, timeouts, refills) reads best whole
    import pickle
    import time
    from collections import deque
    from multiprocessing.connection import wait

    pool = _Pool(fn, tasks, size)
    todo = deque(range(len(tasks)))
    left = len(tasks)
    try:
        while left:
            # hand the waiting tasks to idle workers, starting workers (replacements too) as needed
            for worker in list(pool.workers):
                if todo and worker.task is None:
                    index = todo.popleft()
                    if not worker.give(index):
                        todo.appendleft(index)
            while todo and len(pool.workers) < size:
                index = todo.popleft()
                if not pool.spawn().give(index):  # pragma: no cover - a worker dead at birth
                    todo.appendleft(index)

            deadline = pool.next_deadline(timeout)
            delay = None if deadline is None else max(0.0, deadline - time.monotonic())
            watched: list[Any] = [w.conn for w in pool.workers]
            watched += [w.process.sentinel for w in pool.workers] + [p.sentinel for p, _ in pool.stopping]
            ready = set(wait(watched, delay))

            for worker in list(pool.workers):
                if worker.conn not in ready and worker.process.sentinel not in ready:
                    continue
                data: bytes | None = None
                if worker.conn in ready or worker.conn.poll():  # a result first, even from a worker now dead
                    try:
                        data = worker.conn.recv_bytes()
                    except (EOFError, OSError):
                        data = None
                if data is not None:
                    held, worker.task = worker.task, None
                    try:
                        _, result = pickle.loads(data)
                    except Exception as exc:
                        result = TaskFailed(f"its result could not be received: {_raised(exc)}")
                    if held is not None:
                        left -= 1
                        yield held, result
                    continue
                worker.process.join(KILL_AFTER)  # its sentinel fired or its pipe closed: reap it for the exit code
                alive = worker.process.is_alive()
                pool.retire(worker, kill=alive)
                if worker.task is not None:
                    left -= 1
                    yield worker.task, TaskFailed(_death(None if alive else worker.process.exitcode))

            if timeout is not None:
                now = time.monotonic()
                for worker in list(pool.workers):
                    if worker.task is not None and now - worker.started >= timeout:
                        pool.retire(worker, kill=True)
                        left -= 1
                        yield worker.task, TaskFailed(_timeout_reason(timeout))
            pool.reap()
    finally:
        # all done: the workers are idle and asked to stop; closed early (Ctrl-C, an error, the
        # caller stopped): what has not started is dropped and the workers are stopped now
        pool.close(graceful=left == 0)


class LocalExecutor(Executor):
    """A supervised pool of worker processes on this machine; one per core by default.

    Each worker (a forked process: numba's compiled code is inherited) holds one task at a
    time.  A worker that dies fails its task with ``TaskFailed("worker died: signal 11
    (SIGSEGV)")`` or ``"worker died: exit code 3"``; a task over ``timeout`` fails with
    ``TaskFailed("exceeded the run timeout of ...")``, its worker is sent SIGTERM, then SIGKILL
    two seconds later.  Either worker is replaced and the other tasks go on.

    ``workers: 1`` without a timeout runs the tasks in the calling process (nothing to
    supervise; a crash there ends the batch).  With a timeout it runs them in one supervised
    worker process, so the timeout is enforced and a crash fails one run only.
    """

    kind = "local"

    class Params(ComponentParams):
        workers: int = Field(
            0, ge=0, description="worker processes (0: one per core; 1: in the calling process unless a timeout is given)"
        )

    params: Params

    @property
    def workers(self) -> int:
        """The number of worker processes."""
        return self.params.workers or _cores()

    def describe(self) -> str:
        return f"local, {self.workers} worker(s)"

    def map_unordered(
        self, fn: Callable[[T], R], tasks: Sequence[T], *, timeout: float | None = None
    ) -> Generator[tuple[int, R | TaskFailed], None, None]:
        """Yield ``(index, fn(task) or TaskFailed)`` as the runs finish; see the class docstring."""
        if timeout is not None and not timeout > 0:
            raise ValueError(f"the run timeout must be a positive number of seconds, not {timeout!r}")
        if not tasks:
            return
        workers = max(1, min(self.workers, len(tasks)))
        if workers == 1 and timeout is None:
            yield from _in_process(fn, tasks)
            return
        yield from _supervised(fn, tasks, workers, timeout)


def _in_process(fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R | TaskFailed]]:
    for i, task in enumerate(tasks):
        try:
            result: R | TaskFailed = fn(task)
        except Exception as exc:  # as in a worker process: the task fails, the batch goes on
            result = TaskFailed(f"the task raised {_raised(exc)}")
        yield i, result


# --------------------------------------------------------------------------- Dask
_HOST = r"[A-Za-z0-9_](?:[A-Za-z0-9_-]*[A-Za-z0-9_])?(?:\.[A-Za-z0-9_](?:[A-Za-z0-9_-]*[A-Za-z0-9_])?)*"
_ADDRESS = re.compile(rf"(?:(?:tcp|tls|ws|wss)://)?(?P<host>{_HOST}|\[(?P<ipv6>[0-9A-Fa-f:.]+)\]):(?P<port>[0-9]{{1,5}})")
_INPROC = re.compile(r"inproc://\S+")
_ADDRESS_FORMS = "tcp://host:port, tls://host:port, ws://host:port, wss://host:port, inproc://... or host:port"


def scheduler_address(value: str) -> str:
    """``value`` (stripped) if it is a Dask scheduler address, else ``ValueError`` saying what is expected."""
    text = value.strip()
    if _INPROC.fullmatch(text):
        return text
    match = _ADDRESS.fullmatch(text)
    ok = match is not None and 0 < int(match["port"]) < 65536
    if ok and match is not None and match["ipv6"] is not None:
        try:
            ipaddress.IPv6Address(match["ipv6"])
        except ValueError:
            ok = False
    if not ok:
        raise ValueError(f"not a Dask scheduler address: {value!r} (expected {_ADDRESS_FORMS})")
    return text


def _probe_scheduler(address: str, timeout: float, connection_args: dict[str, Any]) -> None:
    """Raise unless something at ``address`` answers like a Dask scheduler within ``timeout`` seconds.

    ``distributed.Client`` waits for the handshake without a limit, so a server that accepts
    the connection and says nothing (or answers HTTP) would hang it: ask the scheduler for its
    identity first, on a private event loop in a thread, under a deadline.
    """
    import asyncio
    import threading

    from distributed.comm import connect

    async def identity() -> Any:
        comm = await connect(address, timeout=timeout, **connection_args)
        try:
            await comm.write({"op": "identity", "n_workers": 0, "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    answer: list[Any] = []

    def run() -> None:
        try:
            answer.append(asyncio.run(asyncio.wait_for(identity(), timeout)))
        except BaseException as exc:
            answer.append(exc)

    thread = threading.Thread(target=run, name="usvlab-dask-probe", daemon=True)
    thread.start()
    thread.join(timeout + 5.0)
    if not answer:  # pragma: no cover - asyncio.wait_for ends it first
        raise TimeoutError(f"no answer within {timeout:g} s")
    reply = answer[0]
    if isinstance(reply, TimeoutError):
        raise TimeoutError(f"no answer like a Dask scheduler's within {timeout:g} s") from None
    if isinstance(reply, BaseException):
        raise reply
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise ConnectionError("the server there is not a Dask scheduler")


class _DaskWatch:
    """When each of our tasks started running, and where, learned by polling the scheduler.

    The scheduler's ``processing`` lists what it has *sent* to a worker, which includes tasks
    waiting there behind the running one (``worker-saturation``, and every task of a small
    batch), so it would charge a waiting task for its predecessor's time.  What the workers'
    heartbeats report as executing (with how long) is used instead; a scheduler that refuses to
    run a function (``distributed.scheduler.pickle: false``) falls back to ``processing``.
    """

    def __init__(self, client: Any) -> None:
        self.client = client
        self.use_processing = False
        #: ``{key: (worker, time.monotonic() when it started there)}``
        self.running: dict[Any, tuple[str, float]] = {}

    def _snapshot(self) -> dict[Any, tuple[str, float]]:
        """``{key: (worker, seconds it has run there)}`` of what the cluster runs now."""

        def executing(dask_scheduler: Any) -> dict[str, dict[Any, float]]:
            # a local function travels by value: the scheduler need not have usvlab installed
            return {a: {ts.key: float(d) for ts, d in ws.executing.items()} for a, ws in dask_scheduler.workers.items()}

        if not self.use_processing:
            try:
                return {
                    key: (worker, seconds)
                    for worker, keys in self.client.run_on_scheduler(executing).items()
                    for key, seconds in keys.items()
                }
            except Exception as exc:
                log.warning("the Dask scheduler does not report running tasks (%s); timing from its assignments", exc)
                self.use_processing = True
        return {key: (worker, 0.0) for worker, keys in self.client.processing().items() for key in keys}

    def overdue(self, keys: set[Any], timeout: float) -> list[tuple[Any, str]]:
        """``(key, worker)`` of the tasks among ``keys`` that have run for more than ``timeout`` seconds."""
        import time

        now = time.monotonic()
        snapshot = self._snapshot()
        for key in list(self.running):
            if key not in snapshot or key not in keys:
                del self.running[key]  # finished, cancelled, or sent elsewhere: timed anew if it runs again
        for key, (worker, seconds) in snapshot.items():
            if key in keys and self.running.get(key, ("", 0.0))[0] != worker:
                self.running[key] = (worker, now - seconds)
        return [(key, worker) for key, (worker, start) in self.running.items() if now - start > timeout]


def _dask_failure(exc: BaseException) -> TaskFailed:
    """The :class:`TaskFailed` of a future whose result could not be fetched."""
    from distributed.scheduler import KilledWorker

    if isinstance(exc, KilledWorker):
        last = getattr(exc.last_worker, "address", exc.last_worker)
        return TaskFailed(f"worker died: KilledWorker: its workers died {exc.allowed_failures + 1} times (the last was {last})")
    return TaskFailed(f"worker died: {_raised(exc)}")


class DaskExecutor(Executor):
    """Dask distributed: a cluster's scheduler at ``address``, or a LocalCluster on 127.0.0.1.

    A task whose workers died (Dask retries it on others, then reports ``KilledWorker``) or
    whose result cannot be fetched is yielded as ``TaskFailed("worker died: ...")``.  Dask cannot
    interrupt a running task, so with a ``timeout`` the scheduler is asked about once a second
    which of our tasks run where and since when; one over the timeout is cancelled and its
    worker restarted through its nanny (``Client.restart_workers``; a worker without a nanny is
    left running it, with a warning).
    """

    kind = "dask"

    class Params(ComponentParams):
        address: str | None = Field(None, description="scheduler address, e.g. tcp://host:8786 (none: start a LocalCluster)")
        workers: int = Field(0, ge=0, description="LocalCluster worker processes (0: one per core)")
        connect_timeout: float = Field(20.0, gt=0, description="seconds to wait for the scheduler at address to answer")

        @field_validator("address")
        @classmethod
        def _scheduler_address(cls, value: str | None) -> str | None:
            return None if value is None else scheduler_address(value)

    params: Params

    def describe(self) -> str:
        return f"dask, {self.params.address or f'LocalCluster of {self.params.workers or _cores()} worker(s)'}"

    def _client(self) -> tuple[Any, Any]:
        try:
            import dask
            from distributed import Client, LocalCluster
            from distributed.security import Security
        except ImportError:
            raise UsvlabError(
                "the dask executor needs Dask distributed: pip install 'usvlab[dask]' (or 'dask[distributed]')"
            ) from None
        address, wait = self.params.address, self.params.connect_timeout
        if address:
            try:
                if not address.startswith("inproc://"):
                    _probe_scheduler(address, wait, Security().get_connection_args("client"))
                return Client(address, timeout=wait), None
            except Exception as exc:
                raise UsvlabError(f"cannot reach the Dask scheduler at {address}: {_raised(exc)}") from None
        # one task per worker at a time: a worker's death or restart then touches only its own task
        with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
            cluster = LocalCluster(
                n_workers=self.params.workers or _cores(),
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=40,
            )
        try:
            return Client(cluster), cluster
        except BaseException:
            cluster.close()
            raise

    def map_unordered(
        self, fn: Callable[[T], R], tasks: Sequence[T], *, timeout: float | None = None
    ) -> Generator[tuple[int, R | TaskFailed], None, None]:
        """Yield ``(index, fn(task) or TaskFailed)`` as the runs finish; see the class docstring."""
        if timeout is not None and not timeout > 0:
            raise ValueError(f"the run timeout must be a positive number of seconds, not {timeout!r}")
        if not tasks:
            return
        import time
        from concurrent.futures import CancelledError

        from distributed import wait

        client, cluster = self._client()
        futures: list[Any] = []
        try:
            futures = client.map(fn, list(tasks), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            pending = {f.key: f for f in futures}
            watch = _DaskWatch(client) if timeout is not None else None
            restart_within = max(30.0, 2 * self.params.connect_timeout)  # seconds for a restarted worker to come back
            next_poll = time.monotonic()
            while pending:
                with suppress(TimeoutError, CancelledError):  # nothing finished yet / a future was cancelled
                    wait(list(pending.values()), timeout=DASK_POLL, return_when="FIRST_COMPLETED")
                for key, fut in list(pending.items()):
                    if fut.status == "pending":
                        continue
                    del pending[key]
                    result: Any
                    try:
                        result = fut.result()
                    except Exception as exc:
                        result = _dask_failure(exc)
                    yield index[key], result
                if watch is not None and timeout is not None and pending and time.monotonic() >= next_poll:
                    next_poll = time.monotonic() + DASK_POLL
                    for key, worker in watch.overdue(set(pending), timeout):
                        fut = pending.pop(key)
                        reason = _timeout_reason(timeout)
                        client.cancel([fut])
                        try:
                            client.restart_workers([worker], timeout=restart_within, raise_for_error=True)
                        except Exception as exc:
                            log.warning("could not restart the Dask worker %s: %s", worker, _raised(exc))
                            reason = f"exceeded the run timeout of {timeout:g} s; its worker could not be replaced"
                        yield index[key], TaskFailed(reason)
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
