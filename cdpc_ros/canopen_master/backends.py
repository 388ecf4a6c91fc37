# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""CAN backends chosen by name, as python-can chooses its interfaces.

``socketcan`` is the hardware path (``can0`` after ``ip link set can0 up type can bitrate ...``);
``virtual`` links buses inside one process (the simulated drives run there), and ``inline`` is
the same bus received in the sender's thread (lockstep simulation); ``udp_multicast`` links
processes on one machine. Any other python-can interface name is passed through.
"""

from __future__ import annotations

import collections
import errno
import logging
import os
import queue
import socket
import threading

import can
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.utils import pack_message, unpack_message
import can.interfaces.virtual
import canopen

from cdpc_ros.canopen_master.errors import BusUnavailable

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


class _UdpOwnFramesDropped(UdpMulticastBus):
    """python-can's UDP multicast bus that does not hand a process its own frames.

    Multicast loopback delivers every datagram to the socket that sent it too, and python-can
    hands those to the bus's listeners: a SocketCAN socket does not (its own frames come back
    only with ``CAN_RAW_RECV_OWN_MSGS``), and every frame of a cycle decoded twice costs each
    process of a simulation about half of its bus work. The bytes of each frame sent are
    counted and the same bytes coming back are dropped before they are decoded, once per send
    (a frame of another process that is the same byte for byte, time stamp included, is
    delivered in place of the dropped one). Own frames that never came back (a full socket
    buffer) are forgotten after ``OWN_FRAMES_KEPT`` sends.
    """

    #: Sent frames not yet seen back after which the oldest ones are forgotten.
    OWN_FRAMES_KEPT = 1024

    def __init__(self, *args: object, **kwargs: object):
        super().__init__(*args, **kwargs)
        self._own: collections.OrderedDict[bytes, int] = collections.OrderedDict()
        self._own_lock = threading.Lock()
        self.own_frames_dropped = 0

    def enlarge_receive_buffer(self, size: int | None = None) -> int:
        """Give this bus's socket a receive buffer of seconds of frames; return its size.

        For a recorder that must lose nothing and may lag (a sniffer): a real-time consumer keeps
        the default, whose overflow drops frames, rather than handle frames seconds old.
        """
        return enlarge_receive_buffer(self._multicast._socket,
                                      RECEIVE_BUFFER if size is None else size)

    def frames_lost(self) -> int:
        """Datagrams the kernel dropped for this bus's socket (a full receive buffer)."""
        return socket_drops(self._multicast._socket)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send a frame to every bus of the group (and remember it, not to hand it back)."""
        if self._can_protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
            raise can.CanOperationError('cannot send FD message over bus with CAN FD disabled')
        data = pack_message(msg)
        with self._own_lock:
            self._own[data] = self._own.get(data, 0) + 1
            while len(self._own) > self.OWN_FRAMES_KEPT:
                self._own.popitem(last=False)
        try:
            self._multicast.send(data, timeout)
        except can.CanError:
            with self._own_lock:
                self._forget(data)
            raise

    def _forget(self, data: bytes) -> bool:
        n = self._own.get(data)
        if not n:
            return False
        if n == 1:
            del self._own[data]
        else:
            self._own[data] = n - 1
        return True

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        result = self._multicast.recv(timeout)
        if not result:
            return None, False
        data, _, timestamp = result
        with self._own_lock:
            if self._forget(data):
                self.own_frames_dropped += 1
                return None, False
        try:
            msg = unpack_message(data, replace={'timestamp': timestamp}, check=True)
        except Exception as err:
            raise can.CanOperationError('could not unpack received message') from err
        if self._can_protocol is not can.CanProtocol.CAN_FD and msg.is_fd:
            return None, False
        return msg, False


class UdpMulticast(Backend):
    """python-can's UDP multicast bus: links processes on one machine (loopback).

    The channel is the multicast group, optionally with a port: ``239.74.163.2:43120`` or
    ``[ff15::1]:43120``. Every bus of one port receives the frames of every group on the host
    (the socket binds the port on any address): runs that must not hear each other use
    different ports. As on SocketCAN, a bus does not receive the frames it sent itself.
    """

    name = 'udp_multicast'

    def open(self, channel: str, bitrate: int) -> can.BusABC:
        """Open the bus on the group and port of the channel."""
        group, port = split_udp_channel(channel)
        try:
            return _UdpOwnFramesDropped(channel=group, port=port)
        except (OSError, can.CanError, ValueError, ImportError) as err:
            raise BusUnavailable(self.explain(channel, err)) from err


#: Receive buffer of a recording udp_multicast socket (bytes): at about 1 kB of kernel memory
#: per datagram, some 8 s of a 100 Hz crane's bus (the kernel doubles what it is given).
RECEIVE_BUFFER = 4 << 20


def enlarge_receive_buffer(sock: socket.socket, size: int = RECEIVE_BUFFER) -> int:
    """Give a socket a receive buffer of ``size`` bytes; return the size the kernel set.

    The default (net.core.rmem_default, 208 kB) holds about 0.2 s of the frames of a 100 Hz
    crane: a process the scheduler leaves waiting longer loses frames. SO_RCVBUFFORCE (with
    CAP_NET_ADMIN) exceeds net.core.rmem_max; without it SO_RCVBUF is capped there.
    """
    force = getattr(socket, 'SO_RCVBUFFORCE', 33)
    try:
        sock.setsockopt(socket.SOL_SOCKET, force, size)
    except OSError:
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
        except OSError as err:
            log.warning('the receive buffer of a CAN socket stays at its default: %s', err)
    return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)


def socket_drops(sock: socket.socket) -> int:
    """Return the datagrams the kernel dropped for a UDP socket (/proc/net/udp, udp6).

    Raises
    ------
    LookupError
        If the socket is in neither table (not a UDP socket of this network namespace).
    """
    inode = str(os.fstat(sock.fileno()).st_ino)
    for table in ('/proc/net/udp', '/proc/net/udp6'):
        try:
            with open(table, encoding='ascii') as f:
                rows = f.read().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            cols = row.split()
            if len(cols) > 12 and cols[9] == inode:
                return int(cols[12])
    raise LookupError(f'socket inode {inode} is not in /proc/net/udp or udp6')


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
