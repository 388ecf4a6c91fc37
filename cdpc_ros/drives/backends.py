# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""CAN backends chosen by name, as python-can chooses its interfaces.

``socketcan`` is the hardware path (``can0`` after ``ip link set can0 up type can bitrate ...``);
``virtual`` links buses inside one process (the simulated drives run there), and ``inline`` is
the same bus received in the sender's thread (lockstep simulation); ``udp_multicast`` links
processes on one machine. Any other python-can interface name is passed through.
"""

from __future__ import annotations

import errno
import logging
import queue

import can
import can.interfaces.virtual
import canopen

from .errors import BusUnavailable

log = logging.getLogger(__name__)


class Backend:
    """Open a python-can bus for one interface; explain failures in the user's terms."""

    name = ''
    can_simulate = False

    def open(self, channel: str, bitrate: int) -> can.BusABC:
        """Open the bus.

        Raises
        ------
        BusUnavailable
            With a message that says what is missing.
        """
        try:
            return can.Bus(interface=self.name, channel=channel, **self.options(bitrate))
        except (OSError, can.CanError, ValueError, ImportError) as err:
            raise BusUnavailable(self.explain(channel, err)) from err

    def options(self, bitrate: int) -> dict:
        """Keyword arguments for can.Bus."""
        return {'bitrate': bitrate}

    def explain(self, channel: str, err: Exception) -> str:
        """Say why the bus did not open."""
        return f'cannot open CAN interface {self.name!r} channel {channel!r}: {err}'


class SocketCan(Backend):
    """Linux SocketCAN (hardware, or vcan for bench tests)."""

    name = 'socketcan'

    def options(self, bitrate: int) -> dict:
        """Bitrate is set with ip link, not by python-can."""
        return {}

    def explain(self, channel: str, err: Exception) -> str:
        """Name the missing kernel support or the missing interface."""
        code = getattr(err, 'errno', None) or getattr(getattr(err, '__cause__', None), 'errno',
                                                      None)
        text = str(err)
        if code == errno.EAFNOSUPPORT or 'Address family not supported' in text:
            return ('SocketCAN is not available in this kernel (AF_CAN missing, errno 97): load '
                    'the can and can_raw modules, or use can.interface:=virtual with '
                    'simulate_drives:=true')
        if code == errno.ENODEV or 'No such device' in text:
            return (f'CAN interface {channel!r} does not exist: check the adapter and run '
                    f'`ip link set {channel} up type can bitrate 1000000`')
        if code == errno.ENETDOWN or 'Network is down' in text:
            return f'CAN interface {channel!r} is down: `ip link set {channel} up`'
        return super().explain(channel, err)


class Virtual(Backend):
    """python-can's in-process virtual bus; the only one the simulated drives attach to."""

    name = 'virtual'
    can_simulate = True

    def options(self, bitrate: int) -> dict:
        """Drop the bitrate (the virtual bus has none) and never echo our own frames."""
        return {'receive_own_messages': False}


class _Handover(queue.Queue):
    """A virtual bus's receive queue that hands each frame to its listeners at once.

    In the sender's thread, before ``send`` returns; until :meth:`InlineBus.deliver_to` names the
    listeners it queues, as python-can's virtual bus does.
    """

    def __init__(self):
        super().__init__()
        self.listeners = None

    def put(self, item, block=True, timeout=None):
        listeners = self.listeners
        if listeners is None:
            return super().put(item, block, timeout)
        for listener in list(listeners):
            try:
                listener.on_message_received(item)
            except Exception:  # noqa: B902 - one listener failed, not the sender's send
                log.exception('inline bus: a listener failed on frame 0x%X', item.arbitration_id)
        return None


class InlineBus(can.interfaces.virtual.VirtualBus):
    """python-can's virtual bus, each frame received in its sender's thread.

    Every frame still crosses the bus (the same channels, copies and timestamps as ``virtual``),
    but no receive thread wakes for it: a SYNC reaches the drives, their TPDOs reach the master
    and the plant steps before the master's ``send`` returns. For lockstep simulation, where the
    thread handoffs of ``virtual`` cost more than the plant.
    """

    def __init__(self, channel: str = 'channel-0', **kwargs: object):
        super().__init__(channel=channel, **kwargs)
        with can.interfaces.virtual.channels_lock:
            handover = _Handover()
            self.channel[self.channel.index(self.queue)] = handover
            self.queue = handover

    def deliver_to(self, listeners: list) -> None:
        """Hand received frames to ``listeners`` (a Notifier's list, kept by reference)."""
        self.queue.listeners = listeners


class Inline(Virtual):
    """:class:`InlineBus`: the virtual bus received in the sender's thread (lockstep runs)."""

    name = 'inline'

    def open(self, channel: str, bitrate: int) -> can.BusABC:
        """Open an inline bus on the channel (shared with ``virtual`` buses of that name)."""
        return InlineBus(channel=channel, **self.options(bitrate))


def attach(network: canopen.Network) -> None:
    """After ``network.connect()``: an inline bus delivers to the network's listeners at once."""
    deliver = getattr(network.bus, 'deliver_to', None)
    if deliver is not None:
        deliver(network.notifier.listeners)


class UdpMulticast(Backend):
    """python-can's UDP multicast bus: links processes on one machine (loopback).

    The channel is the multicast group, optionally with a port: ``239.74.163.2:43120`` or
    ``[ff15::1]:43120``. Every bus of one port receives the frames of every group on the host
    (the socket binds the port on any address): runs that must not hear each other use
    different ports.
    """

    name = 'udp_multicast'

    def open(self, channel: str, bitrate: int) -> can.BusABC:
        """Open the bus on the group and port of the channel."""
        group, port = split_udp_channel(channel)
        try:
            return can.Bus(interface=self.name, channel=group, port=port)
        except (OSError, can.CanError, ValueError, ImportError) as err:
            raise BusUnavailable(self.explain(channel, err)) from err


#: python-can's default port of the udp_multicast interface.
UDP_PORT = 43113


def split_udp_channel(channel: str) -> tuple[str, int]:
    """(group, port) of a udp_multicast channel ``group``, ``group:port`` or ``[v6]:port``."""
    text = str(channel)
    if text.startswith('['):
        group, _, rest = text[1:].partition(']')
        port = rest[1:] if rest.startswith(':') else ''
    elif text.count(':') == 1:
        group, port = text.split(':')
    else:
        group, port = text, ''
    try:
        port = int(port) if port else UDP_PORT
    except ValueError:
        raise BusUnavailable(f'udp_multicast channel {channel!r}: the port must be a number') \
            from None
    if not 1 <= port <= 65535:
        raise BusUnavailable(f'udp_multicast channel {channel!r}: port {port} is not in 1..65535')
    return group, port


REGISTRY = {b.name: b for b in (SocketCan, Virtual, Inline, UdpMulticast)}


def backend(name: str) -> Backend:
    """Return the backend for an interface name (python-can's own interface otherwise)."""
    if not isinstance(name, str) or not name:
        raise BusUnavailable(f'can.interface must be a python-can interface name, got {name!r}')
    if name in REGISTRY:
        return REGISTRY[name]()
    if name not in can.interfaces.VALID_INTERFACES:
        raise BusUnavailable(f'unknown CAN interface {name!r}: use one of '
                             f'{sorted(REGISTRY)} or a python-can interface')
    generic = type(f'{name}_backend', (Backend,), {'name': name})
    return generic()
