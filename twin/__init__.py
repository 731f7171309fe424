"""twin: a digital-twin controller for robot arms built from DYNAMIXEL servos."""

__version__ = "0.1.0"

from twin.report import report_to_stderr

report_to_stderr()
