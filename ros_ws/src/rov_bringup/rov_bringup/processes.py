"""The graph's child processes: start, reap with rusage, stop in escalating steps."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

_PR_SET_PDEATHSIG = 1


# At the stop, SIGINT is re-sent this often to a node still running (ProcessGroup.stop).
SIGINT_REPEAT_S = 2.0


def _child_setup() -> None:
    """In the child before exec: own process group (the launcher decides when Ctrl-C reaches a
    node), and SIGTERM when the launcher dies so no node outlives it."""
    os.setpgrp()
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class NodeProcess:
    name: str
    module: str
    popen: subprocess.Popen[bytes]
    log_path: Path
    started_wall: float
    returncode: int | None = None
    cpu_user_s: float = 0.0
    cpu_system_s: float = 0.0
    stopped_by_launcher: bool = False
    exited_wall: float | None = None
    # The signal of :meth:`ProcessGroup.stop` that finally ended the node (SIGINT = clean).
    stop_signal: int | None = None
    # How many SIGINTs the stop sent before the node ended (more than one: see stop()).
    sigints_sent: int = 0

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def alive(self) -> bool:
        return self.returncode is None

    @property
    def cpu_s(self) -> float:
        return self.cpu_user_s + self.cpu_system_s


def proc_cpu_seconds(pid: int) -> tuple[float, float] | None:
    """(user, system) CPU seconds of a live process (/proc/<pid>/stat, proc(5) fields 14, 15)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            text = fh.read()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    tick = os.sysconf("SC_CLK_TCK")
    return int(fields[11]) / tick, int(fields[12]) / tick


class ProcessGroup:
    """The graph's child processes: start, reap (with rusage), stop in escalating steps."""

    def __init__(self, log_dir: Path, env: Mapping[str, str]) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(env)
        self.nodes: dict[str, NodeProcess] = {}
        self._lock = threading.Lock()

    def start(
        self,
        name: str,
        module: str,
        params_file: Path | None = None,
        extra_args: Sequence[str] = (),
        ros_args: Sequence[str] = (),
    ) -> NodeProcess:
        """Start ``python -m module [extra_args] --ros-args [--params-file F] [ros_args]``."""
        if name in self.nodes and self.nodes[name].alive:
            raise RuntimeError(f"node {name!r} already running")
        cmd = [sys.executable, "-m", module, *extra_args]
        if params_file is not None or ros_args:
            cmd.append("--ros-args")
        if params_file is not None:
            cmd += ["--params-file", str(params_file)]
        cmd += list(ros_args)
        log_path = self.log_dir / f"{name}.log"
        log = open(log_path, "ab")
        log.write(f"$ {' '.join(cmd)}\n".encode())
        log.flush()
        try:
            popen = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self.env,
                preexec_fn=_child_setup,
            )
        finally:
            log.close()
        proc = NodeProcess(name, module, popen, log_path, time.monotonic())
        self.nodes[name] = proc
        return proc

    def reap(self) -> list[NodeProcess]:
        """Collect children that exited (non-blocking); returns the newly exited ones."""
        exited = []
        with self._lock:
            for proc in self.nodes.values():
                if not proc.alive:
                    continue
                live = proc_cpu_seconds(proc.pid)
                if live is not None:
                    proc.cpu_user_s, proc.cpu_system_s = live
                try:
                    pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
                except ChildProcessError:
                    pid, status, usage = proc.pid, 0, None
                if pid == 0:
                    continue
                proc.returncode = os.waitstatus_to_exitcode(status)
                proc.popen.returncode = proc.returncode
                proc.exited_wall = time.monotonic()
                if usage is not None:
                    proc.cpu_user_s, proc.cpu_system_s = usage.ru_utime, usage.ru_stime
                exited.append(proc)
        return exited

    def alive(self) -> list[str]:
        self.reap()
        return [n for n, p in self.nodes.items() if p.alive]

    def wait(self, names: Iterable[str], timeout_s: float) -> bool:
        """Wait until the named nodes exited; True if they all did within the timeout."""
        names = list(names)
        t_end = time.monotonic() + timeout_s
        while True:
            self.reap()
            if all(not self.nodes[n].alive for n in names if n in self.nodes):
                return True
            if time.monotonic() >= t_end:
                return False
            time.sleep(0.02)

    def signal(self, name: str, sig: int) -> None:
        proc = self.nodes[name]
        if proc.alive:
            proc.stopped_by_launcher = True
            try:
                os.kill(proc.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self, name: str) -> None:
        """SIGKILL one node (fault injection) and reap it."""
        self.signal(name, signal.SIGKILL)
        self.wait([name], 5.0)

    def stop(
        self,
        names: Iterable[str] | None = None,
        sigint_timeout_s: float = 10.0,
        sigterm_timeout_s: float = 15.0,
    ) -> None:
        """SIGINT (clean shutdown: the recorder closes its bag), then SIGTERM, then SIGKILL.

        The 25 s before SIGKILL leave room for a node's own heartbeat watchdog (20 s,
        rov_msgs_py.shutdown_watchdog.Heartbeat) to dump its stacks and exit first."""
        names = [n for n in (names if names is not None else self.nodes) if n in self.nodes]
        for sig, timeout in (
            (signal.SIGINT, sigint_timeout_s),
            (signal.SIGTERM, sigterm_timeout_s),
            (signal.SIGKILL, 5.0),
        ):
            live = [n for n in names if self.nodes[n].alive]
            if not live:
                return
            for n in live:
                self.signal(n, sig)
            if sig == signal.SIGINT:
                self._repeat_sigint(live, timeout)
            else:
                self.wait(live, timeout)
            for n in live:
                if not self.nodes[n].alive:
                    self.nodes[n].stop_signal = sig

    def _repeat_sigint(self, names: list[str], timeout_s: float) -> None:
        """Wait for ``names`` to exit, re-sending SIGINT every SIGINT_REPEAT_S to those still
        running. Why: a few node stops in a thousand ignored one SIGINT (docs/running.md,
        bounded shutdown); one of them ended at the next signal, so a repeated SIGINT gives such
        a node more chances at the clean path before SIGTERM. ``sigints_sent`` records it."""
        for n in names:
            self.nodes[n].sigints_sent = 1
        t_end = time.monotonic() + timeout_s
        while True:
            left = t_end - time.monotonic()
            if self.wait(names, min(SIGINT_REPEAT_S, max(left, 0.0))) or left <= 0.0:
                return
            for n in names:
                if self.nodes[n].alive:
                    self.signal(n, signal.SIGINT)
                    self.nodes[n].sigints_sent += 1

    def repeated_sigint(self) -> dict[str, int]:
        """Nodes that ended on SIGINT only after more than one: name -> SIGINTs sent."""
        return {
            n: p.sigints_sent
            for n, p in self.nodes.items()
            if p.stop_signal == signal.SIGINT and p.sigints_sent > 1
        }

    def escalated(self) -> dict[str, str]:
        """Nodes that did not end on SIGINT at the stop: name -> the signal that ended them."""
        return {
            n: signal.Signals(p.stop_signal).name
            for n, p in self.nodes.items()
            if p.stop_signal is not None and p.stop_signal != signal.SIGINT
        }

    def cpu_report(self) -> dict[str, dict[str, float]]:
        self.reap()
        return {
            n: {"user_s": p.cpu_user_s, "system_s": p.cpu_system_s, "total_s": p.cpu_s}
            for n, p in self.nodes.items()
        }
