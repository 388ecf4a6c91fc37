# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""An operator's client through a fault: ``python -m helpers.operator_pick pick|move``.

Prints one JSON line per step, wall-clock times (the namespaces of test/helpers/two_hosts share
the machine's clock):

- with ``pick``: ``{"event": "planned", "start": s, "t": [...], "q": [[...]]}``, a
  pick-and-place accepted and its trajectory as the bridge took it (cdpc/planned_trajectory: its
  start, times, winch angles); then ``{"event": "result", "status": ..., "message": ...}``, how
  that goal ended;
- after a line on stdin (the test's word that the fault is over): the kinematics node holding a
  measured pose (again), ``{"event": "sending", "at": s}``, a move_to sent,
  ``{"event": "accepted", "at": s}`` and
  ``{"event": "second", "status": ..., "message": ..., "plan": {"start": s, "t": [...],
  "q": [[...]], "qd": [[...]]}}``, its trajectory as the bridge took it.
"""

import json
import sys
import time


def say(**fields):
    """Print one JSON line at once."""
    print(json.dumps(fields), flush=True)


def _plan(msg):
    """A winch trajectory message as JSON fields: its start (s), times, angles, velocities."""
    from cdpc_ros.ros.conversions import trajectory_arrays, WINCH_NAMES

    names, t, q, qd, start = trajectory_arrays(msg)
    order = [names.index(n) for n in WINCH_NAMES]
    return {'start': start, 't': t.tolist(), 'q': q[:, order].tolist(),
            'qd': qd[:, order].tolist()}


def _pick(node, planned):
    """Send the pick-and-place, say its trajectory and its end; False if it did not start."""
    if not node.wait_for_state(('idle',), 90.0, 'holding the measured pose'):
        say(event='error', why=f'the kinematics node never held a pose: {node.status()}')
        return False
    planned.clear()
    if not node.pick_and_place((-0.5, 0.6), (0.45, 0.9), 2.0, timeout=60.0):
        say(event='error', why='pick_and_place refused')
        return False
    if not node.spin_until(lambda: planned, 20.0):
        say(event='error', why='no planned trajectory')
        return False
    plan = _plan(planned[-1])
    say(event='planned', start=plan['start'], t=plan['t'], q=plan['q'])
    res = node.wait_until_done(120.0)
    say(event='result', status=res.status.value, message=res.message)
    return True


def main():
    """Run the steps above; exit 0 (failures are in what it prints)."""
    import rclpy
    from trajectory_msgs.msg import JointTrajectory

    from cdpc_ros.client.commander import CraneCommander
    from cdpc_ros.ros.qos import LATCHED_QOS

    rclpy.init()
    node = CraneCommander('cdpc_operator_pick')
    planned = []
    node.create_subscription(JointTrajectory, 'cdpc/planned_trajectory', planned.append,
                             LATCHED_QOS)
    try:
        if sys.argv[1:] == ['pick'] and not _pick(node, planned):
            return 0
        sys.stdin.readline()
        # the state says what ended last; the detail, that a pose is measured and held again
        if not node.wait_for_state(('idle', 'aborted'), 90.0, 'holding the measured pose'):
            say(event='error', why=f'no pose held after the fault: {node.status()}')
            return 0
        say(event='sending', at=time.time())
        planned.clear()
        if not node.move_to(-0.2, 0.9, 2.0, timeout=60.0):
            say(event='error', why=f'move_to refused: {node.status()}')
            return 0
        say(event='accepted', at=time.time())
        res = node.wait_until_done(120.0)
        say(event='second', status=res.status.value, message=res.message,
            plan=_plan(planned[-1]) if planned else None)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
