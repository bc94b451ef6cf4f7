"""``ChildProcess``: a command run in a session (process group) of its own, its stdout and stderr
in a log file; stopped with a signal and killed, with its whole group, if it does not exit in
time. ``efw demo`` runs its nodes with it, and the test suite's ``nodetools.NodeProcess`` is one."""
from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path
from typing import Dict, Optional, Sequence


class ChildProcess:
    """``cmd`` started now (``name`` for messages); ``proc`` is the ``subprocess.Popen``."""

    def __init__(self, name: str, cmd: Sequence[str], log_path, env: Optional[Dict[str, str]] = None, cwd=None):
        self.name = name
        self.cmd = list(cmd)
        self.log_path = Path(log_path)
        self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(self.cmd, cwd=None if cwd is None else str(cwd), env=env, stdout=self._log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        """Everything the process wrote to stdout and stderr so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def tail(self, n: int = 8) -> str:
        """The last ``n`` lines of ``output``, indented."""
        return "\n".join("    " + line for line in self.output().strip().splitlines()[-n:])

    def wait(self, timeout: float = 30.0) -> int:
        """Wait for the process to exit on its own; its exit status (TimeoutExpired if still running)."""
        return self.proc.wait(timeout=timeout)

    def stop(self, sig=signal.SIGINT, timeout: float = 15.0) -> int:
        """Send ``sig`` (if still running) and wait up to ``timeout`` s; the exit status, −9 if it had
        to be killed. Stopping a process that has exited returns its status."""
        if self.alive():
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.kill()
        return self.proc.returncode

    def kill(self) -> None:
        """SIGKILL to the process group (the command and whatever it started)."""
        if self.alive():
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=10)

    def close(self) -> None:
        """Kill what still runs and close the log."""
        self.kill()
        self._log.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
