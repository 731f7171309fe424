"""DriveController: one arm's drive and mirror over a ServoBus, one cycle at a time.

It sends the goals its playback computes (what drive plays, sampled, mapped to ticks and
limited: twin.hardware.drive.playback); it reads present positions back; it turns torque on
and off, applies on_exit (twin.hardware.drive.exit_policy), recovers from faults and does
the emergency stop. What the state becomes is the state machine's
(twin.hardware.drive.states); who calls the cycles and at what rate is the worker's
(twin.hardware.drive.worker) or the arm host's.

The cycles themselves (one sync write of goals, one sync read of present positions; the next
goals computed while the replies are on the wire) are twin.hardware.drive.cycle's.

Entering drive ramps from the present positions; a servo further outside its limits
than one cycle's step refuses drive (HardwareError naming it), since the first goal
would be the limit, reached at the servo's full speed. An emergency stop cancels a
mode switch or recovery that is queued or under way.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from twin.animation.clip import Clip
from twin.animation.player import LoopMode
from twin.animation.skeleton import Pose, Skeleton
from twin.errors import HardwareError
from twin.hardware.config import ArmConfig, OnExit
from twin.hardware.drive.cycle import DriveCycle
from twin.hardware.drive.exit_policy import TORQUE_OFF, apply_on_exit
from twin.hardware.drive.joint_map import JointMap
from twin.hardware.drive.playback import MAX_ASAP_DT, Playback, Source
from twin.hardware.drive.safety import GoalLimiter
from twin.hardware.drive.servo_checks import check_inside_limits, reboot_and_check
from twin.hardware.drive.states import DriveState, DriveStateMachine, Event, Mode
from twin.hardware.drive.targets import JointValueTargets, PoseTargets
from twin.hardware.dxl.servo_bus import BusError, ServoBus

__all__ = ["MAX_ASAP_DT", "DriveController", "Source"]  # Source, MAX_ASAP_DT: playback's


class DriveController:
    """Attributes: machine (mode, state, fault), playback (source, skeleton, joint map,
    the goal computation; joint_value_clips: see Playback), cycles (the bus cycles and what
    they leave: goal_ticks, present_ticks, present_ok, tracking_error_deg, animation_time,
    shown here too; see DriveCycle), estop_unconfirmed, exit_action, exit_unconfirmed."""

    def __init__(
        self,
        config: ArmConfig,
        bus: ServoBus,
        rate_hz: float,
        skeleton: Skeleton | None = None,
        clock: Callable[[], float] = time.perf_counter,
        joint_value_clips: bool = True,
    ):
        self.config = config
        self.bus = bus
        self.rate_hz = float(rate_hz)
        self.clock = clock
        self.limiter = GoalLimiter(config.arrays)
        self.machine = DriveStateMachine()
        self.playback = Playback(config, self.limiter, self.rate_hz, joint_value_clips)
        if skeleton is not None:
            self.bind(skeleton)
        self.cycles = DriveCycle(config, bus, self.machine, self.playback, clock)
        self.monitor = self.cycles.health.monitor
        self.estop_unconfirmed: list[int] = []
        self.exit_unconfirmed: list[int] | None = None  # set when on_exit is applied
        self.exit_action = TORQUE_OFF  # what on_exit did, in words
        self.estops = 0  # emergency stops so far: a switch begun before one is cancelled
        self.wake: Callable[[], None] = lambda: None  # ends the worker's wait (estop)

    # ------------------------------------------------------------------ setup

    def bind(self, skeleton: Skeleton) -> None:
        self.playback.bind(skeleton)

    @property
    def skeleton(self) -> Skeleton | None:
        return self.playback.skeleton

    @property
    def joint_map(self) -> JointMap | None:
        return self.playback.joint_map

    @property
    def source(self) -> Source | None:
        return self.playback.source

    @source.setter
    def source(self, source: Source | None) -> None:
        self.playback.source = source

    @property
    def _targets(self) -> PoseTargets | JointValueTargets | None:
        return self.playback.targets  # (which path the last goals took: for tests)

    @property
    def mode(self) -> Mode:
        return self.machine.mode

    @property
    def state(self) -> DriveState:
        return self.machine.state

    @property
    def fault(self) -> str | None:
        return self.machine.fault

    # ------------------------------------------------------------------ sources

    def play(
        self, clip: Clip, playhead: float = 0.0, speed: float = 1.0, loop: str = LoopMode.REPEAT
    ):
        """Drive a clip by clock time (no watchdog). A clip the rig cannot play (other
        joints) raises here, not as a silent hold in every cycle."""
        self.playback.check_clip(clip)
        self.source = Source(self.clock(), clip, playhead, speed, True, loop, expires=False)

    def set_pose(self, pose: Pose) -> None:
        """Drive toward this pose; it must be refreshed within watchdog_s."""
        self.source = Source(self.clock(), pose=pose.copy(), expires=True)

    # ------------------------------------------------------------------ measured

    @property
    def measured_ticks(self) -> np.ndarray | None:
        return self.cycles.measured.ticks

    @property
    def measured_values(self) -> np.ndarray | None:
        return self.cycles.measured.values(self.joint_map)

    @property
    def measured_pose(self) -> Pose | None:
        """The whole skeleton posed from the latest present positions."""
        return self.cycles.measured.pose(self.joint_map)

    # ------------------------------------------------------------------ transitions

    def _not_stopped(self, token: int, what: str) -> None:
        """Raise if an emergency stop came after the request (call with the bus lock held:
        emergency_stop counts before it takes the lock, so it cannot slip in after this)."""
        if self.estops != token:
            raise HardwareError(f"{self.bus.where()}: {what} cancelled by an emergency stop")

    def emergency_stop(self) -> list[int]:
        """Torque off on every servo now (from any thread). Returns ids not confirmed.

        A mode switch or recovery that is queued or under way is cancelled: it raises
        HardwareError instead of turning torque on again."""
        self.estops += 1
        machine = self.machine
        machine.fire(Event.EMERGENCY_STOP)
        with self.bus.lock:
            machine.fire(Event.EMERGENCY_STOP)  # a cycle that ended meanwhile cannot undo it
            self.cycles.pending = None
            try:
                unconfirmed = self.bus.torque_off_all()
            except BusError:
                unconfirmed = list(self.config.servo_ids)
        self.estop_unconfirmed = unconfirmed
        machine.fault = "emergency stop: torque off on every servo" + (
            f" (not confirmed: {', '.join(self.bus.servo(s) for s in unconfirmed)})"
            if unconfirmed
            else ""
        )
        self.wake()
        return unconfirmed

    def set_mode(self, mode: Mode, token: int) -> None:
        if mode is Mode.OFF:
            self.enter_off(apply_exit=True)
        elif mode is Mode.DRIVE:
            self.enter_drive(token)
        else:
            self.enter_mirror(token)

    def enter_drive(self, token: int) -> None:
        if self.machine.streaming:
            return  # already streaming: restarting the ramp from present would jump back
        if self.joint_map is None:
            raise HardwareError("drive needs the rig's skeleton: add a Rig or pass skeleton=")
        j = self.config.joints
        bus = self.bus
        self._not_stopped(token, "the switch to drive")
        # servo by servo, each under the bus lock, ending early after an emergency stop
        # (which then takes the lock: a waiting thread would not get it in between)
        bus.configure(
            profile_velocity=[x.profile_velocity for x in j],
            profile_acceleration=[x.profile_acceleration for x in j],
            cancelled=lambda: self.estops != token,
        )
        with bus.lock:
            self._not_stopped(token, "the switch to drive")
            present = bus.read_positions_strict()
            self._check_inside_limits(present)
            goal = self.limiter.reset(present)
            bus.write_goals(goal)  # the goal register holds present before torque engages
            self._not_stopped(token, "the switch to drive")
            try:
                bus.set_torque(True)
            except BusError:
                # the servos switched on before the one that failed hold where they are; the
                # exit would not turn them off (drive never began), so on_exit applies now
                if self.config.on_exit == OnExit.TORQUE_OFF:
                    try:
                        bus.torque_off_all()
                    except BusError:
                        pass
                raise
            self.cycles.goal_ticks = goal
            self.cycles.store_present(present, np.ones(len(j), dtype=bool))
            self.cycles.pending = None
            self.playback.last_send = None
            self.monitor.success()
            self.machine.fire(Event.DRIVE_STARTED)

    def _check_inside_limits(self, present: np.ndarray) -> None:
        first_dt = 1.0 / self.rate_hz if self.rate_hz > 0 else 1e-3  # the dt of a first send
        check_inside_limits(present, self.limiter, first_dt, self.config, self.bus)

    def enter_mirror(self, token: int) -> None:
        bus = self.bus
        with bus.lock:
            bus.set_torque(False)
            present = bus.read_positions_strict()
            self._not_stopped(token, "the switch to mirror")
            self.cycles.store_present(present, np.ones(len(self.config.joints), dtype=bool))
            self.monitor.success()
            self.machine.fire(Event.MIRROR_STARTED)

    def enter_off(self, apply_exit: bool) -> None:
        """Stop streaming; with apply_exit, torque off or hold as the config's on_exit says
        (also after a fault: best effort, servo by servo, then one broadcast). Holding
        after a stream brakes to a stop first."""
        machine = self.machine
        was_mode = machine.mode
        was_on = machine.mode is not Mode.OFF and machine.state is not DriveState.ESTOP
        streaming = machine.streaming
        if apply_exit and streaming and self.config.on_exit == OnExit.HOLD:
            token = self.estops
            self.cycles.brake(cancelled=lambda: self.estops != token)
        machine.fire(Event.STOPPED)
        self.cycles.pending = None
        if apply_exit and was_on:
            self.exit_action, self.exit_unconfirmed = apply_on_exit(
                self.bus, self.config, hold=streaming or was_mode is Mode.DRIVE
            )

    def recover(self, token: int) -> None:
        """Leave fault / hardware_error (resuming the previous mode) or estop (to idle)."""
        state = self.machine.state
        if not self.machine.faulted:
            return
        # No bus lock across the whole recovery (a reboot takes a while): an emergency stop
        # can come in between, and every step that could turn torque on checks for one.
        bus = self.bus
        self._not_stopped(token, "recovery")
        if not bus.is_open:
            bus.open()
        if state is DriveState.HARDWARE_ERROR:
            reboot_and_check(bus, self.cycles.health.alerted)
        try:
            bus.check_servos([j.model_number for j in self.config.joints])
        except (BusError, HardwareError) as exc:
            if isinstance(exc, BusError) and exc.servo_id is None:
                bus.close()  # reopen next time (an unplugged adapter)
            raise
        with bus.lock:
            self._not_stopped(token, "recovery")
            self.cycles.health.alerted = []
            self.monitor.success()
            target = Mode.OFF if state is DriveState.ESTOP else self.machine.resume_mode
            self.machine.fire(Event.RECOVERED)
            if target is Mode.DRIVE:
                self.enter_drive(token)
            elif target is Mode.MIRROR:
                self.enter_mirror(token)

    # ------------------------------------------------------------------ cycles

    @property
    def active(self) -> bool:
        return self.machine.active

    def cycle(self, now: float, t_next: float | None) -> None:
        """One cycle of the current mode; an unexpected error is a fault, never a crash."""
        self.cycles.run(now, t_next)

    def _compute_goals(self, t_send: float, dt: float) -> tuple[np.ndarray, float | None]:
        return self.cycles.goals_at(t_send, dt)

    @property
    def goal_ticks(self) -> np.ndarray:
        return self.cycles.goal_ticks

    @property
    def animation_time(self) -> float | None:
        return self.cycles.animation_time

    @property
    def present_ticks(self) -> np.ndarray:
        return self.cycles.present_ticks

    @property
    def present_ok(self) -> np.ndarray:
        return self.cycles.present_ok

    @property
    def tracking_error_deg(self) -> np.ndarray:
        return self.cycles.tracking_error_deg

    @property
    def last_cycle_s(self) -> float:
        return self.cycles.last_cycle_s

    @last_cycle_s.setter
    def last_cycle_s(self, seconds: float) -> None:
        self.cycles.last_cycle_s = seconds

    @property
    def good_cycles(self) -> int:
        """Cycles every servo answered."""
        return self.cycles.health.good_cycles

    @property
    def good_span_s(self) -> float:
        """Seconds from the first to the last cycle every servo answered."""
        return self.cycles.health.good_span_s
