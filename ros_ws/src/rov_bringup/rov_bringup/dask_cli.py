"""A Dask cluster of separate processes started with the ``dask`` command line, on loopback.

What a study on several machines runs (docs/studies.md): one ``dask scheduler`` and ``dask
worker`` processes that connect to it, each its own OS process, the client (scripts/sweep.py,
scripts/stress_suite.py ``--scheduler tcp://host:port``) a third party. Here all of them run on
this machine: :class:`LoopbackCluster` starts the scheduler and the workers bound to 127.0.0.1
on ports the kernel picks (``--port 0``, no dashboards), waits until every worker has joined,
and at the end stops exactly the processes it started, by pid (SIGTERM, then SIGKILL after a
grace period). tests/test_studies_cluster.py and scripts/bench_studies.py use it.

Each worker is one single-threaded process (``--nthreads 1 --no-nanny``): a closed-loop run is
pure Python and numpy, so threads would only share one interpreter lock, and without a nanny the
pid this class holds is the worker itself.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import TracebackType

__all__ = ["LoopbackCluster", "dask_command"]

_STOP_GRACE_S = 10.0


def dask_command() -> list[str]:
    """The ``dask`` command line of this interpreter's environment (its venv's ``dask``)."""
    exe = Path(sys.executable).with_name("dask")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "dask"]


class LoopbackCluster:
    """``dask scheduler`` + ``n_workers`` x ``dask worker`` on 127.0.0.1 (module docstring).

    ``directory`` holds the scheduler file, the workers' local directories and every process's
    log (``scheduler.log``, ``worker-<i>.log``); ``env`` the environment of the processes
    (default: this process's, so the workers import the same ``rov_*`` packages).
    """

    def __init__(
        self,
        n_workers: int,
        directory: Path,
        env: dict[str, str] | None = None,
        timeout_s: float = 120.0,
    ) -> None:
        if n_workers < 1:
            raise ValueError(f"n_workers = {n_workers}: must be >= 1")
        self.n_workers = n_workers
        self.directory = Path(directory)
        self.env = dict(os.environ if env is None else env)
        self.timeout_s = timeout_s
        self.address = ""
        self.processes: list[subprocess.Popen[bytes]] = []
        self._logs: list[object] = []

    # -- processes ---------------------------------------------------------------------------
    def _spawn(self, args: list[str], log_name: str) -> subprocess.Popen[bytes]:
        log = open(self.directory / log_name, "wb")  # closed in stop()
        self._logs.append(log)
        proc = subprocess.Popen(
            [*dask_command(), *args],
            cwd=self.directory,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # a Ctrl-C of the caller's terminal does not reach them
        )
        self.processes.append(proc)
        return proc

    def start(self) -> LoopbackCluster:
        self.directory.mkdir(parents=True, exist_ok=True)
        scheduler_file = self.directory / "scheduler.json"
        scheduler_file.unlink(missing_ok=True)
        try:
            sched = self._spawn(
                ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                 "--scheduler-file", str(scheduler_file)],
                "scheduler.log",
            )  # fmt: skip
            deadline = time.monotonic() + self.timeout_s
            while not scheduler_file.exists():
                if sched.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"dask scheduler did not start: {self.log('scheduler')}")
                time.sleep(0.1)
            self.address = str(json.loads(scheduler_file.read_text())["address"])
            for i in range(self.n_workers):
                self._spawn(
                    ["worker", self.address, "--host", "127.0.0.1", "--nthreads", "1",
                     "--no-nanny", "--no-dashboard", "--name", f"worker-{i}",
                     "--local-directory", str(self.directory / f"worker-{i}")],
                    f"worker-{i}.log",
                )  # fmt: skip
            self._wait_for_workers(deadline)
        except BaseException:
            self.stop()
            raise
        return self

    def _wait_for_workers(self, deadline: float) -> None:
        from dask.distributed import Client

        with Client(self.address, timeout=max(deadline - time.monotonic(), 1.0)) as client:
            while True:
                try:
                    client.wait_for_workers(self.n_workers, timeout=1.0)
                    return
                except TimeoutError:
                    dead = [p.pid for p in self.processes if p.poll() is not None]
                    if dead or time.monotonic() > deadline:
                        raise RuntimeError(
                            f"dask workers did not join (ended: {dead}): {self.log('worker-0')}"
                        ) from None

    def log(self, name: str) -> str:
        path = self.directory / f"{name}.log"
        return path.read_text(errors="replace")[-2000:] if path.exists() else ""

    def stop(self) -> None:
        """SIGTERM to every process started here (workers first), SIGKILL to any still alive
        after the grace period; waits for all of them."""
        for proc in reversed(self.processes):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + _STOP_GRACE_S
        for proc in reversed(self.processes):
            try:
                proc.wait(max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for log in self._logs:
            log.close()  # type: ignore[attr-defined]
        self._logs.clear()

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self.processes]

    def __enter__(self) -> LoopbackCluster:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
