# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""/diagnostics as diagnostic_updater publishes it (diagnostic_updater is not on PyPI)."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from cdpc_ros.ros.qos import DIAGNOSTICS_QOS


class Diagnostics:
    """Publish DiagnosticArray on /diagnostics, as diagnostic_updater does (not on PyPI)."""

    LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
              'ERROR': DiagnosticStatus.ERROR, 'STALE': DiagnosticStatus.STALE}

    def __init__(self, node, hardware_id='cdpc'):
        self._node = node
        self._hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)

    def publish(self, statuses):
        """Publish (name, level, message, {key: value}) tuples as one DiagnosticArray."""
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        for name, level, message, values in statuses:
            arr.status.append(DiagnosticStatus(
                level=self.LEVELS[level], name=f'{self._node.get_name()}: {name}',
                message=message, hardware_id=self._hardware_id,
                values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()]))
        self._pub.publish(arr)
