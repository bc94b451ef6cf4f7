"""Declared node parameters: each with a descriptor (description, type, inclusive range, read-only
for the restart-only ones), so ``ros2 param describe`` and rclpy's range check work."""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.parameter import Parameter

from ..core.errors import InputError

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def declare(node, name: str, default, description: str, *, low=None, high=None,
            read_only: bool = False, array_of=None):
    """Declare parameter ``name`` with a descriptor (description, type, inclusive range
    [low, high] for numbers, read_only for restart-only parameters) and return its value.
    ``array_of`` = float/int/str declares an array parameter of that element type. A double
    parameter's start-up override may be written as an integer (``publish_rate_hz:=200``)."""
    if array_of is not None:
        ptype = {float: ParameterType.PARAMETER_DOUBLE_ARRAY, int: ParameterType.PARAMETER_INTEGER_ARRAY,
                 str: ParameterType.PARAMETER_STRING_ARRAY}[array_of]
    else:
        ptype = _TYPES[type(default)]
    d = ParameterDescriptor(name=name, type=ptype, description=description, read_only=read_only)
    _integer_override_as_double(node, name, ptype)
    if low is not None or high is not None:
        if ptype in (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY):
            d.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
        else:
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        d.additional_constraints = f"in [{low}, {high}]"
    return node.declare_parameter(name, default, d).value


def _integer_override_as_double(node, name: str, ptype: int) -> None:
    """A start-up override of a double (array) parameter written as an integer (``-p
    publish_rate_hz:=200``, ``mesh_rate_hz: 0`` in a YAML file) is taken as that number: rclpy
    would reject it ("expecting type 'DOUBLE'") although the value is exact."""
    given = node._parameter_overrides.get(name)
    if given is None:
        return
    if ptype == ParameterType.PARAMETER_DOUBLE and given.type_ == Parameter.Type.INTEGER:
        node._parameter_overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(given.value))
    elif ptype == ParameterType.PARAMETER_DOUBLE_ARRAY and given.type_ == Parameter.Type.INTEGER_ARRAY:
        node._parameter_overrides[name] = Parameter(name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in given.value])


def check_overrides(node) -> None:
    """Raise InputError naming every parameter override of ``node`` (``-p name:=v``, a
    ``--params-file`` block that applies to it — its own name, a ``/**`` or ``/**/name``
    wildcard — or a constructor override) that names no declared parameter: rclpy would drop it
    silently, e.g. a misspelt ``publish_rate:=1000``. Called once the node has declared all its
    parameters (``run_node`` does, after construction)."""
    unknown = sorted(set(node._parameter_overrides) - set(node._parameters))
    if unknown:
        declared = ", ".join(sorted(node._parameters))
        raise InputError(unknown[0] if len(unknown) == 1 else ", ".join(unknown),
                         f"no such parameter of {node.get_fully_qualified_name()} (declared: {declared})")
