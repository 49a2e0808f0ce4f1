"""The built-in executors survive their workers: deaths and run timeouts fail one task, the batch goes on."""

from __future__ import annotations

import contextlib
import faulthandler
import http.server
import importlib.util
import multiprocessing
import os
import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from pydantic import ValidationError

from usvlab.contract.errors import UsvlabError
from usvlab.contract.extensions import TaskFailed
from usvlab_executors import DaskExecutor, LocalExecutor

needs_dask = pytest.mark.skipif(importlib.util.find_spec("distributed") is None, reason="Dask distributed is not installed")


# ---------------------------------------------------------------- tasks (module level: picklable)
def act(task: tuple[str, object]) -> object:
    """Do what the task says; an ``ok`` task returns its value times ten."""
    what, value = task
    if what == "exit":
        os._exit(int(value))  # type: ignore[call-overload]
    elif what == "segv":
        faulthandler.disable()  # pytest's, inherited: no traceback on the test's stderr
        os.kill(os.getpid(), signal.SIGSEGV)
    elif what == "hang":
        while True:
            time.sleep(1)
    elif what == "stubborn":  # ignores SIGTERM: only SIGKILL ends it; then touches the file ``value`` if given
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if value:
            Path(str(value)).touch()
        while True:
            time.sleep(0.1)
    elif what == "await":  # finishes once the file exists
        while not Path(str(value)).exists():
            time.sleep(0.01)
        return "awaited"
    elif what == "touch":
        Path(str(value)).touch()
        return "touched"
    elif what == "pid":
        return os.getpid()
    elif what == "raise":
        raise RuntimeError("boom")
    return int(value) * 10  # type: ignore[call-overload]


class Hang(Exception):
    """Raised by :func:`within` when a test runs past its bound."""


@contextlib.contextmanager
def within(seconds: int) -> Iterator[None]:
    """Fail (instead of stalling CI) if the block runs longer than ``seconds``."""

    def alarm(*_: object) -> None:
        raise Hang(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def run_all(executor, tasks, *, timeout=None, bound: int = 60) -> dict[int, object]:
    """Every ``(index, result)`` of a run, checking that each index comes exactly once."""
    seen: list[int] = []
    results: dict[int, object] = {}
    with within(bound):
        for i, result in executor.map_unordered(act, tasks, timeout=timeout):
            seen.append(i)
            results[i] = result
    assert sorted(seen) == list(range(len(tasks)))
    return results


def no_children_left(pids: list[int] | None = None) -> None:
    """No worker process of ours is alive (nor a zombie) any more."""
    for child in multiprocessing.active_children():
        child.join(5)
    assert multiprocessing.active_children() == []
    for pid in pids or ():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


# ---------------------------------------------------------------- local
def test_results_come_back_in_finishing_order_with_their_index(tmp_path):
    flag = tmp_path / "flag"
    # task 0 can only finish once this process has received every other result and touched the flag
    tasks = [("await", flag), ("ok", 1), ("ok", 2), ("ok", 3), ("ok", 4)]
    order = []
    with within(60):
        for i, result in LocalExecutor(workers=2).map_unordered(act, tasks):
            order.append((i, result))
            if len(order) == 4:
                flag.touch()
    assert sorted(order, key=lambda p: p[0]) == [(0, "awaited"), (1, 10), (2, 20), (3, 30), (4, 40)]
    assert order[-1][0] == 0
    no_children_left()


def test_a_dying_worker_fails_only_its_task_and_is_replaced():
    tasks = [("ok", i) for i in range(8)]
    tasks[2] = ("exit", 3)
    tasks[5] = ("segv", 0)
    results = run_all(LocalExecutor(workers=2), tasks)
    assert results.pop(2) == TaskFailed("worker died: exit code 3")
    assert results.pop(5) == TaskFailed("worker died: signal 11 (SIGSEGV)")
    assert results == {i: i * 10 for i in (0, 1, 3, 4, 6, 7)}
    no_children_left()


def test_every_task_may_kill_its_worker():
    results = run_all(LocalExecutor(workers=2), [("exit", 3)] * 5)
    assert set(results.values()) == {TaskFailed("worker died: exit code 3")}
    no_children_left()


def test_a_task_over_the_timeout_fails_alone_and_its_worker_is_replaced():
    tasks = [("ok", 0), ("hang", 0), ("ok", 2), ("ok", 3), ("ok", 4), ("ok", 5)]
    start = time.monotonic()
    results = run_all(LocalExecutor(workers=2), tasks, timeout=2.0)
    assert time.monotonic() - start < 30  # the hanging task would never end
    assert results.pop(1) == TaskFailed("exceeded the run timeout of 2 s; its worker was replaced")
    assert results == {i: i * 10 for i in (0, 2, 3, 4, 5)}
    no_children_left()


def test_a_task_that_ignores_sigterm_is_killed():
    tasks = [("stubborn", 0), ("ok", 1), ("ok", 2)]
    results = run_all(LocalExecutor(workers=2), tasks, timeout=1.5)
    assert results == {0: TaskFailed("exceeded the run timeout of 1.5 s; its worker was replaced"), 1: 10, 2: 20}
    no_children_left()


def test_closing_early_stops_every_worker_promptly(tmp_path):
    flag = tmp_path / "ignoring"
    tasks = [("ok", 0), ("hang", 0), ("stubborn", flag), *[("ok", i) for i in range(3, 10)]]
    with within(60):
        gen = LocalExecutor(workers=3).map_unordered(act, tasks)
        first = next(gen)
        while not flag.exists():  # the stubborn task now ignores SIGTERM
            time.sleep(0.01)
        pids = [c.pid for c in multiprocessing.active_children()]
        assert len(pids) == 3
        start = time.monotonic()
        gen.close()
        assert time.monotonic() - start < 30  # SIGTERM, then SIGKILL for the stubborn one
    assert first[1] in (0, *(i * 10 for i in range(3, 10)))
    no_children_left(pids)


def test_an_exception_in_the_caller_stops_the_workers():
    with within(60), pytest.raises(KeyError):
        for _ in LocalExecutor(workers=2).map_unordered(act, [("hang", 0), ("ok", 1), ("hang", 0)]):
            raise KeyError("the caller failed")
    no_children_left()


def test_one_worker_runs_in_process_without_a_timeout_and_in_a_subprocess_with_one():
    assert run_all(LocalExecutor(workers=1), [("pid", 0)] * 2) == {0: os.getpid(), 1: os.getpid()}
    results = run_all(LocalExecutor(workers=1), [("pid", 0), ("exit", 3), ("hang", 0), ("pid", 0)], timeout=2.0)
    assert results[1] == TaskFailed("worker died: exit code 3")
    assert results[2] == TaskFailed("exceeded the run timeout of 2 s; its worker was replaced")
    assert isinstance(results[0], int) and results[0] != os.getpid()
    assert isinstance(results[3], int) and results[3] not in (os.getpid(), results[0])  # a fresh worker
    no_children_left()


def test_a_task_that_raises_fails_alone():
    for workers in (1, 2):
        results = run_all(LocalExecutor(workers=workers), [("ok", 1), ("raise", 0)])
        assert results == {0: 10, 1: TaskFailed("the task raised RuntimeError: boom")}
    no_children_left()


def test_no_tasks_and_a_bad_timeout():
    assert list(LocalExecutor(workers=2).map_unordered(act, [], timeout=1.0)) == []
    with pytest.raises(ValueError, match="positive"):
        list(LocalExecutor(workers=2).map_unordered(act, [("ok", 1)], timeout=0))


# ---------------------------------------------------------------- dask: parameters and connection
@pytest.mark.parametrize(
    "address",
    ["tcp://127.0.0.1:8786", "tls://scheduler.example.org:8786", "ws://host-1:1", "wss://[::1]:8786",
     "inproc://10.0.0.1/1234/1", "localhost:8786", " tcp://10.1.2.3:65535 "],
)  # fmt: skip
def test_a_scheduler_address_is_accepted(address):
    assert DaskExecutor(address=address).params.address == address.strip()


@pytest.mark.parametrize(
    "address",
    ["http://host:8786", "tcp://host", "host", "tcp://host:0", "tcp://host:99999", "", "tcp://ho st:1",
     "tcp://[zz::1]:8786", "tcp://host:8786/path", "udp://host:1", "tcp://-host:1"],
)  # fmt: skip
def test_anything_else_is_refused_at_construction(address):
    with pytest.raises(ValidationError, match="not a Dask scheduler address"):
        DaskExecutor(address=address)


@contextlib.contextmanager
def silent_server() -> Iterator[int]:
    """A TCP server on 127.0.0.1 that accepts connections and never says anything; yields its port."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        server.settimeout(0.1)
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                held.append(server.accept()[0])

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield server.getsockname()[1]
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        server.close()


@contextlib.contextmanager
def http_server() -> Iterator[int]:
    """An HTTP server on 127.0.0.1; yields its port."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server.server_address[1]
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


@needs_dask
@pytest.mark.parametrize("server", [silent_server, http_server])
def test_a_server_that_is_not_a_scheduler_fails_within_the_connect_timeout(server):
    with server() as port, within(60):
        executor = DaskExecutor(address=f"tcp://127.0.0.1:{port}", connect_timeout=1.0)
        start = time.monotonic()
        with pytest.raises(UsvlabError, match=rf"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:{port}: "):
            list(executor.map_unordered(act, [("ok", 1)]))
        assert time.monotonic() - start < 30


@needs_dask
def test_a_closed_port_fails_within_the_connect_timeout():
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    with within(60), pytest.raises(UsvlabError, match="cannot reach the Dask scheduler"):
        list(DaskExecutor(address=f"127.0.0.1:{port}", connect_timeout=1.0).map_unordered(act, [("ok", 1)]))


# ---------------------------------------------------------------- dask: a LocalCluster of 2 workers on 127.0.0.1
@needs_dask
@pytest.mark.slow
def test_dask_a_dying_worker_fails_only_its_task():
    tasks = [("ok", i) for i in range(8)]
    tasks[2] = ("exit", 3)
    tasks[5] = ("segv", 0)
    results = run_all(DaskExecutor(workers=2), tasks, bound=300)
    for i in (2, 5):
        failed = results.pop(i)
        assert isinstance(failed, TaskFailed) and failed.reason.startswith("worker died: KilledWorker: ")
    assert results == {i: i * 10 for i in (0, 1, 3, 4, 6, 7)}


@needs_dask
@pytest.mark.slow
def test_dask_a_task_over_the_timeout_fails_alone():
    tasks = [("ok", 0), ("hang", 0), ("ok", 2), ("ok", 3), ("ok", 4)]
    results = run_all(DaskExecutor(workers=2), tasks, timeout=3.0, bound=300)
    assert results.pop(1) == TaskFailed("exceeded the run timeout of 3 s; its worker was replaced")
    assert results == {i: i * 10 for i in (0, 2, 3, 4)}
