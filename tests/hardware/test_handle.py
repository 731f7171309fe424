"""ArmHandle: one script of calls against the three ways of holding an arm (in this
process, through an arm host process, served by `twin serve` and seen through Zenoh), each
on simulated servos, giving the same answers in the same units."""

from __future__ import annotations

import contextlib
import functools

import numpy as np
import pytest

from tests.hardware.kit import IDS, omx_skeleton, wait_until
from tests.net.kit import free_port
from twin.hardware.config import load_config
from twin.hardware.drive.joint_map import JointMap
from twin.hardware.ecs_adapter import HardwareSystem
from twin.hardware.handle import ArmHandle
from twin.hardware.host import ArmHostClient
from twin.hardware.sim import SimBusServer, make_bus

CONFIG = load_config()
A = CONFIG.arrays
JOINTS = JointMap(omx_skeleton(), CONFIG)
# one tick of each joint in its own units (rad; m for the gripper)
TICK = np.abs(
    JOINTS.values_from_ticks(np.full(5, 2049)) - JOINTS.values_from_ticks(np.full(5, 2048))
)
BY_HAND = {12: 256, 15: 200}  # shoulder and gripper, moved by hand while mirroring
TARGET_TICKS = np.rint(A.tick_lo + 0.6 * (A.tick_hi - A.tick_lo))
TARGET = JOINTS.values_from_ticks(TARGET_TICKS)
LOADED = (13, 15)  # elbow and gripper: a load they hold against, short of their goal
GRIPPER = CONFIG.joint_names.index("gripper")


def _within(a, b, ticks: float) -> bool:
    """a and b (J,) agree to `ticks` of each joint, in its own units."""
    return bool(np.all(np.abs(np.asarray(a) - np.asarray(b)) <= ticks * TICK))


def _sim_values(sim) -> np.ndarray:
    """Joint values (rad, m) of where the simulated servos are, from the simulator."""
    return JOINTS.values_from_ticks(np.array([sim.bus.position(s) for s in IDS]))


@contextlib.contextmanager
def _on_port(kind: type[HardwareSystem] | type[ArmHostClient], sim):
    """A handle whose bus loop is in this process or in an arm host, on sim's port."""
    hw = kind(CONFIG, omx_skeleton(), port=sim.device, latency_ms=100)
    try:
        yield hw, lambda: hw.set_pose(JOINTS.pose_from_values(TARGET))
    finally:
        hw.stop()


@contextlib.contextmanager
def _remote(sim):
    from twin.net.arm import HardwareArm
    from twin.net.node import open_session
    from twin.net.remote import RemoteArm
    from twin.net.server import ArmServer

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with contextlib.ExitStack() as stack:  # (a Zenoh session left open hangs pytest's exit)
        hw = HardwareSystem(CONFIG, omx_skeleton(), port=sim.device, latency_ms=100)
        stack.callback(hw.stop)
        hw.start()
        arm = HardwareArm(hw)
        hw.set_mode("mirror")
        session = open_session([endpoint])
        stack.callback(session.close)
        server = ArmServer(arm, session)
        stack.callback(server.close)
        remote = RemoteArm([endpoint], omx_skeleton(), role="test")
        stack.callback(remote.stop)
        yield remote, lambda: remote.send_values(CONFIG.joint_names, TARGET)


KINDS = {
    "in process": functools.partial(_on_port, HardwareSystem),
    "arm host": functools.partial(_on_port, ArmHostClient),
    "served": _remote,
}


def _script(kind: str) -> dict:
    """The same calls on each kind of handle; what it answered."""
    seen: dict = {}
    with SimBusServer(make_bus(IDS)) as sim, KINDS[kind](sim) as (arm, send_target):
        assert isinstance(arm, ArmHandle)
        for sid, ticks in BY_HAND.items():
            sim.bus.move_by_hand(sid, ticks)
        arm.start("mirror")

        # a reading from after the move (a served arm may first pass on an older one)
        def caught_up() -> bool:
            values = arm.measured_values
            return values is not None and _within(values, _sim_values(sim), 1.01)

        assert wait_until(caught_up, 30), (kind, arm.measured_values, _sim_values(sim))
        assert arm.measured.values(None if kind == "served" else arm.joint_map) is not None
        seen["mirrored"] = arm.measured_values
        seen["expected mirrored"] = _sim_values(sim)
        assert arm.measured_pose is not None and not arm.state.faulted

        arm.set_mode("drive")

        def settled() -> bool:
            send_target()  # a pose target: refreshed within the watchdog
            values = arm.measured_values
            # (the error is 0 at the switch too: drive ramps from where the servos are)
            return _within(values, TARGET, 1.0) and _within(arm.tracking_error, 0.0, 1.0)

        assert wait_until(settled, 30), (arm.measured_values, arm.tracking_error)
        seen["reached"] = arm.measured_values
        seen["settled error"] = arm.tracking_error
        # a load the elbow and the gripper hold against: they stop short of their goals,
        # and the tracking error is that shortfall in joint units (rad, and m)
        for sid in LOADED:
            sim.bus.set_load(sid, 1.5)
        short = [IDS.index(s) for s in LOADED]

        def held_short() -> bool:
            send_target()
            err = arm.tracking_error
            shortfall = TARGET - _sim_values(sim)
            seen["loaded error"], seen["expected loaded error"] = err, shortfall
            return bool(np.all(np.abs(shortfall[short]) > 20 * TICK[short])) and _within(
                err, shortfall, 1.5
            )

        assert wait_until(held_short, 30), (arm.tracking_error, TARGET - _sim_values(sim))
        for sid in LOADED:
            sim.bus.set_load(sid, 0.0)

        arm.emergency_stop()
        assert wait_until(lambda: arm.state.faulted, 30), arm.state
        seen["stopped"] = arm.state
        arm.recover()
        assert wait_until(lambda: not arm.state.faulted, 30), arm.state
        arm.stop()
        seen["exit action"] = arm.exit_action
    return seen


@pytest.fixture(scope="module")
def answers():
    return {kind: _script(kind) for kind in KINDS}


def test_mirror_reads_the_same_joint_values_whoever_holds_the_arm(answers):
    first = answers["in process"]["mirrored"]
    for kind, seen in answers.items():
        assert _within(seen["mirrored"], seen["expected mirrored"], 1.01), (kind, seen)
        assert _within(seen["mirrored"], first, 1.01), (kind, seen["mirrored"], first)
    moved = np.abs(first - JOINTS.values_from_ticks(np.full(5, 2048)))
    by_hand = [IDS.index(s) for s in BY_HAND]
    by_hand_ticks = np.zeros(5)
    by_hand_ticks[by_hand] = list(BY_HAND.values())
    assert _within(moved, by_hand_ticks * TICK, 1.01), moved


def test_drive_settles_with_no_tracking_error_in_joint_units(answers):
    for kind, seen in answers.items():
        assert _within(seen["reached"], TARGET, 1.01), (kind, seen["reached"], TARGET)
        assert _within(seen["settled error"], 0.0, 1.0), (kind, seen["settled error"])


def test_tracking_error_is_in_radians_and_the_grippers_in_metres(answers):
    for kind, seen in answers.items():
        err, expected = seen["loaded error"], seen["expected loaded error"]
        assert _within(err, expected, 1.5), (kind, err, expected)
        # the gripper's: about a millimetre short, in metres (a slide, not a servo angle)
        assert 1e-4 < abs(err[GRIPPER]) < 0.01, (kind, err)


def test_an_emergency_stop_faults_recover_clears_and_stop_says_what_it_did(answers):
    for kind, seen in answers.items():
        assert seen["stopped"].faulted, kind
    local = answers["in process"]["exit action"]
    assert local and answers["arm host"]["exit action"] == local
    assert answers["served"]["exit action"] == "released: the host holds the arm"
