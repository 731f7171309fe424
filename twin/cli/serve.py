"""`twin serve`: the arm host on the machine wired to the servos, on Zenoh in ROS 2's format."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from twin.cli.checks import integer, number, seconds
from twin.errors import TwinError


def add_net_arguments(p, listen: bool) -> None:
    from twin.net import topics

    g = p.add_argument_group("network (Zenoh, in rmw_zenoh's format)")
    if listen:
        g.add_argument(
            "--listen",
            action="append",
            metavar="ENDPOINT",
            help=f"where peers connect (default {topics.DEFAULT_LISTEN}, this machine only); "
            "repeatable. A network address needs --zenoh-config with authentication and "
            "access control, or --insecure",
        )
    g.add_argument(
        "--domain",
        type=integer(0, 232),
        default=0,
        metavar="N",
        help="ROS domain id, the first chunk of every key (default 0)",
    )
    g.add_argument(
        "--zenoh-config",
        type=Path,
        metavar="FILE",
        help="a Zenoh config (JSON5) with TLS, user/password and access_control settings",
    )


def register(sub) -> None:
    from twin.cli.args import add_model_arguments
    from twin.cli.arm import add_bus_arguments

    p = sub.add_parser(
        "serve",
        help="host the arm on the network (Zenoh, ROS 2 wire format)",
        description=(
            "Own the servos and serve them over Zenoh in rmw_zenoh's format: /joint_states "
            "(measured, radians and metres, the model's joint names) and "
            "/twin/commanded_joint_states at --publish-hz, /twin/status; accepts a pose "
            "stream (/twin/pose_target), a clip to play on this host's clock (/twin/clip) "
            "and trajectory_msgs/msg/JointTrajectory on /arm_controller/joint_trajectory, "
            "all through the config's limits, ramp and watchdog. One peer drives at a time "
            "(`twin drive --connect`, `twin view --connect --mode drive`); any peer can "
            "press the emergency stop. A lost driver makes the arm hold. Starts in mirror "
            "(torque off) until someone drives. Ctrl-C is an emergency stop."
        ),
    )
    add_bus_arguments(p, streams=False)  # the bus loop runs in this process
    add_model_arguments(p)
    add_net_arguments(p, listen=True)
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="also connect to this Zenoh endpoint (a router, e.g. rmw_zenohd); repeatable",
    )
    p.add_argument(
        "--publish-hz",
        type=number(0, 10_000, open_lo=True, what=" Hz"),
        default=100.0,
        metavar="HZ",
        help="joint state messages per second (default 100; the bus rate caps it)",
    )
    p.add_argument(
        "--rate", type=number(0, 10_000, what=" Hz"), metavar="HZ", help="bus cycles per second"
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="allow a network endpoint without authentication (prints a loud warning)",
    )
    p.add_argument("--duration", type=seconds(), metavar="S", help="stop after S seconds")
    p.set_defaults(func=run_serve)


def run_serve(args: argparse.Namespace) -> int:
    from twin.cli.args import load_model_for
    from twin.cli.arm import _interrupted, serial_port
    from twin.hardware.config import load_config
    from twin.hardware.ecs_adapter import HardwareSystem
    from twin.net import topics
    from twin.net.arm import HardwareArm
    from twin.net.node import check_endpoint, open_session
    from twin.net.security import check_exposure
    from twin.net.server import ArmServer

    listen = [check_endpoint(e, "--listen") for e in (args.listen or [topics.DEFAULT_LISTEN])]
    connect = [check_endpoint(e, "--connect") for e in (args.connect or [])]
    if not 0 <= args.domain <= 232:
        raise TwinError(f"--domain {args.domain}: a ROS domain id is 0..232")
    if not 0 < args.publish_hz <= 1000:
        raise TwinError(f"--publish-hz {args.publish_hz:g}: must be in (0, 1000]")
    check_exposure(listen + connect, args.zenoh_config, args.insecure)
    config = load_config(args.config)
    skeleton = load_model_for(args, config).skeleton  # the joint names it publishes
    with serial_port(args, config) as (device, baud):
        hw = HardwareSystem(config, skeleton, port=device, baudrate=baud, rate_hz=args.rate)
        server = session = None
        stopped = False
        try:
            hw.start()
            arm = HardwareArm(hw)
            hw.set_mode("mirror")
            session = open_session(listen, connect, args.zenoh_config)
            server = ArmServer(arm, session, args.domain, args.publish_hz)
            print(
                f"serving {config.name} ({hw.bus.where()}) on {', '.join(listen)}, domain "
                f"{args.domain}: /joint_states at {args.publish_hz:g} Hz; mirror until a "
                "peer drives; Ctrl-C stops",
                flush=True,
            )
            t0 = time.monotonic()
            while args.duration is None or time.monotonic() - t0 < args.duration:
                time.sleep(0.1)
            return 0
        except KeyboardInterrupt as exc:  # Ctrl-C: emergency stop; SIGTERM/SIGHUP: on_exit
            stopped = True
            return _interrupted(exc, config, hw)
        finally:
            if server is not None:
                server.close()
            if session is not None:
                session.close()
            if not stopped:
                hw.stop()
            sys.stderr.flush()


# ---------------------------------------------------------------------- remote twins


def add_connect_argument(p) -> None:
    """--connect ENDPOINT (and --domain, --zenoh-config) for mirror, drive and view."""
    p.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help="the arm served by `twin serve` at this Zenoh endpoint (e.g. "
        "tcp/192.168.1.20:7447) instead of a local port",
    )
    p.add_argument(
        "--domain", type=integer(0, 232), default=0, metavar="N", help="ROS domain id (default 0)"
    )
    p.add_argument(
        "--zenoh-config",
        type=Path,
        metavar="FILE",
        help="a Zenoh config (JSON5) with the credentials the host asks for",
    )


def check_connect(args) -> list[str]:
    from twin.net.node import check_endpoint

    if args.sim or args.port:
        raise TwinError("--connect goes without --sim and --port (the host owns the servos)")
    return [check_endpoint(args.connect, "--connect")]


def open_remote(args, role: str, skeleton=None, rig=None):
    from twin.net.remote import RemoteArm

    remote = RemoteArm(
        check_connect(args), skeleton, domain=args.domain, role=role,
        zenoh_config=args.zenoh_config, rig=rig,
    )  # fmt: skip
    try:
        remote.wait_connected()
    except BaseException:
        remote.stop()
        raise
    return remote


def _remote_loop(args, remote, world, status) -> int:
    t0 = last = shown = time.monotonic()
    while True:
        time.sleep(1 / 30)
        now = time.monotonic()
        if world is not None:
            world.update(now - last)
        last = now
        if remote.state in ("estop", "fault", "hardware_error"):
            print(f"stopped: the host says {remote.state}: {remote.fault}", file=sys.stderr)
            return 1
        if remote.mode == "drive" and not remote.driving:
            print("stopped: the host ended this drive", file=sys.stderr)
            return 1
        if now - shown >= 0.5:
            shown = now
            print(f"{now - t0:6.1f} s  {status()}", flush=True)
        if args.duration is not None and now - t0 >= args.duration:
            return 0


def _values_line(remote) -> str:
    import numpy as np

    values = remote.measured_values
    if values is None:
        return "no reading yet"
    if getattr(remote, "json_lines", False):
        return json.dumps({"stamp_ns": remote.last_stamp_ns, "names": remote.joint_names,
                           "positions": [float(v) for v in values]})  # fmt: skip
    return (
        "  ".join(
            f"{n} {np.degrees(v):+7.2f}°" for n, v in zip(remote.joint_names, values, strict=True)
        )
        + f"  ({remote.cycle_hz:.0f} Hz, host {remote.state})"
    )


def run_remote_mirror(args) -> int:
    remote = open_remote(args, "mirror")
    remote.json_lines = getattr(args, "json", False)
    try:
        print(f"mirroring the arm served on {remote.where}", flush=True)
        status = _remote_loop(args, remote, None, lambda: _values_line(remote))
        print(_values_line(remote), flush=True)
        return status
    except KeyboardInterrupt as exc:
        from twin.exit_guard import exit_status

        return exit_status(exc)
    finally:
        remote.stop()


def run_remote_drive(args, clip) -> int:
    remote = open_remote(args, "drive")
    try:
        remote.claim(recover=getattr(args, "recover", False))
        remote.play_clip(clip, "repeat")
        print(f"driving {clip.name!r} on the arm served on {remote.where} (played on its "
              "clock); Ctrl-C is an emergency stop", flush=True)  # fmt: skip
        return _remote_loop(args, remote, None, lambda: _values_line(remote))
    except KeyboardInterrupt as exc:  # Ctrl-C: emergency stop; SIGTERM/SIGHUP: release
        from twin.exit_guard import exit_status, is_emergency_stop

        if is_emergency_stop(exc):
            remote.emergency_stop()
            print("\nemergency stop sent to the host", file=sys.stderr)
        else:
            print("\nreleased the arm: the host holds it", file=sys.stderr)
        return exit_status(exc)
    finally:
        remote.stop()


def remote_hook(args, mode: str):
    """A scene hook (see twin.app.build_scene) that attaches the arm served at --connect:
    a RemoteArm on the rig; in drive mode it claims driving and a ghost rig shows the
    measured pose, as a local port's hook does."""

    def hook(scene):
        from twin.assets import spawn_model
        from twin.hardware.ghost import MeasuredPoseSystem
        from twin.render.components import Ghost

        world = scene.world
        remote = open_remote(args, "view", scene.model.skeleton, rig=scene.rig)
        world.add_system(remote)
        if mode == "drive":
            ghost = spawn_model(world, scene.model, name="measured arm")
            world.add(ghost, Ghost())
            world.add_system(MeasuredPoseSystem(remote, ghost))
            try:
                remote.claim()
            except BaseException:
                remote.stop()
                raise
        return remote

    hook.device = args.connect
    hook.mode = mode
    return hook


def run_mcap_record(args) -> int:
    """`twin record --mcap FILE`: joint states as ROS 2 messages until --duration or Ctrl-C
    (either way the file is finished and kept)."""
    from twin.net.recording import McapRecorder

    rec = McapRecorder(args.mcap)
    t0 = time.monotonic()
    try:
        if args.connect:
            _record_remote(args, rec)
        else:
            _record_local(args, rec)
    except KeyboardInterrupt:
        pass
    finally:
        path = rec.close()
    print(f"wrote {rec.count} joint states ({time.monotonic() - t0:.1f} s) to {path}", flush=True)
    return 0


def _wait(args) -> None:
    t0 = time.monotonic()
    while args.duration is None or time.monotonic() - t0 < args.duration:
        time.sleep(0.05)


def _record_remote(args, rec) -> None:
    from twin.net import topics
    from twin.net.node import RosNode, open_session

    session = open_session((), check_connect(args), args.zenoh_config)
    node = RosNode(session, f"twin_record_{__import__('os').getpid()}", args.domain)
    try:
        for topic, mtype in (topics.JOINT_STATES, topics.COMMANDED):

            def on(payload, att, sample, topic=topic):
                now = time.time_ns()
                rec.write(topic, payload, now, att.timestamp_ns if att is not None else now)

            node.subscribe(topic, mtype, on)
        print(f"recording the arm served on {args.connect} to {args.mcap}", flush=True)
        _wait(args)
    finally:
        node.close()
        session.close()


def _record_local(args, rec) -> None:
    from twin.cli.args import load_model_for
    from twin.cli.arm import serial_port
    from twin.hardware.config import load_config
    from twin.hardware.ecs_adapter import HardwareSystem
    from twin.net import rmw, topics
    from twin.net.arm import HardwareArm

    config = load_config(args.config)
    skeleton = load_model_for(args, config).skeleton
    with serial_port(args, config) as (device, baud):
        hw = HardwareSystem(config, skeleton, port=device, baudrate=baud)
        try:
            hw.start()
            arm = HardwareArm(hw)
            hw.set_mode("mirror")
            print(f"recording {hw.bus.where()} (torque off) to {args.mcap}", flush=True)
            t0 = time.monotonic()
            cycle = -1
            while args.duration is None or time.monotonic() - t0 < args.duration:
                r = arm.wait_reading(cycle, timeout=0.2)
                if r is None:
                    continue
                cycle = r.cycle
                cdr = rmw.joint_state_bytes(arm.joint_names, r.measured, r.stamp_ns)
                rec.write(topics.JOINT_STATES[0], cdr, time.time_ns(), r.stamp_ns)
        finally:
            hw.stop()
