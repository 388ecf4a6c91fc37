# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The crane's Fast DDS profile (config/fastdds.xml), as Fast DDS reads it and the wire shows it.

A profile Fast DDS cannot parse is not fatal to a node: Fast DDS logs an XMLPARSER error and the
participant starts with the defaults (shared memory included). What the profile does is read off
the participant announcements (SPDP) a node sends to the discovery multicast group, in a ROS
domain of the test's own.
"""

import os
import socket
import struct
import subprocess
import sys
import time

from helpers.ros2cli import fresh_domain, needs_ros2
from helpers.two_hosts import PROFILE

pytestmark = needs_ros2

#: RTPS: the SPDP multicast group and port of domain d (PB 7400 + DG 250 d), the SPDP writer.
SPDP_GROUP, SPDP_WRITER = '239.255.0.1', b'\x00\x01\x00\xc2'
NODE = ('import time, rclpy; rclpy.init(); n = rclpy.create_node("cdpc_profile_probe"); '
        'time.sleep({seconds}); n.destroy_node(); rclpy.shutdown()')


def _listen(domain):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    sock.bind(('', 7400 + 250 * domain))
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                    struct.pack('4s4s', socket.inet_aton(SPDP_GROUP), socket.inet_aton('0.0.0.0')))
    sock.settimeout(0.2)
    return sock


def _announcements(sock, proc):
    """{GUID prefix: [receive times (s)]} of the SPDP packets heard while ``proc`` runs."""
    heard = {}
    while proc.poll() is None:
        try:
            data = sock.recv(65536)
        except socket.timeout:
            continue
        at = time.monotonic()
        if data[:4] == b'RTPS' and SPDP_WRITER in data[20:]:
            heard.setdefault(data[8:20], []).append(at)
    return heard


def _probe(profile, seconds=6.5):
    domain = fresh_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
               FASTRTPS_DEFAULT_PROFILES_FILE=profile)
    env.pop('ROS_STATIC_PEERS', None)
    sock = _listen(domain)
    try:
        proc = subprocess.Popen([sys.executable, '-c', NODE.format(seconds=seconds)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        heard = _announcements(sock, proc)
        out, _ = proc.communicate(timeout=30)
    finally:
        sock.close()
    assert proc.returncode == 0, out
    return out, heard


def _periodic_gaps(times):
    """Gaps between announcements after the initial burst (5 of them, 0.1 s apart; each
    packet heard once per interface it was sent on; the last may be the participant's goodbye
    at its shutdown)."""
    gaps = [b - a for a, b in zip(times, times[1:])]
    return [g for g in gaps if g > 0.5]


def test_fast_dds_reads_the_profile_and_announces_every_second():
    out, heard = _probe(PROFILE)
    assert 'XMLPARSER' not in out, out
    assert len(heard) == 1, heard                      # the probe's participant, alone
    (times,) = heard.values()
    gaps = _periodic_gaps(times)
    # 1 s (leaseAnnouncement); Fast DDS's default would space them 3 s
    assert len(gaps) >= 3 and max(gaps) < 2.0, gaps


def test_a_profile_fast_dds_cannot_parse_says_so(tmp_path):
    """The check above would see a broken profile: Fast DDS names it, and keeps its 3 s."""
    with open(PROFILE) as f:
        bad = f.read().replace('leaseAnnouncement>', 'leaseAnnouncements>')
    (tmp_path / 'fastdds.xml').write_text(bad)
    out, heard = _probe(str(tmp_path / 'fastdds.xml'), seconds=5.0)
    assert 'XMLPARSER' in out, out
    (times,) = heard.values()
    gaps = _periodic_gaps(times)
    assert gaps and max(gaps) > 2.5, gaps
