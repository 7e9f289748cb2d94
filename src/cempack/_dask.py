"""Dask clients for the work cempack spreads over processes (a sweep's tasks, the subdomains
of the split placement): a new LocalCluster on the loopback interface, or a running scheduler
reached by address with a bounded handshake, every failure said in one sentence."""

from __future__ import annotations

import os

from .errors import CempackError

__all__ = ["CONNECT_TIMEOUT_S", "check_scheduler_address", "dask_client"]

#: Seconds to wait for a Dask scheduler given by address.
CONNECT_TIMEOUT_S = 10


def check_scheduler_address(address: str) -> str:
    """A Dask scheduler address ``PROTOCOL://HOST:PORT`` (tcp, tls, ws, wss), checked.

    Parameters
    ----------
    address : str
        The address (``--scheduler`` or ``DASK_SCHEDULER_ADDRESS``).

    Returns
    -------
    str
    """
    import re

    m = re.fullmatch(r"(tcp|tls|ws|wss)://(\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(\d{1,5})", address)
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise CempackError(
            f"scheduler {address!r} is not a Dask scheduler address; give "
            "tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786), 'serial' or nothing"
        )
    return address


def _connect(client_class, address: str):
    """A client of the scheduler at ``address``, or one sentence after
    :data:`CONNECT_TIMEOUT_S` (plus a margin) for the whole handshake: distributed's own
    timeout covers the TCP connect, not a listener that accepts and never answers (an HTTP
    port, a dashboard), where it waited for ever. The attempt runs in a daemon thread, so a
    handshake that never ends cannot hold the process at exit."""
    import queue
    import threading

    box: queue.Queue = queue.Queue(maxsize=1)

    def attempt() -> None:
        try:
            box.put(("ok", client_class(address, timeout=f"{CONNECT_TIMEOUT_S}s")))
        except Exception as exc:  # handed to the caller, which says it in one sentence
            box.put(("error", exc))

    threading.Thread(target=attempt, name="cempack-dask-connect", daemon=True).start()
    try:
        kind, value = box.get(timeout=CONNECT_TIMEOUT_S + 5)
    except queue.Empty:
        raise CempackError(
            f"the Dask scheduler at {address} did not complete the handshake within "
            f"{CONNECT_TIMEOUT_S + 5} s (is that port a Dask scheduler, not a dashboard or "
            "another service?)"
        ) from None
    if kind == "error":
        raise CempackError(
            f"cannot reach the Dask scheduler at {address} within {CONNECT_TIMEOUT_S} s "
            f"({type(value).__name__}); is it running?"
        ) from None
    return value


def dask_client(address: str | None, n_workers: int | None):
    """A Dask client and the cluster it owns (None for a running scheduler).

    Parameters
    ----------
    address : str, optional
        ``PROTOCOL://HOST:PORT`` of a running scheduler (checked with
        :func:`check_scheduler_address`), or None for a new LocalCluster on 127.0.0.1 of
        ``n_workers`` single-threaded worker processes.
    n_workers : int, optional
        Worker processes of the LocalCluster (default: all cores).

    Returns
    -------
    tuple
        ``(client, cluster)``; close both (the cluster when not None) when done.
    """
    from distributed import Client, LocalCluster

    if address:
        return _connect(Client, check_scheduler_address(address)), None
    n = n_workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1"
    )
    return Client(cluster), cluster
