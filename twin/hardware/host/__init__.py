"""The arm host: the bus loop in its own process, and the client that talks to it.

A renderer in the same interpreter stalls a bus thread (every long frame holds the GIL), so
the viewer, `twin drive`, `mirror`, `record` and the demo run the HardwareSystem (sampling
of the clock-driven target, joint mapping, safety, the bus) in a child process, the arm
host, and talk to it through a small typed channel:

- in, on a multiprocessing pipe: commands (Cmd: start, mode, recover, emergency stop,
  stop, bind a skeleton) answered by id, and what drive plays (a clip with its playhead,
  speed and loop, sent once per clip version, or a pose target), not answered;
- out, in shared memory written after every cycle under a sequence lock: mode, state,
  fault text, cycle counts and rates, goals, present positions, tracking error, and a ring
  of the last cycles (what a recorder needs, per cycle).

Both processes read time.perf_counter (CLOCK_MONOTONIC, one clock for the whole machine),
so a clip's playhead published by one is the same instant in the other.

The host owns the port, the limits, the watchdog and on_exit: when its parent disappears
(the pipe reaches end of file, or the parent's pid changes) it applies on_exit and ends;
Ctrl-C reaches the parent only (the host ignores SIGINT; the parent's emergency stop goes
through the channel). SIGTERM to the host is the same as its parent disappearing.

ArmHostClient has HardwareSystem's interface (start, stop, set_mode, emergency_stop,
recover, play, set_pose, update as an ECS system at order 60, and the same attributes).
The in-process HardwareSystem stays for tests and the library API.

The package: channel (the messages between the two processes), status (the shared status
block and its reader), server (the host process: host_main), client (ArmHostClient,
make_hardware); `python -m twin.hardware.host FD` starts the host (__main__).
"""

from twin.hardware.host.channel import Cmd, HostSpec, Play, PoseTarget, Reply, Request
from twin.hardware.host.client import ArmHostClient, make_hardware
from twin.hardware.host.status import RING, CycleRecord, StatusBlock

__all__ = [
    "ArmHostClient",
    "Cmd",
    "CycleRecord",
    "HostSpec",
    "Play",
    "PoseTarget",
    "RING",
    "Reply",
    "Request",
    "StatusBlock",
    "make_hardware",
]
