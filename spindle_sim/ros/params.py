"""ParameterDescriptors of the node's parameters, from the rclpy-free spec table.

rclpy enforces what a descriptor can say (type, read-only, floating-point and integer ranges);
:func:`spindle_sim.engine.settings.validate`, run by the node's on-set callback, checks what it
cannot: choices (also listed in ``additional_constraints``), whole-number ratios, the clearance
staying open under thermal growth at the current and the target speed.
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ..engine.settings import DOUBLE, INTEGER, Spec


def descriptor(spec: Spec) -> ParameterDescriptor:
    """ParameterDescriptor with the unit in the description and the range attached."""
    unit = f' [{spec.unit}]' if spec.unit and spec.unit != '1' else ''
    text = spec.description + unit
    if spec.read_only:
        text += ' (read-only: set at start-up)'
    d = ParameterDescriptor(name=spec.name, description=text, read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if spec.kind == DOUBLE and spec.low is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                     to_value=float(spec.high), step=0.0)]
    elif spec.kind == INTEGER and spec.low is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    return d


__all__ = ['descriptor']
