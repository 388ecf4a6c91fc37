# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The motor bridge without ROS: the CAN process, the trajectory player and the follower.

``can_process`` runs the drives (SYNC, PDOs, heartbeats) in a process of its own, ``can_link`` is
the node's end of it; ``core`` decides what the drives get every cycle, from a ``motion`` (a
``player`` of a validated ``trajectory``, or the ``follower`` of a streamed command) and the
``supervision`` of the node and the planner.
"""
