# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Two hosts on one machine: network namespaces ``crane`` and ``operator`` joined by a switch.

Made and removed by the test (root; nothing of the machine's own interfaces is touched). Each
host has a veth pair to the switch (a third namespace, a bridge) and its loopback up; DDS runs
over the link as between two lab PCs (UDPv4, SUBNET discovery by multicast: a route for
224.0.0.0/4 on the veth; no shared memory across hosts); the crane host's simulated CAN bus
(udp_multicast) stays on that host (its group routed to its loopback). :meth:`TwoHosts.link`
cuts and mends the link. This kernel has no netem (``tc qdisc ... netem``: unknown qdisc kind):
delay and loss cannot be made here. :func:`clock_ahead` runs a process on a clock of its own.
"""

import importlib.util
import itertools
import os
import subprocess

_serial = itertools.count()
#: The crane's Fast DDS profile (UDPv4 only), which the launch sets for its own processes.
PROFILE = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(
    __file__)))), 'config', 'fastdds.xml')


class HostsUnavailable(RuntimeError):
    """The namespaces cannot be made here (the reason is the message)."""


def _ip(*args, check=True):
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check)


class TwoHosts:
    """Context manager: the two hosts, their addresses and the link between them.

    Each host's veth pair ends in a third namespace, the switch, whose bridge joins them: a cut
    (:meth:`link`) takes the switch's ports down, and each host sees its link lose its carrier,
    as at a pulled cable, its address, routes and own traffic unchanged.

    Attributes
    ----------
    crane, operator, switch : str
        The namespaces' names (NodeProcess(netns=...)).
    address : dict
        Each host's address on the link.
    """

    def __init__(self, can_group='239.74.163.0/24'):
        k = os.getpid() % 200 + 20
        n = next(_serial) % 250 + 1
        tag = f'cdpc{os.getpid() % 100000}x{n}'
        self.crane, self.operator, self.switch = f'{tag}_crane', f'{tag}_op', f'{tag}_sw'
        self.veth = {self.crane: f'c{tag}'[:15], self.operator: f'o{tag}'[:15]}
        self.port = {self.crane: f'sc{tag}'[:15], self.operator: f'so{tag}'[:15]}
        self.address = {self.crane: f'10.{k}.{n}.1', self.operator: f'10.{k}.{n}.2'}
        self.can_group = can_group

    def __enter__(self):
        try:
            for ns in (self.crane, self.operator, self.switch):
                _ip('netns', 'add', ns)
            sw = self.switch
            _ip('-n', sw, 'link', 'add', 'br0', 'type', 'bridge', 'mcast_snooping', '0')
            for ns in (self.crane, self.operator):
                dev, port = self.veth[ns], self.port[ns]
                _ip('link', 'add', dev, 'type', 'veth', 'peer', 'name', port)
                _ip('link', 'set', dev, 'netns', ns)
                _ip('link', 'set', port, 'netns', sw)
                _ip('-n', sw, 'link', 'set', port, 'master', 'br0')
                _ip('-n', sw, 'link', 'set', port, 'up')
                _ip('-n', ns, 'addr', 'add', f'{self.address[ns]}/24', 'dev', dev)
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
                _ip('-n', ns, 'link', 'set', dev, 'up')
                _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
            _ip('-n', sw, 'link', 'set', 'br0', 'up')
            _ip('-n', self.crane, 'link', 'set', 'lo', 'multicast', 'on')
            _ip('-n', self.crane, 'route', 'add', self.can_group, 'dev', 'lo')
        except (OSError, subprocess.CalledProcessError) as err:
            self.__exit__(None, None, None)
            why = getattr(err, 'stderr', '') or str(err)
            raise HostsUnavailable(f'cannot make two network namespaces here: {why.strip()}')
        return self

    def __exit__(self, *exc):
        for ns in (self.crane, self.operator, self.switch):   # the veths go with them
            _ip('netns', 'del', ns, check=False)
        return False

    def link(self, up):
        """Cut the link (the switch's ports down: no frame crosses, each host's end loses its
        carrier) or mend it."""
        for ns in (self.crane, self.operator):
            _ip('-n', self.switch, 'link', 'set', self.port[ns], 'up' if up else 'down')

    def env(self):
        """The environment of a process on either host: DDS over the link, as two lab PCs."""
        env = os.environ.copy()
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = PROFILE      # every process of either host
        env.pop('ROS_STATIC_PEERS', None)
        return env


def clock_ahead(env, seconds):
    """``env`` for a process whose wall clock runs ``seconds`` ahead of the machine's.

    Network namespaces share the machine's clock; libfaketime (LD_PRELOAD, the PyPI wheel's
    library) shifts a process's CLOCK_REALTIME, its monotonic clock left alone, as a host whose
    clock is off would be. Raises HostsUnavailable without it.
    """
    spec = importlib.util.find_spec('libfaketime')
    lib = None if spec is None else os.path.join(spec.submodule_search_locations[0], 'vendor',
                                                 'libfaketime', 'src', 'libfaketime.so.1')
    if lib is None or not os.path.exists(lib):
        raise HostsUnavailable('libfaketime is not installed (requirements.txt)')
    return dict(env, LD_PRELOAD=lib, FAKETIME=f'{seconds:+g}s', DONT_FAKE_MONOTONIC='1')
