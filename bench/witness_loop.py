# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""A control loop that does nothing: what the machine allows a loop, beside the node measured.

``python -m bench.witness_loop RATE SECONDS`` runs :class:`cdpc_ros.timing.loop.PeriodicLoop` (the
kinematics node's loop class, at the node's default realtime_priority) with an empty step in its
own process and prints, as one JSON line, the wall-clock start of every cycle (``time.time()``,
the clock of the node's header stamps). Its late and missed cycles cannot come from work of its
own: they are the machine's (host steal, the kernel, other processes), a floor under the node's
figures measured at the same time. A period late in both at once points to a machine-wide event;
the host taking one virtual core away delays only the thread that was on it.
"""

import json
import sys
import threading
import time

from cdpc_ros.timing.loop import PeriodicLoop


def run(rate, seconds, priority=50):
    """Run the empty loop for seconds; return the wall-clock cycle starts (s)."""
    starts = []
    stamp = starts.append
    clock = time.time
    done = threading.Event()
    t_end = time.monotonic() + seconds

    def step():
        stamp(clock())
        if time.monotonic() >= t_end:
            done.set()

    loop = PeriodicLoop(rate, step, name='witness', keep=2, priority=priority).start()
    done.wait(seconds + 5.0)
    loop.stop()
    return starts


def main(argv=None):
    """Print the cycle starts of an empty loop at RATE Hz for SECONDS s as JSON."""
    argv = sys.argv[1:] if argv is None else argv
    rate, seconds = float(argv[0]), float(argv[1])
    starts = run(rate, seconds)
    print(json.dumps({'rate': rate, 'starts': starts}), flush=True)


if __name__ == '__main__':
    main()
