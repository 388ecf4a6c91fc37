# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Fill every field of a ROS message from a seed; serve all cdpc_interfaces services with it.

``python test/helpers/interface_roundtrip.py serve`` runs a node that answers every service type
with ``fill(Response, seed)``, where the seed is the request's first float field, and says in the
response's ``message`` whether the request arrived equal to ``fill(Request, seed)``.
"""

import sys

import numpy as np

SERVICES = ('DistributeTensions', 'ComputeInclination', 'ComputeWorkspace', 'MoveTo',
            'PickAndPlace')


def _value(kind, seed, i):
    base = kind.split('[')[0].split('<')[0]
    if kind.startswith('sequence<') or '[' in kind:
        n = int(kind.split('[')[1].rstrip(']')) if '[' in kind else 3 + i % 4
        inner = kind[len('sequence<'):-1] if kind.startswith('sequence<') else base
        return [_value(inner, seed, i * 7 + j) for j in range(n)]
    if base in ('double', 'float'):
        return float(seed) + 0.25 * i + 0.125
    if base == 'boolean':
        return bool((int(seed) + i) % 2)
    if base == 'string':
        return f's{seed}-{i}'
    if base.startswith('int') or base.startswith('uint'):
        return int(seed) + i
    raise TypeError(base)


def fill(msg, seed):
    """Set every field of msg from seed (nested messages included); return msg."""
    for i, (name, kind) in enumerate(msg.get_fields_and_field_types().items()):
        if '/' in kind:  # nested message type, e.g. geometry_msgs/Point
            fill(getattr(msg, name), seed + 100 * (i + 1))
            continue
        setattr(msg, name, _value(kind, seed, i))
    return msg


def first_float(msg):
    """Return the first float field's value (the seed the client used)."""
    for name, kind in msg.get_fields_and_field_types().items():
        if kind == 'double':
            return getattr(msg, name)
        if '/' in kind:
            return first_float(getattr(msg, name)) - 100
    raise TypeError('no float field')


def diff(a, b, prefix=''):
    """Names of the fields where two messages differ."""
    out = []
    for name, kind in a.get_fields_and_field_types().items():
        va, vb = getattr(a, name), getattr(b, name)
        if '/' in kind:
            out += diff(va, vb, prefix + name + '.')
        elif not np.array_equal(np.asarray(va), np.asarray(vb)):
            out.append(prefix + name)
    return out


def seed_of(request):
    """Undo the fill formula on the first float field."""
    return round(first_float(request) - 0.125)


def serve():
    """Serve every cdpc_interfaces service type until interrupted."""
    import rclpy

    import cdpc_interfaces.srv as srv
    from cdpc_ros.ros.spin import run

    def make(kind):
        def cb(request, response):
            seed = seed_of(request)
            bad = diff(request, fill(kind.Request(), seed))
            fill(response, seed)
            response.message = 'request ok' if not bad else f'request mismatch: {bad}'
            return response
        return cb

    def node_factory():
        node = rclpy.create_node('interface_roundtrip_server')
        for name in SERVICES:
            kind = getattr(srv, name)
            node.create_service(kind, f'roundtrip/{name}', make(kind))
        print('ready', flush=True)
        return node

    run(node_factory)


if __name__ == '__main__':
    if sys.argv[1:] == ['serve']:
        serve()
