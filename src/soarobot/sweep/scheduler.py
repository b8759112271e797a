"""Reaching Dask: a ``--scheduler`` address checked and probed before the client connects, and a LocalCluster
whose every listener (scheduler, workers, dashboard) is bound to loopback, whose scratch space is a temporary
folder removed afterwards, and whose workers leave Ctrl-C to this process.

Dask moves tasks and results by pickle: whoever runs the scheduler can make this process and every worker run
code. Use ``--scheduler`` only with a cluster you trust (docs/sweep.md).
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import shutil
import signal
import socket
import struct
import tempfile
import threading

from ..foundation.errors import SoarobotError

LOOPBACK = "127.0.0.1"
# A Dask scheduler sends its handshake as soon as a client connects; a port that sends nothing for this long,
# or something that is not a handshake, is not a Dask scheduler (Dask's own timeout does not cover that case).
PROBE_SECONDS = 10.0
CONNECT_SECONDS = 20.0
MAX_HANDSHAKE_BYTES = 1 << 20


def parse_address(address: str, what: str = "--scheduler") -> tuple[str, int]:
    """(host, port) of ``tcp://host:port`` (``host:port`` means tcp too; an IPv6 host in brackets), or a
    one-line SoarobotError saying what is wrong with it."""
    if not isinstance(address, str) or not address.strip():
        raise SoarobotError(f"{what} {address!r}: give an address such as tcp://10.0.0.5:8786")
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme != "tcp":
        raise SoarobotError(f"{what} {address!r}: only tcp:// addresses are supported, got {scheme}://")
    if rest.startswith("["):
        host, close, tail = rest[1:].partition("]")
        if not close or not tail.startswith(":"):
            raise SoarobotError(f"{what} {address!r}: an IPv6 address is written [host]:port")
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise SoarobotError(f"{what} {address!r}: {host!r} is not an IPv6 address") from None
        port = tail[1:]
    else:
        host, colon, port = rest.rpartition(":")
        if not colon or not host or ":" in host or "/" in host:
            raise SoarobotError(f"{what} {address!r}: expected tcp://host:port")
    lowest = 0 if what == "--dashboard" else 1  # port 0: any free one, for a listener
    if not (port.isascii() and port.isdigit() and lowest <= int(port) < 65536):
        raise SoarobotError(f"{what} {address!r}: the port must be a number from {lowest} to 65535, got {port!r}")
    return host, int(port)


def probe(address: str, timeout: float | None = None) -> None:
    """Refuse, in one line, an address where no Dask scheduler answers within ``timeout`` (PROBE_SECONDS):
    nothing listening, a port that accepts and never speaks, or one that speaks something other than Dask's
    handshake."""
    host, port = parse_address(address)
    timeout = PROBE_SECONDS if timeout is None else timeout
    try:
        with socket.create_connection((host, port), timeout=timeout) as s:
            s.settimeout(timeout)
            head = _read(s, 8)
            (size,) = struct.unpack("<Q", head)
            if not 0 < size <= MAX_HANDSHAKE_BYTES:
                raise SoarobotError(f"--scheduler {address}: what answers there is not a Dask scheduler")
            body = _read(s, min(size, 4096))
    except SoarobotError:
        raise
    except socket.timeout:
        raise SoarobotError(
            f"--scheduler {address}: nothing answered within {timeout:g} s; is a Dask scheduler listening there?"
        ) from None
    except (OSError, UnicodeError) as e:
        raise SoarobotError(f"cannot reach the Dask scheduler {address}: {e.strerror or e}") from None
    if b"pickle-protocol" not in body and b"compression" not in body:
        raise SoarobotError(f"--scheduler {address}: what answers there is not a Dask scheduler")


def _read(s: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = s.recv(n - len(data))
        if not chunk:
            raise OSError("the connection was closed")
        data += chunk
    return data


def connect(address: str):
    """A Client of the scheduler at ``address``, probed first and connected within CONNECT_SECONDS."""
    from distributed import Client

    probe(address)
    result: dict = {}

    def attempt():
        try:
            result["client"] = Client(address, timeout=f"{CONNECT_SECONDS:g}s")
        except BaseException as e:  # noqa: BLE001 - handed to the caller's thread
            result["error"] = e

    t = threading.Thread(target=attempt, daemon=True)
    t.start()
    t.join(CONNECT_SECONDS + 5)
    if "client" in result:
        return result["client"]
    e = result.get("error")
    raise SoarobotError(
        f"cannot reach the Dask scheduler {address}: "
        + ("it did not answer in time" if e is None else f"{type(e).__name__}: {e}")
    ) from None


@contextlib.contextmanager
def local_cluster(workers: int, dashboard: str = f"{LOOPBACK}:0"):
    """A LocalCluster of ``workers`` single-threaded processes on loopback (the dashboard at ``dashboard``),
    with its scratch space in a temporary folder that is removed on leaving; yields (client, cluster)."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    scratch = tempfile.mkdtemp(prefix="soarobot-dask-")
    cluster = client = None
    try:
        # the scheduler's scratch space too (it takes dask's temporary-directory, not local_directory)
        with _workers_ignore_ctrl_c(), dask.config.set({"temporary-directory": scratch}):
            # logs at CRITICAL only: a worker's heartbeat that races the scheduler's shutdown logs a traceback
            # at ERROR; what matters (a failed batch, a lost worker) reaches this process as an exception
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host=LOOPBACK,
                dashboard_address=dashboard,
                silence_logs=logging.CRITICAL,
                local_directory=scratch,
            )
        client = Client(cluster)
        yield client, cluster
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        shutil.rmtree(scratch, ignore_errors=True)


@contextlib.contextmanager
def _workers_ignore_ctrl_c():
    """Start processes with SIGINT ignored (they inherit it): a terminal's Ctrl-C reaches the whole process
    group, and the workers would each print a traceback; this process stops them itself."""
    if threading.current_thread() is not threading.main_thread() or os.name != "posix":
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
