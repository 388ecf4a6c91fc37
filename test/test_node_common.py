# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""node_common.run: the Jazzy main() pattern ends when its context is shut down."""

import subprocess
import sys
import textwrap
import time

from conftest import ROOT

# A node whose context is shut down at the rcl level, as rclpy's SIGTERM handler does, without
# the guard-condition wake that normally follows: a bare executor.spin() then waits forever
# (a SIGTERM's wake was lost once in CI and in 2 of ~45 exits here); run() must still return
# and clean up.
SCRIPT = textwrap.dedent('''
    import threading, time
    import rclpy.node
    from cdpc_ros.node_common import run

    class Node(rclpy.node.Node):
        def close_on_exit(self):
            print('closed', flush=True)

    def factory():
        node = Node('run_exit_test')
        ctx = node.context

        def shut():
            time.sleep(0.3)
            with ctx.handle:
                ctx.handle.shutdown()
            print('shut down', flush=True)
        threading.Thread(target=shut, daemon=True).start()
        return node

    run(factory)
    print('returned', flush=True)
''')


def test_run_returns_when_the_context_is_shut_down_without_a_wake():
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, '-c', SCRIPT], cwd=ROOT,
                         capture_output=True, text=True, timeout=30)
    elapsed = time.monotonic() - t0
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ['shut', 'down', 'closed', 'returned'], res.stdout
    assert elapsed < 20, elapsed   # a lost wake would wait until the 30 s timeout above
