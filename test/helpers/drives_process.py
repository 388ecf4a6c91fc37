# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Simulated drives in a process of their own (``python -m cdpc_ros.sim.drives``)."""

import itertools
import os
import signal
import subprocess
import sys
import threading
import time

from cdpc_ros.canopen_master import cia402 as c

_ports = itertools.count()
STATES = {c.NOT_READY, c.SWITCH_ON_DISABLED, c.READY, c.SWITCHED_ON, c.OPERATION_ENABLED,
          c.QUICK_STOP_ACTIVE, c.FAULT_REACTION, c.FAULT}


def udp_channel():
    """A udp_multicast channel (group:port) of its own for one test (the port isolates it)."""
    return f'239.74.163.2:{43200 + (os.getpid() % 300) * 10 + next(_ports) % 10}'


class DrivesProcess:
    """The drives process with its events (``event <monotonic> <node id> <what>``) collected."""

    def __init__(self, channel, ids=(1, 2, 3), counts=None, extra=()):
        cmd = [sys.executable, '-m', 'cdpc_ros.sim.drives', '--interface', 'udp_multicast',
               '--channel', channel, '--ids', *map(str, ids), '--events', *extra]
        if counts is not None:
            cmd += ['--counts', *map(str, counts)]
        self.ids = list(ids)
        self.events = []          # (time.monotonic(), node id, what)
        self.lines = []
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        self._ready = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if not self._ready.wait(15.0):
            self.stop()
            raise RuntimeError('the simulated drives did not start:\n' + ''.join(self.lines))

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)
            if line.strip() == 'ready':
                self._ready.set()
            elif line.startswith('event '):
                _, t, nid, what = line.rstrip('\n').split(' ', 3)
                self.events.append((float(t), int(nid), what))

    def state_of(self, nid):
        """The last CiA 402 state the drive reported (or None)."""
        states = [w for _, n, w in self.events if n == nid and w in STATES]
        return states[-1] if states else None

    def first(self, what, since=0.0, nid=None):
        """Time of the first event ``what`` after since (of one drive, or of each: a dict)."""
        if nid is not None:
            return next((t for t, n, w in self.events if n == nid and w == what and t >= since),
                        None)
        return {n: self.first(what, since, n) for n in self.ids}

    def wait(self, predicate, timeout=5.0):
        deadline = time.monotonic() + timeout
        while not predicate() and time.monotonic() < deadline:
            time.sleep(0.005)
        return predicate()

    def stop(self):
        """SIGINT, then SIGKILL after 10 s; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(10.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode
