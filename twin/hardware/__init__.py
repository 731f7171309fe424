"""Servo hardware: joint map, DYNAMIXEL bus, HardwareSystem, safety; sim/ is a simulated bus."""
