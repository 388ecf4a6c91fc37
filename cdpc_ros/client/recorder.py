# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""bag_recorder: record topics into a rosbag2 bag in Jazzy's format (MCAP, metadata version 9).

For machines without rosbag2 (``ros2 bag record`` does the same on a Jazzy installation): raw
(serialized) subscriptions, written as they arrive with rosbags. Topics are matched by fnmatch
patterns (parameter ``topics``, empty for all) and discovered while recording; a topic whose
publishers are transient-local (latched) is subscribed transient-local, as ros2 bag does.

Usage: ``ros2 run cdpc_ros bag_recorder --ros-args -p output:=/tmp/run -p "topics:=['/cdpc/*']"``
"""

import fnmatch
import importlib
import os
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from cdpc_ros.ros.parameters import declare_table
from cdpc_ros.ros.spin import executor_row, run


def message_class(type_name):
    """Python class of a ROS type name such as 'sensor_msgs/msg/JointState'."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def typestore_for(type_names):
    """Build a rosbags Jazzy typestore that also knows the package-local types among type_names.

    Types missing from the Jazzy store (cdpc_interfaces) are read from their installed .msg files.
    """
    from ament_index_python.packages import get_package_share_directory
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores

    store = get_typestore(Stores.ROS2_JAZZY)
    missing = [t for t in type_names if t not in store.fielddefs]
    while missing:
        t = missing.pop()
        pkg, kind, name = t.split('/')
        path = os.path.join(get_package_share_directory(pkg), kind, f'{name}.msg')
        with open(path, encoding='utf-8') as f:
            types = get_types_from_msg(f.read(), t)
        store.register(types)
    return store


#: The recorder's parameters (cdpc_ros.ros.parameters.declare_table's rows).
PARAMETERS = (
    ('output', '', 'bag folder to create (must not exist); empty: cdpc_bag_<YYYYmmdd_HHMMSS> '
     'in the working directory', dict(read_only=True)),
    ('topics', [''], 'fnmatch patterns of topics to record; [""] records every topic',
     dict(read_only=True)),
    ('discovery_period', 0.2, 'how often new topics are looked for (s)',
     dict(read_only=True, low=0.01, high=10.0)),
    # hundreds of messages a second: each wake of the SingleThreadedExecutor rebuilds its wait
    # set in Python, the EventsExecutor dispatches from C++
    executor_row('events'),
)


class BagRecorder(Node):
    """Raw subscriptions to every matching topic, written to one MCAP bag."""

    def __init__(self, **kwargs):
        super().__init__('bag_recorder', **kwargs)
        declare_table(self, PARAMETERS)
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.output = self.get_parameter('output').value or \
            f'cdpc_bag_{time.strftime("%Y%m%d_%H%M%S")}'
        self.patterns = [p for p in self.get_parameter('topics').value if p]
        self.writer = Writer(self.output, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {}
        self.counts = {}
        self._subs = []
        self.create_timer(self.get_parameter('discovery_period').value, self._discover)
        self._discover()
        self.get_logger().info(f'recording {self.patterns or "every topic"} into {self.output}')

    def _wanted(self, topic):
        if topic.startswith('/rosout') or topic.startswith('/parameter_events'):
            return bool(self.patterns) and any(fnmatch.fnmatch(topic, p) for p in self.patterns)
        return not self.patterns or any(fnmatch.fnmatch(topic, p) for p in self.patterns)

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.connections or not self._wanted(topic) or len(types) != 1:
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
                store = typestore_for([type_name])
            except (ImportError, AttributeError, OSError, ValueError) as err:
                self.get_logger().warn(f'cannot record {topic} ({type_name}): {err}')
                self.connections[topic] = None
                continue
            latched = any(info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for info in self.get_publishers_info_by_topic(topic))
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            conn = self.writer.add_connection(topic, type_name, typestore=store)
            self.connections[topic] = conn
            self.counts[topic] = 0
            self._subs.append(self.create_subscription(cls, topic, self._writer_for(topic, conn),
                                                       qos, raw=True))

    def _writer_for(self, topic, conn):
        def cb(data):
            self.writer.write(conn, time.time_ns(), data)
            self.counts[topic] += 1
        return cb

    def close(self):
        """Finish the bag (metadata.yaml is written here) and log the counts."""
        if self.writer is not None:
            self.writer.close()
            self.writer = None
            summary = ', '.join(f'{t}: {n}' for t, n in sorted(self.counts.items()))
            self.get_logger().info(f'bag {self.output} closed: {summary}')

    def destroy_node(self):
        """Close the bag before the node goes."""
        self.close()
        return super().destroy_node()


def main(args=None):
    """Run the recorder (``ros2 run cdpc_ros bag_recorder``); Ctrl-C closes the bag."""
    raise SystemExit(run(BagRecorder, args))


if __name__ == '__main__':
    main()
