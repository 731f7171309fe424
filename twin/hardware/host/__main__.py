"""python -m twin.hardware.host FD: the arm host process, serving its parent on socket FD.

Run as the package's module, so the channel's classes pickle under their own names
(twin.hardware.host.channel), not __main__'s."""

from twin.hardware.host.server import main

if __name__ == "__main__":
    main()
