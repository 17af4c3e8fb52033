"""A node's parameters: declared with descriptors (type, range, description) from the
tables of ``uvg_ros.ros.node_params`` and their values checked; ``wait_for_subscribers``
entries; data files a parameter names; parameter files checked for unknown names.
"""

from __future__ import annotations

from pathlib import Path

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.parameter import Parameter

from uvg_ros.errors import ParameterError
from uvg_ros.ros import compat
from uvg_ros.ros.node_params import (
    NODES,
    Param,
    read_params_file,
    resolve_data_file,
    spec,
)

_TYPES = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
          "double": ParameterType.PARAMETER_DOUBLE, "string": ParameterType.PARAMETER_STRING,
          "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
          "string_array": ParameterType.PARAMETER_STRING_ARRAY}
_PARAM_TYPES = {"bool": Parameter.Type.BOOL, "int": Parameter.Type.INTEGER,
                "double": Parameter.Type.DOUBLE, "string": Parameter.Type.STRING,
                "double_array": Parameter.Type.DOUBLE_ARRAY,
                "string_array": Parameter.Type.STRING_ARRAY}


def _descriptor(param: Param) -> ParameterDescriptor:
    notes = []
    if param.choices:
        notes.append(f"one of: {', '.join(param.choices)}")
    if param.lengths:
        notes.append(f"entries: {' or '.join(map(str, param.lengths))}")
    if param.range and param.kind == "double_array":
        notes.append(f"each in [{param.range[0]:g}, {param.range[1]:g}]")
    desc = ParameterDescriptor(name=param.name, type=_TYPES[param.kind],
                               description=param.description,
                               additional_constraints="; ".join(notes), read_only=True)
    if param.range and param.kind == "double":
        desc.floating_point_range = [FloatingPointRange(from_value=float(param.range[0]),
                                                        to_value=float(param.range[1]))]
    if param.range and param.kind == "int":
        desc.integer_range = [IntegerRange(from_value=int(param.range[0]),
                                           to_value=int(param.range[1]))]
    return desc


def declare(node, params) -> dict:
    """Declare ``params`` on ``node`` with descriptors; their values, checked.

    Raises ParameterError naming the parameter (wrong type, out of range, bad choice
    or array length)."""
    values = {}
    where = f"{node.get_name()}: "
    for param in params:
        empty = isinstance(param.default, list) and not param.default
        default = _PARAM_TYPES[param.kind] if empty else param.default
        try:
            node.declare_parameter(param.name, default, _descriptor(param))
        except (InvalidParameterTypeException, InvalidParameterValueException) as err:
            given = compat.parameter_override(node, param.name)
            if given is not None:
                param.check(given.value, where)  # raises with our wording
            raise ParameterError(f"{where}parameter '{param.name}': {err}") from None
        try:
            value = node.get_parameter(param.name).value
        except ParameterUninitializedException:
            value = []
        values[param.name] = param.check(list(value) if param.kind.endswith("array")
                                         else value, where)
    return values


def parse_wait_for(node_name: str, entries, publishers) -> list:
    """``wait_for_subscribers`` entries ('/topic=N') as [(publisher, N)], the publishers
    being the node's own; ParameterError naming the entry otherwise."""
    pubs = {p.topic_name: p for p in publishers}
    out = []
    for entry in entries:
        topic, _, count = entry.partition("=")
        if topic not in pubs or not count.isdigit():
            raise ParameterError(f"{node_name}: parameter 'wait_for_subscribers': {entry!r} "
                                 f"must be '/topic=N' with a topic of {', '.join(pubs)}")
        out.append((pubs[topic], int(count)))
    return out


def subscribers_ready(wait_for) -> bool:
    """Whether each (publisher, N) of ``parse_wait_for`` has matched N subscriptions."""
    return all(pub.get_subscription_count() >= need for pub, need in wait_for)


def data_file(node_name: str, value: str, param: str) -> Path:
    """A file named by a parameter (see node_params.resolve_data_file), or ParameterError."""
    try:
        return resolve_data_file(value)
    except ParameterError as err:
        raise ParameterError(f"{node_name}: parameter '{param}': {err}") from None


def check_params_files(node_name: str, argv: list[str]):
    """Every ``--params-file`` in ``argv`` exists and is a parameter file whose section
    for this node names only its parameters (rcl would ignore a typo silently)."""
    known = spec(node_name) if node_name in NODES else None
    args = list(argv)
    for i, arg in enumerate(args):
        if arg != "--params-file":
            continue
        if i + 1 >= len(args):
            raise ParameterError("--params-file needs a file name")
        sections = read_params_file(args[i + 1])
        for section, values in sections.items():
            if section.split("/")[-1] != node_name or known is None:
                continue
            for key in values:
                if key not in known and key != "use_sim_time":
                    raise ParameterError(f"{args[i + 1]}: {node_name}: '{key}' is not a "
                                         f"parameter of {node_name} "
                                         f"(known: {', '.join(sorted(known))})")
