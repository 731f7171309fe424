"""The DYNAMIXEL wire: control tables as data, error names, the Protocol 2.0 packet codec,
Sync Read and Fast Sync Read, the serial port and its lock, and the bus (set-up through
dynamixel-sdk, the control cycle on its own packets)."""
