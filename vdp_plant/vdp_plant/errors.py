"""The project's two kinds of failure, told apart by their exit codes.

ParameterError: bad input, found before anything starts (exit 2).
RunError: a run that could not be carried out: a missing executable, no free ROS
domain, a peer that does not answer (exit 1).
Both print as one line that names what went wrong.
"""


class VdpError(Exception):
    """Base of the project's errors; str() is the one-line message."""

    exit_code = 1


class ParameterError(VdpError, ValueError):
    """A parameter value that is not allowed; str() names the parameter and what is."""

    exit_code = 2


class RunError(VdpError, RuntimeError):
    """A failure at run time; str() says its cause."""

    exit_code = 1
