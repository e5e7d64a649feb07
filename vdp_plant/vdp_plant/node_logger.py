"""The loop nodes' logger: rclpy's, with its caller found from the frames alone.

rclpy's RcutilsLogger finds the code that logs a line with inspect.getframeinfo, five times
a line, each a realpath of a source file (an lstat a path component) and a look through
sys.modules: ~0.5 ms a line.  A direct run logs 7 lines in ~100 ms, so 3% of it went
there.  This logger hands rcutils the same name, severity, message, function, file and
line, found by walking the frames past rclpy's own logging code; a line with one of
rclpy's filters (once, throttle, skip_first) or another logger name goes through
rclpy's own path, whose filters keep their state by caller.
"""

import os
import sys

import rclpy.logging
from rclpy.impl import rcutils_logger
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.impl.logging_severity import LoggingSeverity

# The files whose frames are rclpy's logging, not its caller (rclpy's _find_caller skips
# the same two).
_RCLPY_LOGGING_FILES = frozenset({rcutils_logger.__file__, rclpy.logging.__file__})
# rclpy's own path skips this file's frames too: the list is there for third parties.
rcutils_logger._internal_callers.append(os.path.realpath(__file__))


class NodeLogger(rcutils_logger.RcutilsLogger):
    """RcutilsLogger whose plain lines cost ~0.07 ms, not ~0.5 (writing the line included)."""

    def log(self, message, severity, **kwargs) -> bool:
        if kwargs:
            return super().log(message, severity, **kwargs)
        if not self.is_enabled_for(severity):
            return False
        frame = sys._getframe(1)
        while frame.f_code.co_filename in _RCLPY_LOGGING_FILES:
            frame = frame.f_back
        _rclpy.rclpy_logging_rcutils_log(
            LoggingSeverity(severity), self.name, message, frame.f_code.co_name,
            os.path.abspath(frame.f_code.co_filename), frame.f_lineno)
        return True
