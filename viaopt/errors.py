"""Exceptions shared by all packages.  Each carries a message that names what is wrong."""


class ViaoptError(Exception):
    """Base class of every error viaopt raises on purpose."""


class InputError(ViaoptError, ValueError):
    """Bad input (a file, a value, a flag): the CLI prints it and exits with code 2 (a ValueError too)."""


class RobotFileError(InputError):
    """A robot drive file or URDF is invalid; the message names file, field and value."""


class LimitError(InputError):
    """A target or a pose violates a robot limit; the message names the axis, value and limit."""


class PlanningError(ViaoptError):
    """A motion cannot be planned within the robot's limits (e.g. static torque too high)."""


class ProfileLimitError(PlanningError):
    """A motion profile's distance or limit is no usable number after the overrides and the normalization
    (zero, subnormal, overflowing or NaN), or the profile would last longer than any plan: the message
    names the axis (when the caller knows it) and the limit."""
