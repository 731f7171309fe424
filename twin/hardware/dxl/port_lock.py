"""One program per serial port: an advisory lock file and TIOCEXCL, as serial tools do.

Two programs on one servo bus interleave packets: a `twin scan` beside a running
`twin drive` kills the drive, a `twin mirror` turns its torque off. Before the port is
opened, :class:`PortLock` takes the lock file ``LCK..<device>`` in /run/lock (the
FHS lock folder minicom and picocom use; the user's runtime folder or the temp folder
where that is not writable), holding an flock on it and writing the owner's PID (the
UUCP layout: ten digits and a newline) and its command. A second twin is refused with
the owner's PID and command; a lock left by a process that died is taken over (its
flock went with it; a PID file of another tool counts while that PID lives). Once the
port is open, :func:`make_exclusive` sets TIOCEXCL on it: the kernel then refuses any
other open of the device, by any program (except root's).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import sys
import tempfile
import termios
from pathlib import Path

from twin.errors import HardwareError

LOCK_DIRS = ("/run/lock", "/var/lock")


class PortInUseError(HardwareError):
    """Another process holds the port."""

    def __init__(self, port: str, pid: int | None, command: str, lock_path: Path):
        who = f"PID {pid}" if pid else "another process"
        super().__init__(
            f"port {port}: in use by {who}" + (f" ({command})" if command else "")
            + f". Stop that program first (two programs on one bus corrupt each other's "
            f"packets); if no such program runs, remove {lock_path}"
        )  # fmt: skip
        self.pid, self.command, self.lock_path = pid, command, lock_path


def lock_dir() -> Path:
    for d in (*LOCK_DIRS, os.environ.get("XDG_RUNTIME_DIR")):
        if d and os.path.isdir(d) and os.access(d, os.W_OK | os.X_OK):
            return Path(d)
    return Path(tempfile.gettempdir())


def lock_path(port: str, folder: Path | None = None) -> Path:
    """LCK..ttyUSB0 for /dev/ttyUSB0 (LCK..pts_3 for /dev/pts/3); symlinks such as
    /dev/serial/by-id/… resolve to the device, so both names share one lock."""
    real = os.path.realpath(port)
    name = real[len("/dev/") :] if real.startswith("/dev/") else real.lstrip("/")
    return (folder or lock_dir()) / ("LCK.." + name.replace("/", "_"))


# (pid, command) to write instead of this process's: an arm host holds the port for the
# program that started it, and a user asking who has the port should be told that program
OWNER: tuple[int, str] | None = None


def command_line() -> str:
    """This process as a user would name it: 'twin drive', or the program's name."""
    argv = sys.argv
    prog = Path(argv[0]).name if argv else "python"
    if prog == "__main__.py" and argv and Path(argv[0]).parent.name == "twin":
        prog = "twin"
    words = [a for a in argv[1:] if not a.startswith("-")][:1] if prog == "twin" else []
    return " ".join([prog, *words])


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read_owner(fd: int) -> tuple[int | None, str]:
    try:
        text = os.pread(fd, 512, 0).decode("ascii", "replace")
    except OSError:
        return None, ""
    lines = text.splitlines()
    try:
        pid = int(lines[0].strip()) if lines else None
    except ValueError:
        pid = None
    return pid, lines[1].strip() if len(lines) > 1 else ""


class PortLock:
    """The lock file of one port. acquire() or refuse; release() removes it."""

    def __init__(self, port: str, folder: Path | None = None):
        self.port = str(port)
        self.path = lock_path(self.port, folder)
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> PortLock:
        if self._fd is not None:
            return self
        for _ in range(5):  # another process may replace the file between open and flock
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
                    return self  # a lock folder we may not write: TIOCEXCL still guards
                raise HardwareError(f"port {self.port}: cannot create {self.path}: {exc}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid, command = _read_owner(fd)
                os.close(fd)
                raise PortInUseError(self.port, pid, command, self.path) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # its owner removed it as we opened it: start again
                os.close(fd)
                continue
            pid, command = _read_owner(fd)
            if pid and pid != os.getpid() and _alive(pid) and not command.startswith("twin"):
                # another tool's PID file (no flock): it counts while that PID lives
                os.close(fd)
                raise PortInUseError(self.port, pid, command, self.path)
            os.ftruncate(fd, 0)
            owner_pid, owner = OWNER or (os.getpid(), command_line())
            os.pwrite(fd, f"{owner_pid:10d}\n{owner}\n".encode(), 0)
            self._fd = fd
            return self
        raise HardwareError(f"port {self.port}: its lock file {self.path} keeps changing")

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)  # while still holding the flock: nobody takes a stale name
        os.close(fd)

    def __enter__(self) -> PortLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def make_exclusive(fd: int) -> None:
    """TIOCEXCL: further opens of this tty fail with EBUSY (root's excepted)."""
    with contextlib.suppress(OSError, termios.error):
        fcntl.ioctl(fd, termios.TIOCEXCL)


__all__ = ["PortInUseError", "PortLock", "command_line", "lock_dir", "lock_path", "make_exclusive"]
