# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Whose cdpc/winch_states and cdpc/bridge_state the kinematics node acts on: the bridge's alone.

Pure logic over what the ROS graph says of a topic's publishers (rclpy's
``get_publishers_info_by_topic``: each writer's node name and GID). Another publisher on either
topic (a second bridge, a test tool, a replayed bag) would be followed as if it were the drives,
so the node trusts them only while the node named by its ``bridge_node`` parameter is their only
publisher.

The graph names a writer once its participant's ``ros_discovery_info`` has arrived; until then it
is ``_NODE_NAME_UNKNOWN_``. After a break longer than the DDS lease (a network cable pulled for
30 s), the remote participant is dropped and found again, and its writers can stay unnamed for
minutes: the bridge's writer comes back with the GID it had, since its process never changed.
A writer named once is therefore known by its GID from then on; one never named is judged
again when the graph names it.
"""

from __future__ import annotations

from collections.abc import Iterable

#: The name the ROS graph gives a publisher whose node discovery has not named yet.
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


class PublisherTrust:
    """Which publishers of a topic are the bridge (see the module docstring)."""

    def __init__(self):
        self._named: dict[bytes, str] = {}     # writer GID -> the node name it was given

    def names(self, publishers: Iterable[tuple[str, bytes]]) -> list[str]:
        """Return the node names of a topic's publishers, sorted; remember those given.

        ``publishers``: (node name, writer GID) of each, as the graph tells them now; an unnamed
        writer seen named before gets that name.
        """
        out = []
        for name, gid in publishers:
            gid = bytes(gid)
            if name == UNKNOWN_NODE:
                name = self._named.get(gid, UNKNOWN_NODE)
            else:
                self._named[gid] = name
            out.append(name)
        return sorted(out)

    @staticmethod
    def why_not(topic: str, names: list[str], bridge_node: str) -> str:
        """Say why the publishers ``names`` of ``topic`` are not trusted ('' if they are).

        ``bridge_node``: the bridge's node name (the kinematics node's parameter).

        Trusted: the bridge alone, or no publisher known (a message the graph has not caught up
        with). A writer not named yet is untrusted: wait for its name before acting on it.
        """
        if not names or names == [bridge_node]:
            return ''
        return (f'{topic} is published by {names}, trusted only from {bridge_node!r} '
                'alone (parameter bridge_node)')


__all__ = ['PublisherTrust', 'UNKNOWN_NODE']
