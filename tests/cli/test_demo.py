"""`twin demo` end to end: simulated bus in its own process, real dynamixel-sdk, headless GL."""

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from twin.cli.demo import run_demo
from twin.hardware.config import load_config
from twin.hardware.sim import SimBusProcess

SIZE = (160, 120)


def test_demo_command_writes_gif_sheet_and_report(tmp_path):
    out = tmp_path / "demo"
    r = subprocess.run(
        [sys.executable, "-m", "twin", "demo", "--headless", "--duration", "2",
         "--out", str(out), "--size", "160x120", "--fps", "5"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    gif = Image.open(out / "demo.gif")
    assert gif.size == SIZE and 8 <= gif.n_frames <= 12  # 2 s at 5 fps
    sheet = Image.open(out / "keyframes.png")
    keys = 8  # the default clip's keyframes, 4 per row
    assert sheet.size == (4 * SIZE[0], (keys // 4) * SIZE[1])
    report = json.loads((out / "report.json").read_text())
    assert report["simulated"] and report["fault"] is None
    # how close to 100 Hz a loaded machine gets is a figure of `twin bench`, not a test
    assert report["cycles"] > 20 and report["loop_hz"] > 0 and report["target_hz"] == 100
    errors = report["tracking_error"]
    assert set(errors) == {"base_yaw", "shoulder", "elbow", "wrist", "gripper"}
    assert errors["gripper"]["unit"] == "mm" and errors["shoulder"]["unit"] == "°"
    # the servos' position loops lag their goals (an XM430-W350 at its default P gain needs
    # 142 ticks of error for full speed, ≈ 1° per 22 °/s): a real error, not zero, and small
    for name, e in errors.items():
        if name == "gripper":  # millimetres of finger travel; it may hardly move in 2 s
            assert 0 <= e["mean"] <= e["max"] < 5, (name, e)
        else:
            assert 0.3 < e["mean"] <= e["max"] < 12, (name, e)
    for line in ("tracking error", "servos' lag", "faults    none", str(out / "demo.gif")):
        assert line in r.stdout


def test_tracking_error_comes_from_positions_read_back(tmp_path):
    """A servo with a weak position loop lags its goals: only its joint's error grows."""
    config = load_config()
    models = {j.servo_id: j.model for j in config.joints}
    positions = {j.servo_id: j.zero_offset_ticks for j in config.joints}
    with SimBusProcess(config.servo_ids, models=models, positions=positions,
                       true_timing=False) as sim:  # fmt: skip
        # base_yaw: Position P Gain 20 instead of 800, so 885 PWM (full speed) takes 5670
        # ticks of error; at the clip's ≈ 27 °/s (a tenth of full speed) it lags ≈ 48°
        sim.bus.set(11, "Position P Gain", 20)
        report = run_demo(duration=2.0, out_dir=tmp_path, port=sim.device, size=SIZE, fps=4)
    errors = {e.name: e for e in report.errors}
    assert errors["base_yaw"].max > 10.0  # the clip turns it 40° in 1.5 s
    for name in ("shoulder", "elbow", "wrist"):  # default gains: a few degrees
        assert errors[name].max < 8.0
        assert errors["base_yaw"].mean > 3 * errors[name].mean
    assert not report.simulated and report.device == sim.device


def test_bad_demo_arguments_are_clear(tmp_path):
    from twin.errors import TwinError

    with pytest.raises(TwinError, match="--duration must be > 0"):
        run_demo(duration=0, out_dir=tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(TwinError, match="cannot create output folder"):
        run_demo(duration=1, out_dir=blocker / "sub")
    r = subprocess.run(
        [sys.executable, "-m", "twin", "demo", "--headless", "--port", str(tmp_path / "nope")],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "nope" in r.stderr


def test_recorded_arrays_have_one_row_per_cycle():
    from twin.cli.demo_report import Recording, tracking_errors

    rec = Recording(["a", "g"], ["revolute", "prismatic"])
    rec.cycle_present = [np.array([0.0, 0.001]), np.array([np.radians(2), 0.0])]
    errs = tracking_errors(rec, np.zeros((2, 2)))
    assert np.isclose(errs[0].max, 2.0) and np.isclose(errs[0].mean, 1.0)
    assert np.isclose(errs[1].max, 1.0) and errs[1].unit == "mm"


def test_demo_opens_the_viewer_where_there_is_a_display(xvfb_display):
    import os

    r = subprocess.run(
        [sys.executable, "-m", "twin", "demo", "--frames", "5"],
        env={**os.environ, "DISPLAY": xvfb_display}, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "simulated servo bus" in r.stderr  # the viewer drove the simulated arm
