"""Connecting over a noisy line: each servo is tried a few times, and the message tells
corrupted replies (noise, baud rate) from silence (power, cable)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.hardware.kit import omx_skeleton
from tests.kit import ROOT
from twin.errors import HardwareError
from twin.hardware.config import load_config
from twin.hardware.dxl.bus import CONNECT_TRIES, DynamixelBus
from twin.hardware.ecs_adapter import HardwareSystem
from twin.hardware.sim import SimBusServer, make_bus

IDS = [11, 12, 13, 14, 15]


@pytest.fixture
def sim():
    with SimBusServer(make_bus(IDS, seed=7)) as server:
        yield server


@pytest.mark.parametrize("fault", ["drop_requests", "corrupt_replies"])
def test_set_up_finishes_with_three_packets_in_ten_lost(sim, fault):
    getattr(sim.bus, fault)(rate=0.3)
    hw = HardwareSystem(load_config(), omx_skeleton(), port=sim.device, rate_hz=50, latency_ms=16)
    try:
        hw.start()
        hw.set_mode("drive")  # configure, read present, torque on: all retried
        assert hw.mode == "drive"
        assert all(sim.bus.servo(s).torque_enabled for s in IDS)
    finally:
        sim.bus.drop_requests(rate=0.0)
        sim.bus.corrupt_replies(rate=0.0)
        hw.stop()
    assert hw.exit_unconfirmed == []


def test_corrupted_replies_are_not_blamed_on_the_cable(sim):
    sim.bus.corrupt_replies(rate=1.0)
    with DynamixelBus(sim.device, 1_000_000, IDS, latency_ms=16) as bus:
        with pytest.raises(HardwareError) as info:
            bus.check_servos()
    message = str(info.value)
    assert "every reply arrived corrupted" in message
    assert f"{CONNECT_TRIES} tries each" in message
    assert "electrical noise" in message and "baud rate" in message
    assert "did not answer" not in message and "no servo answers" not in message


def test_silence_is_a_missing_servo(sim):
    sim.bus.unplug(13)
    with DynamixelBus(sim.device, 1_000_000, IDS, latency_ms=16) as bus:
        with pytest.raises(HardwareError) as info:
            bus.check_servos()
        assert sim.bus.counts["packets"] >= len(IDS) + CONNECT_TRIES - 1  # 13 was asked again
    assert f"servo 13 (id 13) did not answer ({CONNECT_TRIES} tries each); the others did" in str(
        info.value
    )


def test_drive_connects_to_a_noisy_simulator_process():
    """`twin sim-bus --corrupt-rate 0.3 --seed 1` in its own process, `twin drive` on it."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    server = subprocess.Popen(
        [sys.executable, "-m", "twin", "sim-bus", "--corrupt-rate", "0.3", "--seed", "1",
         "--duration", "120"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env,
    )  # fmt: skip
    try:
        assert server.stdout.readline().startswith("sim-bus: 5 servos")
        device = server.stdout.readline().strip()
        run = subprocess.run(
            [sys.executable, "-m", "twin", "drive", "--port", device, "--duration", "0.3"],
            cwd=ROOT, capture_output=True, text=True, env=env, timeout=60,
        )  # fmt: skip
    finally:
        server.kill()
        server.wait()
    assert "driving 'wave'" in run.stdout, run.stderr  # set-up finished
    assert "Traceback" not in run.stderr
    # streaming through 30 % corrupted replies may fault; if so, it says so and exits 1
    assert run.returncode == 0 or "communication fault" in run.stderr, run.stderr
