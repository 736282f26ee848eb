"""Where a campaign's runs go: a LocalCluster on this machine's cores, or a running Dask
scheduler. Getting there fails within seconds, in one line naming `--scheduler`, before the
campaign writes anything; a scheduler without workers is reported after a stated wait; Ctrl-C
reaches the client only (the local workers ignore it and are shut down by the client), so it
ends with the campaign's one-line message and no worker's traceback."""

from __future__ import annotations

import logging
import os
import re
import signal
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from smcgen.derive.errors import ModelError

CONNECT_SECONDS = 5.0  # for the TCP connection and Dask's handshake each
WORKER_WAIT = 60.0  # s a scheduler may take to have its first worker (--worker-wait)

_ADDRESS = re.compile(r"(?:(?P<scheme>tcp|tls)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+)"
                      r":(?P<port>[0-9]{1,5})")


def parse_address(text: str) -> tuple[str, int]:
    """(host, port) of a scheduler address (tcp://host:port, tls://host:port or host:port)."""
    m = _ADDRESS.fullmatch(text)
    if m is None or not 0 < int(m["port"]) < 65536:
        raise ModelError("--scheduler", "(option)", f"'{text}' is not a scheduler address: give "
                         "tcp://HOST:PORT (as 'dask scheduler' prints it)")
    return m["host"].strip("[]"), int(m["port"])


@contextmanager
def _quiet_dask() -> Iterator[None]:
    """distributed logs a failed connection or a worker shut down mid-task as errors of its
    own; the campaign reports what matters in one line."""
    names = ["distributed", *(n for n in logging.root.manager.loggerDict
                              if n.startswith("distributed."))]
    loggers = [logging.getLogger(n) for n in names]  # each may carry a level of its own
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def connect(address: str, worker_wait: float = WORKER_WAIT) -> Any:
    """A Client of the scheduler at `address` that has at least one worker."""
    from dask.distributed import Client

    host, port = parse_address(address)
    try:
        socket.create_connection((host, port), timeout=CONNECT_SECONDS).close()
    except OSError as exc:
        raise ModelError("--scheduler", "(option)", f"nothing answers at {address}: "
                         f"{exc.strerror or exc}") from None
    try:
        client = _within(lambda: Client(address, timeout=f"{CONNECT_SECONDS}s"),
                         2 * CONNECT_SECONDS)
    except Exception as exc:  # a port that answers but is no scheduler (SSH: a 2.8 EiB frame
        # size), a refused handshake, a server that never speaks: dask raises several types
        raise ModelError("--scheduler", "(option)", f"{address} answers but not as a Dask "
                         f"scheduler ({type(exc).__name__}): is the port right?") from None
    try:
        client.wait_for_workers(1, timeout=worker_wait)
    except TimeoutError:
        client.close()
        raise ModelError("--scheduler", "(option)", f"no worker joined {address} within "
                         f"{worker_wait:g} s: start one ('dask worker {address}') or raise "
                         "--worker-wait") from None
    return client


def _within(make: Any, seconds: float) -> Any:
    """make() in a daemon thread, or TimeoutError after `seconds`: Dask's own timeout does not
    cover every way a server can stall a handshake (an HTTP server, a TCP server that never
    speaks kept a campaign waiting for minutes). A stalled thread is left behind, which is
    why it is a daemon: the command then ends with its error."""
    import threading

    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = make()
        except BaseException as exc:  # handed to the caller
            box["error"] = exc

    thread = threading.Thread(target=run, daemon=True, name="smcgen-connect")
    thread.start()
    thread.join(seconds)
    if thread.is_alive():
        raise TimeoutError(f"no answer in {seconds:g} s")
    if "error" in box:
        raise box["error"]
    return box["value"]


@contextmanager
def interrupt_held() -> Iterator[None]:
    """Ctrl-C recorded while the body runs and raised as KeyboardInterrupt after it. The body is
    a campaign's start (imports, building, the cluster's start, shipping the inputs), where a
    library that catches every exception (an optional import's bare except, distributed's
    synchronous calls) swallowed the KeyboardInterrupt: a campaign interrupted in its first
    15 s ran to its end and exited 0. Only the main thread receives signals; elsewhere this
    holds nothing."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    hit: list[int] = []
    old = signal.signal(signal.SIGINT, lambda _sig, _frame: hit.append(1))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if hit:
        raise KeyboardInterrupt


@contextmanager
def client_for(scheduler: str | None, workers: int,
               worker_wait: float = WORKER_WAIT) -> Iterator[Any]:
    """A Client of `scheduler`, or of a LocalCluster of `workers` single-threaded processes."""
    from dask.distributed import Client, LocalCluster

    environ = dict(os.environ)  # distributed's nanny sets OPENBLAS_NUM_THREADS=1 and the like
    with _quiet_dask():  # in this process's environment: every later subprocess inherited it
        cluster = client = None
        try:
            if scheduler:
                client = connect(scheduler, worker_wait)
            else:
                # The worker processes inherit SIGINT ignored (Python keeps an inherited SIG_IGN),
                # so Ctrl-C interrupts the client alone, which then closes them. A Ctrl-C in
                # this window (a second or two) is lost: neither a Python handler nor a blocked
                # SIGINT reaches the spawned workers (tried: each then printed a traceback).
                old = signal.signal(signal.SIGINT, signal.SIG_IGN)
                try:
                    # dashboard_address=None still binds the HTTP server to 8787 ("Port 8787
                    # is already in use" when another cluster runs): a free loopback port.
                    cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, dashboard_address="127.0.0.1:0",
                                           silence_logs=logging.CRITICAL)
                finally:
                    signal.signal(signal.SIGINT, old)
                client = Client(cluster)
            _restore(environ)
            yield client
        finally:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
            _restore(environ)


def _restore(environ: dict[str, str]) -> None:
    """The process environment as it was (a single-threaded BLAS left behind by dask made a
    later `smcgen excite` in the same session optimise differently)."""
    for key in set(os.environ) - set(environ):
        del os.environ[key]
    os.environ.update(environ)


def worker_address() -> str:
    """This task's worker, for the messages of a run that failed there."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "(this process)"
