# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Whose winch states the kinematics node acts on, from what the graph says of the publishers."""

from cdpc_ros.kinematics.trust import PublisherTrust, UNKNOWN_NODE

BRIDGE = 'motor_bridge'
GID = bytes(range(16))           # rmw_fastrtps: a writer's 16-byte GUID
OTHER = bytes(range(1, 17))


def test_the_bridge_alone_is_trusted_and_no_publisher_known_is_not_held_against_it():
    trust = PublisherTrust()
    assert trust.why_not('cdpc/winch_states', trust.names([(BRIDGE, GID)]), BRIDGE) == ''
    assert trust.why_not('cdpc/winch_states', trust.names([]), BRIDGE) == ''


def test_another_publisher_beside_the_bridge_is_named_in_the_refusal():
    trust = PublisherTrust()
    names = trust.names([(BRIDGE, GID), ('replay', OTHER)])
    assert names == [BRIDGE, 'replay']
    why = trust.why_not('cdpc/winch_states', names, BRIDGE)
    assert "['motor_bridge', 'replay']" in why and 'bridge_node' in why
    assert trust.why_not('cdpc/winch_states', ['replay'], BRIDGE) != ''


def test_a_writer_named_once_keeps_its_name_when_discovery_forgets_it():
    trust = PublisherTrust()
    assert trust.names([(UNKNOWN_NODE, GID)]) == [UNKNOWN_NODE]     # not named yet: untrusted
    assert trust.why_not('cdpc/winch_states', [UNKNOWN_NODE], BRIDGE) != ''
    assert trust.names([(BRIDGE, list(GID))]) == [BRIDGE]            # rclpy gives a list of ints
    # its participant dropped at the lease and found again: the same writer, unnamed
    assert trust.names([(UNKNOWN_NODE, list(GID))]) == [BRIDGE]
    assert trust.why_not('cdpc/winch_states', trust.names([(UNKNOWN_NODE, GID)]), BRIDGE) == ''
    # a writer never named is not the bridge, whatever it publishes
    names = trust.names([(UNKNOWN_NODE, GID), (UNKNOWN_NODE, OTHER)])
    assert names == sorted([BRIDGE, UNKNOWN_NODE])
    assert trust.why_not('cdpc/winch_states', names, BRIDGE) != ''


def test_a_gid_named_as_another_node_is_not_the_bridge():
    trust = PublisherTrust()
    trust.names([('replay', OTHER)])
    assert trust.names([(UNKNOWN_NODE, OTHER)]) == ['replay']
    assert trust.why_not('cdpc/bridge_state', ['replay'], BRIDGE) != ''
