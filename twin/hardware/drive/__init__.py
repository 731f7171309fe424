"""What a drive cycle does, independent of the wire: modes and states, goals from a clip
or a pose, limits and the ramp, tracking, the watchdog, the worker thread and the exit
policy. The bus it drives is a ServoBus (twin.hardware.dxl.servo_bus)."""
