# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A listening device on a python-can bus: every frame with its arrival time, and what it shows.

``python -m cdpc_ros.client.sniffer --interface udp_multicast --channel G:P --out F`` runs it as
a process of its own, as a CAN analyser beside the crane would (no rclpy): every frame it sees
(``--cobs``: only these COB-IDs) until SIGINT or SIGTERM is written to ``F`` as it arrives, one
line each, ``<time> <COB-ID hex> <data hex>``. On udp_multicast and socketcan the time is the
kernel's receive time of the frame (s, wall clock), which no scheduling of this process delays.

:func:`held_back` compares what the drives were sent at each SYNC with a trajectory's own
samples, as the CiA 402 drives received them: the measure of whether a planned motion reached
the winches as it was planned.
"""

from __future__ import annotations

import argparse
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


def main(argv: list[str] | None = None) -> int:
    """Record the frames of a bus to a file, as they arrive, until SIGINT or SIGTERM."""
    from cdpc_ros.canopen_master.backends import backend

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--interface', default='udp_multicast')
    p.add_argument('--channel', required=True)
    p.add_argument('--out', required=True)
    p.add_argument('--cobs', nargs='+', default=None, metavar='HEX',
                   help='record only these COB-IDs (hex: 80 201 202 203)')
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    cobs = None if args.cobs is None else {int(c, 16) for c in args.cobs}
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    bus = backend(args.interface).open(args.channel, 1_000_000)
    with open(args.out, 'w', encoding='ascii') as f:
        print('ready', flush=True)
        while not stop.is_set():
            m = bus.recv(timeout=0.1)
            if m is None or (cobs is not None and m.arbitration_id not in cobs):
                continue
            f.write(f'{m.timestamp:.6f} {m.arbitration_id:x} {bytes(m.data).hex()}\n')
    bus.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
