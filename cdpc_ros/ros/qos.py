# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Named QoS profiles of the cdpc topics (every one recordable by ``ros2 bag record``)."""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Commands and measured states at the control rate: reliable, the last few samples.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

#: Status a late joiner needs at once (motion status, markers): the last sample is latched.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Emergency stop as published (commander, tools): reliable and latched, so that a stop sent
#: before a node starts still holds.
ESTOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Emergency stop as heard: every publisher matches one of these two
#: (cdpc_ros.ros.estop.subscribe_estop), a volatile ``ros2 topic pub`` or button node as well as a
#: latched one; the queues keep a stop that its release follows before the executor takes either.
ESTOP_LISTEN_QOS = (QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL),
                    QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                               reliability=ReliabilityPolicy.BEST_EFFORT,
                               durability=DurabilityPolicy.VOLATILE))

#: /diagnostics as diagnostic_updater publishes it.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

#: A planner's heartbeat (cdpc/planner_alive): the newest counts, a lost one is the next's.
HEARTBEAT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE)

#: Requests of the motion services and actions (goal, cancel, result): reliable, and a queue
#: deep enough that a burst from several clients is answered whole while the node plans one
#: (the services' default keeps 10: a deeper burst lost requests that were never answered).
REQUESTS_DEPTH = 100
REQUESTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=REQUESTS_DEPTH,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
