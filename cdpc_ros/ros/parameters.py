# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Parameters on a node: one table mechanism for every node, the crane read from its table.

A node's parameters are a table of rows ``(name, default, description, descriptor options)``
(:func:`descriptor`'s keywords: ``read_only``, ``low``, ``high``, ``integer``, ``values``,
``dynamic``, ``effect``: when a change takes effect, which every writable row must say);
:func:`declare_table` declares them with their descriptors, which ``ros2 param describe`` shows
and scripts/generated_docs.py turns into docs/parameters.md. The crane's table is made from
cdpc_ros.model.params.PARAMETERS with config/crane.yaml's values as defaults.
"""

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType

from cdpc_ros.model.workspace import check_max_payload
from cdpc_ros.model.params import CraneParams, load_yaml, OPTIONAL, PARAMETERS, PER_WINCH
from cdpc_ros.paths import config_path


_POSITIVE = {'geometry.loop_drum_radius', 'geometry.hoist_drum_radius', 'geometry.gear_ratio',
             'platform.mass', 'winches.drum_radius', 'winches.max_velocity',
             'winches.max_acceleration'}


#: How additional_constraints tells when a change takes effect (``ros2 param describe``).
EFFECT = 'a change takes effect: '


def descriptor(description, read_only=False, low=None, high=None, integer=False, values=None,
               dynamic=False, effect=None):
    """Build a ParameterDescriptor with an optional range (and the allowed values in the text).

    ``dynamic``: the parameter may be given as a number or as an array (dynamic typing).
    ``effect``: when a change (``ros2 param set``) takes effect, in additional_constraints;
    required unless ``read_only`` (read at start).

    Raises
    ------
    ValueError
        A writable parameter that does not say when a change takes effect.
    """
    if not read_only and not effect:
        raise ValueError(f'a writable parameter must say when a change takes effect: '
                         f'{description!r}')
    d = ParameterDescriptor(description=description, read_only=read_only,
                            dynamic_typing=dynamic)
    constraints = ['one of: ' + ', '.join(values)] if values else []
    if effect:
        constraints.append(EFFECT + effect)
    d.additional_constraints = '; '.join(constraints)
    if low is not None or high is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(-1e300 if low is None else low),
                to_value=float(1e300 if high is None else high), step=0.0)]
    return d


def declare_table(node, table, types=None):
    """Declare every row of a parameter table on ``node``; return {name: value}.

    ``types``: {name: ParameterType} for rows whose default does not tell the type (an array of
    floats written as integers, an empty array).
    """
    values = {}
    for name, default, text, extra in table:
        d = descriptor(text, **extra)
        if types and name in types:
            d.type = types[name]
        values[name] = node.declare_parameter(name, default, d).value
    return values


def crane_table():
    """Return the crane's parameter table (read-only rows) and its types.

    Defaults are the shipped config/crane.yaml's values.
    """
    defaults = load_yaml(config_path()).to_parameters()
    rows, types = [], {}
    for name, (length, doc) in PARAMETERS.items():
        value = defaults[name]
        if length is None:
            rows.append((name, float(value), doc,
                         dict(read_only=True, low=0.0 if name in _POSITIVE else None)))
            types[name] = ParameterType.PARAMETER_DOUBLE
        elif name in PER_WINCH:     # one number, or one per winch
            text = f'{doc}; {length} values, or one for all'
            rows.append((name, [float(v) for v in value], text,
                         dict(read_only=True, dynamic=True)))
        elif name in OPTIONAL:      # an empty array (rclpy types it as bytes) or the values
            rows.append((name, [float(v) for v in value], f'{doc}; {length} values or none',
                         dict(read_only=True, dynamic=True)))
        else:
            rows.append((name, [float(v) for v in value], f'{doc}; {length} values',
                         dict(read_only=True)))
            types[name] = ParameterType.PARAMETER_DOUBLE_ARRAY
    return rows, types


def declare_crane_parameters(node):
    """Declare every crane parameter (read-only, described) and build the crane from them.

    Defaults are the shipped config/crane.yaml; a ``--params-file`` overrides them.

    Raises
    ------
    ValueError
        If the parameters do not describe a physical crane (the message names the parameter).
    """
    crane = CraneParams.from_parameters(declare_table(node, *crane_table()))
    check_max_payload(crane)
    return crane
