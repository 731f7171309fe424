"""`twin calibrate`: the arm posed at its zero by hand; each servo's zero offset saved
in the config."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import TYPE_CHECKING

import numpy as np

from twin.cli.args import serial_port
from twin.cli.endings import interrupted
from twin.cli.streaming import arm_skeleton, arm_system
from twin.errors import HardwareError
from twin.hardware.config import limits_that_fit, load_config, save_zero_offsets

if TYPE_CHECKING:
    from twin.app import LocalArm


def _fresh_positions(hw: LocalArm, timeout_s: float = 10.0) -> np.ndarray:
    """Present ticks of a mirror cycle that began after this call and that every servo
    answered; HardwareError naming the fault, or the servos that did not answer."""
    start = hw.cycles
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not hw.state.streaming:
            raise HardwareError(f"calibrate: {hw.fault or 'the bus loop stopped'}")
        if hw.cycles > start + 1 and np.all(hw.present_ok):
            return np.array(hw.present_ticks, dtype=np.int64)
        time.sleep(0.005)
    silent = [s for s, ok in zip(hw.config.servo_ids, hw.present_ok, strict=True) if not ok]
    raise HardwareError(
        f"calibrate: no complete reading of the present positions in {timeout_s:g} s"
        + (f" (no answer from id {', '.join(map(str, silent))})" if silent else "")
    )


def run_calibrate(args: argparse.Namespace) -> int:
    from twin.recovery import check_writable

    config = load_config(args.config)
    if config.path is None:
        raise HardwareError("calibrate needs a config file to write")
    check_writable(config.path, "--config")  # before the arm is posed
    skeleton = arm_skeleton(args, config)
    with serial_port(args, config) as (device, baud):
        # the arm host in mirror mode: torque off, so the arm can be posed by hand
        hw = arm_system(config, device, baud, skeleton=skeleton)
        try:
            hw.start()
            hw.set_mode("mirror")
            if not args.yes:
                print(
                    "Torque is off: put the arm in the model's rest pose (every joint at 0) "
                    "by hand, then press Enter.",
                    file=sys.stderr,
                    flush=True,
                )
                if not sys.stdin.readline():
                    raise HardwareError("calibration cancelled (no Enter); nothing written")
            present = _fresh_positions(hw)
        except KeyboardInterrupt as exc:
            return interrupted(exc, config, hw=hw)
        finally:
            hw.stop()
    offsets = {j.name: int(t) for j, t in zip(config.joints, present, strict=True)}
    # a new zero moves the limits' ticks: where they would leave the servo's range, they
    # shrink to what it can reach (said below and in the file) instead of refusing the pose
    limits = {
        j.name: fit
        for j in config.joints
        if (fit := limits_that_fit(j, offsets[j.name])) is not None
    }
    path, backup = save_zero_offsets(config, offsets, limits)
    for j in config.joints:
        old, new = j.zero_offset_ticks, offsets[j.name]
        change = f"{new - old:+d} ticks ({(new - old) * 360 / j.ticks_per_rev:+.2f}°)"
        print(f"{j.name:<12} id {j.servo_id:>3}: zero {old:>4} -> {new:>4}  {change}")
        if j.name in limits:
            lo, hi = limits[j.name]
            was = f"{math.degrees(j.min_rad):.2f}..{math.degrees(j.max_rad):.2f}°"
            print(
                f"{'':<12}         limits {was} -> {lo:.2f}..{hi:.2f}°: the servo's range "
                "0..4095 ends there with this zero"
            )
    print(f"wrote {path}" + (f" (old file kept as {backup})" if backup else ""), flush=True)
    return 0
