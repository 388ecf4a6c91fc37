# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The CAN process of the motor bridge: the drives, the SYNC cycle and its deadlines, no ROS.

``python -m cdpc_ros.bridge_core.can_process --ipc-fd N`` is started by the motor bridge node at
configure (cdpc_ros.motor_bridge.node) and joined to it by a pipe (cdpc_ros.ipc). Everything with
a deadline runs here, where no DDS call and no thread of an rclpy executor can hold it up: the
SYNC cycle (RPDO targets, SYNC, the master's heartbeat, the TPDO states), the heartbeat consumer,
EMCY and bus-error handling, and the command follower (cdpc_ros.bridge_core.core.DriveBridge).

The node asks (requests): ``configure``, ``enable``, ``disable``, ``resume``, ``halt``,
``recover``, ``play`` (a trajectory, validated whole), ``stop_trajectory``, ``goodbye``,
``close``; it tells (messages): ``command`` (a motor command and when it arrived), ``estop``,
``alive`` (a planner's heartbeat). This process tells the node: ``state`` (on every change),
``winch`` (the winch states of every SYNC the drives answered), ``trajectory`` (a trajectory
started, its progress at 20 Hz, its end), ``stats`` (twice a second) and ``log``.

It answers to the node and to nobody else: when the node is gone (its end of the pipe closed:
even a SIGKILL closes it) or silent for ``node_timeout`` (hung; then nobody could deliver an
emergency stop), the drives quick-stop at once and the goodbye follows (disable, 0x1016
cleared, NMT pre-operational); then this process ends. SIGINT is ignored (a terminal's Ctrl-C is
the node's to handle, which ends this process in order); SIGTERM counts as the node gone.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import gc
import math
import signal
import sys
import threading
import time

import can

from cdpc_ros.bridge_core.core import DriveBridge, ENABLED
from cdpc_ros.canopen_master.errors import DriveError
from cdpc_ros.timing.loop import claim_process, PeriodicLoop, raise_process

#: How often the statistics go to the node (s).
STATS_PERIOD = 0.5
#: How often a playing trajectory's progress goes to the node (s).
PROGRESS_PERIOD = 0.05
#: Requests the node may make.
REQUESTS = ('configure', 'enable', 'disable', 'resume', 'halt', 'recover', 'play',
            'stop_trajectory', 'goodbye', 'close')


class CanProcess:
    """The CAN side of the motor bridge (see the module docstring), without its pipe.

    Parameters
    ----------
    send : callable(name, *args, droppable=False)
        Where the messages to the node go (the link's ``send``; a test's recorder).
    simulator : callable(configs, simulation) -> drives, optional
        Boots simulated drives in this process for the ``simulation`` settings of a configure
        (``simulate_drives``); None: the drives are on the bus.
    """

    def __init__(self, send: Callable[..., None], simulator: Callable | None = None):
        self.send = send
        self.simulator = simulator
        self.core = None
        self.loop = None
        self.node_lost = ''
        self.finished = threading.Event()     # the process may end
        self._throttled = {}
        self._stats_due = self._progress_due = 0.0
        self._lock = threading.Lock()         # one request or loss at a time

    # -- what goes to the node ------------------------------------------------------------------
    def log(self, level: str, text: str, every: float = 0.0) -> None:
        """Send a log line to the node; one of a kind at most every ``every`` s."""
        if every > 0.0:
            kind, now = (level, text[:24]), time.monotonic()
            if now - self._throttled.get(kind, -every) < every:
                return
            self._throttled[kind] = now
        self.send('log', level, text)

    def state(self) -> dict:
        """Return what the node reports of the drives (its bridge_state)."""
        core = self.core
        if core is None:
            return {'mode': 'unconfigured', 'reason': self.node_lost or 'not configured',
                    'estop': False, 'captured': False, 'waiting': False, 'watchdog': False,
                    'playing': False}
        f, motion = core.follower, core.motion
        return {'mode': core.mode, 'reason': core.reason, 'estop': core.estop,
                'captured': bool(f and f.captured), 'waiting': bool(f and f.waiting),
                'watchdog': bool(f and f.watchdog), 'playing': bool(motion and motion.busy)}

    def _on_state(self):
        self.send('state', self.state())

    def _trajectory(self, ident, event, *args):
        self.send('trajectory', ident, event, *args)

    def _publish(self, stamp, q, qd, effort):
        self.send('winch', stamp, list(q), list(qd), None if effort is None else list(effort),
                  droppable=True)

    def stats(self) -> dict:
        """Return the counters and every drive's state, for the node's /diagnostics."""
        core = self.core
        if core is None:
            return {}
        f, drives = core.follower, core.drives
        out = {'cycles': core.cycles, 'stalls': core.stalls,
               'missed_cycles': self.loop.missed if self.loop is not None else 0,
               'lag_rad': round(f.lag, 6) if f else 0.0,
               'max_lag_rad': round(f.max_lag_seen, 6) if f else 0.0,
               'catch_up_cycles': f.catch_up_cycles if f else 0,
               'lost_commands': f.lost if f else 0, 'simulated': core.sim is not None,
               'drives': []}
        if drives is None:
            return out
        out.update(controller_state=drives.controller_state,
                   last_bus_error=drives.last_bus_error or 'none',
                   master_heartbeats=drives.frames_sent['heartbeat'],
                   warnings=list(drives.warnings))
        if drives.nodes:
            snap = drives.snapshot()
            for cfg in core.configs:
                st = snap[cfg.node_id]
                age = drives.heartbeat_age(cfg.node_id)
                out['drives'].append({
                    'node_id': cfg.node_id, 'fault': st.fault, 'nmt_state':
                    drives.nmt_state(cfg.node_id), 'cia402_state': st.cia402_state,
                    'last_emcy': f'0x{st.emcy_code:04X}',
                    'heartbeat_age_ms': 'none' if math.isinf(age) else f'{age * 1e3:.0f}',
                    'statusword': f'0x{st.statusword:04X}', 'position': st.position})
        return out

    # -- the SYNC cycle -------------------------------------------------------------------------
    def _cycle(self):
        core = self.core
        core.cycle(scheduled=self.loop.scheduled)
        now = time.monotonic()
        motion = core.motion
        if motion is not None and motion.busy and now >= self._progress_due:
            self._progress_due = now + PROGRESS_PERIOD
            pb = motion.playback
            ident, t, duration, stopping = (pb.ident, pb.t, pb.duration, False) if pb else \
                (motion.stopping[0], motion.stopping[2], motion.stopping[3], True)
            self.send('trajectory', ident, 'progress', t, duration, stopping, droppable=True)
        if now >= self._stats_due:
            self._stats_due = now + STATS_PERIOD
            self.send('stats', self.stats(), droppable=True)

    # -- requests of the node -------------------------------------------------------------------
    def handle(self, name: str, args: tuple) -> object:
        """Answer a request of the node (raises what the node's transition reports)."""
        if name not in REQUESTS:
            raise ValueError(f'unknown request {name!r}')
        with self._lock:
            if self.node_lost:
                raise RuntimeError(f'the CAN process is stopping: {self.node_lost}')
            return getattr(self, f'_{name}')(*args)

    def _configure(self, config):
        """Open the bus, start the SYNC loop and the heartbeat, find and configure the drives.

        ``config``: ``configs``, ``master``, ``limits``, ``priority`` and ``simulation`` (the
        simulated drives' settings, or None). Returns the drives' warnings.
        """
        self._close()
        core = self.core = DriveBridge(self.log, self._on_state, self._publish, self._trajectory)
        try:
            core.open(config['configs'], config['master'], config['limits'])
            self.loop = PeriodicLoop(core.drives.rate, self._cycle, 'cdpc-sync',
                                     on_error=lambda e: self.log(
                                         'error', f'SYNC cycle failed: {type(e).__name__}: {e}',
                                         1.0), priority=config['priority'])
            self.loop.start()
            if self.loop.realtime is False:
                self.log('warning', f'could not set SCHED_FIFO priority {self.loop.priority} '
                         'for the SYNC thread (grant rtprio in /etc/security/limits.conf, or '
                         'set realtime_priority: 0): it runs at normal priority')
            simulation = config.get('simulation')
            if simulation is not None and self.simulator is None:
                raise DriveError('simulate_drives: this CAN process has no simulated drives')
            core.configure(None if simulation is None else
                           (lambda configs: self.simulator(configs, simulation)))
        except (DriveError, can.CanError, OSError, ValueError):
            self._close()
            raise
        core.set_mode('inactive', 'configured')
        # what exists now lives as long as the drives: out of the collector's reach, a full
        # collection no longer holds the SYNC thread for tens of milliseconds
        gc.collect()
        gc.freeze()
        return list(core.drives.warnings)

    def _enable(self, why):
        try:
            self.core.enable(why)
        except (DriveError, can.CanError) as err:
            self.core.disable()
            self.core.set_mode('inactive', f'activate failed: {err}')
            raise

    def _disable(self):
        self.core.disable()
        self.core.set_mode('inactive', 'deactivated')

    def _resume(self):
        return self.core.resume()

    def _halt(self, reason):
        return self.core.halt(reason)

    def _recover(self):
        return self.core.recover()

    def _play(self, ident, names, t, q, qd, start, planner, planner_timeout, tolerance):
        """Validate a trajectory and play it; its start (s, wall clock). ValueError: why not."""
        return self.core.play(ident, names, t, q, qd, start, planner, planner_timeout,
                              tolerance)

    def _stop_trajectory(self, reason, ident=None):
        return self.core.stop_trajectory(reason, ident)

    def _goodbye(self):
        if self.core is not None:
            self.core.goodbye()
        self._close()

    def _close(self):
        if self.loop is not None:
            self.loop.stop()
            self.loop = None
        if self.core is not None:
            self.core.close()
        self.core = None

    # -- messages of the node -------------------------------------------------------------------
    def message(self, name: str, args: tuple) -> None:
        """Take a one-way message of the node: a motor command, the estop, a planner's beat."""
        core = self.core
        if core is None:
            return
        if name == 'command':
            core.on_command(*args)
        elif name == 'estop':
            core.set_estop(bool(args[0]))
        elif name == 'alive' and core.motion is not None:
            core.motion.alive(*args)

    # -- the node gone --------------------------------------------------------------------------
    def lose_node(self, reason: str) -> None:
        """Lose the node (gone or silent): quick stop at once, the goodbye, then the end."""
        if self.node_lost:
            return
        self.node_lost = f'the motor bridge node is gone ({reason})'
        core = self.core
        if core is not None and core.mode in ENABLED and core.follower is not None:
            core.quick_stop(self.node_lost, fault=True)
        with self._lock:
            self._goodbye()
        self.finished.set()


def main(argv: list[str] | None = None, simulator: Callable | None = None) -> int:
    """Run the CAN process on the pipe of ``--ipc-fd`` until the node closes or is lost."""
    from cdpc_ros.ipc import child_link

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--ipc-fd', type=int, required=True)
    p.add_argument('--node-timeout', type=float, default=0.5,
                   help='silence of the node after which the drives stop (s)')
    p.add_argument('--priority', type=int, default=0,
                   help='SCHED_FIFO priority of the SYNC thread (the others one below)')
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    claim_process()             # its real-time loop raises every thread of this process
    raise_process(args.priority - 1)     # before any thread starts: they inherit it
    holder = {}

    def send(name, *a, droppable=False):
        holder['link'].send(name, *a, droppable=droppable)

    side = CanProcess(send, simulator)

    def request(name, a):
        value = side.handle(name, a)
        if name == 'close':
            side.finished.set()
        return value

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: threading.Thread(
        target=side.lose_node, args=('SIGTERM',), daemon=True).start())
    holder['link'] = link = child_link(
        args.ipc_fd, on_message=side.message, on_request=request,
        on_lost=lambda why: threading.Thread(target=side.lose_node, args=(why,),
                                             daemon=True).start(),
        timeout=args.node_timeout, name='cdpc-node')
    link.send('ready', threading.get_native_id())
    side.finished.wait()
    link.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
