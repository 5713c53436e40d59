"""Per-run work as tasks on a Dask cluster: ``effmass analyze --scheduler ADDRESS|local``.

:func:`dask_map` gives the ``mapper`` of :func:`analysis.command.analyze`: each run's fit is
one task (``client.map``), gathered in input order, so the analysis is the serial one whoever
computed it. ``local`` starts a LocalCluster of ``LOCAL_WORKERS`` single-threaded worker
processes for the command's lifetime; an address (``tcp://host:port``) uses an existing
scheduler, which the command leaves running. Dask is an optional dependency (the
``distributed`` extra): without it ``--scheduler`` is refused with the install command.
"""

from __future__ import annotations

import asyncio
import contextlib
import os

from effmass.app.errors import UsageError

LOCAL = "local"
LOCAL_WORKERS = max(1, min(4, os.cpu_count() or 1))
"""Worker processes of ``--scheduler local``: one per core, a few at most (the fits are
CPU-bound and single-threaded)."""

CONNECT_TIMEOUT_S = 5.0
"""How long to try to reach a scheduler before the command gives up with a message."""


@contextlib.contextmanager
def dask_map(scheduler: str):
    """A ``mapper(func, items)`` running ``func`` on each item as a Dask task, results in order.

    Parameters
    ----------
    scheduler : str
        ``"local"`` for a LocalCluster started here (closed on exit), or the address of a
        running scheduler.

    Yields
    ------
    callable

    Raises
    ------
    UsageError
        Dask is not installed, or no scheduler answers at ``scheduler``.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise UsageError("--scheduler needs Dask; install it with pip install 'effmass[distributed]' "
                         "or leave --scheduler out to analyse the runs here") from None
    with contextlib.ExitStack() as stack:
        if scheduler == LOCAL:
            # Loopback only, and an HTTP port of the system's choosing: with the default 8787
            # a second cluster on the machine turns into a warning (an error under strict tests).
            target = stack.enter_context(LocalCluster(n_workers=LOCAL_WORKERS, threads_per_worker=1,
                                                      processes=True, host="127.0.0.1",
                                                      dashboard_address="127.0.0.1:0"))
        else:
            # A client that cannot connect raises from its constructor and leaves its event
            # loop's thread running: the address is tried first, on a loop of its own.
            try:
                asyncio.run(_reachable(scheduler))
            except (OSError, TimeoutError, ValueError) as exc:
                raise UsageError(f"no Dask scheduler answers at {scheduler} ({exc}); start one "
                                 "('dask scheduler' and 'dask worker ADDRESS'), check the address, or "
                                 "give --scheduler local") from None
            target = scheduler
        client = stack.enter_context(Client(target, timeout=CONNECT_TIMEOUT_S))

        def mapper(func, items):
            # pure=False: every item is computed, none taken for another by its hash.
            return client.gather(client.map(func, list(items), pure=False))

        yield mapper


async def _reachable(address):
    """Open and close a connection to ``address`` (OSError or TimeoutError if none)."""
    from distributed.comm import connect

    comm = await connect(address, timeout=CONNECT_TIMEOUT_S)
    await comm.close()
