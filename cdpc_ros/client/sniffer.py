# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A listening device on a python-can bus: every frame with its arrival time (tests, benches).

``python -m cdpc_ros.client.sniffer --interface udp_multicast --channel G:P --out F`` runs it as
a process of its own, as a CAN analyser beside the crane would (no rclpy): every frame it sees
until SIGINT or SIGTERM is written to ``F``, one line each, ``<time> <COB-ID hex> <data hex>``.
On udp_multicast and socketcan the time is the kernel's receive time of the frame (s, wall
clock), which no scheduling of this process delays.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time

import can
import numpy as np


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


def main(argv: list[str] | None = None) -> int:
    """Record the frames of a bus to a file until SIGINT or SIGTERM."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--interface', default='udp_multicast')
    p.add_argument('--channel', required=True)
    p.add_argument('--out', required=True)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    sniffer = Sniffer(args.channel, args.interface)
    print('ready', flush=True)
    stop.wait()
    sniffer.close()
    with open(args.out, 'w', encoding='ascii') as f:
        for _, m in sniffer.frames:
            f.write(f'{m.timestamp:.6f} {m.arbitration_id:x} {bytes(m.data).hex()}\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
