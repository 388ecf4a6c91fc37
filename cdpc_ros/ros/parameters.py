# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""Crane parameters on a node: descriptors with ranges, the crane read from them."""

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType

from cdpc_ros.model.workspace import check_max_payload
from cdpc_ros.model.params import CraneParams, load_yaml, PARAMETERS
from cdpc_ros.paths import config_path


_POSITIVE = {'geometry.loop_drum_radius', 'geometry.hoist_drum_radius', 'geometry.gear_ratio',
             'platform.mass', 'winches.drum_radius', 'winches.max_velocity',
             'winches.max_acceleration'}


def descriptor(description, read_only=False, low=None, high=None, integer=False, values=None):
    """Build a ParameterDescriptor with an optional range (and the allowed values in the text)."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if values:
        d.additional_constraints = 'one of: ' + ', '.join(values)
    if low is not None or high is not None:
        if integer:
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(-1e300 if low is None else low),
                to_value=float(1e300 if high is None else high), step=0.0)]
    return d


def declare_crane_parameters(node):
    """Declare every crane parameter (read-only, described) and build the crane from them.

    Defaults are the shipped config/crane.yaml; a ``--params-file`` overrides them.

    Raises
    ------
    ValueError
        If the parameters do not describe a physical crane (the message names the parameter).
    """
    defaults = load_yaml(config_path()).to_parameters()
    values = {}
    for name, (length, doc) in PARAMETERS.items():
        value = defaults[name]
        if length is None:
            d = descriptor(doc, read_only=True, low=0.0 if name in _POSITIVE else None)
            d.type = ParameterType.PARAMETER_DOUBLE
            value = float(value)
        else:
            d = descriptor(f'{doc}; {length} values', read_only=True)
            d.type = ParameterType.PARAMETER_DOUBLE_ARRAY
            value = [float(v) for v in value]
        values[name] = node.declare_parameter(name, value, d).value
    crane = CraneParams.from_parameters(values)
    check_max_payload(crane)
    return crane
