# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The pipe between two processes of the crane: messages, requests, and losing the other side.

Both ends are real :class:`cdpc_ros.ipc.Link` objects on a real Unix socket pair; the other
process of the last tests is a real child, killed by SIGKILL.
"""

import multiprocessing.connection
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from cdpc_ros.ipc import child_link, Link, LinkLost, RemoteError


def until(predicate, timeout=3.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


def pair():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    return (multiprocessing.connection.Connection(a.detach()),
            multiprocessing.connection.Connection(b.detach()))


@pytest.fixture
def thread_errors():
    """Exceptions raised in any thread during the test (a reader that died, say)."""
    errors, hook = [], threading.excepthook
    threading.excepthook = errors.append
    yield errors
    threading.excepthook = hook


def test_messages_arrive_in_order_and_requests_get_their_own_answers(thread_errors):
    a_conn, b_conn = pair()
    heard = []

    def answer(name, args):
        if name == 'square':
            return args[0] ** 2
        raise ValueError(f'no such request {name!r}')

    a = Link(a_conn, on_message=lambda *m: None, name='a')
    b = Link(b_conn, on_message=lambda name, args: heard.append((name, args)),
             on_request=answer, name='b')
    for k in range(500):
        a.send('sample', k, droppable=True)
    assert [a.request('square', k) for k in (3, -4)] == [9, 16]
    with pytest.raises(RemoteError, match="no such request 'cube'"):
        a.request('cube', 2)
    with pytest.raises(RemoteError, match='answers no request'):
        b.request('square', 2)   # a has no handler: b gets the reason, not a hang
    assert until(lambda: len(heard) == 500)
    assert heard == [('sample', (k,)) for k in range(500)]
    a.close()
    # seen at the pipe (EOF, or a reset when a closed with b's pings unread), not by silence
    assert until(lambda: b.lost, 0.8)
    assert b.lost in ('the other process closed the pipe',
                      'the pipe broke: [Errno 104] Connection reset by peer'), b.lost
    b.close()
    assert thread_errors == []


def test_a_side_that_stops_pinging_is_lost_after_the_timeout():
    mine, silent = pair()      # the other end is a bare connection: one ping, then silence
    lost = []
    link = Link(mine, on_message=lambda *m: None, on_lost=lost.append, timeout=0.3)
    silent.send(('ping',))
    assert until(lambda: link.heard_once, 1.0)
    with pytest.raises(LinkLost):
        link.request('anything', timeout=5.0)   # never answered: fails when the side is lost
    waited = time.monotonic() - link.heard     # the silence since its last word
    assert 0.3 <= waited < 5.0
    assert len(lost) == 1 and lost[0].startswith('nothing heard for')
    link.send('late')                           # dropped silently, no error
    link.close()
    silent.close()


def test_a_side_that_has_not_spoken_yet_has_its_startup_time():
    """A child still importing its modules says nothing: it is given ``startup``, then the
    silence allowed is ``timeout`` again, counted from its first word."""
    mine, child = pair()
    lost = []
    link = Link(mine, on_message=lambda *m: None, on_lost=lost.append, timeout=0.2, startup=1.0)
    time.sleep(0.6)
    assert not lost and not link.lost             # three timeouts of silence: still starting
    child.send(('ping',))                         # its first word
    assert until(lambda: link.heard_once, 1.0)
    spoke = time.monotonic()
    assert until(lambda: lost, 2.0)
    assert lost[0].startswith('nothing heard for') and time.monotonic() - spoke < 1.0
    link.close()
    child.close()
    mine, child = pair()                          # one that never speaks is lost after startup
    lost = []
    start = time.monotonic()
    link = Link(mine, on_message=lambda *m: None, on_lost=lost.append, timeout=0.2, startup=0.5)
    assert until(lambda: lost, 3.0)
    assert lost[0].startswith('it said nothing in its first') and \
        time.monotonic() - start >= 0.5
    link.close()
    child.close()


def test_a_request_unanswered_in_its_time_fails_while_the_link_holds():
    a_conn, b_conn = pair()
    release = threading.Event()
    a = Link(a_conn, on_message=lambda *m: None)
    b = Link(b_conn, on_message=lambda *m: None,
             on_request=lambda name, args: release.wait(5.0))
    with pytest.raises(LinkLost, match='no answer to slow within 0.2 s'):
        a.request('slow', timeout=0.2)
    assert not a.lost                           # the pings still come: only this request failed
    release.set()
    a.close()
    b.close()


def test_closing_an_end_while_its_reader_waits_raises_in_no_thread(thread_errors):
    for _ in range(20):
        a_conn, b_conn = pair()
        a = Link(a_conn, on_message=lambda *m: None)
        b = Link(b_conn, on_message=lambda *m: None)
        time.sleep(0.01)
        a.close()
        b.close()
    assert thread_errors == []


CHILD = """
import sys, time
from cdpc_ros.ipc import child_link
link = child_link(int(sys.argv[1]), on_message=lambda *m: None,
                  on_request=lambda name, args: sum(args))
print('up', flush=True)
time.sleep(60)
"""


def test_a_child_killed_by_sigkill_is_lost_at_once_not_after_the_timeout():
    mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    fd = theirs.fileno()
    child = subprocess.Popen([sys.executable, '-c', CHILD, str(fd)], pass_fds=(fd,),
                             stdout=subprocess.PIPE, text=True)
    theirs.close()
    lost = []
    link = Link(multiprocessing.connection.Connection(mine.detach()),
                on_message=lambda *m: None, on_lost=lost.append, timeout=30.0)
    try:
        assert child.stdout.readline().strip() == 'up'
        assert link.request('sum', 2, 3, timeout=5.0) == 5
        os.kill(child.pid, signal.SIGKILL)
        killed = time.monotonic()
        assert until(lambda: lost, 5.0)
        assert time.monotonic() - killed < 5.0     # far inside the 30 s silence timeout
        assert len(lost) == 1 and lost[0] in (
            'the other process closed the pipe',
            'the pipe broke: [Errno 104] Connection reset by peer')
        with pytest.raises(LinkLost):
            link.request('sum', 1)
    finally:
        child.kill()
        child.wait()
        link.close()


def test_child_link_wraps_an_inherited_descriptor():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    heard = []
    child_end = child_link(b.detach(), on_message=lambda name, args: heard.append(args))
    parent_end = Link(multiprocessing.connection.Connection(a.detach()),
                      on_message=lambda *m: None)
    parent_end.send('hello', 1, 2)
    assert until(lambda: heard == [(1, 2)])
    parent_end.close()
    child_end.close()
