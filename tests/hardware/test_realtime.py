"""Real-time priority for the arm host and the simulator: asked for as bus.realtime says,
reported, and refused by the OS for a process without the privilege (a child with no
rtprio limit and, under root, without CAP_SYS_NICE)."""

from __future__ import annotations

import ctypes
import os
import resource
import subprocess
import sys
import textwrap

import pytest

from tests.hardware.kit import omx_skeleton
from tests.kit import ROOT
from twin.animation.clipfile import load_clip
from twin.cli.main import main
from twin.errors import HardwareError
from twin.hardware.config import load_config
from twin.hardware.host import ArmHostClient
from twin.hardware.realtime import (
    HOST_PRIORITY,
    SHORT_SLICE_S,
    check_realtime,
    parse_realtime,
    request_short_slice,
)
from twin.hardware.sim import SimBusProcess, SimBusServer, make_bus

IDS = [11, 12, 13, 14, 15]
PR_CAPBSET_DROP, CAP_SYS_NICE = 24, 23


def _unprivileged() -> None:
    """(preexec) What a normal user has: no rtprio limit; root also loses CAP_SYS_NICE for
    the program this child runs."""
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    if os.geteuid() == 0:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP, CAP_SYS_NICE)")


def _run_unprivileged(script: str) -> subprocess.CompletedProcess:
    code = f"import sys; sys.path.insert(0, {str(ROOT)!r})\n"
    return subprocess.run(
        [sys.executable, "-c", code + textwrap.dedent(script)],
        preexec_fn=_unprivileged,
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )


def _permitted() -> bool:
    """Whether a child of this process gets SCHED_FIFO (root, CAP_SYS_NICE, rtprio)."""
    probe = f"import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({HOST_PRIORITY}))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


@pytest.fixture
def sim():
    with SimBusServer(make_bus(IDS)) as server:
        yield server


def test_off_asks_for_nothing_and_a_bad_mode_is_named():
    before = os.sched_getscheduler(0)
    got = check_realtime("off")
    assert not got.realtime and "realtime off" in got.words
    assert os.sched_getscheduler(0) == before
    with pytest.raises(HardwareError, match="realtime must be one of auto, on, off, got 'fast'"):
        parse_realtime("fast")


def test_a_call_the_os_refuses_falls_back_under_auto_and_fails_under_on():
    """A priority past SCHED_FIFO's range: the kernel refuses it, whoever asks."""
    before = os.sched_getscheduler(0)
    got = check_realtime("auto", priority=1000)
    assert not got.realtime and got.words.startswith("normal priority: real-time priority refused")
    assert got.priority is None
    with pytest.raises(HardwareError, match="realtime on: real-time priority refused"):
        check_realtime("on", priority=1000)
    assert os.sched_getscheduler(0) == before


def test_without_the_privilege_auto_runs_normally_and_on_refuses():
    run = _run_unprivileged(
        """
        import os
        from twin.errors import HardwareError
        from twin.hardware.realtime import check_realtime
        got = check_realtime("auto")
        print(got.realtime, os.sched_getscheduler(0) == os.SCHED_OTHER, got.words)
        try:
            check_realtime("on")
        except HardwareError as exc:
            print("refused:", exc)
        """
    )
    assert run.returncode == 0, run.stderr
    auto, on = run.stdout.splitlines()
    assert auto.startswith("False True normal priority: real-time priority refused")
    assert "the rtprio limit is 0" in auto and "CAP_SYS_NICE" in auto
    assert on.startswith("refused: realtime on: real-time priority refused")


def test_the_host_reports_what_it_got_and_without_the_privilege_on_does_not_start(sim):
    run = _run_unprivileged(
        f"""
        from tests.hardware.kit import omx_skeleton
        from twin.errors import HardwareError
        from twin.hardware.config import load_config
        from twin.hardware.host import ArmHostClient
        for realtime in ("auto", "on"):
            hw = ArmHostClient(load_config(), omx_skeleton(), port={sim.device!r},
                               latency_ms=100, realtime=realtime)
            try:
                hw.start()
                print(realtime, hw.scheduling.realtime, hw.scheduling.words)
            except HardwareError as exc:
                print(realtime, "refused:", exc, hw.running)
            finally:
                hw.stop()
        """
    )
    assert run.returncode == 0, run.stderr
    auto, on = run.stdout.splitlines()
    assert auto.startswith("auto False normal priority: real-time priority refused")
    assert on.startswith("on refused: realtime on: real-time priority refused")
    assert on.endswith("False")  # the host ended
    assert not any(sim.bus.servo(s).torque_enabled for s in IDS)


def _fifo_threads(pid: int) -> list[int]:
    tasks = os.listdir(f"/proc/{pid}/task")
    return [int(t) for t in tasks if os.sched_getscheduler(int(t)) == os.SCHED_FIFO]


@pytest.mark.skipif(not _permitted(), reason="this user may not use real-time scheduling")
def test_with_the_privilege_the_bus_thread_and_the_simulator_get_it(sim):
    """The host's bus thread runs at SCHED_FIFO while it streams (its other threads, and
    the set-up between cycles, at normal priority); the caller's scheduling stays as it
    was."""
    config = load_config()
    for realtime in ("auto", "off"):
        hw = ArmHostClient(config, omx_skeleton(), port=sim.device, latency_ms=100,
                           realtime=realtime)  # fmt: skip
        try:
            hw.start()
            hw.play(load_clip())
            hw.set_mode("drive")
            assert hw.scheduling.realtime == (realtime == "auto")
            assert hw.scheduling.priority == (HOST_PRIORITY if realtime == "auto" else None)
            fifo = _fifo_threads(hw._proc.pid)
            assert len(fifo) == (1 if realtime == "auto" else 0)
            assert hw.state == "running"
        finally:
            hw.stop()
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    with SimBusProcess(IDS, true_timing=False, realtime=True) as child:
        assert child.scheduling.realtime
        assert os.sched_getscheduler(child._proc.pid) == os.SCHED_FIFO
    with SimBusProcess(IDS, true_timing=False) as child:
        assert not child.scheduling.realtime
        assert os.sched_getscheduler(child._proc.pid) == os.SCHED_OTHER


def test_the_option_on_the_command_line(sim, capsys):
    args = ("drive", "--sim", "--rate", "100", "--duration", "0.3")
    assert main([*args, "--realtime", "off"]) == 0
    out = capsys.readouterr().out
    assert "bus loop: normal priority (real-time not asked for: realtime off)" in out
    with pytest.raises(SystemExit):
        main([*args, "--realtime", "always"])
    assert "invalid choice: 'always'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["scan", "--port", sim.device, "--realtime", "off"])  # scan runs no bus loop
    assert "unrecognized arguments: --realtime" in capsys.readouterr().err


@pytest.mark.skipif(os.uname().machine != "x86_64", reason="reads the slice back by x86-64's call")
def test_a_bus_thread_at_normal_priority_asks_for_a_short_slice():
    """The call it makes is real: read back with sched_getattr, the thread's slice is what
    it asked for (where the kernel has slices; else the request says it was refused)."""
    import struct
    import threading

    libc = ctypes.CDLL(None, use_errno=True)
    got = {}

    def thread():
        got["asked"] = request_short_slice()
        buf = ctypes.create_string_buffer(56)
        assert libc.syscall(315, 0, buf, 56, 0) == 0  # sched_getattr
        got["slice_ns"] = struct.unpack("IIQiIQQQII", buf.raw)[5]

    t = threading.Thread(target=thread)
    t.start()
    t.join()
    if not got["asked"]:
        pytest.skip("this kernel refuses a slice for a normal thread")
    assert got["slice_ns"] == round(SHORT_SLICE_S * 1e9)
