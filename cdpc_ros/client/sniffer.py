# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A listening device on a python-can bus: every frame with its arrival time, and what it shows.

``python -m cdpc_ros.client.sniffer --interface udp_multicast --channel G:P --out F`` runs it as
a process of its own, as a CAN analyser beside the crane would (no rclpy): every frame it sees
(``--cobs``: only these COB-IDs) until SIGINT or SIGTERM is written to ``F`` as it arrives, one
line each, ``<time> <COB-ID hex> <data hex>``. On udp_multicast and socketcan the time is the
kernel's receive time of the frame (s, wall clock), which no scheduling of this process delays.
On udp_multicast it prints ``lost N`` as it ends: the frames the kernel dropped from its socket's
receive buffer (enlarged to hold seconds of traffic), which the file lacks.

``--witness W`` also runs a witness on every CPU: a process of its own (one thread: no lock is
shared with anything), pinned to the CPU at SCHED_FIFO above the crane's threads, that wakes
every millisecond and writes to ``W`` each wake later than :data:`WITNESS_GAP` (``<from> <to>
<cpu>``, wall clock): a stall of the machine itself (the host took the virtual CPU away, the
kernel held it), which no process of the crane caused and none could avoid.
:func:`unexplained_gaps` keeps the SYNC gaps that no such stall explains.

:func:`held_back` compares what the drives were sent at each SYNC with a trajectory's own
samples, as the CiA 402 drives received them: the measure of whether a planned motion reached
the winches as it was planned.
"""

from __future__ import annotations

import argparse
import os
import signal
import struct
import sys
import threading
import time

import can
import numpy as np
from scipy.interpolate import CubicHermiteSpline


class Sniffer(can.Listener):
    """Record every frame on a channel, as a third device on the bus sees it.

    ``frames`` holds ``(time.monotonic(), can.Message)`` in arrival order.
    """

    def __init__(self, channel: str, interface: str = 'virtual'):
        from cdpc_ros.canopen_master.backends import backend

        self.bus = backend(interface).open(channel, 1_000_000)
        self.frames = []
        self.notifier = can.Notifier(self.bus, [self])

    def on_message_received(self, msg: can.Message) -> None:
        """Store a frame with its arrival time."""
        self.frames.append((time.monotonic(), msg))

    def close(self) -> None:
        """Stop listening and close the bus."""
        self.notifier.stop()
        self.bus.shutdown()


def read_frames(path: str) -> list[tuple[float, int, bytes]]:
    """Read the frames a sniffer process wrote: (time s, COB-ID, data)."""
    out = []
    with open(path, encoding='ascii') as f:
        for line in f:
            t, cob, data = (line.split() + [''])[:3]
            out.append((float(t), int(cob, 16), bytes.fromhex(data)))
    return out


#: A witness's wake later than this after its last one is a stall of the machine (s).
WITNESS_GAP = 0.008
#: SCHED_FIFO priority of the witness threads: above every thread of the crane.
WITNESS_PRIORITY = 80


def witness(path: str, stop: threading.Event, cpu: int, tick: float = 0.001) -> None:
    """Write the stalls of one CPU to ``path`` until ``stop`` (a process's only thread).

    Pinned to ``cpu`` at SCHED_FIFO :data:`WITNESS_PRIORITY` first; raises OSError without
    the right to (no CAP_SYS_NICE).
    """
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(WITNESS_PRIORITY))
    with open(path, 'a', encoding='ascii', buffering=1) as f:    # O_APPEND: whole lines
        print('ready', flush=True)
        last = time.time()
        while not stop.is_set():
            time.sleep(tick)
            now = time.time()
            if now - last > WITNESS_GAP:
                f.write(f'{last:.6f} {now:.6f} {cpu}\n')
            last = now


def start_witnesses(path: str) -> list:
    """Start a witness process per CPU of this process; return them once each runs.

    Raises RuntimeError with the witness's reason if one cannot run as it must.
    """
    import subprocess

    open(path, 'w').close()
    procs = [subprocess.Popen([sys.executable, '-m', 'cdpc_ros.client.sniffer', '--witness-cpu',
                               str(cpu), '--witness', path], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
             for cpu in sorted(os.sched_getaffinity(0))]
    for proc in procs:
        if proc.stdout.readline().strip() != 'ready':
            why = proc.stderr.read().strip().splitlines()[-1:]
            for other in procs:
                other.kill()
            raise RuntimeError(f'a witness did not start: {why}')
    return procs


def read_stalls(path: str) -> np.ndarray:
    """Read a witness file: the machine's stalls as rows (from, to) (s, wall clock)."""
    rows = []
    with open(path, encoding='ascii') as f:
        for line in f:
            a, b = line.split()[:2]
            rows.append((float(a), float(b)))
    return np.array(rows, dtype=float).reshape(-1, 2)


def unexplained_gaps(frames: list[tuple[float, int, bytes]], stalls: np.ndarray,
                     limit: float, cob: int = 0x80) -> list[tuple[float, float]]:
    """Return the gaps between frames of ``cob`` over ``limit`` that no stall explains.

    Each as (start s, length s). A stall explains a gap when it overlaps it by at least the gap
    less ``limit``: what is left of the gap is within the limit.
    """
    times = [t for t, c, _ in frames if c == cob]
    out = []
    for a, b in zip(times, times[1:]):
        if b - a <= limit:
            continue
        over = [min(b, s1) - max(a, s0) for s0, s1 in stalls if s0 < b and s1 > a]
        if not over or max(over) < (b - a) - limit:   # the overlap, not the whole stall
            out.append((a, b - a))
    return out


def sync_gaps(frames: list[tuple[float, int, bytes]], cob: int = 0x80) -> np.ndarray:
    """Return the seconds between consecutive frames of one COB-ID (SYNC by default)."""
    return np.diff([t for t, c, _ in frames if c == cob])


def targets_per_sync(frames: list[tuple[float, int, bytes]], node_ids: list[int],
                     sync: int = 0x80) -> list[tuple[float, dict[int, int]]]:
    """Return, per SYNC, its time and each drive's target position (counts) at that SYNC.

    CiA 402 cyclic synchronous position: a drive takes the target of the last RPDO1 (controlword
    u16, target position i32, COB-ID 0x200 + node id) it received before a SYNC. SYNCs before
    every drive got one are left out.
    """
    out, last = [], {}
    for t, cob, data in frames:
        if cob == sync:
            if len(last) == len(node_ids):
                out.append((t, dict(last)))
        elif cob - 0x200 in node_ids and len(data) >= 6:
            last[cob - 0x200] = struct.unpack_from('<Hi', data)[1]
    return out


def held_back(frames: list[tuple[float, int, bytes]], configs, t: np.ndarray, q: np.ndarray,
              qd: np.ndarray, start: float, cycle: float,
              tolerance: float = 1e-4) -> tuple[int, int]:
    """Count the SYNCs at which the drives' targets were off a played trajectory.

    Parameters
    ----------
    frames : list of (time s, COB-ID, data)
        The bus, on the clock of ``start`` (a sniffer process: wall clock).
    configs : sequence of DriveConfig
        The drives of winch 1, 2, 3 (node ids, counts per rad, offsets).
    t : ndarray, shape (m,)
        The trajectory's times from its start (s), increasing.
    q, qd : ndarray, shape (m, 3)
        Its winch angles (rad) and velocities (rad/s), interpolated as cubic Hermite.
    start : float
        When its time 0 was (s): the bridge's report, a SYNC's scheduled time.
    cycle : float
        The SYNC period (s).
    tolerance : float
        Largest distance of a target from the trajectory's sample (rad), at least half a count.

    Returns
    -------
    (held, played, late) : (int, int, int)
        SYNCs of the trajectory's span whose targets were farther than ``tolerance`` from its
        sample at that SYNC; SYNCs of its span seen; and of those, SYNCs that went out more than
        3/4 of a cycle after they were due. A SYNC goes out after its scheduled time (the
        thread's wake-up), never before: the k-th SYNC of the trajectory is seen k to k + 0.75
        cycles after ``start``, or later; one seen later still carries the sample of the SYNC
        before, which no earlier SYNC took (each SYNC plays the next sample of the grid: one
        that repeats a sample already played is held back).
    """
    t, q, qd = np.asarray(t, float), np.asarray(q, float), np.asarray(qd, float)
    spline = CubicHermiteSpline(t, q, qd, axis=0)
    ids = [c.node_id for c in configs]
    tol = np.array([max(tolerance, 0.5001 / abs(c.counts_per_rad)) for c in configs])

    def off(k, got):
        return bool(np.any(np.abs(got - spline(min(k * cycle, t[-1]))) > tol))

    held = played = late = 0
    prev = -1
    for ts, counts in targets_per_sync(frames, ids):
        k = int(np.floor((ts - start) / cycle + 0.25))
        if k < 0 or k * cycle > t[-1] + 1e-9:
            continue
        played += 1
        got = np.array([c.to_rad(counts[c.node_id]) for c in configs])
        wrong = off(k, got)
        if wrong and k - 1 > prev and not off(k - 1, got):
            k, wrong = k - 1, False          # a late SYNC with its own sample
            late += 1
        held += wrong
        prev = k
    return held, played, late


class BusSniffer:
    """A CAN analyser on the simulated bus, as a process of its own (cdpc_ros.client.sniffer).

    It records the SYNCs and the drives' RPDO1 (their targets) to ``path``.
    """

    def __init__(self, channel, path, node_ids):
        import subprocess

        self.name, self.path = 'bus_sniffer', path
        self.log_path = path
        self._printed = None
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'cdpc_ros.client.sniffer', '--channel', channel, '--out',
             path, '--cobs', '80', *(f'{0x200 + n:x}' for n in node_ids)],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if self.proc.stdout.readline().strip() != 'ready':
            raise ConnectionError('the bus sniffer did not start: '
                                  f'{self.proc.stdout.read()[-500:]}')

    def alive(self):
        """Whether the process runs."""
        return self.proc.poll() is None

    def output(self):
        """Return what it printed (errors, and the frames it lost: the frames go to the file)."""
        if self.alive():
            return ''
        if self._printed is None:
            self._printed = self.proc.stdout.read()
        return self._printed

    def frames_lost(self):
        """Frames the kernel dropped before the sniffer read them, once it has stopped.

        None if it did not say (it did not end normally, or its bus cannot tell).
        """
        for line in self.output().splitlines():
            if line.startswith('lost '):
                return int(line.split()[1])
        return None

    def stop(self):
        """End it (SIGINT: it closes its file); its exit code."""
        import signal
        import subprocess

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


def main(argv: list[str] | None = None) -> int:
    """Record the frames of a bus to a file, as they arrive, until SIGINT or SIGTERM."""
    from cdpc_ros.canopen_master.backends import backend

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--interface', default='udp_multicast')
    p.add_argument('--channel')
    p.add_argument('--out')
    p.add_argument('--cobs', nargs='+', default=None, metavar='HEX',
                   help='record only these COB-IDs (hex: 80 201 202 203)')
    p.add_argument('--witness', default=None, metavar='PATH',
                   help='write the machine\'s stalls here (a witness process per CPU)')
    p.add_argument('--witness-cpu', type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument('--priority', type=int, default=0,
                   help='SCHED_FIFO priority of the receiving thread (0: normal), so that a busy '
                   'machine never makes it drop frames')
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    if args.witness_cpu is None and not (args.channel and args.out):
        p.error('--channel and --out are required')
    cobs = None if args.cobs is None else {int(c, 16) for c in args.cobs}
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if args.witness_cpu is not None:
        try:
            witness(args.witness, stop, args.witness_cpu)
        except OSError as err:
            print(f'witness on CPU {args.witness_cpu}: {err}', file=sys.stderr)
            return 1
        return 0
    witnesses = []
    if args.witness:
        try:
            witnesses = start_witnesses(args.witness)
        except RuntimeError as err:
            print(f'sniffer: {err}', file=sys.stderr)
            return 1
    try:                    # the witnesses end with the sniffer, whatever ends it
        if args.priority:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))
            except OSError as err:
                print(f'sniffer: SCHED_FIFO {args.priority}: {err}', file=sys.stderr)
                return 1
        bus = backend(args.interface).open(args.channel, 1_000_000)
        if hasattr(bus, 'enlarge_receive_buffer'):
            bus.enlarge_receive_buffer()        # seconds of frames: a late wake loses none
        with open(args.out, 'w', encoding='ascii') as f:
            print('ready', flush=True)
            while not stop.is_set():
                m = bus.recv(timeout=0.1)
                if m is None or (cobs is not None and m.arbitration_id not in cobs):
                    continue
                f.write(f'{m.timestamp:.6f} {m.arbitration_id:x} {bytes(m.data).hex()}\n')
        lost = getattr(bus, 'frames_lost', None)
        if lost is not None:
            print(f'lost {lost()}', flush=True)
        bus.shutdown()
    finally:
        for proc in witnesses:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=5)
    return 0


if __name__ == '__main__':
    sys.exit(main())
