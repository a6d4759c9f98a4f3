"""Many flights on Dask distributed: the executor of `quadsitl sweep` and `quadsitl reproduce`.

By default a `LocalCluster` on this machine: one worker process a core, one thread each (a flight is
single-threaded, compiled numba and Python). A Dask cluster runs whatever code a client it accepts sends,
so the local one accepts only this process and its own workers: TLS with a certificate made for it
(`Security.temporary`), which every member must present, and no HTTP server. With a scheduler address,
the cluster that scheduler runs (started with Dask's own `dask scheduler` and `dask worker` commands, on
any number of machines with this package installed): tls:// with the cluster's certificates (`TLS_CONFIG`),
or plain tcp:// with a warning. Every worker loads the compiled kernels once, when it joins
(`WarmKernels`), not at each flight. Dask runs again, elsewhere, the flights of a worker that is lost.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, TypeVar

import dask
from distributed import Client, LocalCluster, as_completed
from distributed.diagnostics.plugin import WorkerPlugin
from distributed.security import Security

T = TypeVar("T")
R = TypeVar("R")
# a worker's statistical profiler samples its task thread's stack every 10 ms, taking the GIL from the
# flight each time: off (`DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False` does it for `dask worker`)
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}
# the local cluster's HTTP servers (the scheduler's /info and /json, a worker's /metrics) answer anyone
# without a certificate: no routes while they start, and closed once they have (Dask always starts them)
NO_HTTP: dict[str, list[str]] = {"distributed.scheduler.http.routes": [],
                                 "distributed.worker.http.routes": []}
# ... and the scheduler's on a loopback port of its own while it is open, not 8787 (a dashboard's)
SCHEDULER_HTTP = {"dashboard": False, "dashboard_address": "127.0.0.1:0"}
# where Dask's `Security()` reads a client's certificates, as --tls-ca-file, --tls-cert and --tls-key set
# them (a Dask config file or DASK_DISTRIBUTED__COMM__TLS__CA_FILE, ... set the same)
TLS_CONFIG = {"--tls-ca-file": "distributed.comm.tls.ca-file",
              "--tls-cert": "distributed.comm.tls.client.cert",
              "--tls-key": "distributed.comm.tls.client.key"}
ENCRYPTED = ("tls", "wss")  # Dask's schemes whose comms are TLS
_warned: set[str] = set()  # the plain-TCP addresses already warned of, in this process


def tls_config(ca_file: Path | None, cert: Path | None, key: Path | None) -> dict[str, str]:
    """The Dask config of the certificate options given (for `dask.config.set`)."""
    given = zip(TLS_CONFIG.values(), (ca_file, cert, key), strict=True)
    return {k: str(v) for k, v in given if v is not None}


def remote_security(address: str) -> Security | None:
    """The client's Security for a scheduler's address (ValueError: certificates missing, absent, or given
    for a plain address); a plain address is warned of once, not refused: a private network or an SSH
    tunnel may be all the protection a cluster needs, and that is the user's call."""
    scheme = (address.split("://", 1)[0] if "://" in address
              else dask.config.get("distributed.comm.default-scheme"))
    files = {opt: dask.config.get(key, None) for opt, key in TLS_CONFIG.items()}
    if scheme not in ENCRYPTED:
        if any(files.values()):
            raise ValueError(f"{address} is plain {scheme}://, not TLS: the certificates "
                             f"({', '.join(o for o, f in files.items() if f)}) are for a tls:// scheduler")
        if address not in _warned:
            _warned.add(address)
            print(f"quadsitl: warning: {address} is plain {scheme}://: whoever can reach the scheduler or "
                  "its workers can run any code as their users and read every flight; a tls:// scheduler "
                  "with certificates (docs/sweeps.md) admits only their holders", file=sys.stderr, flush=True)
        return None
    missing = [opt for opt in ("--tls-ca-file", "--tls-cert") if not files[opt]]
    if missing:
        raise ValueError(f"{address}: a tls:// scheduler needs the cluster's CA and this client's "
                         f"certificate: {' and '.join(missing)} (or Dask's config "
                         f"{', '.join(TLS_CONFIG[o] for o in missing)})")
    for opt, f in files.items():
        if f and "\n" not in f and not Path(f).is_file():  # (Dask's config may hold the PEM itself)
            raise ValueError(f"{opt} {f}: no such file")
    return Security(require_encryption=True)


def warm_kernels() -> None:
    """Load every kernel a flight runs: both engines, both builds of the firmware, real sensors."""
    from quadsitl.engines import run
    from quadsitl.engines.config import RunConfig

    run(RunConfig(duration=0.1, window_s=0.1))
    run(RunConfig(preset="paper", duration=0.01, window_s=0.01))
    for arith in ("fixed", "float"):
        run(RunConfig(engine="firmware", arith=arith, sensors="real", duration=0.1, window_s=0.1,
                      boot_s=0.04))


async def _close_http(server: Any) -> None:
    server.http_server.stop()


class NoHttp(WorkerPlugin):
    """Closes each local worker's HTTP server as it joins (a worker restarted by its nanny too)."""

    name = "quadsitl-no-http"

    def setup(self, worker: Any) -> None:
        worker.http_server.stop()


class WarmKernels(WorkerPlugin):
    """Loads the kernels on each worker as it joins the cluster, before its first flight."""

    name = "quadsitl-warm-kernels"

    def setup(self, worker: Any) -> None:
        warm_kernels()


class Executor:
    """A Dask client on a local cluster or on a scheduler's; `map` runs a function on many items."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None, port: int = 0) -> None:
        """`port`: the local cluster's scheduler's (0: any free one)."""
        if workers is not None and workers < 1:
            raise ValueError(f"--workers must be at least 1, got {workers}")
        if scheduler is not None and workers is not None:
            raise ValueError("--workers is the local cluster's size; a scheduler's cluster has the workers "
                             "started for it")
        self.security = remote_security(scheduler) if scheduler is not None else None
        self.scheduler = scheduler
        self.workers = workers or os.cpu_count() or 1
        self.port = port
        self.cluster: LocalCluster | None = None
        self.client: Client | None = None

    def __enter__(self) -> Executor:
        try:
            self._start()
        except BaseException:  # (a Ctrl-C in the cluster's start included): nothing left running
            self.__exit__(None, None, None)
            raise
        return self

    def _start(self) -> None:
        if self.scheduler is None:
            # the nannies hand the config to the workers they start; a flight's errors are its row's, and
            # the workers' own at shutdown (a heartbeat to a scheduler already closed) are noise
            with dask.config.set(WORKER_CONFIG | NO_HTTP):
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", scheduler_port=self.port, protocol="tls://",
                                            security=Security.temporary(), dashboard_address=None,
                                            scheduler_kwargs=SCHEDULER_HTTP, silence_logs=logging.CRITICAL)
            self.cluster.sync(_close_http, self.cluster.scheduler)
            self.client = Client(self.cluster)
            self.client.register_plugin(NoHttp())
        else:
            try:
                self.client = Client(self.scheduler, timeout=10, security=self.security)
            except OSError as e:
                raise OSError(f"no Dask scheduler at {self.scheduler}: {e}") from None
        self.client.register_plugin(WarmKernels())

    @property
    def n_workers(self) -> int:
        """The workers the cluster has now."""
        assert self.client is not None, "use the executor in a with block"
        return len(self.client.scheduler_info()["workers"])

    def __exit__(self, kind: type[BaseException] | None, e: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def map(self, fn: Callable[[T], R], items: Sequence[T],
            failed: Callable[[T, Exception], R] | None = None) -> Iterator[tuple[T, R]]:
        """(item, fn(item)) as each finishes, on the cluster's workers. fn's own exceptions are its
        business (make it return its errors); the cluster's (a flight whose workers kept dying: Dask's
        KilledWorker) are `failed`'s, or raised without it."""
        assert self.client is not None, "use the executor in a with block"
        futures = self.client.map(fn, items, pure=False)
        pending = {f.key: (i, f) for i, f in enumerate(futures)}
        del futures
        try:
            for f in as_completed([f for _, f in pending.values()]):
                i, _ = pending.pop(f.key)
                try:
                    result = f.result()
                except Exception as e:
                    if failed is None:
                        raise
                    result = failed(items[i], e)
                f.release()  # its result is ours: a worker lost later does not fly it again
                yield items[i], result
        finally:
            self.client.cancel([f for _, f in pending.values()])  # an interrupted map leaves nothing running


class Progress:
    """One line on stderr: done of total, flights a minute, the time left."""

    def __init__(self, total: int, enabled: bool = True, what: str = "flights") -> None:
        self.total, self.done, self.enabled, self.what = total, 0, enabled, what
        self.t0 = time.perf_counter()

    def step(self, label: str = "") -> None:
        self.done += 1
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        rate = self.done / el * 60 if el > 0 else 0.0
        left = (self.total - self.done) / rate * 60 if rate > 0 else 0.0
        n = 30 * self.done // max(1, self.total)
        sys.stderr.write(f"\r[{'#' * n}{'.' * (30 - n)}] {self.done}/{self.total} {self.what}, "
                         f"{rate:5.1f}/min, {_clock(left)} left  {label[:32]:32s}")
        if self.done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _clock(s: float) -> str:
    s = round(s)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"
