"""A node parameter declared once: its default (which gives its ROS type) and what it means.
The nodes declare their parameters from such tables, and the launcher's parameter
catalogue (vdp_bringup/launcher/params_file.py) reads the same tables for their names and
types, so the two cannot drift apart.  Without rclpy."""

from dataclasses import dataclass
from typing import Any

# The ROS parameter type of a default value, for parameter files and their checks.
ROS_TYPES = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}


@dataclass(frozen=True)
class Parameter:
    """A node parameter: its default (which gives its ROS type) and what it means."""

    default: Any
    description: str

    def ros_type(self) -> str:
        return ros_type(self.default)


def ros_type(default: Any) -> str:
    """The ROS parameter type of `default`: 'double' for 1.0, 'integer[]' for [1, 2]."""
    if isinstance(default, (list, tuple)):
        items = {ROS_TYPES.get(type(item)) for item in default}
        if len(items) != 1 or None in items:
            raise TypeError('a list default must hold items of one type')
        return f'{items.pop()}[]'
    if type(default) not in ROS_TYPES:
        raise TypeError(f'default {default!r}: must be bool, int, float, str or a '
                        'list of one of them')
    return ROS_TYPES[type(default)]


def parameter_types(parameters: dict[str, Parameter]) -> dict[str, str]:
    """{name: ROS type} of a table of parameters."""
    return {name: parameter.ros_type() for name, parameter in parameters.items()}


# Declared by every node that watches the plant (the controllers and the recorder).
PLANT_TIMEOUT = {'plant_timeout': Parameter(
    6.0, "wall seconds without a state from the plant before giving up (longer than the "
    "plant's step_timeout)")}
