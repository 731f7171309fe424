"""`twin scan | drive | mirror | record | calibrate`: the arm from the command line.

Every verb takes --config FILE (default: the OpenMANIPULATOR-X joint map), --port
DEVICE or --sim (a simulated servo bus for the config, in its own process, with
timing true to the baud rate), and --baud N. Ctrl-C is an emergency stop: torque
off on every servo, exit status 130.

Other commands (twin view) reuse add_bus_arguments() and serial_port()."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from twin.cli.checks import baud_rate, number, seconds
from twin.errors import ConfigError, HardwareError, TwinError
from twin.exit_guard import describe, exit_status, is_emergency_stop, note
from twin.hardware.config import (
    ArmConfig,
    default_config_path,
    limits_that_fit,
    load_config,
    save_zero_offsets,
)
from twin.hardware.drive.realtime import REALTIME


def add_bus_arguments(p: argparse.ArgumentParser, streams: bool = True) -> None:
    """--config, --port / --sim, --baud; for commands that stream (an arm host runs the bus
    loop), --realtime."""
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"arm joint map, TOML (default: {default_config_path().name}, the OpenMANIPULATOR-X)",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--port", metavar="DEVICE", help="serial device of the servo bus (default: the config's)"
    )
    where.add_argument(
        "--sim",
        action="store_true",
        help="use a simulated servo bus for the config (no arm needed)",
    )
    p.add_argument(
        "--baud", type=baud_rate(), metavar="N", help="baud rate (default: the config's)"
    )
    if streams:
        p.add_argument(
            "--realtime",
            choices=REALTIME,
            help="the bus loop's priority: auto (real-time where the OS permits), on (refuse "
            "to run without it), off (default: the config's bus.realtime, auto)",
        )


def load_bus_config(args) -> ArmConfig:
    """The config of --config, with --realtime where given."""
    config = load_config(args.config)
    realtime = getattr(args, "realtime", None)
    return config if realtime is None else dataclasses.replace(config, realtime=realtime)


@contextlib.contextmanager
def serial_port(args, config: ArmConfig) -> Iterator[tuple[str, int]]:
    """(device, baud rate) for args: the given port, the config's, or a started simulator."""
    baud = args.baud or config.baudrate
    if not getattr(args, "sim", False):
        yield (args.port or config.port), baud
        return
    from twin.hardware.sim import SimBusProcess

    models = {j.servo_id: j.model for j in config.joints}
    sim = SimBusProcess(
        config.servo_ids,
        models=models,
        baudrate=baud,
        true_timing=True,
        realtime=config.realtime != "off",
    )
    sim.start()
    try:
        print(f"simulated servo bus on {sim.device} ({len(models)} servos)", file=sys.stderr)
        yield sim.device, baud
    finally:
        sim.close()


def _skeleton(args, config: ArmConfig):
    """The skeleton of --model, else of the config's model, else of the bundled arm."""
    from twin.cli.args import load_model_for

    return load_model_for(args, config).skeleton


def _servo_list(ids) -> str:
    return ", ".join(map(str, ids))


def _report_exit(action: str, ids, unconfirmed, servo) -> None:
    """'<action> on servos …' and, for servos that did not confirm it, a warning naming them."""
    confirmed = "" if unconfirmed else "; confirmed by every servo"
    note(f"{action} on servos {_servo_list(ids)}{confirmed}")
    if unconfirmed:
        note(
            "warning: not confirmed by "
            + ", ".join(servo(s) for s in unconfirmed)
            + ": it may still have torque; check it"
        )


def stop_servos(hw, exc: BaseException | None = None) -> list[int] | None:
    """End a HardwareSystem as the process ends, and say whether every servo confirmed it.

    exc is what ends it: Ctrl-C is an emergency stop (torque off, whatever on_exit says,
    even while connecting); anything else (SIGTERM, SIGHUP, an error, the end of the
    command) applies on_exit. Returns the ids that did not confirm, or None when the
    servos were never driven."""
    emergency = exc is not None and is_emergency_stop(exc)
    if emergency or (isinstance(exc, KeyboardInterrupt) and hw.config.on_exit == "torque_off"):
        unconfirmed = hw.emergency_stop()  # the fastest torque off, even with the thread stuck
        hw.stop()
        what = ("\nemergency stop" if emergency else "on_exit") + ": torque off"
    else:
        unconfirmed = hw.stop()
        what = f"on_exit: {hw.exit_action}"
    if unconfirmed is not None:
        _report_exit(what, hw.config.servo_ids, unconfirmed, hw.bus.servo)
    return unconfirmed


def _interrupted(exc: KeyboardInterrupt, config, hw=None, bus=None) -> int:
    """Ctrl-C: an emergency stop (torque off on every servo, whatever on_exit says).
    SIGTERM / SIGHUP: the config's on_exit (torque off, or brake and hold). Reports
    which servos confirmed it; returns 128 + the signal (130 for Ctrl-C)."""
    emergency = is_emergency_stop(exc)
    if not emergency:
        note(f"\ntwin: {describe(exc)}")
    if hw is not None:
        if stop_servos(hw, exc) is None:
            note("the servos were not driven: left as they were")
    elif emergency or config.on_exit == "torque_off":
        try:
            unconfirmed = bus.torque_off_all()
        except TwinError:
            unconfirmed = list(config.servo_ids)
        what = "\nemergency stop" if emergency else "on_exit"
        _report_exit(f"{what}: torque off", config.servo_ids, unconfirmed, bus.servo)
    else:
        note("on_exit = hold: torque left as it was")
    return exit_status(exc)


def _fmt_values(names, types, values) -> str:
    parts = []
    for name, kind, v in zip(names, types, values, strict=True):
        if kind == "prismatic":
            parts.append(f"{name} {v * 1000:+7.2f} mm")
        else:
            parts.append(f"{name} {np.degrees(v):+7.2f}°")
    return "  ".join(parts)


# ---------------------------------------------------------------------- registration


def _verb(
    sub, name: str, func, help: str, description: str, streams: bool = True
) -> argparse.ArgumentParser:
    """A subcommand with the bus arguments, running func."""
    from twin.cli.args import add_model_arguments

    p = sub.add_parser(name, help=help, description=description)
    add_bus_arguments(p, streams)
    add_model_arguments(p)
    p.set_defaults(func=func)
    return p


def register(sub) -> None:
    from twin.cli.serve import add_connect_argument

    p = _verb(
        sub,
        "scan",
        run_scan,
        help="list the servos that answer on a port",
        description="Ping the servos on the bus (a broadcast ping, then each one) and list "
        "id, model name and number, firmware, and the joint the config maps to each.",
        streams=False,
    )
    p.add_argument("--ids", help="ids to ping one by one, e.g. 1-20,100 (default: broadcast)")
    p.add_argument(
        "--all-rates",
        action="store_true",
        help="try every X-series baud rate, not just --baud: finds a servo after a baud "
        "change or a factory reset (57600 bps, ID 1); about a second a rate",
    )

    p = _verb(
        sub,
        "drive",
        run_drive,
        help="stream a clip to the arm",
        description="Play a clip and stream its joint angles to the servos at a fixed rate "
        "(one sync write of goals and one sync read of present positions per cycle), "
        "limited to the config's joint limits, velocities and accelerations. Loops until "
        "Ctrl-C (an emergency stop: torque off) or --duration.",
    )
    p.add_argument("--clip", type=Path, metavar="FILE", help="clip JSON (default: wave.json)")
    p.add_argument(
        "--from-mcap",
        type=Path,
        metavar="FILE",
        help="replay the commanded (else measured) joint states of an MCAP recording",
    )
    p.add_argument(
        "--rate",
        type=number(0, 10_000, what=" Hz"),
        metavar="HZ",
        help="bus cycles per second (0 = as fast as possible)",
    )
    p.add_argument("--duration", type=seconds(), metavar="S", help="stop after S seconds")
    p.add_argument(
        "--clamp",
        action="store_true",
        help="drive a clip whose keys leave the joint limits, clamped (default: refuse it)",
    )
    p.add_argument(
        "--recover", action="store_true", help="with --connect: clear the host's emergency stop"
    )
    add_connect_argument(p)

    p = _verb(
        sub,
        "mirror",
        run_mirror,
        help="show the arm's joint angles as you move it by hand",
        description="Torque off; read the servos' present positions at the bus rate, pose "
        "the rig from them and print the joint angles.",
    )
    p.add_argument(
        "--rate", type=number(0, 10_000, what=" Hz"), metavar="HZ", help="bus cycles per second"
    )
    p.add_argument("--duration", type=seconds(), metavar="S", help="stop after S seconds")
    p.add_argument("--json", action="store_true", help="with --connect: print each reading as JSON")
    add_connect_argument(p)

    p = _verb(
        sub,
        "record",
        run_record,
        help="record a clip by moving the arm by hand",
        description="Torque off; move the arm by hand. Each Enter captures the present pose "
        "as a keyframe (--spacing seconds apart); q (or the end of input) saves the clip.",
    )
    p.add_argument("--out", type=Path, metavar="FILE", help="clip JSON to write")
    p.add_argument(
        "--mcap",
        type=Path,
        metavar="FILE",
        help="instead: record the measured (and, from a served arm, commanded) joint states "
        "as ROS 2 messages in an MCAP file until --duration or Ctrl-C",
    )
    p.add_argument("--duration", type=seconds(), metavar="S", help="with --mcap: stop after S s")
    add_connect_argument(p)
    p.add_argument(
        "--spacing", type=seconds(3600), default=1.0, metavar="S", help="seconds between keyframes"
    )
    p.add_argument("--name", help="clip name (default: the file name)")

    p = _verb(
        sub,
        "calibrate",
        run_calibrate,
        help="store the arm's present pose as its zero (rest) pose in the config",
        description="Turns torque off; put the arm in the model's rest pose by hand and "
        "press Enter, then this writes each servo's present position as the joint's "
        "zero_offset_ticks into the config file (only those lines change; the old file is "
        "kept as <file>.bak). A limit that the new zero would put past the servo's range "
        "(0..4095) shrinks to the last tick the servo reaches, and says so.",
        streams=False,
    )
    p.add_argument("--yes", action="store_true", help="do not wait for Enter")


# ---------------------------------------------------------------------- verbs


def _parse_ids(text: str) -> list[int]:
    ids: set[int] = set()
    try:
        for part in text.split(","):
            if "-" in part:
                a, b = part.split("-", 1)
                ids.update(range(int(a), int(b) + 1))
            elif part.strip():
                ids.add(int(part))
    except ValueError:
        raise HardwareError(f"--ids {text!r}: use numbers and ranges like 1-20,100") from None
    bad = [i for i in ids if not 0 <= i <= 252]
    if bad:
        raise HardwareError(f"--ids: servo ids are 0..252, got {bad[0]}")
    return sorted(ids)


def _bus(config, device, baud):
    from twin.hardware.dxl.bus import DynamixelBus

    return DynamixelBus(
        device, baud, config.servo_ids, names=config.joint_names, latency_ms=config.latency_timer_ms
    )


def _scan_all_rates(args, config, ids) -> int:
    from twin.hardware.dxl.control_table import BAUD_RATES

    rows = []
    with serial_port(args, config) as (device, baud):
        for rate in BAUD_RATES:
            print(f"scanning {device} at {rate} baud ...", file=sys.stderr, flush=True)
            bus = _bus(config, device, rate)
            with bus:
                try:
                    rows += [(rate, s) for s in bus.scan(ids)]
                except KeyboardInterrupt as exc:
                    return _interrupted(exc, config, bus=bus)
    if not rows:
        raise HardwareError(
            f"port {device}: no servo answers at any of {', '.join(map(str, BAUD_RATES))} "
            "baud. Check the power supply and the cable."
        )
    joints = {j.servo_id: j for j in config.joints}
    print(f"port {device}: {len(rows)} servo{'s' if len(rows) != 1 else ''}")
    print(f"{'baud':>8}  {'id':>4}  {'model':<12} {'number':>6}  {'firmware':>8}  joint")
    for rate, s in rows:
        j = joints.get(s.servo_id)
        note = j.name if j else "-"
        if j and rate != config.baudrate:
            note += f" (config says {config.baudrate} baud)"
        print(
            f"{rate:>8}  {s.servo_id:>4}  {s.model_name:<12} {s.model_number:>6}  "
            f"{s.firmware:>8}  {note}"
        )
    return 0


def run_scan(args) -> int:
    config = load_config(args.config)
    ids = _parse_ids(args.ids) if args.ids else None
    if getattr(args, "all_rates", False):
        return _scan_all_rates(args, config, ids)
    with serial_port(args, config) as (device, baud):
        bus = _bus(config, device, baud)
        with bus:
            try:
                found = bus.scan(ids)
            except KeyboardInterrupt as exc:
                return _interrupted(exc, config, bus=bus)
        if not found:
            raise HardwareError(
                f"{bus.where()}: no servo answers. Check the power supply, the cable and the "
                "baud rate (--baud)."
            )
        joints = {j.servo_id: j for j in config.joints}
        print(f"{bus.where()}: {len(found)} servo{'s' if len(found) != 1 else ''}")
        print(f"{'id':>4}  {'model':<12} {'number':>6}  {'firmware':>8}  joint")
        for s in found:
            j = joints.get(s.servo_id)
            note = j.name if j else "-"
            if j and j.model_number != s.model_number:
                note += f" (config says {j.model})"
            print(
                f"{s.servo_id:>4}  {s.model_name:<12} {s.model_number:>6}  {s.firmware:>8}  {note}"
            )
        missing = [j for sid, j in joints.items() if sid not in {s.servo_id for s in found}]
        if missing and ids is None:
            print(
                "missing: " + ", ".join(f"{j.servo_id} ({j.name})" for j in missing),
                file=sys.stderr,
            )
    return 0


def _world_with_rig(skeleton, clip=None):
    from twin.animation.player import AnimationPlayer
    from twin.ecs import World
    from twin.scene import AnimationSystem, Rig

    world = World()
    arm = world.create_entity("arm")
    world.add(arm, Rig(skeleton))
    if clip is not None:
        world.add(arm, AnimationPlayer(clip, loop="repeat"))
        world.add_system(AnimationSystem())
    return world, arm


def _system(config, device, baud, rate=None, skeleton=None):
    """The arm's bus loop, in an arm host process of its own (twin.hardware.host.host)."""
    from twin.hardware.host.host import make_hardware

    return make_hardware(config, skeleton, port=device, baudrate=baud, rate_hz=rate)


def run_drive(args) -> int:
    from twin.animation.clip import sampler_for
    from twin.animation.clipfile import load_clip

    config = load_bus_config(args)
    skeleton = _skeleton(args, config)
    if args.from_mcap is not None:
        from twin.net.recording import clip_from_mcap

        if args.clip is not None:
            raise HardwareError("give --clip or --from-mcap, not both")
        kinds = dict(zip(skeleton.joint_names, skeleton.joint_types, strict=True))
        clip = clip_from_mcap(args.from_mcap, kinds)
    else:
        clip = load_clip(args.clip)
    from twin.hardware.drive.joint_map import JointMap

    sampler_for(clip, skeleton, None)  # a clip for other joints fails here, clearly
    joint_map = JointMap(skeleton, config)
    clamped = _check_clip_limits(clip, args, config, joint_map)
    if args.connect:
        from twin.cli.serve import run_remote_drive

        return run_remote_drive(args, clip)
    if args.rate is not None and args.rate < 0:
        raise HardwareError("--rate must be ≥ 0 (0 = as fast as possible)")
    world, _ = _world_with_rig(skeleton, clip)

    def banner(hw) -> str:
        rate = "as fast as possible" if hw.rate_hz == 0 else f"{hw.rate_hz:g} Hz"
        return f"driving {clip.name!r} on {hw.bus.where()} at {rate}; Ctrl-C stops"

    from twin.hardware.drive.tracking import ClipTracking

    # the goals are the clip limited; this measures the arm against the clip itself
    against_clip = ClipTracking(clip, joint_map)

    def drive_status(hw) -> str:
        line = _drive_status(hw)
        return f"{line}, {against_clip.words()}" if clamped and against_clip.cycles else line

    status, hw = _stream(
        args, config, world, "drive", banner, drive_status, on_cycle=against_clip.record
    )
    if status > 128:  # a signal: _interrupted reported it
        return status
    tracking = f"; tracking error {against_clip.words()}" if against_clip.cycles else ""
    print(f"done: {_driven_words(hw, args.duration)}{tracking}; {exit_words(hw)}", flush=True)
    return _exit_status(hw, status)


def _check_clip_limits(clip, args, config, jm) -> bool:
    """A key outside its joint's limits (the wrong unit, a typo) is an error: driven, it
    would be clamped without a word. --clamp drives it clamped, with a warning (True).
    jm: the JointMap of config on the clip's skeleton."""
    from twin.animation.limits import clip_outside_limits

    lo = np.asarray(config.arrays.min_rad, dtype=float) / jm.ratio
    hi = np.asarray(config.arrays.max_rad, dtype=float) / jm.ratio
    limits = {n: (min(a, b), max(a, b)) for n, a, b in zip(jm.names, lo, hi, strict=True)}
    problems = clip_outside_limits(clip, limits)
    if not problems:
        return False
    where = getattr(args, "clip", None) or getattr(args, "from_mcap", None) or clip.name
    text = f"{where}: " + "; ".join(problems) + f" ({config.describe()})"
    if not getattr(args, "clamp", False):
        raise ConfigError(text + ". Fix the clip, or pass --clamp to drive it clamped.")
    note(f"warning: {text}; driving it clamped to the limits (--clamp)")
    return True


def _driven_words(hw, asked: float | None) -> str:
    """How long and how fast the servos were actually driven (answered cycles only)."""
    if not hw.good_cycles:
        return "no cycle was answered by every servo"
    span = hw.good_span_s
    rate = (hw.good_cycles - 1) / span if span > 0 else 0.0
    words = f"drove {span:.1f} s"
    if asked is not None and span < asked - 0.5:
        words += f" of the {asked:g} s asked"
    words += f", {hw.good_cycles} cycles answered ({rate:.1f} Hz"
    if hw.rate_hz > 0:
        words += f" of {hw.rate_hz:g}"
    return words + ")"


def exit_words(hw) -> str:
    """What on_exit did and whether every servo confirmed it."""
    unconfirmed, n = hw.exit_unconfirmed, len(hw.config.servo_ids)
    if unconfirmed is None:
        return "on_exit not applied: the servos were not driven"
    if unconfirmed:
        return f"{hw.exit_action} NOT confirmed by {len(unconfirmed)} of {n} servos"
    return f"{hw.exit_action}, confirmed by every servo"


def _exit_status(hw, status: int) -> int:
    """status, or 1 (with a warning naming them) when servos did not confirm on_exit."""
    if hw.exit_unconfirmed:
        _report_exit(f"on_exit: {hw.exit_action}", hw.config.servo_ids, hw.exit_unconfirmed,
                     hw.bus.servo)  # fmt: skip
        return 1
    return status


def _drive_status(hw) -> str:
    err = np.abs(hw.tracking_error_deg)
    worst = int(np.nanargmax(err)) if np.any(np.isfinite(err)) else 0
    return (
        f"{hw.cycles:7d} cycles  {hw.cycle_hz:7.1f} Hz  state {hw.state:<7} "
        f"max tracking error {err[worst]:.2f}° ({hw.joint_names[worst]})"
    )


def _mirror_status(hw) -> str:
    values = hw.measured_values
    if values is None:
        return "no reading yet"
    return _fmt_values(hw.joint_names, hw.joint_map.types, values)


def _stream(args, config, world, mode, banner, status, on_cycle=None):
    """A HardwareSystem on world's rig in mode, frames until --duration, a fault (status 1)
    or Ctrl-C (an emergency stop, 130), then stopped (on_exit). Returns (status, system).
    on_cycle(cycle) sees every finished cycle (in the caller's thread with an arm host)."""
    with serial_port(args, config) as (device, baud):
        hw = _system(config, device, baud, args.rate)
        hw.on_cycle = on_cycle
        world.add_system(hw)
        try:
            hw.start()
            world.update(0.0)
            hw.set_mode(mode)
            print(banner(hw), flush=True)
            if hw.scheduling is not None:
                print(f"bus loop: {hw.scheduling.words}", flush=True)
            return _loop(args, hw, world, status), hw
        except KeyboardInterrupt as exc:
            return _interrupted(exc, config, hw=hw), hw
        finally:
            hw.stop()


SLOW_RATE = 0.8  # a bus loop below this share of its target rate is warned about


def _loop(args, hw, world, status) -> int:
    """Frames at ~30 Hz (the bus thread runs at its own rate); a status line twice a second;
    one warning if the bus loop runs far below its target rate."""
    t0 = last = time.perf_counter()
    shown = t0
    warned = False
    while True:
        time.sleep(1 / 30)
        now = time.perf_counter()
        world.update(now - last)
        last = now
        if hw.state in ("fault", "hardware_error", "estop"):
            print(f"stopped: {hw.fault}", file=sys.stderr, flush=True)
            return 1
        if now - shown >= 0.5:
            shown = now
            print(f"{now - t0:6.1f} s  {status(hw)}", flush=True)
            if not warned and now - t0 >= 2.0 and 0 < hw.cycle_hz < SLOW_RATE * hw.rate_hz:
                warned = True
                note(slow_rate_warning(hw.cycle_hz, hw.rate_hz))
        if args.duration is not None and now - t0 >= args.duration:
            return 0


def slow_rate_warning(measured: float, target: float) -> str:
    return (
        f"warning: the bus loop runs at {measured:.1f} Hz of the {target:g} Hz asked: the "
        "machine is busy, or the baud rate and the adapter's latency cannot carry it; "
        "goals arrive late and less smoothly"
    )


def run_mirror(args) -> int:
    if args.connect:
        from twin.cli.serve import run_remote_mirror

        return run_remote_mirror(args)
    config = load_bus_config(args)
    skeleton = _skeleton(args, config)
    world, _ = _world_with_rig(skeleton)

    def banner(hw) -> str:
        return f"mirroring {hw.bus.where()} (torque off: move the arm by hand)"

    status, hw = _stream(args, config, world, "mirror", banner, _mirror_status)
    if status > 128:
        return status
    print(_mirror_status(hw), flush=True)
    note(f"done: {exit_words(hw)}")
    return _exit_status(hw, status)


def run_record(args) -> int:
    from twin.recovery import check_writable

    if args.mcap is not None:
        from twin.cli.serve import run_mcap_record

        return run_mcap_record(args)
    if args.out is None:
        raise HardwareError("record needs --out FILE (a clip) or --mcap FILE (joint states)")
    if not (args.spacing > 0 and math.isfinite(args.spacing)):
        raise HardwareError(f"--spacing {args.spacing:g}: must be a number of seconds > 0")
    check_writable(args.out)  # before anything is captured
    config = load_bus_config(args)
    skeleton = _skeleton(args, config)
    keys: list[np.ndarray] = []
    with serial_port(args, config) as (device, baud):
        hw = _system(config, device, baud, skeleton=skeleton)
        try:
            hw.start()
            hw.set_mode("mirror")
            print(
                "torque off: move the arm by hand. Enter captures a keyframe; q then Enter "
                "(or end of input) saves the clip.",
                file=sys.stderr,
                flush=True,
            )
            while True:
                line = sys.stdin.readline()
                if not line or line.strip().lower() in ("q", "quit"):
                    break
                seen = hw.cycles
                deadline = time.monotonic() + 2.0
                while hw.cycles < seen + 2 and hw.state == "running":
                    if time.monotonic() > deadline:
                        raise HardwareError(f"{hw.bus.where()}: no fresh reading from the servos")
                    time.sleep(0.001)
                if hw.state != "running":
                    raise HardwareError(hw.fault or f"bus state {hw.state}")
                values = hw.measured_values
                keys.append(values)
                t = (len(keys) - 1) * args.spacing
                print(
                    f"keyframe {len(keys)} at {t:g} s: "
                    + _fmt_values(hw.joint_names, hw.joint_map.types, values),
                    flush=True,
                )
        except KeyboardInterrupt as exc:
            status = _interrupted(exc, config, hw=hw)
            _recover_keyframes(args, hw, keys, describe(exc))
            return status
        except TwinError as exc:
            hw.stop()
            _recover_keyframes(args, hw, keys, f"stopped by an error ({exc})")
            raise
        finally:
            hw.stop()
    if not keys:
        raise HardwareError("no keyframes captured (press Enter to capture one); nothing saved")
    from twin.recovery import save_or_recover

    text, seconds = _recorded_clip_text(args, hw, keys)
    path = save_or_recover(args.out, text, f"the {len(keys)} keyframes")
    print(f"saved {len(keys)} keyframes ({seconds:g} s) to {path}", flush=True)
    return 0


def _recorded_clip_text(args, hw, keys) -> tuple[str, float]:
    """The clip file text of the keyframes captured, and its duration."""
    import json

    from twin.animation.clip import Clip, Track
    from twin.animation.clipfile import clip_from_dict, dumps_clip

    values = np.array(keys)
    times = np.arange(len(keys)) * args.spacing
    tracks = {}
    for k, (name, kind) in enumerate(zip(hw.joint_names, hw.joint_map.types, strict=True)):
        tracks[name] = Track(
            times, values=values[:, k], value_kind="position" if kind == "prismatic" else "angle"
        )
    text = dumps_clip(Clip(args.name or args.out.stem, tracks, "slerp"))
    clip_from_dict(json.loads(text), args.out)  # never write what could not be read back
    return text, float(times[-1])


def _recover_keyframes(args, hw, keys, why: str) -> None:
    """A recording cut short keeps its keyframes: in a recovery file, said where."""
    from twin.recovery import write_recovery

    if not keys:
        note(f"record {why}: no keyframe was captured; nothing to keep")
        return
    text, seconds = _recorded_clip_text(args, hw, keys)
    where = write_recovery(args.out.name, text)
    if where is None:
        note(f"record {why}: {len(keys)} keyframes are printed above (no folder was writable)")
        return
    note(
        f"record {why}: the {len(keys)} keyframes captured so far ({seconds:g} s) are saved "
        f"in {where}; {args.out} was not written (`cp {where} {args.out}` to keep them there)"
    )


def _fresh_positions(hw, timeout_s: float = 10.0) -> np.ndarray:
    """Present ticks of a mirror cycle that began after this call and that every servo
    answered; HardwareError naming the fault, or the servos that did not answer."""
    start = hw.cycles
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if hw.state not in ("running", "hold"):
            raise HardwareError(f"calibrate: {hw.fault or 'the bus loop stopped'}")
        if hw.cycles > start + 1 and np.all(hw.present_ok):
            return np.array(hw.present_ticks, dtype=np.int64)
        time.sleep(0.005)
    silent = [s for s, ok in zip(hw.config.servo_ids, hw.present_ok, strict=True) if not ok]
    raise HardwareError(
        f"calibrate: no complete reading of the present positions in {timeout_s:g} s"
        + (f" (no answer from id {', '.join(map(str, silent))})" if silent else "")
    )


def run_calibrate(args) -> int:
    from twin.recovery import check_writable

    config = load_config(args.config)
    if config.path is None:
        raise HardwareError("calibrate needs a config file to write")
    check_writable(config.path, "--config")  # before the arm is posed
    skeleton = _skeleton(args, config)
    with serial_port(args, config) as (device, baud):
        # the arm host in mirror mode: torque off, so the arm can be posed by hand
        hw = _system(config, device, baud, skeleton=skeleton)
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
            return _interrupted(exc, config, hw=hw)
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
