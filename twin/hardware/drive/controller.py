"""DriveController: one arm's drive and mirror over a ServoBus, one cycle at a time.

It samples what drive plays (a clip by clock time, or a pose under the watchdog), maps
it to ticks (a joint-value clip goes straight to ticks: twin.hardware.drive.targets),
limits it, and sends it; it reads present positions back; it turns torque on
and off, applies on_exit, recovers from faults and does the emergency stop. What the
state becomes is the state machine's (twin.hardware.drive.states); who calls the cycles and at
what rate is the worker's (twin.hardware.drive.worker) or the arm host's.

One drive cycle: one sync write of goals, one sync read of present positions. The next
goals are computed while the replies are on the wire.

Entering drive ramps from the present positions; a servo further outside its limits
than one cycle's step refuses drive (HardwareError naming it), since the first goal
would be the limit, reached at the servo's full speed. An emergency stop cancels a
mode switch or recovery that is queued or under way.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from twin.animation.clip import Clip
from twin.animation.player import clip_time
from twin.animation.skeleton import Pose, Skeleton
from twin.errors import HardwareError, TwinError
from twin.hardware.config import ArmConfig
from twin.hardware.drive.joint_map import JointMap
from twin.hardware.drive.safety import FaultMonitor, GoalLimiter
from twin.hardware.drive.states import DriveState, DriveStateMachine, Event, Mode
from twin.hardware.drive.targets import JointValueTargets, PoseTargets, clip_targets
from twin.hardware.dxl.bus import BusError, ServoHardwareError, hardware_error_words
from twin.hardware.dxl.control_table import ITEM
from twin.hardware.dxl.servo_bus import ServoBus

MAX_ASAP_DT = 0.05  # as-fast-as-possible mode: longest dt the limiter is given


@dataclass(frozen=True)
class Source:
    """What drive mode plays, published by the ECS adapter, play() or set_pose()."""

    wall: float  # clock time of publication
    clip: Clip | None = None
    playhead: float = 0.0
    speed: float = 1.0
    playing: bool = False
    loop: str = "repeat"
    pose: Pose | None = None
    expires: bool = True  # subject to the watchdog

    def time_at(self, t: float) -> float:
        head = self.playhead + (t - self.wall) * self.speed if self.playing else self.playhead
        return clip_time(head, self.clip.duration, self.loop)


class DriveController:
    """Attributes: machine (mode, state, fault), goal_ticks (J,), animation_time (clip
    time of those goals, None when not from a clip), present_ticks (J,), present_ok (J,),
    tracking_error_deg (J,) (goal − present, servo degrees), estop_unconfirmed.

    joint_value_clips: interpolate joint-value clips straight to ticks where that gives
    the pose path's numbers (twin.hardware.drive.targets); False samples every clip's pose
    (the reference the direct path is tested and benchmarked against)."""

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
        self.joint_value_clips = joint_value_clips
        self.bus = bus
        self.rate_hz = float(rate_hz)
        self.clock = clock
        self.limiter = GoalLimiter(config.arrays)
        self.monitor = FaultMonitor(config.max_comm_failures)
        self.machine = DriveStateMachine()
        self.joint_map: JointMap | None = None
        self.skeleton: Skeleton | None = None
        self._drive_skeleton: Skeleton | None = None
        self._targets: PoseTargets | JointValueTargets | None = None
        if skeleton is not None:
            self.bind(skeleton)
        n = len(config.joints)
        self.goal_ticks = np.zeros(n, dtype=np.int64)
        self.present_ticks = np.zeros(n, dtype=np.int64)
        self.present_ok = np.zeros(n, dtype=bool)
        self.tracking_error_deg = np.zeros(n)
        self.estop_unconfirmed: list[int] = []
        self.good_cycles = 0  # cycles every servo answered
        self._good_first: float | None = None
        self._good_last: float | None = None
        self.exit_unconfirmed: list[int] | None = None  # set when on_exit is applied
        self.exit_action = "torque off"  # what on_exit did, in words
        self.estops = 0  # emergency stops so far: a switch begun before one is cancelled
        self.source: Source | None = None
        self.wake: Callable[[], None] = lambda: None  # ends the worker's wait (estop)
        self._pose_lock = threading.Lock()
        self._measured_pose: Pose | None = None
        self._measured_ticks: np.ndarray | None = None
        self._alerted: list[int] = []
        self._pending: tuple[np.ndarray, float | None] | None = None
        self.animation_time: float | None = None  # clip time of the goals last sent
        self._last_send: float | None = None
        self.last_cycle_s = 0.0  # set by whoever runs the cycles (rate 0 look-ahead)

    # ------------------------------------------------------------------ setup

    def bind(self, skeleton: Skeleton) -> None:
        self.skeleton = skeleton
        self.joint_map = JointMap(skeleton, self.config)
        # Drive samples clips with a mimic-free twin of the skeleton: servos never drive
        # mimic joints, and updating them is most of a sample's cost.
        self._drive_skeleton = replace(skeleton, mimic={}) if skeleton.mimic else skeleton
        self._targets = None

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

    def play(self, clip: Clip, playhead: float = 0.0, speed: float = 1.0, loop: str = "repeat"):
        """Drive a clip by clock time (no watchdog). A clip the rig cannot play (other
        joints) raises here, not as a silent hold in every cycle."""
        if self._drive_skeleton is not None:
            self._targets = self._clip_targets(clip)
        self.source = Source(self.clock(), clip, playhead, speed, True, loop, expires=False)

    def set_pose(self, pose: Pose) -> None:
        """Drive toward this pose; it must be refreshed within watchdog_s."""
        self.source = Source(self.clock(), pose=pose.copy(), expires=True)

    # ------------------------------------------------------------------ measured

    @property
    def measured_ticks(self) -> np.ndarray | None:
        with self._pose_lock:
            return None if self._measured_ticks is None else self._measured_ticks.copy()

    @property
    def measured_values(self) -> np.ndarray | None:
        ticks = self.measured_ticks
        if ticks is None or self.joint_map is None:
            return None
        return self.joint_map.values_from_ticks(ticks)

    @property
    def measured_pose(self) -> Pose | None:
        """The whole skeleton posed from the latest present positions."""
        with self._pose_lock:
            ticks = self._measured_ticks
            cached = self._measured_pose
        if ticks is None or self.joint_map is None:
            return None
        if cached is None:
            cached = self.joint_map.pose_from_ticks(ticks)
            with self._pose_lock:
                if self._measured_ticks is ticks:
                    self._measured_pose = cached
        return cached

    def _store_present(self, ticks: np.ndarray, ok: np.ndarray) -> None:
        self.present_ticks = ticks
        self.present_ok = ok
        with self._pose_lock:
            self._measured_ticks = ticks
            self._measured_pose = None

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
            self._pending = None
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
                if self.config.on_exit == "torque_off":
                    try:
                        bus.torque_off_all()
                    except BusError:
                        pass
                raise
            self.goal_ticks = goal
            self._store_present(present, np.ones(len(j), dtype=bool))
            self._pending = None
            self._last_send = None
            self.monitor.success()
            self.machine.fire(Event.DRIVE_STARTED)

    def _check_inside_limits(self, present: np.ndarray) -> None:
        """Torque may engage only where the first goal is next to the servo: a servo past
        its limit by more than one cycle's step would jump to the limit at full speed."""
        lim = self.limiter
        past = np.maximum(lim.lo - present, present - lim.hi)
        first_dt = 1.0 / self.rate_hz if self.rate_hz > 0 else 1e-3  # _dt() of a first send
        far = np.flatnonzero(past > lim.max_step_ticks(first_dt))
        if not len(far):
            return
        a = self.config.arrays
        angles = np.degrees(a.ticks_to_angles(present))
        parts = [
            f"{self.bus.servo(int(a.ids[k]))} is at {angles[k]:.1f}°, outside its limits "
            f"{np.degrees(a.min_rad[k]):g}..{np.degrees(a.max_rad[k]):g}°"
            for k in far
        ]
        raise HardwareError(
            "; ".join(parts) + f" ({self.config.describe()}). Not driving: move it inside by "
            "hand (`twin mirror` shows the angles), or widen min_deg/max_deg in the config."
        )

    def enter_mirror(self, token: int) -> None:
        bus = self.bus
        with bus.lock:
            bus.set_torque(False)
            present = bus.read_positions_strict()
            self._not_stopped(token, "the switch to mirror")
            self._store_present(present, np.ones(len(self.config.joints), dtype=bool))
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
        if apply_exit and streaming and self.config.on_exit == "hold":
            self._brake()
        machine.fire(Event.STOPPED)
        self._pending = None
        if apply_exit and was_on:
            self.exit_unconfirmed = self._apply_on_exit(hold=streaming or was_mode is Mode.DRIVE)

    def _apply_on_exit(self, hold: bool) -> list[int]:
        """Torque off (servo by servo, then the emergency broadcast for any that failed)
        or, for on_exit = hold after drive, ask each servo that its torque is still on
        (mirror had torque off: it stays off). Sets exit_action; returns the ids that did
        not confirm it."""
        bus = self.bus
        hold = hold and self.config.on_exit == "hold"
        self.exit_action = "holding the last goal (torque on)" if hold else "torque off"
        if not hold:
            try:
                bus.set_torque(False)
                return []
            except BusError:
                try:
                    return bus.torque_off_all()
                except BusError:
                    return list(self.config.servo_ids)
        unconfirmed = []
        for sid in self.config.servo_ids:
            try:
                if bus.read(sid, ITEM["Torque Enable"], alert=False) != 1:
                    unconfirmed.append(sid)
            except BusError:
                unconfirmed.append(sid)
        return unconfirmed

    def _brake(self, limit_s: float = 2.0) -> None:
        """Bring the goals to a stop at the acceleration limit, as the watchdog's hold does,
        instead of freezing them mid-move (a stop from full speed in one cycle); at most
        limit_s, and not past an emergency stop or a failed write."""
        dt = 1.0 / self.rate_hz if self.rate_hz > 0 else 0.01
        token = self.estops
        end = self.clock() + limit_s
        while np.any(self.limiter.velocity) and self.clock() < end:
            goals = self.limiter.hold(dt)
            with self.bus.lock:
                if self.estops != token:
                    return
                try:
                    self.bus.write_goals(goals)
                except BusError:
                    return
            self.goal_ticks = goals
            time.sleep(dt)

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
            self._reboot_alerted()
        try:
            bus.check_servos([j.model_number for j in self.config.joints])
        except (BusError, HardwareError) as exc:
            if isinstance(exc, BusError) and exc.servo_id is None:
                bus.close()  # reopen next time (an unplugged adapter)
            raise
        with bus.lock:
            self._not_stopped(token, "recovery")
            self._alerted = []
            self.monitor.success()
            target = Mode.OFF if state is DriveState.ESTOP else self.machine.resume_mode
            self.machine.fire(Event.RECOVERED)
            if target is Mode.DRIVE:
                self.enter_drive(token)
            elif target is Mode.MIRROR:
                self.enter_mirror(token)

    def _reboot_alerted(self) -> None:
        bus = self.bus
        for sid in self._alerted:
            bus.reboot(sid)
        deadline = time.monotonic() + 3.0
        for sid in self._alerted:
            while True:
                try:
                    bus.ping(sid)
                    break
                except BusError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.02)
        for sid in self._alerted:
            bits = bus.hardware_error(sid)
            if bits:
                raise ServoHardwareError(
                    f"{bus.servo(sid)}: hardware error persists after reboot: "
                    f"{hardware_error_words(bits)}",
                    sid,
                    bits,
                )

    def _enter_fault(self, event: Event, message: str) -> None:
        if self.machine.fire(event, message):
            self._pending = None

    # ------------------------------------------------------------------ cycles

    @property
    def active(self) -> bool:
        return self.machine.active

    def cycle(self, now: float, t_next: float | None) -> None:
        """One cycle of the current mode; an unexpected error is a fault, never a crash."""
        try:
            if self.machine.mode is Mode.DRIVE:
                self.drive_cycle(now, t_next)
            else:
                self.mirror_cycle()
        except Exception as exc:  # never let the loop die: report it as a fault
            self.bus.release()  # the cycle may have left replies unread
            self._enter_fault(Event.COMM_FAULT, f"internal error in the bus loop: {exc!r}")

    def _compute_goals(self, t_send: float, dt: float) -> tuple[np.ndarray, float | None]:
        """(goals, clip time they were sampled at, or None) for a send at t_send."""
        src = self.source
        if src is None or (src.expires and t_send - src.wall > self.config.watchdog_s):
            self.machine.fire(Event.SOURCE_LOST)
            return self.limiter.hold(dt), None
        self.machine.fire(Event.SOURCE_FRESH)
        at = None
        try:
            if src.clip is not None:
                self._targets = targets = self._clip_targets(src.clip)
                at = src.time_at(t_send)
                target = targets.ticks(at)
            else:
                target = self.joint_map.target_ticks(src.pose)
        except (TwinError, RuntimeError, ValueError, IndexError, KeyError):
            return self.limiter.hold(dt), None  # the clip was being edited: hold this cycle
        return self.limiter.step(target, dt), at

    def _clip_targets(self, clip: Clip) -> PoseTargets | JointValueTargets:
        return clip_targets(
            clip, self._drive_skeleton, self.joint_map, self._targets, self.joint_value_clips
        )

    def _dt(self, now: float) -> float:
        if self.rate_hz > 0:
            return 1.0 / self.rate_hz
        if self._last_send is None:
            return 1e-3
        return min(max(now - self._last_send, 1e-4), MAX_ASAP_DT)

    def drive_cycle(self, now: float, t_next: float | None) -> None:
        bus = self.bus
        with bus.lock:
            if not self.machine.streaming:
                return  # an emergency stop came first
            if self._pending is None:
                self._pending = self._compute_goals(now, self._dt(now))
            goals, at = self._pending
            try:
                bus.write_goals(goals)
            except BusError as exc:
                self._bus_failure(exc)  # _pending stays: the same goal is sent again next cycle
                return
            self.goal_ticks = goals
            self.animation_time = at
            self._last_send = now
            try:
                bus.request_positions()
            except BusError as exc:
                self._pending = None
                self._bus_failure(exc)
                return
            # the replies are on the wire: compute the next goals meanwhile
            if t_next is None:
                t_next = now + max(self.last_cycle_s, 1e-4)
            self._pending = self._compute_goals(t_next, self._dt(t_next))
            try:
                res = bus.receive_positions()
            except BusError as exc:
                self._bus_failure(exc)
                return
        self._store_present(res.ticks, res.ok)
        err = (goals - res.ticks) / self.config.arrays.ticks_per_rad
        self.tracking_error_deg = np.where(res.ok, np.degrees(err), np.nan)
        self._check_result(res)

    def mirror_cycle(self) -> None:
        bus = self.bus
        with bus.lock:
            if self.machine.mode is not Mode.MIRROR or self.machine.state is not DriveState.RUNNING:
                return
            try:
                res = bus.read_positions()
            except BusError as exc:
                self._bus_failure(exc)
                return
        self._store_present(res.ticks, res.ok)
        self._check_result(res)

    @property
    def good_span_s(self) -> float:
        """Seconds from the first to the last cycle every servo answered."""
        if self._good_first is None:
            return 0.0
        return self._good_last - self._good_first

    def _check_result(self, res) -> None:
        if res.ok.all():
            now = self.clock()
            self.good_cycles += 1
            if self._good_first is None:
                self._good_first = now
            self._good_last = now
        if res.alerts:
            self._hardware_alert(res.alerts)
        elif not res.ok.all():
            self._comm_failure({self.bus.servo(s): why for s, why in res.reasons.items()})
        else:
            self.monitor.success()

    def _bus_failure(self, exc: BusError) -> None:
        self._comm_failure({self.bus.servo(exc.servo_id): exc.reason})

    def _comm_failure(self, who_reasons: dict[str, str]) -> None:
        if len(who_reasons) == len(self.config.joints) and len(set(who_reasons.values())) == 1:
            why = next(iter(who_reasons.values()))
            who_reasons = {f"every servo ({self.bus.where()})": why}
        message = self.monitor.failure(who_reasons)
        if message is not None:
            self._enter_fault(Event.COMM_FAULT, message)

    def _hardware_alert(self, ids: list[int]) -> None:
        bus = self.bus
        parts = []
        for sid in ids:
            try:
                words = hardware_error_words(bus.hardware_error(sid))
                parts.append(f"{bus.servo(sid)}: hardware error: {words}")
            except BusError as exc:
                parts.append(f"{bus.servo(sid)}: hardware error (status unreadable: {exc.reason})")
        self._alerted = list(ids)
        self._enter_fault(Event.HARDWARE_ALERT, "; ".join(parts) + "; streaming stopped")
