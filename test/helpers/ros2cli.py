# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The ros2 command line as a user types it: commands run by bash in a workspace, a domain each.

The tools are upstream ROS 2 Jazzy's (``make setup`` installs them from ../shared/ros2-jazzy-tools,
or a Jazzy installation's ``ros2`` is on the PATH). Without them these tests are skipped, except
with ``CI=true``, where a missing tool fails the run.
"""

import itertools
import os
import re
import shutil
import signal
import subprocess
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROS2 = shutil.which('ros2')
IN_CI = os.environ.get('CI') == 'true'

#: Mark of a module whose tests need the ros2 command line.
needs_ros2 = pytest.mark.skipif(
    ROS2 is None and not IN_CI,
    reason='no ros2 command line here (make setup installs it from ../shared/ros2-jazzy-tools; '
           'or source a ROS 2 Jazzy installation)')

_domains = itertools.count(os.getpid() % 20 * 5)


def fresh_domain():
    """A ROS_DOMAIN_ID of its own (100..199) for one launch and the commands that talk to it."""
    return 100 + next(_domains) % 100


class Workspace:
    """A colcon-style workspace (``src/cdpc_ros`` is this clone) with its own ROS domain.

    Commands run as bash runs them there (``$(ros2 pkg prefix ...)`` expands as printed). A ros2
    daemon of the domain is started for the graph queries and stopped at close.
    """

    def __init__(self, tmp_path, domain=None):
        assert ROS2, 'the ros2 command line is missing (CI must have it: make setup)'
        self.domain = fresh_domain() if domain is None else domain
        self.path = tmp_path / 'ws'
        (self.path / 'src').mkdir(parents=True, exist_ok=True)
        link = self.path / 'src' / 'cdpc_ros'
        if not link.exists():
            link.symlink_to(ROOT)
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain), PYTHONUNBUFFERED='1')
        self.logs = tmp_path / 'logs'
        self.logs.mkdir(exist_ok=True)
        self.started = []
        self.run('ros2 daemon stop; ros2 daemon start', timeout=30)

    def run(self, command, timeout=60, check=False):
        """Run one command line; return the CompletedProcess (stdout and stderr as text)."""
        proc = subprocess.run(['bash', '-c', command], cwd=self.path, env=self.env,
                              capture_output=True, text=True, timeout=timeout)
        if check:
            assert proc.returncode == 0, f'{command}\n{proc.stdout}\n{proc.stderr}'
        return proc

    def start(self, command, name):
        """Start a long-running command (its own process group, as a terminal runs it)."""
        log = open(self.logs / f'{name}.log', 'w')
        proc = subprocess.Popen(['bash', '-c', f'exec {command}'], cwd=self.path, env=self.env,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        proc.log_path = self.logs / f'{name}.log'
        self.started.append(proc)
        return proc

    @staticmethod
    def output(proc):
        return proc.log_path.read_text()

    @staticmethod
    def interrupt(proc, sig=signal.SIGINT):
        """Ctrl-C in a terminal: the signal to the whole foreground process group."""
        os.killpg(proc.pid, sig)

    def wait_for(self, command, pattern, timeout=60.0, every=1.0):
        """Run command until its output matches pattern; return the match (or fail).

        Each attempt may take what is left of the timeout (at least 10 s): on two loaded cores a
        ``ros2`` command takes 15 s and more to start beside a running crane.
        """
        deadline = time.monotonic() + timeout
        last = ''
        while time.monotonic() < deadline:
            try:
                proc = self.run(command, timeout=max(10.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired as err:
                last = f'(timed out after {err.timeout:.0f} s)\n{err.stdout or ""}'
                continue
            last = f'{proc.stdout}\n{proc.stderr}'
            found = re.search(pattern, proc.stdout + proc.stderr)
            if found:
                return found
            time.sleep(every)
        raise AssertionError(f'{command!r} never printed {pattern!r}; last:\n{last}')

    def stream(self, command, pattern, timeout=15.0, name='stream'):
        """Start a streaming command, wait until its output matches, stop it.

        Returns (the match, the whole output); fails if it never matched within timeout.
        """
        proc = self.start(command, name)
        deadline = time.monotonic() + timeout
        found = None
        while time.monotonic() < deadline and found is None:
            time.sleep(0.5)
            found = re.search(pattern, self.output(proc))
        self.stop(proc)
        out = self.output(proc)
        assert found, (command, out[-2000:])
        return found, out

    def stop(self, proc, timeout=10.0):
        """Ctrl-C, then SIGKILL of the group if it is still there after timeout."""
        if proc.poll() is None:
            self.interrupt(proc)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
        return proc.returncode

    def close(self):
        for proc in self.started:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(5)
        self.run('ros2 daemon stop', timeout=30)


def field(text, name):
    """The value of ``name=...`` in a printed response (``Response(success=True, ...)``)."""
    found = re.search(rf'\b{name}=([^,)]+)', text)
    assert found, f'no {name}= in:\n{text}'
    return found.group(1).strip("'")
