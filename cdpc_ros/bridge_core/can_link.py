# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge node's end of its CAN process (cdpc_ros.bridge_core.can_process), no ROS.

:class:`CanLink` starts the process, makes its requests, forwards the commands and the emergency
stop, keeps what the process last told (``state``, ``stats``) and watches it: a process that
ended or fell silent for ``timeout`` is *dead*. Its drives then stop by themselves (their
heartbeat consumers, 0x1016, see the master fall silent); a silent process is killed, so that
it cannot come back to drives that stopped; ``dead`` says why, and every later request is
refused until a new CanLink is started (the node's cleanup and configure).
"""

from __future__ import annotations

from collections.abc import Callable
import subprocess
import threading

from cdpc_ros.ipc import LinkLost, RemoteError, spawn

#: The module the node runs as its CAN process; the simulation's wraps it with simulated drives.
MODULE = 'cdpc_ros.bridge_core.can_process'

#: What the bridge reports before a CAN process told it anything.
IDLE = {'mode': 'unconfigured', 'reason': 'not configured', 'estop': False, 'captured': False,
        'waiting': False, 'watchdog': False, 'playing': False}


class CanLink:
    """A running CAN process and what it last told (see the module docstring).

    Parameters
    ----------
    on_state : callable(state dict)
        Every change of the drives' mode (in the link's reader thread).
    on_winch : callable(stamp, q, qd, effort)
        The winch states of a SYNC.
    on_log : callable(level, text)
    on_dead : callable(reason)
        Once, when the process ended or fell silent.
    module : str
        The module to run (:data:`MODULE`, or the simulation's).
    on_trajectory : callable(ident, event, *args), optional
        A trajectory ``started``, its ``progress`` (seconds played, duration) or its ``ended``
        (success, message, seconds played).
    timeout : float
        Silence of the process (s) after which it is dead.
    node_timeout : float
        Silence of this side (s) after which the process stops the drives and ends.
    priority : int
        SCHED_FIFO priority of the process's SYNC thread (its other threads one below; 0:
        normal scheduling).
    """

    #: Longest start of the process (s): its interpreter and imports, then its first word; a
    #: process silent that long is dead. Afterwards ``timeout`` is the silence allowed.
    STARTUP = 10.0

    def __init__(self, on_state: Callable[[dict], None], on_winch: Callable[..., None],
                 on_log: Callable[[str, str], None], on_dead: Callable[[str], None],
                 module: str = MODULE, on_trajectory: Callable[..., None] | None = None,
                 timeout: float = 1.0, node_timeout: float = 0.5, priority: int = 0):
        self.state, self.stats = dict(IDLE), {}
        self.dead = ''
        self._on_state, self._on_winch, self._on_log = on_state, on_winch, on_log
        self._on_dead = on_dead
        self._on_trajectory = on_trajectory or (lambda *args: None)
        self._ready = threading.Event()
        self._closing = False
        self.proc = self.link = None
        self.proc, self.link = spawn(module, ['--node-timeout', f'{node_timeout:g}',
                                              '--priority', str(int(priority))],
                                     on_message=self._message, on_lost=self._lost,
                                     timeout=timeout, name='cdpc-can',
                                     startup=self.STARTUP)
        if not self._ready.wait(max(self.STARTUP, 3 * timeout)) and not self.dead:
            self._lost('it did not start')

    def _message(self, name, args):
        if name == 'state':
            self.state = args[0]
            self._on_state(self.state)
        elif name == 'winch':
            self._on_winch(*args)
        elif name == 'stats':
            self.stats = args[0]
        elif name == 'log':
            self._on_log(*args)
        elif name == 'trajectory':
            self._on_trajectory(*args)
        elif name == 'ready':
            self._ready.set()

    def _lost(self, reason):
        if self._closing or self.dead:
            return
        proc = self.proc
        code = proc.poll() if proc is not None else None
        if code is None and proc is not None:
            proc.kill()                 # silent: it must not come back to stopped drives
            try:
                code = proc.wait(2.0)
            except subprocess.TimeoutExpired:
                pass
        self.dead = (f'the CAN process ended ({reason}; exit code {code}): the drives stop by '
                     'their heartbeat consumers (0x1016); cleanup and configure the bridge')
        self.state = dict(self.state, mode='quick_stop', reason=self.dead)
        self._ready.set()
        self._on_dead(self.dead)

    def request(self, name: str, *args: object, timeout: float = 10.0) -> object:
        """Ask the CAN process; its answer.

        Raises
        ------
        RuntimeError
            The process refused or failed (its reason), or is dead.
        """
        if self.dead:
            raise RuntimeError(self.dead)
        try:
            return self.link.request(name, *args, timeout=timeout)
        except RemoteError as err:
            raise RuntimeError(str(err)) from None
        except LinkLost as err:
            raise RuntimeError(self.dead or f'the CAN process did not answer {name}: {err}') \
                from None

    def send(self, name: str, *args: object) -> None:
        """Tell the CAN process (a command, the emergency stop); nothing if it is dead."""
        if not self.dead:
            self.link.send(name, *args)

    def close(self, timeout: float = 5.0) -> int | None:
        """End the process in order (it closes, then exits); kill it after ``timeout``.

        Returns its exit code.
        """
        dead, self._closing = self.dead, True
        if not dead:
            try:
                self.link.request('close', timeout=timeout)
            except (RemoteError, LinkLost):
                pass
        self.link.close()
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


__all__ = ['CanLink', 'IDLE', 'MODULE']
