"""A viewer whose X display dies still leaves the servos as on_exit says (Xlib would
end the process without any Python clean-up)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import pytest

from tests.kit import ROOT
from twin.hardware.sim import SimBusServer, make_bus

IDS = [11, 12, 13, 14, 15]


def _torque(sim):
    return [sim.bus.get(s, "Torque Enable") for s in IDS]


def _window_is_up(display: str) -> bool:
    tree = subprocess.run(
        ["xwininfo", "-root", "-tree", "-display", display], capture_output=True, text=True
    )
    return '"twin view' in tree.stdout


def test_a_dead_display_stops_the_servos():
    exe = shutil.which("Xvfb")
    if exe is None or shutil.which("xwininfo") is None:
        pytest.skip("Xvfb or xwininfo is not installed (apt-get install xvfb x11-utils)")
    r, w = os.pipe()
    xvfb = subprocess.Popen(
        [exe, "-displayfd", str(w), "-screen", "0", "640x480x24", "-nolisten", "tcp"],
        pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    with SimBusServer(make_bus(IDS)) as sim:
        env = dict(os.environ, DISPLAY=f":{number}", PYTHONUNBUFFERED="1")
        view = subprocess.Popen(
            [sys.executable, "-m", "twin", "view", "--port", sim.device, "--mode", "drive",
             "--size", "160x120", "--no-gui"],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 60
            # the servos are driven and the window is open: then the display dies
            while not (all(_torque(sim)) and _window_is_up(f":{number}")):
                assert view.poll() is None, view.stderr.read()
                assert time.monotonic() < deadline, "the viewer did not open"
                time.sleep(0.1)
            time.sleep(0.3)
            xvfb.kill()  # the display dies under the window
            xvfb.wait()
            _, err = view.communicate(timeout=60)
        finally:
            for proc in (view, xvfb):
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        assert "the display is gone" in err, err
        assert "on_exit: torque off on servos 11, 12, 13, 14, 15; confirmed by every servo" in err
        assert view.returncode == 1
        assert _torque(sim) == [0, 0, 0, 0, 0]
