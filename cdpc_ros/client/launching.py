# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Start installed cdpc executables as ``ros2 run`` does.

``ros2 run PKG EXE`` executes ``<prefix>/lib/PKG/EXE`` where the prefix comes from the ament index;
:func:`executable` does the same lookup, so the demo and the tests start exactly what users run.
"""

import functools
import os
import signal
import subprocess


def executable(name, package='cdpc_ros'):
    """Path of an installed executable, looked up in the ament index like ``ros2 run``.

    Raises
    ------
    FileNotFoundError
        If the package is not installed (run ``make setup`` or source the install).
    """
    from ament_index_python.packages import get_package_prefix, PackageNotFoundError

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise FileNotFoundError(f'package {package!r} is not in the ament index: '
                                'source install/setup.bash') from None
    path = os.path.join(prefix, 'lib', package, name)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is not an installed executable')
    return path


class NodeProcess:
    """One installed node running in its own process, its output in a log file."""

    def __init__(self, name, params_file=None, ros_args=(), log_dir=None, env=None, args=(),
                 realtime_priority=0):
        """Start it; ``realtime_priority`` > 0: SCHED_FIFO for every thread, where allowed."""
        self.name = name
        cmd = [executable(name), *args]
        args = list(ros_args)
        if params_file:
            args = ['--params-file', str(params_file)] + args
        if args:
            cmd += ['--ros-args'] + args
        self.log_path = os.path.join(log_dir or '/tmp', f'{name}.log')
        self._log = open(self.log_path, 'w')
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env or os.environ.copy(), start_new_session=True,
                                     preexec_fn=functools.partial(_in_child,
                                                                  realtime_priority))

    def alive(self):
        """Whether the process still runs."""
        return self.proc.poll() is None

    def stop(self, timeout=10.0):
        """SIGINT (as Ctrl-C), then SIGKILL after timeout; returns the exit code."""
        code = stop_process(self.proc, timeout)
        self._log.close()
        return code

    def output(self):
        """Everything the process printed so far."""
        with open(self.log_path, encoding='utf-8', errors='replace') as f:
            return f.read()


def _in_child(realtime_priority=0):
    """In the child before exec: die with the parent; SCHED_FIFO (inherited by its threads)."""
    _die_with_parent()
    if realtime_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(realtime_priority)))
        except (OSError, AttributeError):     # not allowed here: normal scheduling
            pass


def _die_with_parent():
    """Ask for SIGINT when the parent dies (Linux; in the child before exec).

    A demo or test killed from outside then leaves no node running; elsewhere nothing.
    """
    try:
        import ctypes

        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGINT)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def stop_process(proc, timeout=10.0):
    """Stop a node's process with SIGINT (as Ctrl-C), then SIGKILL after timeout.

    SIGINT, not SIGTERM: a node whose DDS threads are busy when SIGTERM arrives has been seen
    to hang in shutdown here. Returns the exit code.
    """
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def child_pids(pid):
    """Return the process ids whose parent is ``pid`` (read from /proc; Linux)."""
    out = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as f:
                    fields = f.read().rsplit(')', 1)[1].split()
            except OSError:
                continue              # gone meanwhile
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out
