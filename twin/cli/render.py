"""`twin view` (a window with the animation GUI) and `twin render` (images and
animations without a display)."""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

import numpy as np

from twin.cli.checks import integer, number
from twin.errors import ConfigError, RenderError


def parse_size(text: str, largest: int = 8192) -> tuple[int, int]:
    """argparse type for WIDTHxHEIGHT."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"size {text!r} is not WIDTHxHEIGHT, e.g. 640x480"
        ) from None
    if not (16 <= w <= largest and 16 <= h <= largest):
        raise argparse.ArgumentTypeError(f"size {text!r}: each side must be 16..{largest} pixels")
    return w, h


def _vec3(text: str) -> np.ndarray:
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"{text!r} is not three numbers X,Y,Z")
    return v


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


def _fov(text: str) -> float:
    v = _finite(text)
    if not 0 < v < 180:
        raise argparse.ArgumentTypeError(f"--fov {text}: must be between 0 and 180 degrees")
    return v


def _pitch(text: str) -> float:
    v = _finite(text)
    if not -89 <= v <= 89:
        raise argparse.ArgumentTypeError(
            f"--pitch {text}: must be within -89..89 degrees (straight up or down has no "
            "defined up direction; use --eye, --target and --up for that)"
        )
    return v


MAX_FRAMES = 10_000  # a GIF is assembled in memory: one byte a pixel a frame


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not v > 0 or not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return v


def _arms(text: str) -> int:
    from twin.app import MAX_ARMS

    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_ARMS:
        raise argparse.ArgumentTypeError(f"--arms {text}: a whole number 1..{MAX_ARMS}")
    return n


def _add_scene_args(p) -> None:
    from twin.cli.args import add_model_arguments

    add_model_arguments(p)
    p.add_argument(
        "--arms",
        type=_arms,
        default=1,
        metavar="N",
        help=(
            "a fleet: N copies of the model on a square grid, each at its own phase of the "
            "clip, drawn instanced (default 1)"
        ),
    )
    p.add_argument(
        "--clip",
        metavar="NAME|FILE",
        help=(
            "a clip embedded in the model (by name, see `twin model show`), a bundled clip "
            "(wave) or a twin clip file (.json). Default: the model's first clip; wave for "
            "the bundled arm; none (rest pose) for a model without clips"
        ),
    )


def _add_camera_args(p) -> None:
    g = p.add_argument_group(
        "camera", "Default: orbit the arm from yaw 45°, pitch 20°, far enough to fit it."
    )
    g.add_argument("--eye", type=_vec3, metavar="X,Y,Z", help="camera position (m)")
    g.add_argument("--target", type=_vec3, metavar="X,Y,Z", help="point looked at (m)")
    g.add_argument("--up", type=_vec3, metavar="X,Y,Z", help="up direction (default 0,1,0)")
    g.add_argument(
        "--fov",
        type=_fov,
        metavar="DEG",
        default=40.0,
        help="vertical field of view (default 40)",
    )
    g.add_argument("--yaw", type=_finite, metavar="DEG", help="orbit angle about +Y, from +Z")
    g.add_argument("--pitch", type=_pitch, metavar="DEG", help="orbit elevation")
    g.add_argument("--distance", type=_positive, metavar="M", help="orbit distance")


def register(sub) -> None:
    view = sub.add_parser(
        "view",
        help="open a window with the animated arm (or any rigged model) and an animation GUI",
        description=(
            "Open a window showing the GPU-skinned, Phong-lit arm, or any rigged model "
            "(MODEL or --model), playing its clip, with a GUI to play, scrub, switch clips "
            "and edit keyframes (per-joint sliders in degrees, X/Y/Z rotations for a "
            "character's joints), move the camera and light, and change the material. Press "
            "F1 or H in the window for its keys; mouse: left drag orbits, right drag pans, "
            "scroll zooms."
        ),
    )
    view.add_argument(
        "model_file",
        nargs="?",
        metavar="MODEL",
        help="model file to show (the same as --model FILE; default: the bundled arm)",
    )
    _add_scene_args(view)
    view.add_argument(
        "--size",
        type=parse_size,
        default=(1280, 720),
        metavar="WxH",
        help="window size (default 1280x720)",
    )
    view.add_argument("--no-gui", action="store_true", help="the model only, no GUI panels")
    view.add_argument("--no-floor", action="store_true", help="no floor grid")
    view.add_argument(
        "--frames",
        type=integer(1, 10**7),
        metavar="N",
        help="draw N frames, then exit (a smoke test)",
    )
    view.add_argument(
        "--screenshot", metavar="FILE.png", help="with --frames: save the last frame as a PNG"
    )
    from twin.app import add_hardware_arguments

    bus = view.add_argument_group(
        "servos",
        "With --sim or --port the viewer also streams to the servos (drive: the animation "
        "moves the arm, and the pose read back is drawn as a translucent ghost) or reads "
        "them (mirror: the arm on screen follows the servos, torque off). X in the window "
        "is an emergency stop.",
    )
    add_hardware_arguments(bus)
    bus.add_argument(
        "--mode",
        choices=("drive", "mirror"),
        help="what the servos do (default: drive when --sim or --port is given; mirror "
        "with --connect)",
    )
    from twin.cli.serve import add_connect_argument

    add_connect_argument(bus)
    view.set_defaults(func=run_view)

    render = sub.add_parser(
        "render",
        help="render a PNG of one moment or pose, or a GIF / MP4 of a time range, headless",
        description=(
            "Render the bundled arm, or any rigged model (--model: glTF, GLB, COLLADA, FBX, "
            ".x, ... playing its own clip, framed over the clip, lit and textured), without "
            "a display (OpenGL through EGL; Mesa's llvmpipe where there is no GPU). One of: "
            "--time S (the clip at S seconds), --pose JOINT=VALUE,... (a fixed pose: degrees "
            "for revolute joints, millimetres for prismatic ones, X,Y,Z degrees for a "
            "character's free joints), or --start S --end S (a GIF, or an MP4 when ffmpeg "
            "is installed, with a progress bar on stderr)."
        ),
    )
    _add_scene_args(render)
    when = render.add_mutually_exclusive_group(required=True)
    when.add_argument(
        "--time", type=number(0, what=" s"), metavar="S", help="one frame of the clip at S s"
    )
    when.add_argument(
        "--pose",
        metavar="JOINT=VALUE[,...]",
        help=(
            "one frame of a fixed pose; unlisted joints stay at rest. A joint with an axis "
            "takes one value (degrees, or mm for a sliding joint): shoulder=30. Any other "
            "joint takes a rotation from rest as X,Y,Z degrees (intrinsic XYZ): "
            "L_elbow=0,0,45"
        ),
    )
    when.add_argument(
        "--start", type=number(0, what=" s"), metavar="S", help="first time of a range (with --end)"
    )
    render.add_argument(
        "--end", type=number(0, what=" s"), metavar="S", help="end time of a range (with --start)"
    )
    render.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="output: .png for one frame, .gif or .mp4 for a range",
    )
    render.add_argument(
        "--size",
        type=parse_size,
        default=(640, 480),
        metavar="WxH",
        help="image size (default 640x480)",
    )
    render.add_argument(
        "--fps",
        type=_positive,
        default=20.0,
        metavar="N",
        help="frames per second of a range (default 20)",
    )
    render.add_argument(
        "--samples",
        type=integer(0, 16),
        default=4,
        metavar="N",
        help="multisampling (default 4; 0 for none)",
    )
    look = render.add_argument_group("look")
    look.add_argument(
        "--weights", action="store_true", help="colour each vertex by its bone weights"
    )
    look.add_argument("--no-texture", action="store_true", help="material colours only")
    look.add_argument("--wireframe", action="store_true", help="draw triangle edges")
    look.add_argument(
        "--no-floor",
        action="store_true",
        help="no floor (default: a floor under the model's lowest point over its clip)",
    )
    _add_camera_args(render)
    render.set_defaults(func=run_render)


# ---------------------------------------------------------------------- helpers


def parse_pose(text: str, skeleton):
    """--pose text → a Pose of skeleton (unlisted joints at rest).

    JOINT=V for a joint with an axis: degrees about a revolute joint's axis,
    millimetres along a prismatic one. JOINT=X,Y,Z for a free joint (a character's,
    see skeleton.free_joints): a
    rotation from its rest orientation by X, then Y, then Z degrees about its own
    axes (intrinsic XYZ), e.g. "L_elbow=0,0,45,shoulder=30". Entries are separated
    by commas or semicolons; a number after a free joint's first belongs to it."""
    from twin.animation.skeleton import free_joints
    from twin.math import quat_mul
    from twin.math.euler import quat_from_euler_xyz

    names = set(skeleton.joint_names)
    free_names = set(free_joints(skeleton))
    items: list[tuple[str, list[str]]] = []
    for token in filter(None, (t.strip() for t in text.replace(";", ",").split(","))):
        name, sep, number = token.partition("=")
        if sep:
            items.append((name.strip(), [number]))
        elif items:
            items[-1][1].append(token)
        else:
            raise ConfigError(f"--pose: {token!r} is not JOINT=DEG")
    values = skeleton.joint_values(skeleton.rest_pose())
    free: dict[int, np.ndarray] = {}
    for name, numbers in items:
        if name not in names:
            posable = [
                n for i, n in enumerate(skeleton.joint_names)
                if skeleton.joint_types[i] != "fixed" or n in free_names
            ]  # fmt: skip
            close = [n for n in posable if name.lower() in n.lower()][:3]
            hint = f"did you mean {', '.join(close)}? " if close else ""
            shown = ", ".join(posable[:8]) + (
                f", … ({len(posable) - 8} more)" if len(posable) > 8 else ""
            )
            raise ConfigError(
                f"--pose: unknown joint {name!r}; {hint}valid joints: {shown} "
                "(`twin model show FILE` lists them)"
            )
        try:
            v = np.array([float(x) for x in numbers])
        except ValueError:
            raise ConfigError(f"--pose: {name}={','.join(numbers)!r} is not a number") from None
        if not np.all(np.isfinite(v)):
            raise ConfigError(f"--pose: {name}={','.join(numbers)} is not a finite number")
        j = skeleton.index(name)
        kind = skeleton.joint_types[j]
        if name in free_names:
            if len(v) != 3:
                raise ConfigError(
                    f"--pose: joint {name!r} has no axis: give a rotation as X,Y,Z degrees, "
                    f"e.g. {name}=0,0,45"
                )
            free[j] = quat_from_euler_xyz(np.radians(v))
            continue
        if kind == "fixed":
            raise ConfigError(f"--pose: joint {name!r} is fixed")
        if len(v) != 1:
            raise ConfigError(
                f"--pose: joint {name!r} is {kind}: give one value "
                f"({'degrees' if kind == 'revolute' else 'millimetres'}), e.g. {name}=30"
            )
        values[j] = math.radians(v[0]) if kind == "revolute" else v[0] * 1e-3
    pose = skeleton.pose_from_values(values)
    for j, q in free.items():
        pose.rotations[j] = quat_mul(skeleton.rest_rotations[j], q)
    skeleton.apply_mimic(pose)
    return pose


def _apply_camera(args, scene, aspect: float) -> None:
    from twin.render.camera import clip_planes
    from twin.render.headless import frame_camera
    from twin.scene import Camera

    cam = scene.world.get(scene.camera, Camera)
    cam.fovy = math.radians(args.fov)
    lo, hi = scene.framing if scene.framing is not None else scene.bounds()
    orbit = frame_camera(
        cam,
        lo,
        hi,
        yaw_deg=45.0 if args.yaw is None else args.yaw,
        pitch_deg=20.0 if args.pitch is None else args.pitch,
        aspect=aspect,
    )
    if args.distance is not None:
        orbit.distance = args.distance
    if args.target is not None:
        orbit.target = args.target
    orbit.apply(cam)
    if args.eye is not None:
        cam.eye = args.eye
    if args.up is not None:
        cam.up = args.up
    forward = np.asarray(cam.target, float) - np.asarray(cam.eye, float)
    if np.linalg.norm(forward) < 1e-9:
        raise ConfigError("camera: --eye and --target are the same point")
    up = np.asarray(cam.up, float)
    if np.linalg.norm(up) < 1e-9:
        raise ConfigError("camera: --up must not be the zero vector")
    if np.linalg.norm(np.cross(forward / np.linalg.norm(forward), up / np.linalg.norm(up))) < 1e-6:
        raise ConfigError(
            f"camera: --up {','.join(f'{v:g}' for v in up)} is parallel to the view direction "
            "(from --eye to --target); give an --up across it, e.g. --up 0,0,-1"
        )
    clip_planes(cam, lo, hi)


def run_render(args) -> int:
    from twin.app import build_scene, model_from_args
    from twin.render.components import RenderSettings
    from twin.render.headless import HeadlessRenderer
    from twin.render.video import Progress, check_output, save_png, write_frames
    from twin.scene import Rig

    out = Path(args.out)
    ranged = args.start is not None
    if ranged and args.end is None:
        raise ConfigError("--start needs --end")
    if args.end is not None and not ranged:
        raise ConfigError("--end goes with --start")
    check_output(out, ranged)
    if ranged and args.end <= args.start:
        raise ConfigError(f"--end ({args.end:g}) must be after --start ({args.start:g})")

    scene = build_scene(model_from_args(args), args.clip, animate=args.pose is None, arms=args.arms)
    w, h = args.size
    if args.pose is not None:
        rig = scene.world.get(scene.rig, Rig)
        sk = rig.skeleton
        rig.pose.assign(parse_pose(args.pose, sk))
        scene.world.update(0.0)
    _warn_outside_limits(scene, args)
    _apply_camera(args, scene, w / h)

    settings = RenderSettings(
        shade_mode="weights" if args.weights else "material",
        textures=not args.no_texture,
        wireframe=args.wireframe,
        floor=not args.no_floor,
    )
    with HeadlessRenderer((w, h), samples=max(args.samples, 0), settings=settings) as hr:
        if not ranged:
            if args.time is not None:
                frame = next(hr.frames(scene, [args.time]))
            else:
                frame = hr.render(scene.world)
            save_png(out, frame)
            print(f"wrote {out} ({w}x{h})", file=sys.stderr)
            return 0
        n = int(round((args.end - args.start) * args.fps))
        if n < 1:
            raise ConfigError("the time range is shorter than one frame at this --fps")
        if n > MAX_FRAMES:
            raise ConfigError(
                f"--start {args.start:g} --end {args.end:g} at --fps {args.fps:g} is {n} frames; "
                f"at most {MAX_FRAMES} (shorten the range or lower --fps)"
            )
        times = args.start + np.arange(n) / args.fps
        progress = Progress(n, label=f"render {out.name}")
        written = write_frames(out, hr.frames(scene, times), n, args.fps, progress)
        progress.finish()
        print(f"wrote {out} ({written} frames, {w}x{h}, {args.fps:g} fps)", file=sys.stderr)
    return 0


def _warn_outside_limits(scene, args) -> None:
    """A clip key or --pose value outside the model's joint limits renders as given, with a
    warning naming it (the wrong unit, a typo): the picture would not show the cause."""
    from twin.animation import AnimationPlayer
    from twin.animation.clip import Clip, Track
    from twin.animation.limits import clip_outside_limits
    from twin.scene import Rig

    limits = getattr(scene.model, "joint_limits", None) or {}
    if not limits:
        return
    if args.pose is not None:
        sk = scene.world.get(scene.rig, Rig).skeleton
        tracks = {}
        for item in args.pose.replace(";", ",").split(","):  # JOINT=V of joints with an axis
            name, _, number = item.partition("=")
            name = name.strip()
            if name not in limits or name not in sk.joint_names:
                continue
            kind = sk.joint_types[sk.index(name)]
            if kind not in ("revolute", "prismatic"):
                continue
            v = float(number)  # parse_pose has checked it
            v = math.radians(v) if kind == "revolute" else v * 1e-3
            value_kind = "angle" if kind == "revolute" else "position"
            tracks[name] = Track(np.zeros(1), values=np.array([v]), value_kind=value_kind)
        problems = clip_outside_limits(Clip("--pose", tracks), limits)
        problems = [p.replace("tracks.", "--pose ").replace(" at 0 s", "") for p in problems]
    else:
        player = scene.world.try_get(scene.rig, AnimationPlayer)
        if player is None:
            return
        problems = clip_outside_limits(player.clip, limits)
    for p in problems:
        print(f"warning: {p}; rendered as given", file=sys.stderr)


def run_view(args) -> int:
    from twin.app import hardware_from_args

    if args.model_file:
        if args.model and args.model != args.model_file:
            raise ConfigError(f"two models given: {args.model_file} and --model {args.model}")
        args.model = args.model_file

    if args.connect:  # the arm `twin serve` serves, instead of a port
        from twin.cli.serve import remote_hook

        return _view(args, remote_hook(args, args.mode or "mirror"))
    mode = args.mode or ("drive" if (args.sim or args.port) else None)
    with hardware_from_args(args, mode) as hook:
        return _view(args, hook)


def _view(args, hardware=None) -> int:
    from twin.app import build_scene, model_from_args, stop_hardware
    from twin.exit_guard import Terminated
    from twin.render.components import RenderSettings
    from twin.render.window import Viewer

    mode = getattr(hardware, "mode", None)
    model = model_from_args(args, getattr(hardware, "config", None))
    scene = build_scene(
        model, args.clip, animate=mode != "mirror", hardware=hardware, arms=args.arms
    )
    hw = scene.hardware
    try:
        viewer = Viewer(
            scene.world,
            scene.rig,
            size=args.size,
            gui=not args.no_gui,
            clip_path=scene.clip_path,
            materials=scene.materials,
            joint_limits=getattr(scene.model, "joint_limits", None),
            framing=scene.framing,
            clips=scene.model.clips,
            settings=RenderSettings(floor=not args.no_floor),
            title="twin view" + (f": {mode} {hardware.device}" if hw else ""),
        )
        viewer.controller.hardware = hw
        if hw is not None:
            from twin.exit_guard import on_display_lost

            on_display_lost(lambda: stop_hardware(hw, Terminated(signal.SIGHUP)))
        if args.frames is None:
            return viewer.run()
        try:
            for _ in range(max(args.frames, 1)):
                if not viewer.step():
                    break
            if args.screenshot and viewer.window is not None:
                from twin.render.video import save_png

                viewer.window.switch_to()
                viewer.draw(0.0)
                save_png(Path(args.screenshot), viewer.screenshot())
        finally:
            viewer.close()
        return 0
    except BaseException as exc:  # Ctrl-C: emergency stop; SIGTERM, SIGHUP, errors: on_exit
        if hw is not None:
            stop_hardware(hw, exc)
            hw = None
        raise
    finally:
        if hw is not None:
            stop_hardware(hw)


__all__ = ["parse_pose", "parse_size", "register", "run_render", "run_view", "RenderError"]
