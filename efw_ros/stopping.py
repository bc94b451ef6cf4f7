"""SIGINT and SIGTERM for every efw_ros executable (servo_node, wing_node, command_player,
``efw record``), in two stages, with the standard library only:

1. from the moment ``efw_ros`` is imported by one of these executables (``install_early``, called
   from ``efw_ros/__init__.py``): a signal ends the process at once with its documented status
   (0; 130 for command_player). Nothing exists yet that needs closing: this stage covers the
   imports (numpy, scipy, rclpy: about 1 s), where Python's defaults would print a
   KeyboardInterrupt traceback or end the process with -15;
2. from ``install_stop_handlers`` (the first thing ``runner.run_node`` and ``recorder.record``
   do) a signal only sets a flag (``stop_requested``): the node or recorder stops in order,
   however many signals come and whenever; ``ignore_signals`` once shut down, since Python's
   finalisation resets Python-level handlers to SIG_DFL and a signal during the interpreter's
   and Fast DDS's tear-down would end the process with -2 or -15.

A Python-level handler runs only when the main thread runs Python code, and a spinning node's
main thread sleeps in the executor's wait. ``SignalWake`` wakes it: Python's C-level handler
writes each signal's number to a pipe (``signal.set_wakeup_fd``), and a thread blocked reading
the pipe calls ``wake`` (a guard condition's trigger), so the wait returns and the flag is seen
at once. The spin loop then needs no timeout (``runner.spin_until_stopped``).

Only the interpreter's own start (before ``efw_ros`` is imported, ~0.1 s) keeps the defaults."""
from __future__ import annotations

import os
import signal
import sys
import threading
from typing import Optional

SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: executables (``python -m`` module, console-script name) -> exit status after a signal
EXECUTABLES = {"efw_ros.ros.servo_node": 0, "efw_ros.ros.wing_node": 0, "efw_ros.ros.command_player": 130}
SCRIPTS = {"servo_node": "efw_ros.ros.servo_node", "wing_node": "efw_ros.ros.wing_node",
           "command_player": "efw_ros.ros.command_player", "efw": "efw_ros.cli"}

#: set by the handler, read by ``stop_requested``: a plain flag, not a threading.Event, because a
#: second signal can run the handler again inside the first one (0 ms apart), and Event.set takes
#: a non-reentrant lock: the main thread then waited on itself for ever (1 in 84 SIGTERM pairs)
_STOP = [False]


def executable_status(argv=None) -> Optional[int]:
    """The exit status after a signal if this process is one of the executables above or
    ``efw record`` (``sys.orig_argv``: ``python -m MODULE ...`` or a console script), else None."""
    argv = list(sys.orig_argv if argv is None else argv)
    if "-m" in argv[1:-1]:
        i = argv.index("-m", 1)
        module, rest = argv[i + 1], argv[i + 2:]
    else:
        script = next((a for a in argv[1:] if not a.startswith("-")), None) if len(argv) > 1 else None
        if script is None:
            return None
        module = SCRIPTS.get(os.path.basename(script))
        rest = argv[argv.index(script) + 1:]
    if module in EXECUTABLES:
        return EXECUTABLES[module]
    if module in ("efw_ros.cli", "efw_ros.cli.main") and rest[:1] == ["record"]:
        return 0
    return None


def install_early(argv=None) -> None:
    """Stage 1 (module docstring), only in an efw_ros executable; main thread only."""
    status = executable_status(argv)
    if status is None or threading.current_thread() is not threading.main_thread():
        return

    def exit_now(signum, frame):
        os._exit(status)

    for s in SIGNALS:
        signal.signal(s, exit_now)


def _on_signal(signum, frame) -> None:
    _STOP[0] = True


def install_stop_handlers() -> None:
    """Stage 2: SIGINT and SIGTERM set the stop flag and do nothing else (main thread only)."""
    for s in SIGNALS:
        signal.signal(s, _on_signal)


def ignore_signals() -> None:
    """SIGINT and SIGTERM ignored from now on (the process is shutting down)."""
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM has arrived (after ``install_stop_handlers``)."""
    return _STOP[0]


class SignalWake:
    """While open (a context manager; main thread only): each SIGINT/SIGTERM also calls ``wake()``
    from a helper thread, at once (module docstring). ``wake`` must be thread-safe (an rclpy
    GuardCondition's ``trigger``). Closing restores the previous wakeup fd and ends the thread."""

    def __init__(self, wake):
        self._wake = wake
        self._r = self._w = -1
        self._previous = -1
        self._thread = None

    def __enter__(self) -> "SignalWake":
        self._r, self._w = os.pipe()
        os.set_blocking(self._w, False)         # set_wakeup_fd needs a non-blocking fd
        self._previous = signal.set_wakeup_fd(self._w, warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._run, name="efw_signal_wake", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        while True:
            try:
                data = os.read(self._r, 64)
            except OSError:
                return
            if not data:                        # the write end closed: __exit__
                return
            try:
                self._wake()
            except Exception:                   # the guard is gone (shutting down): nothing to wake
                return

    def __exit__(self, *exc) -> None:
        signal.set_wakeup_fd(self._previous)
        os.close(self._w)
        self._thread.join(timeout=1.0)
        os.close(self._r)
