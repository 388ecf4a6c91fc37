# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Two processes of the crane joined by a pipe: messages, requests, and each watching the other.

A :class:`Link` is one end of a Unix socket pair (``multiprocessing.connection``: pickled
tuples; both ends are this package's own processes). Over it go one-way messages
(:meth:`Link.send`), requests answered by the other side's handler (:meth:`Link.request`), and
pings. Each end hears the other: the link is *lost* when the other end closed (it died, even by
SIGKILL: the kernel closes its socket) or when nothing came for ``timeout`` s (it hangs); then
``on_lost(reason)`` runs once.

Nothing here blocks its caller on the other process: messages go out from a writer thread of
the link (a real-time thread that sends is never held by a peer that stopped reading), requests
wait at most their timeout. :func:`spawn` starts a child process with its end of the pair;
:func:`child_link` is the child's end.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
import itertools
import multiprocessing.connection
import os
import socket
import subprocess
import sys
import threading
import time

#: How often each end pings the other when it has nothing else to send (s).
PING_PERIOD = 0.05
#: Messages that may wait to go out; past it the oldest droppable one is dropped.
QUEUE_LIMIT = 2000


class LinkLost(ConnectionError):
    """The other process is gone or silent: a request cannot be answered."""


class RemoteError(RuntimeError):
    """The other side's handler refused or failed a request (its message says why)."""


class Link:
    """One end of a pipe to another process (see the module docstring).

    Parameters
    ----------
    conn : multiprocessing.connection.Connection
    on_message : callable(name, args)
        A one-way message from the other side, called in the link's reader thread (keep it
        short: the next message waits for it).
    on_request : callable(name, args) -> value, optional
        Answers a request of the other side, in a worker thread of its own (one request at a
        time, in order). An exception becomes a :class:`RemoteError` there.
    on_lost : callable(reason), optional
        Called once when the link is lost.
    timeout : float
        Silence (s) after which the other side counts as lost.
    startup : float, optional
        Silence (s) allowed before the other side is first heard (default ``timeout``): a child
        process that is still starting its interpreter and importing its modules (about a
        second on a loaded 2-core machine) says nothing yet.
    name : str
        Names the threads.
    """

    def __init__(self, conn: multiprocessing.connection.Connection,
                 on_message: Callable[[str, tuple], None],
                 on_request: Callable[[str, tuple], object] | None = None,
                 on_lost: Callable[[str], None] | None = None, timeout: float = 1.0,
                 name: str = 'link', startup: float | None = None):
        self._conn = conn
        self._on_message, self._on_request, self._on_lost = on_message, on_request, on_lost
        self.timeout = float(timeout)
        self.startup = self.timeout if startup is None else float(startup)
        self.heard = time.monotonic()        # when the other side was last heard
        self.heard_once = False              # the other side has said something
        self.lost = ''                        # why the link was lost ('' while it holds)
        self._out = deque()
        self._out_ready = threading.Condition()
        self._sent = time.monotonic()
        self._pending = {}                    # request id -> [event, ok, value]
        self._ids = itertools.count(1)
        self._requests = deque()
        self._request_ready = threading.Condition()
        self._closing = False
        self.dropped = 0                      # droppable messages dropped (a full queue)
        self._threads = [threading.Thread(target=f, name=f'{name}-{role}', daemon=True)
                         for f, role in ((self._read, 'reader'), (self._write, 'writer'),
                                         (self._serve, 'requests'))]
        for t in self._threads:
            t.start()

    # -- sending --------------------------------------------------------------------------------
    def send(self, name: str, *args: object, droppable: bool = False) -> None:
        """Queue a one-way message (returns at once; dropped silently once the link is lost).

        ``droppable``: a message that a newer one makes worthless (a sample): the first to go
        when the queue is full.
        """
        self._queue(('msg', name, args), droppable)

    def _queue(self, item, droppable=False):
        with self._out_ready:
            if self.lost or self._closing:
                return
            if len(self._out) >= QUEUE_LIMIT:
                for k, (old, can_drop) in enumerate(self._out):
                    if can_drop:
                        del self._out[k]
                        break
                else:
                    self._out.popleft()
                self.dropped += 1
            self._out.append((item, droppable))
            self._out_ready.notify()

    def request(self, name: str, *args: object, timeout: float = 10.0) -> object:
        """Ask the other side and wait for its answer (at most ``timeout`` s).

        Raises
        ------
        RemoteError
            The other side's handler refused or failed (its message).
        LinkLost
            The link is lost, or no answer came in time.
        """
        rid = next(self._ids)
        slot = self._pending[rid] = [threading.Event(), None, None]   # ok stays None unanswered
        try:
            if self.lost:
                raise LinkLost(self.lost)
            self._queue(('req', rid, name, args))
            deadline = time.monotonic() + timeout
            while not slot[0].wait(0.05):
                if self.lost:
                    raise LinkLost(self.lost)
                if time.monotonic() > deadline:
                    raise LinkLost(f'no answer to {name} within {timeout:g} s')
        finally:
            self._pending.pop(rid, None)
        if slot[1] is None:   # woken by the loss of the link, not by an answer
            raise LinkLost(self.lost or f'no answer to {name}')
        if not slot[1]:
            raise RemoteError(slot[2])
        return slot[2]

    def _write(self):
        while True:
            with self._out_ready:
                while not self._out and not self._closing and not self.lost:
                    left = PING_PERIOD - (time.monotonic() - self._sent)
                    if left <= 0:
                        break
                    self._out_ready.wait(left)
                if self.lost or (self._closing and not self._out):
                    return
                item = self._out.popleft()[0] if self._out else ('ping',)
            try:
                self._conn.send(item)
            except (OSError, ValueError) as err:
                self._lose(f'the pipe broke: {err}')
                return
            self._sent = time.monotonic()

    # -- receiving ------------------------------------------------------------------------------
    def _read(self):
        while not self.lost:
            try:
                if not self._conn.poll(PING_PERIOD):
                    # judged here only, after a wait that found nothing: a thread that was not
                    # scheduled for a while finds what came meanwhile before it judges
                    quiet = time.monotonic() - self.heard
                    limit = self.timeout if self.heard_once else self.startup
                    if quiet > limit and not self._conn.poll(0):
                        self._lose(f'nothing heard for {quiet * 1e3:.0f} ms' if self.heard_once
                                   else f'it said nothing in its first {quiet:.1f} s')
                    continue
                item = self._conn.recv()
            except (EOFError, OSError, TypeError) as err:
                if self._closing:
                    return   # this end closed its pipe under the reader (TypeError, handle None)
                self._lose('the other process closed the pipe' if isinstance(err, EOFError)
                           else f'the pipe broke: {err}')
                return
            self.heard, self.heard_once = time.monotonic(), True
            kind = item[0]
            if kind == 'msg':
                self._on_message(item[1], item[2])
            elif kind == 'rep':
                slot = self._pending.get(item[1])
                if slot is not None:
                    slot[1], slot[2] = item[2], item[3]
                    slot[0].set()
            elif kind == 'req':
                with self._request_ready:
                    self._requests.append(item[1:])
                    self._request_ready.notify()

    def _serve(self):
        while True:
            with self._request_ready:
                while not self._requests and not self.lost and not self._closing:
                    self._request_ready.wait(0.25)
                if not self._requests:
                    if self.lost or self._closing:
                        return
                    continue
                rid, name, args = self._requests.popleft()
            try:
                if self._on_request is None:
                    raise RuntimeError(f'this side answers no request ({name})')
                reply = ('rep', rid, True, self._on_request(name, args))
            except Exception as err:  # noqa: B902 - the asker gets the reason
                reply = ('rep', rid, False, str(err) or type(err).__name__)
            self._queue(reply)

    # -- the end --------------------------------------------------------------------------------
    def _lose(self, reason):
        with self._out_ready:
            if self.lost:
                return
            self.lost = reason
            self._out_ready.notify_all()
        with self._request_ready:
            self._request_ready.notify_all()
        for slot in list(self._pending.values()):
            slot[0].set()
        if self._on_lost is not None:
            self._on_lost(reason)

    def close(self, timeout: float = 1.0) -> None:
        """Send what is queued (within ``timeout``), then close this end."""
        with self._out_ready:
            self._closing = True
            self._out_ready.notify_all()
        writer = self._threads[1]
        if writer is not threading.current_thread():
            writer.join(timeout)
        with self._out_ready:
            if not self.lost:
                self.lost = 'closed'
        reader = self._threads[0]
        if reader is not threading.current_thread():
            reader.join(2 * PING_PERIOD)   # it sees ``lost`` after its poll
        try:
            self._conn.close()
        except OSError:
            pass


def spawn(module: str, args: Sequence[str] = (), env: dict | None = None,
          **link_args: object) -> tuple[subprocess.Popen, Link]:
    """Start ``python -m module --ipc-fd N args...`` with its end of a socket pair.

    The child runs in a session of its own: a terminal's Ctrl-C reaches the parent, which ends
    the child in order. Returns the process and the parent's :class:`Link` (``link_args`` are
    Link's).
    """
    mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    fd = theirs.fileno()
    os.set_inheritable(fd, True)
    try:
        proc = subprocess.Popen([sys.executable, '-m', module, '--ipc-fd', str(fd), *args],
                                pass_fds=(fd,), env=env, start_new_session=True)
    finally:
        theirs.close()
    conn = multiprocessing.connection.Connection(mine.detach())
    return proc, Link(conn, **link_args)


def child_link(fd: int, **link_args: object) -> Link:
    """Return the child's end of the pair :func:`spawn` made (``--ipc-fd``)."""
    return Link(multiprocessing.connection.Connection(fd), **link_args)


__all__ = ['child_link', 'Link', 'LinkLost', 'RemoteError', 'spawn']
