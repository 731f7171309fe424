"""HardwareSystem: the ECS system that streams the rig to servos (drive) or the
servos to the rig (mirror), in this process.

It puts three parts together: a DynamixelBus (a ServoBus), a DriveController (the
cycles, transitions and safety; its state machine is twin.hardware.drive.states) and a
BusWorker (the thread that runs the cycles at a fixed rate, config bus.rate_hz,
default 100 Hz; rate_hz=0 runs as fast as the bus allows). The worker samples the
animation by clock time itself, so bus rate and frame rate are independent: update()
(order 60, after the AnimationSystem) only publishes what to play — the Rig entity's
AnimationPlayer (clip, playhead, speed, loop) or, without a playing clip, the rig's
pose — and, in mirror mode, writes the measured pose into the Rig.

States (attribute ``state``, a DriveState):
  idle            not streaming (mode off)
  running         streaming (drive) or reading (mirror)
  hold            drive, but no fresh pose for watchdog_s: braking to a stop, holding
  fault           max_comm_failures consecutive failed cycles; ``fault`` names the
                  servo(s) and the reason. Streaming stopped; servos keep their last
                  goal. recover() pings every servo and resumes (ramping from present).
  hardware_error  a servo raised its alert bit; ``fault`` gives its Hardware Error
                  Status in words. Streaming stopped. recover() reboots that servo and
                  resumes.
  estop           emergency_stop(): torque off on every servo. recover() → idle.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from twin.animation.clip import Clip
from twin.animation.player import AnimationPlayer
from twin.animation.skeleton import Pose, Skeleton
from twin.ecs import Entity, World
from twin.ecs.stages import SystemStage
from twin.errors import HardwareError, TwinError
from twin.hardware.config import ArmConfig
from twin.hardware.drive.controller import MAX_ASAP_DT, DriveController, Source
from twin.hardware.drive.measured import MeasuredState, tracking_error
from twin.hardware.drive.states import DriveState, Mode, parse_mode
from twin.hardware.drive.worker import BusWorker
from twin.hardware.dxl.bus import DynamixelBus
from twin.hardware.dxl.port import clocked_port_factory
from twin.hardware.dxl.servo_bus import ServoBus

MODES = tuple(m.value for m in Mode)
STATES = tuple(s.value for s in DriveState)

__all__ = ["MAX_ASAP_DT", "MODES", "STATES", "HardwareSystem"]


class HardwareSystem:
    """Drive or mirror a servo arm. See the module docstring for states.

    Attributes for viewers and tools: mode, state, fault (message or None),
    joint_names, goal_ticks (J,), animation_time (clip time of those goals, None when
    not from a clip), present_ticks (J,), tracking_error_deg (J,) (goal − present,
    servo degrees), tracking_error (J,) (the same in joint units: rad or m), measured
    (the latest reading, a MeasuredState), measured_pose (Pose of the whole skeleton
    from the present positions, or None), measured_values (J,) (rad or m), cycles,
    cycle_hz (rolling), average_hz (whole run), last_cycle_s."""

    order = SystemStage.DEVICES

    def __init__(
        self,
        config: ArmConfig,
        skeleton: Skeleton | None = None,
        *,
        port: str | None = None,
        baudrate: int | None = None,
        rate_hz: float | None = None,
        latency_ms: float | None = None,
        rig: Entity | None = None,
        clock: Callable[[], float] = time.perf_counter,
        bus: ServoBus | None = None,
        reply_clock: Callable[[], float] | None = None,  # (tests) the bus port's reply clock
        realtime_priority: int | None = None,
    ):
        self.config = config
        self.port = port or config.port
        self.baudrate = int(baudrate or config.baudrate)
        self.rate_hz = float(config.rate_hz if rate_hz is None else rate_hz)
        if self.rate_hz < 0:
            raise HardwareError(f"rate must be ≥ 0 Hz (0 = as fast as possible), got {rate_hz}")
        self.clock = clock
        self.rig = rig
        self.joint_names = config.joint_names
        self.bus = bus or DynamixelBus(
            self.port,
            self.baudrate,
            config.servo_ids,
            names=config.joint_names,
            latency_ms=config.latency_timer_ms if latency_ms is None else latency_ms,
            port_factory=None if reply_clock is None else clocked_port_factory(reply_clock),
        )
        self.controller = DriveController(config, self.bus, self.rate_hz, skeleton, clock)
        self.worker = BusWorker(self.rate_hz, clock, realtime_priority=realtime_priority)
        self.controller.wake = self.worker.wake
        self.on_cycle: Callable[[HardwareSystem], None] | None = None  # tests, recorders
        self.scheduling = None  # (an arm host's: it passes realtime_priority for its bus thread)

    # ------------------------------------------------------------------ views

    @property
    def mode(self) -> Mode:
        return self.controller.mode

    @property
    def state(self) -> DriveState:
        return self.controller.state

    @property
    def fault(self) -> str | None:
        return self.controller.fault

    @property
    def skeleton(self) -> Skeleton | None:
        return self.controller.skeleton

    @property
    def joint_map(self):
        return self.controller.joint_map

    @property
    def limiter(self):
        return self.controller.limiter

    @property
    def goal_ticks(self) -> np.ndarray:
        return self.controller.goal_ticks

    @property
    def present_ticks(self) -> np.ndarray:
        return self.controller.present_ticks

    @property
    def present_ok(self) -> np.ndarray:
        return self.controller.present_ok

    @property
    def tracking_error_deg(self) -> np.ndarray:
        return self.controller.tracking_error_deg

    @property
    def tracking_error(self) -> np.ndarray:
        """Goal − present per joint in joint units (rad or m); nan where unknown."""
        ctl = self.controller
        return tracking_error(
            ctl.joint_map, ctl.goal_ticks, ctl.present_ticks, ctl.present_ok, ctl.machine.streaming
        )

    @property
    def animation_time(self) -> float | None:
        return self.controller.animation_time

    @property
    def estop_unconfirmed(self) -> list[int]:
        return self.controller.estop_unconfirmed

    @property
    def exit_unconfirmed(self) -> list[int] | None:
        """Ids that did not confirm on_exit; None until on_exit was applied."""
        return self.controller.exit_unconfirmed

    @property
    def exit_action(self) -> str:
        """What on_exit did, in words."""
        return self.controller.exit_action

    @property
    def measured(self) -> MeasuredState:
        return self.controller.cycles.measured

    @property
    def measured_ticks(self) -> np.ndarray | None:
        return self.controller.measured_ticks

    @property
    def measured_values(self) -> np.ndarray | None:
        return self.controller.measured_values

    @property
    def measured_pose(self) -> Pose | None:
        return self.controller.measured_pose

    @property
    def cycles(self) -> int:
        return self.worker.cycles

    @property
    def good_cycles(self) -> int:
        """Cycles every servo answered."""
        return self.controller.good_cycles

    @property
    def good_span_s(self) -> float:
        """Seconds from the first to the last cycle every servo answered."""
        return self.controller.good_span_s

    @property
    def cycle_hz(self) -> float:
        return self.worker.cycle_hz

    @property
    def average_hz(self) -> float:
        return self.worker.average_hz

    @property
    def last_cycle_s(self) -> float:
        return self.worker.last_cycle_s

    @property
    def playing(self) -> bool:
        """Drive plays a clip that runs (not paused): what the goals just sent came from."""
        src = self.controller.source
        return src is not None and src.clip is not None and src.playing

    @property
    def last_cycle_at(self) -> float | None:
        """Clock time the latest cycle ended."""
        return self.worker.last_cycle_at

    @property
    def last_cycle_due(self) -> float | None:
        """Clock time the latest cycle was scheduled to start (None at rate 0)."""
        return self.worker.last_cycle_due

    @property
    def last_cycle_started_at(self) -> float | None:
        """Clock time the latest cycle started (its sync write went out right after)."""
        return self.worker.last_cycle_started_at

    @property
    def running(self) -> bool:
        return self.worker.running

    def servo_name(self, servo_id: int | None) -> str:
        """ "servo 11 (base_yaw)", as messages name it."""
        return self.bus.servo(servo_id)

    def bind(self, skeleton: Skeleton) -> None:
        self.controller.bind(skeleton)

    # ------------------------------------------------------------------ lifetime

    def start(self, mode: str = "off") -> HardwareSystem:
        """Open the port, check every configured servo answers, start the bus thread."""
        if self.running:
            self.set_mode(mode)
            return self
        self.bus.open()
        try:
            self.bus.check_servos([j.model_number for j in self.config.joints])
        except Exception:  # not on Ctrl-C: the emergency stop that follows needs the port
            self.bus.close()
            raise
        self.worker.start(self.controller.cycle, lambda: self.controller.active, self._cycled)
        if mode != "off":
            self.set_mode(mode)
        return self

    def _cycled(self) -> None:
        self.controller.last_cycle_s = self.worker.last_cycle_s
        if self.on_cycle is not None:
            self.on_cycle(self)

    def stop(self) -> list[int] | None:
        """Stop streaming (torque off or hold, per config on_exit), end the thread, close.

        Returns the ids that did not confirm on_exit (also kept as exit_unconfirmed), or
        None when nothing was streaming (on_exit not applied). After an emergency stop
        they are the servos that did not confirm the stop."""
        ctl = self.controller
        if self.running:
            try:
                if self.state is DriveState.ESTOP:
                    ctl.exit_action = "torque off"
                    ctl.exit_unconfirmed = list(ctl.estop_unconfirmed)
                else:
                    self._call(lambda: ctl.enter_off(apply_exit=True), timeout=5.0)
            except TwinError:
                ctl.exit_unconfirmed = list(self.config.servo_ids)  # unknown: say so
            self.worker.stop()
        self.bus.close()
        return ctl.exit_unconfirmed

    def __enter__(self) -> HardwareSystem:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ commands

    def _call(self, fn: Callable[[], object], timeout: float = 10.0):
        """Run fn on the bus thread (between cycles) and return its result."""
        return self.worker.call(fn, timeout, self.bus.where())

    def set_mode(self, mode: str) -> None:
        """Switch to off, drive or mirror; errors (servo missing, …) raise here."""
        m = parse_mode(mode)
        token = self.controller.estops
        self._call(lambda: self.controller.set_mode(m, token))

    def emergency_stop(self) -> list[int]:
        """Torque off on every servo now (from any thread). Returns ids not confirmed.

        A mode switch or recovery that is queued or under way is cancelled: it raises
        HardwareError instead of turning torque on again."""
        return self.controller.emergency_stop()

    def recover(self) -> None:
        """Leave fault / hardware_error (resuming the previous mode) or estop (to idle)."""
        token = self.controller.estops
        self._call(lambda: self.controller.recover(token), timeout=15.0)

    # ------------------------------------------------------------------ sources

    def play(self, clip: Clip, playhead: float = 0.0, speed: float = 1.0, loop: str = "repeat"):
        """Drive a clip directly by clock time (no ECS needed; no watchdog). A clip the
        rig cannot play (other joints) raises here, not as a silent hold in every cycle."""
        self.controller.play(clip, playhead, speed, loop)

    def set_pose(self, pose: Pose) -> None:
        """Drive toward this pose; it must be refreshed within watchdog_s."""
        self.controller.set_pose(pose)

    def update(self, world: World, dt: float) -> None:
        """ECS hook (order 60): publish the rig's animation; in mirror, pose the rig."""
        source = publish_rig(self, world)
        if source is not None:
            self.controller.source = source


class RigPublisher(Protocol):
    """What publish_rig needs of a hardware system: a HardwareSystem, or an arm host's
    client (ArmHostClient, which publishes to its host the same way)."""

    rig: Entity | None

    @property
    def mode(self) -> Mode: ...
    @property
    def skeleton(self) -> Skeleton | None: ...
    @property
    def measured_pose(self) -> Pose | None: ...
    @property
    def clock(self) -> Callable[[], float]: ...

    def bind(self, skeleton: Skeleton) -> None: ...


def publish_rig(hw: RigPublisher, world: World) -> Source | None:
    """The ECS side of a hardware system (in this process or an arm host's client): find
    the rig, bind its skeleton, in mirror pose it from the measurement, else return what
    drive should play (the rig's playing clip, or its pose)."""
    from twin.scene.components import Rig

    if hw.rig is None:
        for e, _ in world.query(Rig):
            hw.rig = e
            break
        if hw.rig is None:
            return None
    rig = world.get(hw.rig, Rig)
    if hw.skeleton is not rig.skeleton:
        hw.bind(rig.skeleton)
    if hw.mode is Mode.MIRROR:
        pose = hw.measured_pose
        if pose is not None:
            rig.pose.assign(pose)
        return None
    player = world.try_get(hw.rig, AnimationPlayer)
    now = hw.clock()
    if player is not None and player.playing:
        return Source(now, player.clip, player.playhead, player.speed, True, player.loop)
    return Source(now, pose=rig.pose.copy())
