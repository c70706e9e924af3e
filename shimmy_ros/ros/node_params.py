"""The node's ROS parameters: declarations (description, range, read-only) in one table.

``gear.<name>`` mirrors every field of :class:`GearParameters` (defaults from ``gear_file``);
they, the velocity source and the disturbance can change at run time and are validated as a
whole before anything is applied. Everything structural (rates, modes, runway, recording
directory) is read-only after start.

As ROS users type them: an integer where a double is declared (``-p publish_rate_hz:=200``,
``publish_rate_hz: 200`` in a params file, ``ros2 param set ... 20``) is taken as that
double, at start-up and at run time. Any other override rclpy refuses (a string, a double
for an integer, a value out of the declared range, NaN) stops the start with one line that
names the parameter, the value and what is allowed (:class:`StartupError`).
"""

import math
from typing import Any, Dict, Optional

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.exceptions import (
    InvalidParameterTypeException, InvalidParameterValueException, ParameterException)
from rclpy.parameter import Parameter

from shimmy_ros.core import plants
from shimmy_ros.core.errors import ShimmyError
from shimmy_ros.core.run.settings import NODE_PARAMS

#: Names rclpy itself declares, and the prefix of its QoS override parameters.
ROS_OWN = ('use_sim_time', 'start_type_description_service')
QOS_PREFIX = 'qos_overrides.'


class StartupError(ShimmyError, ValueError):
    """The node cannot start with the given parameters."""


def _descriptor(name: str, description: str, read_only: bool, limits, value,
                choices=None) -> ParameterDescriptor:
    text = description + (f" (one of: {', '.join(choices)})" if choices else '')
    d = ParameterDescriptor(name=name, description=text, read_only=read_only)
    if limits is not None and isinstance(value, bool) is False:
        if isinstance(value, int):
            d.integer_range = [IntegerRange(from_value=int(limits[0]), to_value=int(limits[1]),
                                            step=0)]
        elif isinstance(value, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(limits[0]),
                                                         to_value=float(limits[1]), step=0.0)]
    return d


def _kind_word(value: Any) -> str:
    if isinstance(value, bool):
        return 'true or false'
    if isinstance(value, int):
        return 'an integer'
    if isinstance(value, float):
        return 'a number (a double)'
    if isinstance(value, str):
        return 'a string'
    return 'a list'


def _shown(value: Any) -> str:
    """A value as a user typed it, capped in length."""
    if isinstance(value, str):
        text = repr(value)
        kind = 'the string '
    else:
        text = str(value).lower() if isinstance(value, (bool, float)) else str(value)
        kind = {bool: 'the boolean ', int: 'the integer ', float: ''}.get(type(value), '')
    if len(text) > 80:
        text = text[:77] + '...'
    return kind + text


def as_declared(default: Any, parameter: Parameter) -> Parameter:
    """``parameter`` converted to the declared type when that is lossless (int -> double)."""
    if isinstance(default, float) and parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    return parameter


def _declare(node, name: str, default: Any, descriptor: ParameterDescriptor) -> Any:
    """Declare one parameter (override converted as :func:`as_declared`); its value."""
    overrides = node._parameter_overrides     # the node's own -p / params-file overrides
    override = overrides.get(name)
    if override is not None:
        overrides[name] = as_declared(default, override)
        value = overrides[name].value
    else:
        value = default
    try:
        return node.declare_parameter(name, default, descriptor).value
    except InvalidParameterTypeException:
        raise StartupError(f'parameter {name} must be {_kind_word(default)}, got '
                           f'{_shown(value)}') from None
    except InvalidParameterValueException:
        raise StartupError(f'parameter {name} = {_shown(value)} is not allowed: '
                           f'{_allowed(descriptor, default)}') from None
    except ParameterException as exc:
        raise StartupError(f'parameter {name}: {exc}') from None


def _allowed(descriptor: ParameterDescriptor, default: Any) -> str:
    if descriptor.floating_point_range:
        r = descriptor.floating_point_range[0]
        return f'it must be a finite number in [{r.from_value:g}, {r.to_value:g}]'
    if descriptor.integer_range:
        r = descriptor.integer_range[0]
        return f'it must be an integer in [{r.from_value}, {r.to_value}]'
    return f'it must be {_kind_word(default)}'


def declare_node_params(node, table=NODE_PARAMS) -> Dict[str, Any]:
    """Declare the node parameters; return their values (overrides from the launch applied).

    ``table``: the NodeParam list (gear_sim's by default). Raises StartupError (one line)
    for an override rclpy refuses.
    """
    values = {}
    for p in table:
        d = _descriptor(p.name, p.description, p.read_only, p.limits, p.default, p.choices)
        values[p.name] = _declare(node, p.name, p.default, d)
        if p.choices and values[p.name] not in p.choices:
            raise StartupError(f'parameter {p.name} must be one of {", ".join(p.choices)}, '
                               f'got {_shown(values[p.name])}')
        if isinstance(values[p.name], float) and not math.isfinite(values[p.name]):
            raise StartupError(f'parameter {p.name} must be finite, got {values[p.name]}')
    return values


def declare_gear_params(node, defaults: Dict[str, Any], plant=None) -> Dict[str, Any]:
    """Declare ``gear.<name>`` for every parameter of the plant; return their values.

    ``plant``: the run's plant (:mod:`shimmy_ros.core.plants`; None: the default one).
    """
    plant = plant or plants.get(plants.DEFAULT_PLANT)
    values = {}
    for name in plant.parameters():
        text, accepted = plant.describe_parameter(name)
        d = ParameterDescriptor(name=f'gear.{name}', read_only=False, description=text)
        if accepted is not None:       # the range the model is analysed over
            lo, hi = accepted
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
        override = node._parameter_overrides.get(f'gear.{name}')
        if override is not None and isinstance(override.value, (int, float)):
            try:            # the gear's own line (what is physical) before rclpy's range line
                plant.check_value(name, override.value)
            except ShimmyError as exc:
                raise StartupError(f'parameter gear.{name}: {exc}') from None
        values[name] = _declare(node, f'gear.{name}', defaults[name], d)
    return values


def gear_value_refusal(parameter_list, plant=None) -> Optional[SetParametersResult]:
    """A refusal of the first numeric ``gear.*`` value the gear does not accept, else None.

    Checked before rclpy's descriptor checks, so that the line says what is physical (the
    constraint and the range the model is analysed over), not only the range.
    """
    plant = plant or plants.get(plants.DEFAULT_PLANT)
    known = plant.parameters()
    for parameter in parameter_list:
        name = parameter.name[len('gear.'):] if parameter.name.startswith('gear.') else None
        if name not in known or isinstance(parameter.value, bool) or \
                not isinstance(parameter.value, (int, float)):
            continue
        try:
            plant.check_value(name, parameter.value)
        except ShimmyError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    return None


def ignored_overrides(node) -> Dict[str, Any]:
    """Overrides given to the node for parameters it does not declare (typos, mostly)."""
    return {name: p.value for name, p in node._parameter_overrides.items()
            if not node.has_parameter(name) and name not in ROS_OWN
            and not name.startswith(QOS_PREFIX)}


def warn_ignored_overrides(node, program: str) -> None:
    """Log each parameter override the node does not declare, with the closest name."""
    for name, value in ignored_overrides(node).items():
        near = closest_name(node, name)
        node.get_logger().warning(f'ignored parameter {name} = {value!r}: {program} has no '
                                  f'such parameter' + (f' (did you mean {near}?)' if near
                                                       else ''))


def closest_name(node, name: str) -> Optional[str]:
    """The declared parameter closest to ``name`` (for 'did you mean')."""
    import difflib
    names = [n for n in node._parameters if n not in ROS_OWN]
    found = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
    return found[0] if found else None


def undeclared_refusal(node, program: str, parameter_list) -> Optional[SetParametersResult]:
    """A refusal naming the first undeclared parameter of a set, with the closest name.

    rclpy's own answer is ``Invalid access to undeclared parameter(s): []``; this says which
    name and what was probably meant, at run time as at start-up. None when all are declared.
    """
    for parameter in parameter_list:
        if not node.has_parameter(parameter.name):
            name = parameter.name if len(parameter.name) <= 80 else parameter.name[:77] + '...'
            near = closest_name(node, parameter.name[:200])
            hint = f' (did you mean {near}?)' if near else ''
            return SetParametersResult(successful=False,
                                       reason=f'{program} has no parameter {name}{hint}')
    return None


def rejection_kind(node, parameter: Parameter, reason: str) -> str:
    """The kind of a refused parameter change, for the rejection counts.

    ``parameter_undeclared``, ``parameter_read_only``, ``parameter_type``,
    ``parameter_range`` (rclpy's descriptor checks) or ``parameter_invalid`` (the node's
    own validation: a non-physical gear, an unknown choice).
    """
    if not node.has_parameter(parameter.name):
        return 'parameter_undeclared'
    descriptor = node.describe_parameter(parameter.name)
    if descriptor.read_only or parameter.name in ROS_OWN:
        return 'parameter_read_only'
    if parameter.type_ != Parameter.Type.NOT_SET and \
            parameter.type_.value != descriptor.type and not descriptor.dynamic_typing:
        return 'parameter_type'
    if parameter.type_ == Parameter.Type.NOT_SET:
        return 'parameter_type'
    if descriptor.floating_point_range or descriptor.integer_range:
        if 'range' in reason or 'step' in reason:
            return 'parameter_range'
    return 'parameter_invalid'
