# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A listening device on a python-can bus: every frame with its arrival time (tests, benches)."""

from __future__ import annotations

import time

import can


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
