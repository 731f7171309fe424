"""twin: a digital-twin controller for robot arms built from DYNAMIXEL servos."""

__version__ = "0.1.0"
