"""Clip values outside the joint limits are caught before they are driven (or rendered),
and the reports say what happened: the time and rate actually driven, a slow loop."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from tests.kit import ROOT
from twin.cli.demo_report import DemoReport, JointError
from twin.cli.main import main


def _degrees_as_radians(tmp_path) -> Path:
    clip = tmp_path / "rad.json"
    clip.write_text(json.dumps({
        "units": {"angle": "rad"},
        "tracks": {"shoulder": {"times": [0, 1], "angle": [0, 30]},
                   "elbow": {"times": [0, 1], "angle": [0, -0.5]}},
    }))  # fmt: skip
    return clip


def test_a_clip_outside_the_limits_is_refused_unless_clamped(sim, tmp_path, capsys):
    clip = _degrees_as_radians(tmp_path)
    assert main(["drive", "--port", sim.device, "--clip", str(clip), "--duration", "0.3"]) == 1
    err = capsys.readouterr().err
    assert f"{clip}: tracks.shoulder.angle: 1719° at 1 s is outside the joint's limits" in err
    assert 'units.angle says "rad"' in err and "--clamp" in err
    assert "elbow" not in err  # within its limits
    assert sim.bus.counts["packets"] == 0  # refused before the bus was touched

    args = ["drive", "--port", sim.device, "--clip", str(clip), "--duration", "0.3", "--clamp"]
    assert main([*args, "--rate", "100"]) == 0
    out, err = capsys.readouterr()
    assert "warning:" in err and "driving it clamped to the limits (--clamp)" in err
    assert "done: drove 0." in out and "cycles answered (" in out and " Hz of 100)" in out


def test_a_clamped_drive_reports_its_error_against_the_clip(sim, tmp_path, capsys):
    """The goals of a clamped clip stop at the limit, so goal − present says little; the
    report also gives the arm's distance from the clip itself."""
    clip = tmp_path / "far.json"
    clip.write_text(json.dumps({
        "tracks": {"shoulder": {"times": [0, 0.2], "angle": [0, 120]}},
    }))  # fmt: skip
    args = ["drive", "--port", sim.device, "--clip", str(clip), "--duration", "1.0", "--clamp"]
    assert main([*args, "--rate", "100"]) == 0
    out = capsys.readouterr().out
    done = next(line for line in out.splitlines() if line.startswith("done: "))
    m = re.search(r"tracking error max ([\d.]+)° \((\w+)\) against the clip", done)
    assert m is not None, done
    # the shoulder's upper limit is 85.9°: the servo never gets closer to 120° than that
    assert m.group(2) == "shoulder" and float(m.group(1)) >= 120 - 85.95
    # the status lines of a clamped drive show it as they go
    assert any(line.endswith("against the clip") for line in out.splitlines()[:-1])


def test_the_bundled_clip_is_within_the_limits(sim, capsys):
    assert main(["drive", "--port", sim.device, "--duration", "0.2"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_slow_loop_and_a_short_drive_are_said_in_the_demo_report():
    report = DemoReport(
        device="/dev/ttyUSB0", simulated=False, duration_s=2.5, cycles=240, loop_hz=40.1,
        target_hz=100.0, state="fault", fault="communication fault", asked_s=6.0,
        errors=[JointError("shoulder", "°", 0.5, 1.0)], files={},
        on_exit="torque off NOT confirmed by 5 of 5 servos",
    )  # fmt: skip
    lines = report.lines()
    assert lines[1].startswith("  drove     2.5 s of the 6 s asked, 240 bus cycles answered")
    assert "40.1 Hz (target 100 Hz)" in lines[1]
    assert lines[2].startswith("  warning   the loop ran far below its target (40.1 of 100 Hz)")
    assert "  on_exit   torque off NOT confirmed by 5 of 5 servos" in lines
    assert report.to_json()["asked_s"] == 6.0


def test_demo_with_a_stale_display_falls_back_to_headless(tmp_path):
    env = dict(os.environ, DISPLAY=":987", PYTHONUNBUFFERED="1")  # no X server there
    out = tmp_path / "demo"
    run = subprocess.run(
        [sys.executable, "-m", "twin", "demo", "--duration", "0.6", "--size", "64x48",
         "--fps", "4", "--out", str(out)],
        capture_output=True, text=True, cwd=ROOT, env=env, timeout=300,
    )  # fmt: skip
    assert "DISPLAY=:987 does not answer; running headless" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr
    report = json.loads((out / "report.json").read_text())
    assert 0 < report["duration_s"] <= 0.6 + 0.05 and report["asked_s"] == 0.6
    assert report["on_exit"] == "torque off, confirmed by every servo"
    assert run.returncode == (0 if report["fault"] is None else 1), run.stderr
    assert "on_exit   torque off, confirmed by every servo" in run.stdout
